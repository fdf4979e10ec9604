//! The viewer's on-screen controls: egui (input through egui-winit, or synthetic pointer events
//! from a script), laid out by `panel`, tessellated here and painted by `vk::UiPainter` into the
//! target over the frame. Hidden with H; a screenshot's frame is drawn without them.

use super::actions::Action;
use super::panel::{Panel, Shown};
use crate::error::Error;
use crate::vk::{Gpu, GpuImage, UiMesh, UiPainter, UiVertex};
use std::sync::Arc;
use winit::window::Window;

/// A pointer event a script sends instead of a mouse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pointer {
    /// To window pixel (x, y).
    At(f64, f64),
    /// To the TF editor's point of value v and opacity a (both 0..1).
    AtTf(f64, f64),
    /// To the crop box's handle on face `handles::FACES[i]` (x0 x1 y0 y1 z0 z1).
    AtCrop(usize),
    /// By (dx, dy) window pixels from where it is.
    By(f64, f64),
    Press,
    Release,
}

pub(super) struct Controls {
    painter: UiPainter,
    ctx: egui::Context,
    state: egui_winit::State,
    /// The font atlas as egui last described it (premultiplied RGBA), for partial updates.
    atlas: Option<([usize; 2], Vec<u8>)>,
    pub(super) visible: bool,
    synthetic: Vec<egui::Event>,
    pointer: egui::Pos2,
    primitives: Vec<egui::ClippedPrimitive>,
    pixels_per_point: f32,
    pub(super) panel: Panel,
    /// `window-shot` paths, saved from the next frame with the controls on it.
    window_shots: Vec<std::path::PathBuf>,
    /// Why the controls could not go on (their atlas did not fit): they stay hidden.
    broken: Option<String>,
}

impl Controls {
    pub(super) fn new(
        gpu: &Arc<Gpu>,
        window: &Window,
        target_format: crate::vk::Format,
        (histogram, data_range): (Vec<f64>, (f64, f64)),
    ) -> Result<Controls, Error> {
        let ctx = egui::Context::default();
        let state = egui_winit::State::new(
            ctx.clone(),
            egui::ViewportId::ROOT,
            window,
            Some(window.scale_factor() as f32),
            None,
            Some(gpu.info().max_image_dimension_2d as usize),
        );
        let mut controls = Controls {
            painter: UiPainter::new(gpu, target_format)?,
            ctx,
            state,
            atlas: None,
            visible: true,
            synthetic: Vec::new(),
            pointer: egui::Pos2::ZERO,
            primitives: Vec::new(),
            pixels_per_point: window.scale_factor() as f32,
            panel: Panel::new(histogram, data_range),
            window_shots: Vec::new(),
            broken: None,
        };
        // The font atlas now, at the size the panel needs (its glyphs drawn once, with the
        // window's own input settings), so that it is in the ledger before the renderer plans.
        let input = controls.state.take_egui_input(window);
        let output = controls.ctx.run(input, |ctx| {
            egui::CentralPanel::default().show(ctx, |ui| {
                let text: String = (' '..='~').collect();
                for style in [
                    egui::TextStyle::Small,
                    egui::TextStyle::Body,
                    egui::TextStyle::Button,
                ] {
                    ui.label(egui::RichText::new(&text).text_style(style));
                }
                ui.heading(&text);
            });
        });
        controls.update_atlas(output.textures_delta)?;
        Ok(controls)
    }

    /// Bytes the controls hold in the ledger (category `ui`).
    pub(super) fn held_bytes(&self) -> u64 {
        self.painter.held_bytes()
    }

    /// A window event for the controls; true if they took it (the camera then leaves it).
    pub(super) fn on_window_event(
        &mut self,
        window: &Window,
        event: &winit::event::WindowEvent,
    ) -> bool {
        let response = self.state.on_window_event(window, event);
        self.visible && response.consumed
    }

    /// Whether the pointer is over the controls (a drag that starts there is theirs).
    pub(super) fn wants_pointer(&self) -> bool {
        self.visible && (self.ctx.wants_pointer_input() || self.ctx.is_pointer_over_area())
    }

    /// A script's pointer event, given to egui with the next frame.
    pub(super) fn synthetic(&mut self, pointer: Pointer) {
        let ppp = self.pixels_per_point;
        let event = match pointer {
            Pointer::At(x, y) => {
                self.pointer = egui::pos2(x as f32 / ppp, y as f32 / ppp);
                egui::Event::PointerMoved(self.pointer)
            }
            Pointer::AtTf(v, a) => {
                self.pointer = self.panel.tf_point_on_screen(v, a);
                egui::Event::PointerMoved(self.pointer)
            }
            Pointer::By(dx, dy) => {
                self.pointer += egui::vec2(dx as f32 / ppp, dy as f32 / ppp);
                egui::Event::PointerMoved(self.pointer)
            }
            Pointer::AtCrop(face) => {
                self.pointer = self.panel.handles.handle_on_screen(face);
                egui::Event::PointerMoved(self.pointer)
            }
            Pointer::Press | Pointer::Release => egui::Event::PointerButton {
                pos: self.pointer,
                button: egui::PointerButton::Primary,
                pressed: pointer == Pointer::Press,
                modifiers: egui::Modifiers::NONE,
            },
        };
        self.synthetic.push(event);
    }

    /// Lays the (shown) controls out for this frame and returns what the user asked for.
    pub(super) fn run(&mut self, window: &Window, shown: &Shown) -> Result<Vec<Action>, Error> {
        let mut input = self.state.take_egui_input(window);
        input.events.append(&mut self.synthetic);
        let mut actions = Vec::new();
        let panel = &mut self.panel;
        let output = self.ctx.run(input, |ctx| actions = panel.show(ctx, shown));
        self.state
            .handle_platform_output(window, output.platform_output);
        self.pixels_per_point = output.pixels_per_point;
        if let Err(e) = self.update_atlas(output.textures_delta) {
            // A larger atlas the budget has no room for: the viewer goes on without controls.
            eprintln!("viewer: the controls are hidden: {e}");
            self.visible = false;
            self.broken = Some(e.to_string());
        }
        self.primitives = self.ctx.tessellate(output.shapes, output.pixels_per_point);
        Ok(actions)
    }

    /// Applies egui's texture changes to the font atlas (the only texture the panel uses).
    fn update_atlas(&mut self, delta: egui::TexturesDelta) -> Result<(), Error> {
        let mut changed = false;
        for (id, image) in delta.set {
            if id != egui::TextureId::default() {
                continue;
            }
            let pixels: Vec<egui::Color32> = match &image.image {
                egui::ImageData::Color(c) => c.pixels.clone(),
                egui::ImageData::Font(f) => f.srgba_pixels(None).collect(),
            };
            let [w, h] = image.image.size();
            let rgba: Vec<u8> = pixels.iter().flat_map(|c| c.to_array()).collect();
            match (image.pos, self.atlas.as_mut()) {
                (Some([x0, y0]), Some((size, atlas))) => {
                    for row in 0..h {
                        let from = row * w * 4;
                        let to = ((y0 + row) * size[0] + x0) * 4;
                        atlas[to..to + w * 4].copy_from_slice(&rgba[from..from + w * 4]);
                    }
                }
                _ => self.atlas = Some(([w, h], rgba)),
            }
            changed = true;
        }
        if let (true, Some((size, rgba))) = (changed, &self.atlas) {
            let size = [size[0] as u32, size[1] as u32];
            self.painter.set_atlas(size, rgba)?;
        }
        Ok(())
    }

    /// Paints the last laid-out controls over the renderer's target, then saves the frame for
    /// any `window-shot` waiting (over `background`, as the window shows it).
    pub(super) fn paint(
        &mut self,
        renderer: &mut crate::render::SliceRenderer,
        background: [f64; 3],
    ) -> Result<(), Error> {
        self.paint_over(renderer.target())?;
        for path in std::mem::take(&mut self.window_shots) {
            let image = renderer.read_back(background)?;
            crate::output::write_png(&image, &path)?;
            println!("window shot {}", path.display());
        }
        Ok(())
    }

    fn paint_over(&mut self, target: &GpuImage) -> Result<(), Error> {
        if !self.visible {
            return Ok(());
        }
        let ppp = self.pixels_per_point;
        let [w, h, _] = target.desc().extent;
        let mut vertices: Vec<Vec<UiVertex>> = Vec::new();
        let mut clips = Vec::new();
        let mut indices = Vec::new();
        for primitive in &self.primitives {
            let egui::epaint::Primitive::Mesh(mesh) = &primitive.primitive else {
                continue;
            };
            let r = primitive.clip_rect;
            let (x0, y0) = ((r.min.x * ppp).max(0.0), (r.min.y * ppp).max(0.0));
            let (x1, y1) = ((r.max.x * ppp).min(w as f32), (r.max.y * ppp).min(h as f32));
            if x1 <= x0 || y1 <= y0 {
                continue;
            }
            vertices.push(
                mesh.vertices
                    .iter()
                    .map(|v| UiVertex {
                        position: [v.pos.x, v.pos.y],
                        uv: [v.uv.x, v.uv.y],
                        colour: v.color.to_array(),
                    })
                    .collect(),
            );
            indices.push(mesh.indices.clone());
            clips.push([
                x0 as u32,
                y0 as u32,
                (x1 - x0).ceil() as u32,
                (y1 - y0).ceil() as u32,
            ]);
        }
        let meshes: Vec<UiMesh> = (0..vertices.len())
            .map(|i| UiMesh {
                vertices: &vertices[i],
                indices: &indices[i],
                clip: clips[i],
            })
            .collect();
        let screen = [w as f32 / ppp, h as f32 / ppp];
        self.painter.paint(target, screen, &meshes)?;
        Ok(())
    }
}

impl super::App {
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
        };
        let actions = controls.run(&running.window, &shown)?;
        for action in actions {
            if self.apply(action)? == super::Flow::Quit {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The controls' H and a script's `ui` and pointer lines.
    pub(super) fn controls_action(&mut self, action: Action) {
        let Some(controls) = self.running.as_mut().and_then(|r| r.controls.as_mut()) else {
            return;
        };
        match action {
            Action::Ui(switch) => match &controls.broken {
                Some(why) => eprintln!("viewer: the controls stay hidden: {why}"),
                None => controls.visible = switch.apply(controls.visible),
            },
            Action::Pointer(pointer) => controls.synthetic(pointer),
            Action::WindowShot(path) => controls.window_shots.push(path),
            _ => {}
        }
    }
}
