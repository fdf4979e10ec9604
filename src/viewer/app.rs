//! The viewer's state and event loop: the window, GPU, renderer, swapchain and controls it
//! runs (`Running`), what the keys and the script change, one frame drawn and presented, and
//! the session's summary.

use super::actions::{self, Action, Awaited, BudgetChange};
use super::panel::PANEL_WIDTH;
use super::series::{Playback, TimeSeries};
use super::stream::Streaming;
use super::ui;

use crate::config::{Drawing, RenderConfig, Sampling, DEFAULT_MARCHED_SAMPLING};
use crate::error::Error;
use crate::render::SliceRenderer;
use crate::scene::{Mode, View};
use crate::slicing::Intermediate;
use crate::source::VolumeSource;
use crate::transfer::TransferFunction;
use crate::units::format_bytes;
use crate::vk::{Gpu, GpuDesc, Presented, Swapchain, WindowHandles};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle, RawWindowHandle};
use winit::window::{Window, WindowId};

/// What the viewer is given.
pub struct ViewerConfig {
    pub volume: Box<dyn VolumeSource>,
    /// How the volume is named in saved scenes (`synthetic:…` or a path).
    pub volume_spec: String,
    pub view: View,
    /// How it draws at the start (the keys change the mode and the drawing).
    pub render: RenderConfig,
    /// The device-memory budget; `None`: what the device allows (`Gpu::auto_budget`).
    pub budget: Option<u64>,
    pub device: Option<String>,
    pub validation: bool,
    pub script: Option<Vec<Action>>,
    /// While the user drags, sampling is lowered to hold this frame rate.
    pub target_fps: f64,
    /// The time series `volume` is one time point of, if it is one of several.
    pub series: Option<TimeSeries>,
    /// `--record DIR`: every presented frame (the volume, as a screenshot saves it) as
    /// `DIR/frame-NNNN.png`.
    pub record: Option<PathBuf>,
}

/// What a running viewer holds. Each part keeps what it needs alive (every device object holds
/// the GPU, and the GPU the window its surface is made for), so they may go in any order.
pub(super) struct Running {
    pub(super) controls: Option<ui::Controls>,
    pub(super) renderer: Option<SliceRenderer>,
    pub(super) swapchain: Option<Swapchain>,
    pub(super) gpu: Arc<Gpu>,
    pub(super) window: Arc<Window>,
}

pub(super) struct App {
    pub(super) config: ViewerConfig,
    pub(super) view: View,
    pub(super) home: View,
    pub(super) options: RenderConfig,
    pub(super) running: Option<Running>,
    pub(super) error: Option<Error>,
    pub(super) script: VecDeque<Action>,
    pub(super) waiting: u32,
    pub(super) drag: Option<(MouseButton, (f64, f64))>,
    pub(super) cursor: (f64, f64),
    /// What lies under the cursor (the status line), as of this frame.
    pub(super) status: Option<String>,
    pub(super) frame_ms: Vec<f64>,
    pub(super) second: (Instant, u32),
    pub(super) tf_index: usize,
    pub(super) budget_violations: u32,
    /// L is held: dragging moves the light instead of the camera.
    pub(super) light_held: bool,
    /// B: block outlines on.
    pub(super) outlines: bool,
    /// A scripted drag: frames left and degrees per frame.
    pub(super) scripted_drag: Option<(u32, f64, f64)>,
    /// Frame times while dragging (the others are in `frame_ms`).
    pub(super) drag_ms: Vec<f64>,
    /// Wall time of each frame drawn while a store streams: its step and the frame together.
    pub(super) streaming_ms: Vec<f64>,
    /// When the last frame was presented, and the time between presented frames (what a user
    /// sees as the frame rate), at rest and while dragging.
    pub(super) last_present: Option<Instant>,
    /// The figures of the last frame the device finished.
    pub(super) last_stats: crate::render::FrameStats,
    pub(super) rest_interval_ms: Vec<f64>,
    pub(super) drag_interval_ms: Vec<f64>,
    /// How much coarser than the scene's step frames are drawn while dragging (≥ 1).
    pub(super) coarsen: f64,
    /// What the script waits for before its next action, and since when.
    pub(super) awaiting: Option<(Awaited, Instant)>,
    /// The size of the last frame presented.
    pub(super) presented_size: Option<(u32, u32)>,
    /// Screenshots to save once the frame being drawn has been presented.
    pub(super) pending_screenshots: Vec<PathBuf>,
    /// The last change refused, shown in the title.
    pub(super) notice: Option<String>,
    /// A streamed store's refinement, a step per frame.
    pub(super) stream: Streaming,
    /// The time series played, if the volume is one.
    pub(super) playback: Option<Playback>,
    /// Frames written by `--record`.
    pub(super) recorded: u32,
}

impl App {
    pub(super) fn fail(&mut self, event_loop: &ActiveEventLoop, error: Error) {
        self.error.get_or_insert(error);
        event_loop.exit();
    }

    /// Makes the renderer again for the current view (mode, shading, drawing or size
    /// changed), keeping the resident blocks the new plan keeps: only what changed is uploaded.
    /// The old target may still be presenting; the swapchain holds it until its frame is done.
    /// `why` names the change in the line that says how many texel bytes it uploaded.
    pub(super) fn rebuild(&mut self, why: &str) -> Result<(), Error> {
        let Some(running) = self.running.as_mut() else {
            return Ok(());
        };
        let (volume, view) = (&*self.config.volume, &self.view);
        // A store's first plan streams in (`stream`); later ones are made resident whole.
        let first = running.renderer.is_none() && volume.streamed();
        let config = RenderConfig {
            progressive: first,
            ..self.options
        };
        let before = running.renderer.as_ref().map(SliceRenderer::uploaded_bytes);
        let mut renderer = match running.renderer.take() {
            Some(old) => old.rebuild(volume, view, config)?,
            None => SliceRenderer::new(&running.gpu, volume, view, config)?,
        };
        if let Some(before) = before {
            report_upload(why, renderer.uploaded_bytes() - before);
        }
        if self.outlines {
            renderer.set_outlines(true)?;
        }
        running.renderer = Some(renderer);
        if before.is_none() {
            self.start_series();
        }
        Ok(())
    }

    pub(super) fn resize(&mut self, size: PhysicalSize<u32>) -> Result<(), Error> {
        let Some(running) = self.running.as_mut() else {
            return Ok(());
        };
        let first = running.renderer.is_none();
        // The old swapchain lets its frames finish as it goes. A size the surface cannot have
        // leaves the window undrawn until the next resize, with the reason in the title.
        running.swapchain = None;
        match Swapchain::new(&running.gpu, size.width, size.height) {
            Ok(swapchain) => running.swapchain = swapchain,
            Err(e) if !first => {
                let text = format!("resize to {}×{} refused: {e}", size.width, size.height);
                eprintln!("viewer: {text}");
                self.notice = Some(text);
                return Ok(());
            }
            Err(e) => return Err(e.into()),
        }
        let Some((w, h)) = running
            .swapchain
            .as_ref()
            .map(|s| (s.extent.width, s.extent.height))
        else {
            return Ok(());
        };
        if [w, h] == [self.view.camera.width, self.view.camera.height] && !first {
            return Ok(());
        }
        let resized = |app: &mut App| {
            for camera in [&mut app.view.camera, &mut app.home.camera] {
                (camera.width, camera.height) = (w, h);
            }
            app.rebuild("resize")
        };
        if first {
            // The first renderer has nothing to go back to: failing to make it ends the viewer.
            resized(self)
        } else {
            // Otherwise the old size stays, drawn scaled into the window.
            self.survive("resize", resized)
        }
    }

    /// Re-plans under a new budget, uploading only the blocks whose level changes. A budget
    /// below what the scene needs is refused with its minimum, and the old one stays.
    pub(super) fn set_budget(&mut self, change: BudgetChange) -> Result<(), Error> {
        let Some(running) = self.running.as_mut() else {
            return Ok(());
        };
        let budget = change.from(running.gpu.memory_stats().budget);
        let Some(renderer) = running.renderer.as_mut() else {
            running.gpu.set_budget(budget);
            return Ok(());
        };
        let before = renderer.uploaded_bytes();
        renderer.set_budget(&*self.config.volume, &self.view, budget)?;
        report_upload("budget", renderer.uploaded_bytes() - before);
        Ok(())
    }

    /// Does what a key or a script line asks.
    pub(super) fn apply(&mut self, action: Action) -> Result<Flow, Error> {
        match action {
            Action::Orbit(dx, dy) => self.orbit(dx, dy),
            Action::Zoom(f) => self.zoom(f),
            Action::Drag(n, dx, dy) => {
                self.scripted_drag = Some((n, dx / n as f64, dy / n as f64));
                return Ok(Flow::Frames);
            }
            Action::Mode(m) => self.survive("mode", |app| {
                app.options.mode = m;
                app.rebuild("mode")
            })?,
            Action::Drawing(switch) => self.survive("drawing", |app| app.set_drawing(switch))?,
            Action::Inter(i) => self.view.inter = i,
            Action::NextInter => {
                self.view.inter = match self.view.inter {
                    Intermediate::Auto => Intermediate::Fixed(0),
                    Intermediate::Fixed(n) if n < 3 => Intermediate::Fixed(n + 1),
                    _ => Intermediate::Auto,
                };
            }
            Action::Shading(switch) => self.survive("shading", |app| {
                app.view.shading.enabled = switch.apply(app.view.shading.enabled);
                app.rebuild("shading")
            })?,
            Action::NextPreset => self.survive("TF preset", App::next_preset)?,
            Action::Outlines(switch) => self.survive("outlines", |app| {
                app.outlines = switch.apply(app.outlines);
                match app.running.as_mut().and_then(|r| r.renderer.as_mut()) {
                    Some(r) => r.set_outlines(app.outlines),
                    None => Ok(()),
                }
            })?,
            Action::Budget(change) => self.survive("budget", |app| app.set_budget(change))?,
            Action::Resize(w, h) => {
                if let Some(r) = &self.running {
                    let _ = r.window.request_inner_size(PhysicalSize::new(w, h));
                }
                self.awaiting = Some((Awaited::Size(w, h), Instant::now()));
                return Ok(Flow::Frames);
            }
            Action::ResetView => self.view.camera = self.home.camera,
            Action::Wait(n) => {
                self.waiting = n;
                return Ok(Flow::Frames);
            }
            Action::Screenshot(p) => {
                self.pending_screenshots.push(p);
                return Ok(Flow::Frames);
            }
            Action::Pick(x, y) => {
                self.centre_in_free_area();
                let text = self.picked_at(x, y).unwrap_or_else(|| "nothing".into());
                println!("pick {x} {y}: {text}");
            }
            Action::Key(name) => {
                let key = match name.as_str() {
                    "Escape" => Key::Named(NamedKey::Escape),
                    "Space" => Key::Named(NamedKey::Space),
                    c => Key::Character(c.into()),
                };
                if !self.key(key.clone(), true)? {
                    return Ok(Flow::Quit);
                }
                self.key(key, false)?;
            }
            Action::AwaitFile(path) => {
                self.awaiting = Some((Awaited::File(path), Instant::now()));
                return Ok(Flow::Frames);
            }
            Action::AwaitStreamed => {
                self.awaiting = Some((Awaited::Streamed, Instant::now()));
                return Ok(Flow::Frames);
            }
            Action::Edit(edit) => self.survive("edit", |app| app.edit(edit))?,
            // A window shot is saved from the next frame: the script waits for it, as for a
            // screenshot, so that a `quit` right after it does not lose it.
            Action::WindowShot(_) => {
                self.controls_action(action);
                return Ok(Flow::Frames);
            }
            Action::Ui(_) | Action::Help(_) | Action::Pointer(_) => self.controls_action(action),
            Action::Time(change) => self.survive("time", |app| app.change_time(change))?,
            Action::Play(switch) => self.survive("play", |app| app.set_playing(switch))?,
            Action::Fps(fps) => self.set_fps(fps),
            Action::Quit => return Ok(Flow::Quit),
        }
        Ok(Flow::Go)
    }

    /// The drawing asked for, or (M) marched and sliced in turn; 2^{2N} tiles have only slices,
    /// and the single pass refuses object-aligned mode (the rebuild says so, and is undone).
    pub(super) fn set_drawing(&mut self, change: actions::DrawingChange) -> Result<(), Error> {
        let drawing = match change {
            actions::DrawingChange::To(d) => d,
            actions::DrawingChange::Toggle if self.options.drawing == Drawing::Slices => {
                Drawing::Marched
            }
            actions::DrawingChange::Toggle => Drawing::Slices,
        };
        let marched = drawing != Drawing::Slices;
        if marched && self.options.tiles() {
            eprintln!("viewer: 2^{{2N}} tiles are drawn as slices");
            return Ok(());
        }
        self.options.drawing = drawing;
        // Slices sample every plane and leap nowhere; marched drawing gets back the sampling
        // and leaping it started with.
        self.options.sampling = match marched {
            true if self.config.render.marched() => self.config.render.sampling,
            true => DEFAULT_MARCHED_SAMPLING,
            false => Sampling::Uniform,
        };
        self.options.leaping = drawing == Drawing::Marched
            && self.config.render.leaping
            && !self.options.preintegrated();
        self.rebuild("drawing")
    }

    pub(super) fn next_preset(&mut self) -> Result<(), Error> {
        self.tf_index = (self.tf_index + 1) % TransferFunction::PRESETS.len();
        self.view.tf =
            TransferFunction::preset(TransferFunction::PRESETS[self.tf_index]).expect("a preset");
        if let Some(r) = self.running.as_mut().and_then(|r| r.renderer.as_mut()) {
            r.set_transfer_function(&*self.config.volume, &self.view)?;
        }
        Ok(())
    }

    /// One refinement step before the frame is drawn; the title's note says the progress.
    pub(super) fn stream_step(&mut self) -> Result<(), Error> {
        let Some(renderer) = self.running.as_mut().and_then(|r| r.renderer.as_mut()) else {
            return Ok(());
        };
        if let Some(note) = self
            .stream
            .step(renderer, &*self.config.volume, &self.view)?
        {
            self.notice = note;
        }
        Ok(())
    }

    /// Whether the renderer is still raising blocks (what `wait-streamed` waits for).
    pub(super) fn streaming(&self) -> bool {
        self.running
            .as_ref()
            .and_then(|r| r.renderer.as_ref())
            .is_some_and(SliceRenderer::refining)
    }

    pub(super) fn frame(&mut self) -> Result<bool, Error> {
        let (started, streaming) = (Instant::now(), self.streaming());
        self.stream_step()?;
        // A time point that cannot be shown (its plan over the budget, a read that failed)
        // pauses the series; the viewer says why and goes on with the one shown.
        if let Err(error) = self.play_step() {
            if let Some(playback) = self.playback.as_mut() {
                playback.playing = false;
            }
            self.survive("playing", |_| Err(error))?;
        }
        if self.config.script.is_some() && !self.step_script()? {
            return Ok(false);
        }
        if !self.run_controls()? {
            return Ok(false);
        }
        self.centre_in_free_area();
        // The status line: what lies under the cursor, while it is over the view.
        self.status = match self.drag {
            None => self.picked_at(self.cursor.0, self.cursor.1),
            Some(_) => None,
        };
        let dragging = self.drag.is_some() || self.scripted_drag.is_some();
        let Some(running) = self.running.as_mut() else {
            return Ok(true);
        };
        let (Some(renderer), Some(swapchain)) =
            (running.renderer.as_mut(), running.swapchain.as_mut())
        else {
            return Ok(true);
        };
        // While the user drags, draw fewer slices (no intermediate slices, a longer step, as
        // coarse as holding --target-fps needs); full quality once the view rests.
        let mut view = self.view.clone();
        if dragging {
            view.inter = Intermediate::Fixed(0);
            view.step_voxels *= self.coarsen;
        }
        // Recorded while the device draws the frame before; what comes back is the figures of
        // the frames it has finished meanwhile.
        let done = renderer.draw(&view)?;
        // A screenshot's frame is the volume alone.
        if let (Some(controls), true) = (
            running.controls.as_mut(),
            self.pending_screenshots.is_empty(),
        ) {
            controls.paint(renderer, self.view.background)?;
        }
        for stats in &done {
            let ms = stats.gpu_ms.unwrap_or(stats.wall_ms);
            if dragging {
                let budget_ms = 1000.0 / self.config.target_fps.max(1.0);
                self.coarsen = if ms > budget_ms {
                    (self.coarsen * 1.25).min(8.0)
                } else {
                    (self.coarsen / 1.1).max(1.0)
                };
            }
            match dragging {
                true => self.drag_ms.push(ms),
                false => self.frame_ms.push(ms),
            }
        }
        if let Some(&stats) = done.last() {
            self.last_stats = stats;
        }
        let presented = swapchain.present(renderer.target())?;
        if presented != Presented::OutOfDate {
            self.presented_size = Some((swapchain.extent.width, swapchain.extent.height));
        }
        let memory = running.gpu.memory_stats();
        if memory.held > memory.budget || memory.allocator_reserved > memory.budget {
            self.budget_violations += 1;
        }
        let now = Instant::now();
        let last = self.last_present.replace(now);
        let interval = last.map(|last| (now - last).as_secs_f64() * 1e3);
        if let Some(interval) = interval {
            match dragging {
                true => self.drag_interval_ms.push(interval),
                false => self.rest_interval_ms.push(interval),
            }
        }
        if streaming {
            self.streaming_ms
                .push(started.elapsed().as_secs_f64() * 1e3);
        }
        self.second.1 += 1;
        let per_level = (self.second.0.elapsed().as_secs_f64() >= 1.0)
            .then(|| renderer.block_summary().per_level);
        let window = running.window.clone();
        if let Some(per_level) = per_level {
            let stats = self.last_stats;
            window.set_title(&self.second_line(&stats, &memory, per_level));
        }
        if presented == Presented::OutOfDate {
            let size = window.inner_size();
            self.resize(size)?;
        } else {
            for path in std::mem::take(&mut self.pending_screenshots) {
                self.screenshot(&path)?;
            }
            if let Some(dir) = self.config.record.clone() {
                self.record_frame(&dir)?;
            }
        }
        self.step_presented(interval);
        Ok(true)
    }

    /// The once-a-second line (printed, and the title with the last refused change).
    pub(super) fn second_line(
        &mut self,
        stats: &crate::render::FrameStats,
        memory: &crate::vk::MemoryStats,
        per_level: Vec<usize>,
    ) -> String {
        let fps = self.second.1 as f64 / self.second.0.elapsed().as_secs_f64();
        let mode = match self.options.mode {
            Mode::ObjectAligned => "object-aligned",
            Mode::ImageAligned => "image-aligned",
        };
        let line = format!(
            "{fps:.1} fps, {:.1} ms, {mode}, {} slices, {:.1}/{:.1} MiB, blocks per level {per_level:?}",
            stats.gpu_ms.unwrap_or(stats.wall_ms),
            stats.slices,
            memory.held as f64 / (1 << 20) as f64,
            memory.budget as f64 / (1 << 20) as f64,
        );
        println!("{line}");
        self.second = (Instant::now(), 0);
        let notice = self
            .notice
            .as_deref()
            .map(|n| format!(" — {n}"))
            .unwrap_or_default();
        format!("volslice — {line}{notice}")
    }

    /// A key went down or up: L is held while dragging moves the light; other keys act.
    pub(super) fn key(&mut self, key: Key, pressed: bool) -> Result<bool, Error> {
        if matches!(&key, Key::Character(c) if c.eq_ignore_ascii_case("l")) {
            self.light_held = pressed;
            return Ok(true);
        }
        match actions::key_action(&key).filter(|_| pressed) {
            Some(action) => Ok(self.apply(action)? != Flow::Quit),
            None => Ok(true),
        }
    }
}

/// One line per change that re-plans or rebuilds: what it moved to the device.
fn report_upload(why: &str, bytes: u64) {
    println!("viewer: {why} uploaded {bytes} texel bytes");
}

/// What the viewer does after an action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Flow {
    /// Go on with the next action.
    Go,
    /// Let frames pass before the next scripted action.
    Frames,
    Quit,
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.running.is_some() {
            return;
        }
        // The view's size beside the panel, so that the volume keeps the area it asked for. A
        // script starts with the controls hidden (`ui on` shows them), so its window is the
        // view's size.
        let (width, height) = (self.view.camera.width, self.view.camera.height);
        let panel_points = match self.config.script {
            None => PANEL_WIDTH as f64,
            Some(_) => 0.0,
        };
        let attributes = Window::default_attributes()
            .with_title("volslice")
            .with_inner_size(PhysicalSize::new(width + panel_points as u32, height));
        let window = match event_loop.create_window(attributes) {
            Ok(w) => Arc::new(w),
            Err(e) => {
                return self.fail(
                    event_loop,
                    Error::Scene(format!("cannot open a window: {e}")),
                )
            }
        };
        let panel = (panel_points * window.scale_factor()).round() as u32;
        if panel != panel_points as u32 {
            let _ = window.request_inner_size(PhysicalSize::new(width + panel, height));
        }
        eprintln!(
            "viewer: window {}×{height}: the view's {width}×{height} beside the panel",
            width + panel
        );
        let handles = match (window.display_handle(), window.window_handle()) {
            (Ok(d), Ok(w)) => WindowHandles {
                display: d.as_raw(),
                window: w.as_raw(),
                owner: window.clone(),
            },
            _ => {
                return self.fail(
                    event_loop,
                    Error::Scene("the window has no handles for a Vulkan surface".into()),
                )
            }
        };
        let desc = GpuDesc {
            validation: self.config.validation,
            device: self.config.device.clone(),
            // Under `auto`, opened under a budget nothing reaches, then given the device's own.
            budget: self.config.budget.unwrap_or(u64::MAX / 2),
            allocation_limit: None,
            window: Some(handles),
            faults: Default::default(),
        };
        let gpu = match Gpu::new(&desc) {
            Ok(g) => g,
            Err(e) => return self.fail(event_loop, e.into()),
        };
        let budget = match self.config.budget {
            Some(budget) => budget,
            None => {
                let (budget, why) = gpu.auto_budget();
                eprintln!("budget auto: {} ({budget} B; {why})", format_bytes(budget));
                if !gpu.set_budget(budget) {
                    let e = Error::Scene(format!(
                        "budget auto: {} is less than the device already holds",
                        format_bytes(budget)
                    ));
                    return self.fail(event_loop, e);
                }
                budget
            }
        };
        eprintln!(
            "device {}: {} ({}), budget {}",
            gpu.info().index,
            gpu.info().name,
            gpu.info().device_type,
            format_bytes(budget)
        );
        eprintln!("controls: {}", actions::CONTROLS);
        // The X window's id, for a test (or a person) to capture what the screen shows.
        if let Ok(handle) = window.window_handle() {
            match handle.as_raw() {
                RawWindowHandle::Xlib(x) => println!("viewer: window 0x{:x}", x.window),
                RawWindowHandle::Xcb(x) => println!("viewer: window 0x{:x}", x.window.get()),
                _ => {}
            }
        }
        let controls = self.make_controls(&gpu, &window);
        self.running = Some(Running {
            controls,
            renderer: None,
            swapchain: None,
            gpu,
            window: window.clone(),
        });
        if let Err(e) = self.resize(window.inner_size()) {
            self.fail(event_loop, e);
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let taken = self.controls_take(&event);
        let result = match event {
            WindowEvent::KeyboardInput { .. } | WindowEvent::MouseWheel { .. } if taken => Ok(true),
            WindowEvent::MouseInput { .. } if taken => {
                self.drag = None;
                Ok(true)
            }
            WindowEvent::CloseRequested => Ok(false),
            WindowEvent::Resized(size) => self.resize(size).map(|_| true),
            WindowEvent::RedrawRequested => self.frame(),
            WindowEvent::KeyboardInput { event, .. } => {
                self.key(event.logical_key, event.state == ElementState::Pressed)
            }
            WindowEvent::MouseInput { state, button, .. } => {
                self.drag = (state == ElementState::Pressed).then_some((button, self.cursor));
                Ok(true)
            }
            WindowEvent::CursorMoved { position, .. } => {
                let (x, y) = (position.x, position.y);
                if let Some((button, (px, py))) = self.drag {
                    let (dx, dy) = (x - px, y - py);
                    match button {
                        MouseButton::Left if self.light_held => self.move_light(dx * 0.4, dy * 0.4),
                        MouseButton::Left => self.orbit(dx * 0.4, dy * 0.4),
                        MouseButton::Right => self.zoom((1.0 + dy * 0.005).max(0.1)),
                        MouseButton::Middle => self.pan(dx, dy),
                        _ => {}
                    }
                    self.drag = Some((button, (x, y)));
                }
                self.cursor = (x, y);
                Ok(true)
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                self.zoom(1.1f64.powf(lines));
                Ok(true)
            }
            _ => Ok(true),
        };
        match result {
            Ok(true) => {}
            Ok(false) => event_loop.exit(),
            Err(e) => self.fail(event_loop, e),
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(r) = &self.running {
            r.window.request_redraw();
        }
    }
}

/// What a session did, printed when the window closes.
#[derive(Clone, Debug)]
pub struct Summary {
    pub frames: usize,
    /// At rest (full quality).
    pub median_frame_ms: f64,
    /// While dragging (lowered sampling); 0 when there was no drag.
    pub median_drag_ms: f64,
    pub drag_frames: usize,
    /// Frames drawn while a store streamed, and their wall times (step and frame).
    pub streaming_ms: Vec<f64>,
    /// Milliseconds between presented frames, at rest and while dragging.
    pub rest_interval_ms: Vec<f64>,
    pub drag_interval_ms: Vec<f64>,
    /// gpu-allocator's reserved peak over the session.
    pub peak: u64,
    /// The ledger's peak over the session.
    pub ledger_peak: u64,
    pub budget: u64,
    pub budget_violations: u32,
    /// Frames `--record` wrote.
    pub recorded: u32,
    /// A time series: each step's time from being asked for to its first frame presented,
    /// where it had been staged and where not, and the intervals between frames while playing.
    pub staged_step_ms: Vec<f64>,
    pub unstaged_step_ms: Vec<f64>,
    pub playing_interval_ms: Vec<f64>,
}

/// Opens the window and runs until it is closed, Esc/Q is pressed or the script quits.
pub fn run(mut config: ViewerConfig) -> Result<Summary, Error> {
    let event_loop = EventLoop::new().map_err(|e| {
        Error::Scene(format!(
            "cannot start the window system (is DISPLAY set?): {e}"
        ))
    })?;
    let options = config.render;
    let playback = config.series.take().map(|series| {
        let v = &*config.volume;
        let voxels: u64 = v.dims().iter().map(|&d| d as u64).product();
        // A streamed time point holds its host cache (and statistics far smaller), not its
        // voxels.
        let bytes = match v.cache_report() {
            Some(cache) if v.streamed() => cache.budget,
            _ => voxels * (v.kind().bytes() * v.channel_count()) as u64,
        };
        Playback::new(series, bytes)
    });
    let script: VecDeque<Action> = config.script.clone().unwrap_or_default().into();
    let mut app = App {
        view: config.view.clone(),
        home: config.view.clone(),
        config,
        options,
        running: None,
        error: None,
        script,
        waiting: 0,
        drag: None,
        cursor: (0.0, 0.0),
        status: None,
        frame_ms: Vec::new(),
        second: (Instant::now(), 0),
        tf_index: 0,
        budget_violations: 0,
        light_held: false,
        outlines: false,
        scripted_drag: None,
        drag_ms: Vec::new(),
        streaming_ms: Vec::new(),
        last_present: None,
        last_stats: Default::default(),
        rest_interval_ms: Vec::new(),
        drag_interval_ms: Vec::new(),
        coarsen: 2.0,
        awaiting: None,
        presented_size: None,
        pending_screenshots: Vec::new(),
        notice: None,
        stream: Streaming::new(),
        playback,
        recorded: 0,
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| Error::Scene(format!("window event loop: {e}")))?;
    let (peak, ledger_peak, budget) = app.running.as_ref().map_or((0, 0, 0), |r| {
        let m = r.gpu.memory_stats();
        (m.allocator_reserved_peak, m.peak, m.budget)
    });
    // Free the device's objects (the swapchain lets its frames finish as it goes), then report.
    app.running = None;
    if let Some(e) = app.error {
        return Err(e);
    }
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    Ok(Summary {
        frames: app.frame_ms.len() + app.drag_ms.len(),
        median_frame_ms: median(&app.frame_ms),
        median_drag_ms: median(&app.drag_ms),
        drag_frames: app.drag_ms.len(),
        streaming_ms: app.streaming_ms.clone(),
        rest_interval_ms: app.rest_interval_ms.clone(),
        drag_interval_ms: app.drag_interval_ms.clone(),
        peak,
        ledger_peak,
        budget,
        budget_violations: app.budget_violations,
        recorded: app.recorded,
        staged_step_ms: app
            .playback
            .as_ref()
            .map_or(Vec::new(), |p| p.staged_ms.clone()),
        unstaged_step_ms: app
            .playback
            .as_ref()
            .map_or(Vec::new(), |p| p.unstaged_ms.clone()),
        playing_interval_ms: app
            .playback
            .as_ref()
            .map_or(Vec::new(), |p| p.playing_interval_ms.clone()),
    })
}
