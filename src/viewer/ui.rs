//! The viewer's on-screen controls: egui (input through egui-winit, or synthetic pointer events
//! from a script), laid out by `panel`, tessellated here and painted by `vk::UiPainter` into the
//! target over the frame. Hidden with H; a screenshot's frame is drawn without them.

use super::actions::{Action, Pointer};
use super::panel::Panel;
use super::shown::Shown;
use crate::error::Error;
use crate::vk::{Gpu, GpuImage, UiMesh, UiPainter, UiVertex};
use std::sync::Arc;
use winit::window::Window;

pub(super) struct Controls {
    pub(super) painter: UiPainter,
    pub(super) ctx: egui::Context,
    pub(super) state: egui_winit::State,
    /// The font atlas as egui last described it (premultiplied RGBA), for partial updates.
    pub(super) atlas: Option<([usize; 2], Vec<u8>)>,
    pub(super) visible: bool,
    /// The keys shown in a window over the view (F1 or ?).
    pub(super) help: bool,
    pub(super) synthetic: Vec<egui::Event>,
    pub(super) pointer: egui::Pos2,
    pub(super) primitives: Vec<egui::ClippedPrimitive>,
    pub(super) pixels_per_point: f32,
    pub(super) panel: Panel,
    /// `window-shot` paths, saved from the next frame with the controls on it.
    pub(super) window_shots: Vec<std::path::PathBuf>,
    /// Why the controls could not go on (their atlas did not fit): they stay hidden.
    pub(super) broken: Option<String>,
    /// What the panel leaves of the window at the last layout, in points.
    pub(super) free_area: Option<egui::Rect>,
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
            help: false,
            synthetic: Vec::new(),
            pointer: egui::Pos2::ZERO,
            primitives: Vec::new(),
            pixels_per_point: window.scale_factor() as f32,
            panel: Panel::new(histogram, data_range),
            window_shots: Vec::new(),
            broken: None,
            free_area: None,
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
        let (panel, help, free_area) = (&mut self.panel, self.help, &mut self.free_area);
        let output = self.ctx.run(input, |ctx| {
            actions = panel.show(ctx, shown);
            *free_area = Some(ctx.available_rect());
            if let Some(text) = shown.status {
                status_line(ctx, text, ctx.available_rect().width() - 12.0);
            }
            if help {
                show_keys(ctx);
            }
        });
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

    /// What the panel leaves of the window, in whole pixels [x, y, width, height], while the
    /// controls are shown: where the viewer centres the volume, and what a screenshot keeps.
    pub(super) fn free_rect_px(&self) -> Option<[u32; 4]> {
        let free = self.free_area.filter(|_| self.visible)?;
        let px = |points: f32| (points * self.pixels_per_point).round().max(0.0) as u32;
        let (x0, y0) = (px(free.min.x), px(free.min.y));
        let (x1, y1) = (px(free.max.x), px(free.max.y));
        (x1 > x0 && y1 > y0).then_some([x0, y0, x1 - x0, y1 - y0])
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

/// The keys, one a line, in a window at the top left of the view (F1 or ? closes it).
/// The status line at the bottom left of the view: what lies under the cursor.
/// The status line at the bottom left of the view, at most `width` points wide (it wraps
/// rather than run under the panel): what lies under the cursor.
fn status_line(ctx: &egui::Context, text: &str, width: f32) {
    egui::Area::new(egui::Id::new("volslice status"))
        .anchor(egui::Align2::LEFT_BOTTOM, [6.0, -6.0])
        .interactable(false)
        .show(ctx, |ui| {
            egui::Frame::popup(ui.style()).show(ui, |ui| {
                ui.set_max_width(width.max(80.0));
                ui.label(egui::RichText::new(text).monospace());
            });
        });
}

fn show_keys(ctx: &egui::Context) {
    egui::Window::new("Keys (F1 or ? to close)")
        .anchor(egui::Align2::LEFT_TOP, [8.0, 8.0])
        .collapsible(false)
        .resizable(false)
        .show(ctx, |ui| {
            for key in super::actions::CONTROLS.split(" · ") {
                ui.label(key);
            }
        });
}
