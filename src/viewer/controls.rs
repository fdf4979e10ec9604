//! The viewer's side of its on-screen controls: made with the window, given the window's
//! events first, laid out each frame from what the viewer shows, and their actions applied as
//! keys are.

use super::actions::Action;
use super::app::{App, Flow};
use super::shown::Shown;
use super::ui::Controls;
use crate::error::Error;
use crate::vk::Gpu;
use std::sync::Arc;
use winit::window::Window;

impl App {
    /// Makes the controls for the new window, before the renderer plans, so that their memory
    /// is in the ledger first; if they cannot be made the viewer goes on without them.
    pub(super) fn make_controls(&self, gpu: &Arc<Gpu>, window: &Window) -> Option<Controls> {
        let volume = &self.config.volume;
        let histogram = match volume.histogram(256) {
            Ok(h) => h,
            Err(e) => {
                log::warn!("no histogram for the controls: {e}");
                vec![0.0; 256]
            }
        };
        let made = crate::render::SliceRenderer::target_format(gpu).and_then(|format| {
            Controls::new(gpu, window, format, (histogram, volume.value_range()))
        });
        match made {
            Ok(mut c) => {
                // Scripts start without them (`ui on` shows them): their screenshots and
                // captures are of the volume.
                c.visible = self.config.script.is_none();
                println!(
                    "viewer: the controls hold {} bytes (ledger category ui)",
                    c.held_bytes()
                );
                Some(c)
            }
            Err(e) => {
                eprintln!("viewer: no on-screen controls: {e}");
                None
            }
        }
    }

    /// Gives a window event to the controls first; true if they took it.
    pub(super) fn controls_take(&mut self, event: &winit::event::WindowEvent) -> bool {
        let Some(running) = self.running.as_mut() else {
            return false;
        };
        let Some(controls) = running.controls.as_mut() else {
            return false;
        };
        let taken = controls.on_window_event(&running.window, event);
        let press = matches!(
            event,
            winit::event::WindowEvent::MouseInput {
                state: winit::event::ElementState::Pressed,
                ..
            }
        );
        taken || (press && controls.wants_pointer())
    }

    /// Lays the controls out for this frame and applies what they ask, as keys are applied.
    pub(super) fn run_controls(&mut self) -> Result<bool, Error> {
        let Some(running) = self.running.as_mut() else {
            return Ok(true);
        };
        let (Some(controls), Some(renderer)) =
            (running.controls.as_mut(), running.renderer.as_ref())
        else {
            return Ok(true);
        };
        if !controls.visible {
            // Nothing to lay out: what the window sent while hidden is dropped, not acted on
            // once the controls come back.
            controls.state.take_egui_input(&running.window);
            return Ok(true);
        }
        let memory = running.gpu.memory_stats();
        let summary = renderer.block_summary();
        let shown = Shown {
            view: &self.view,
            options: &self.options,
            memory: &memory,
            per_level: &summary.per_level,
            resident_images: summary.resident_images,
            frame_ms: &self.frame_ms,
            notice: self.notice.as_deref(),
            extent: self.config.volume.extent(),
            fixed: &renderer.plan().fixed.items,
            status: self.status.as_deref(),
            time: self.playback.as_ref().map(|p| p.state()),
        };
        let actions = controls.run(&running.window, &shown)?;
        for action in actions {
            if self.apply(action)? == Flow::Quit {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The controls' H and a script's `ui` and pointer lines.
    pub(super) fn controls_action(&mut self, action: Action) {
        // A script's pointer is the cursor too: the status line follows it.
        if let Action::Pointer(super::actions::Pointer::At(x, y)) = action {
            self.cursor = (x, y);
        }
        let Some(controls) = self.running.as_mut().and_then(|r| r.controls.as_mut()) else {
            return;
        };
        match action {
            Action::Ui(switch) => match &controls.broken {
                Some(why) => eprintln!("viewer: the controls stay hidden: {why}"),
                None => controls.visible = switch.apply(controls.visible),
            },
            // The keys are shown with the controls (the panel comes back with them).
            Action::Help(switch) => match &controls.broken {
                Some(_) => println!("viewer: keys: {}", super::actions::CONTROLS),
                None => {
                    controls.help = switch.apply(controls.help);
                    controls.visible |= controls.help;
                }
            },
            Action::Pointer(pointer) => controls.synthetic(pointer),
            Action::WindowShot(path) => controls.window_shots.push(path),
            _ => {}
        }
    }
}
