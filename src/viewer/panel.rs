//! The controls' panel on the right of the window: frame times, the transfer-function editor
//! over the volume's histogram (drag, double-click to add, right-click to remove, a colour per
//! point, presets, window/level), the render settings, and residency against the budget with a
//! budget slider. It only reads the viewer's state and returns `Action`s, which the viewer
//! applies as it applies keys and script lines.

use super::actions::{Action, BudgetChange, ChannelEdit, DrawingChange, Edit, Switch, TimeChange};
use super::shown::{Shown, TimeState};
use crate::config::Drawing;
use crate::scene::{Blend, Mode, TfClassification};
use crate::transfer::TransferFunction;
use crate::units::format_bytes;
use egui::{Color32, Pos2, Rect, Sense, Stroke};

/// The panel's width in points.
pub const PANEL_WIDTH: f32 = 270.0;
/// Frame times the graph shows.
const FRAMES_SHOWN: usize = 120;
/// How near (in points) the pointer must be to pick a TF point.
const PICK_RADIUS: f32 = 10.0;

/// The panel's own state between frames.
pub(super) struct Panel {
    /// Fractions of voxels in equal bins over the data's range, and that range.
    histogram: Vec<f64>,
    data_range: (f64, f64),
    log_scale: bool,
    dragging: Option<usize>,
    selected: Option<usize>,
    /// The budget slider's value while it is being dragged (MiB).
    budget_mib: Option<f64>,
    /// Where the TF editor was last laid out (points).
    tf_rect: Option<Rect>,
    /// The crop box's sliders while one is dragged (world units: lo, hi).
    crop: Option<[[f64; 3]; 2]>,
    /// The path the TF is loaded from and saved to (ParaView .json, or Slicer .vp to load).
    tf_path: String,
    /// The crop box's handles in the view.
    pub(super) handles: super::handles::CropHandles,
    /// Several channels drawn together: the one the TF editor and the range edit.
    channel: usize,
}

impl Panel {
    pub(super) fn new(histogram: Vec<f64>, data_range: (f64, f64)) -> Panel {
        Panel {
            histogram,
            data_range,
            log_scale: true,
            dragging: None,
            selected: None,
            budget_mib: None,
            tf_rect: None,
            crop: None,
            tf_path: "volslice-tf.json".into(),
            handles: Default::default(),
            channel: 0,
        }
    }

    /// Where the TF editor shows value v at opacity a (0 0 before it was laid out).
    pub(super) fn tf_point_on_screen(&self, v: f64, a: f64) -> Pos2 {
        self.tf_rect.map_or(Pos2::ZERO, |r| {
            egui::pos2(
                r.left() + v as f32 * r.width(),
                r.bottom() - a as f32 * r.height(),
            )
        })
    }

    pub(super) fn show(&mut self, ctx: &egui::Context, shown: &Shown) -> Vec<Action> {
        let mut actions = Vec::new();
        egui::SidePanel::right("volslice controls")
            .exact_width(PANEL_WIDTH)
            .resizable(false)
            .show(ctx, |ui| {
                // Dragging is the editors' (a TF point), not the scroll area's.
                egui::ScrollArea::vertical()
                    .drag_to_scroll(false)
                    .show(ui, |ui| self.contents(ui, shown, &mut actions));
            });
        self.handles.show(ctx, shown, &mut actions);
        actions
    }

    fn contents(&mut self, ui: &mut egui::Ui, shown: &Shown, actions: &mut Vec<Action>) {
        {
            {
                ui.heading("volslice");
                frame_graph(ui, shown.frame_ms);
                ui.separator();
                self.tf_editor(ui, shown, actions);
                ui.separator();
                settings(ui, shown, actions);
                ui.separator();
                if let Some(time) = shown.time {
                    time_controls(ui, time, actions);
                    ui.separator();
                }
                if !shown.view.channels.is_empty() {
                    channel_controls(ui, shown, actions);
                    ui.separator();
                }
                self.clipping(ui, shown, actions);
                ui.separator();
                self.residency(ui, shown, actions);
                if let Some(notice) = shown.notice {
                    ui.colored_label(Color32::from_rgb(255, 160, 90), notice);
                }
                if ui.button("Save scene (volslice-scene.json)").clicked() {
                    let path = std::path::PathBuf::from("volslice-scene.json");
                    actions.push(Action::Edit(Edit::SaveScene(path)));
                }
                ui.weak("H hides this panel");
            }
        }
    }

    fn tf_editor(&mut self, ui: &mut egui::Ui, shown: &Shown, actions: &mut Vec<Action>) {
        ui.horizontal(|ui| {
            ui.strong("Transfer function");
            ui.checkbox(&mut self.log_scale, "log histogram");
        });
        // With several channels the editor shows and edits one of them: its TF and its range.
        let channels = &shown.view.channels;
        self.channel = self.channel.min(channels.len().saturating_sub(1));
        let editing = channels.get(self.channel).map(|c| (self.channel, c));
        let tf_edit = |tf: TransferFunction| match editing {
            Some((c, _)) => Action::Edit(Edit::Channel(c, ChannelEdit::Tf(tf))),
            None => Action::Edit(Edit::Tf(tf)),
        };
        ui.horizontal(|ui| {
            if !channels.is_empty() {
                egui::ComboBox::from_id_salt("tf channel")
                    .selected_text(format!("channel {}", self.channel))
                    .show_ui(ui, |ui| {
                        for c in 0..channels.len() {
                            ui.selectable_value(&mut self.channel, c, format!("channel {c}"));
                        }
                    });
            }
            egui::ComboBox::from_id_salt("tf preset")
                .selected_text("preset")
                .show_ui(ui, |ui| {
                    for name in TransferFunction::PRESETS {
                        if ui.selectable_label(false, name).clicked() {
                            let tf = TransferFunction::preset(name).expect("a preset");
                            actions.push(tf_edit(tf));
                        }
                    }
                });
        });
        let (tf, range) = match editing {
            Some((_, c)) => (&c.tf, c.range),
            None => (&shown.view.tf, shown.view.range),
        };
        // Clear of the scroll bar on the right, so a point at v = 1 can be picked.
        let size = egui::vec2(ui.available_width() - 14.0, 110.0);
        let (response, painter) = ui.allocate_painter(size, Sense::click_and_drag());
        let rect = response.rect;
        self.tf_rect = Some(rect);
        painter.rect_filled(rect, 0.0, Color32::from_gray(28));
        self.draw_histogram(&painter, rect, range);
        let mut points = tf.points().to_vec();
        let changed = self.edit_points(&response, rect, &mut points);
        draw_points(&painter, rect, &points, self.selected);
        let changed = self.point_colour(ui, &mut points) || changed;
        if changed {
            if let Ok(tf) = TransferFunction::new(points) {
                actions.push(tf_edit(tf));
            }
        }
        if let Some((lo, hi)) = window_level(ui, range) {
            actions.push(match editing {
                Some((c, _)) => Action::Edit(Edit::Channel(c, ChannelEdit::Range(lo, hi))),
                None => Action::Edit(Edit::Range(lo, hi)),
            });
        }
        self.tf_file(ui, actions);
    }

    /// Load (ParaView or Slicer) and save (ParaView) the TF at a path.
    fn tf_file(&mut self, ui: &mut egui::Ui, actions: &mut Vec<Action>) {
        ui.horizontal(|ui| {
            ui.add(egui::TextEdit::singleline(&mut self.tf_path).desired_width(130.0));
            let path = std::path::PathBuf::from(&self.tf_path);
            if ui.button("load").clicked() {
                match crate::scene::parse_tf_spec(&self.tf_path, std::path::Path::new("")) {
                    Ok(spec @ crate::scene::TfSpec::File(..)) => {
                        actions.push(Action::Edit(Edit::TfFile(spec)));
                    }
                    _ => eprintln!(
                        "viewer: {} is not a ParaView .json or Slicer .vp file",
                        self.tf_path
                    ),
                }
            }
            if ui.button("save").clicked() {
                actions.push(Action::Edit(Edit::SaveTf(path)));
            }
        });
    }

    fn draw_histogram(&self, painter: &egui::Painter, rect: Rect, (lo, hi): (f64, f64)) {
        let (dlo, dhi) = self.data_range;
        let n = self.histogram.len().max(1);
        let scale = |f: f64| match self.log_scale {
            true => (1.0 + f * 1e4).ln() / (1.0 + 1e4f64).ln(),
            false => f,
        };
        let top = self
            .histogram
            .iter()
            .copied()
            .map(scale)
            .fold(1e-12, f64::max);
        for (i, &f) in self.histogram.iter().enumerate() {
            let value = dlo + (i as f64 + 0.5) / n as f64 * (dhi - dlo);
            let v = (value - lo) / (hi - lo);
            if !(0.0..=1.0).contains(&v) {
                continue;
            }
            let x = rect.left() + v as f32 * rect.width();
            let height = (scale(f) / top) as f32 * rect.height();
            painter.line_segment(
                [
                    egui::pos2(x, rect.bottom()),
                    egui::pos2(x, rect.bottom() - height),
                ],
                Stroke::new(1.0, Color32::from_gray(90)),
            );
        }
    }

    /// Drag, double-click (add) and right-click (remove) on the editor; true if the points
    /// changed.
    fn edit_points(
        &mut self,
        response: &egui::Response,
        rect: Rect,
        points: &mut Vec<[f64; 5]>,
    ) -> bool {
        let Some(pos) = response.interact_pointer_pos().or(response.hover_pos()) else {
            return false;
        };
        let on_screen = |p: &[f64; 5]| {
            egui::pos2(
                rect.left() + p[0] as f32 * rect.width(),
                rect.bottom() - p[4] as f32 * rect.height(),
            )
        };
        let nearest_to = |at: Pos2| {
            points
                .iter()
                .enumerate()
                .map(|(i, p)| (i, on_screen(p).distance(at)))
                .filter(|&(_, d)| d <= PICK_RADIUS)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i)
        };
        let nearest = nearest_to(pos);
        let v = (((pos.x - rect.left()) / rect.width()) as f64).clamp(0.0, 1.0);
        let a = (((rect.bottom() - pos.y) / rect.height()) as f64).clamp(0.0, 1.0);
        if response.drag_started() {
            // The point under the press, not under the pointer once it has moved far enough
            // to count as a drag.
            let origin = response.ctx.input(|i| i.pointer.press_origin());
            self.dragging = nearest_to(origin.unwrap_or(pos));
            self.selected = nearest.or(self.selected);
        }
        if response.drag_stopped() {
            self.dragging = None;
        }
        if let (true, Some(i)) = (response.dragged(), self.dragging) {
            let lower = if i > 0 { points[i - 1][0] } else { 0.0 };
            let upper = points.get(i + 1).map_or(1.0, |p| p[0]);
            points[i][0] = v.clamp(lower, upper);
            points[i][4] = a;
            return true;
        }
        if response.double_clicked() {
            let tf = TransferFunction::new(points.clone()).ok();
            let [r, g, b, _] = tf.map_or([1.0; 4], |t| t.eval(v));
            let at = points.iter().position(|p| p[0] > v).unwrap_or(points.len());
            points.insert(at, [v, r, g, b, a]);
            self.selected = Some(at);
            return true;
        }
        if let (true, Some(i)) = (response.secondary_clicked(), nearest) {
            if points.len() > 2 {
                points.remove(i);
                self.selected = None;
                return true;
            }
        }
        if response.clicked() {
            self.selected = nearest;
        }
        false
    }

    /// The selected point's colour picker; true if it changed.
    fn point_colour(&mut self, ui: &mut egui::Ui, points: &mut [[f64; 5]]) -> bool {
        let Some(p) = self.selected.and_then(|i| points.get_mut(i)) else {
            ui.weak("drag a point, double-click to add, right-click to remove");
            return false;
        };
        let mut changed = false;
        ui.horizontal(|ui| {
            ui.label(format!("v {:.3}  a {:.3}", p[0], p[4]));
            let mut rgb = [p[1] as f32, p[2] as f32, p[3] as f32];
            if egui::color_picker::color_edit_button_rgb(ui, &mut rgb).changed() {
                (p[1], p[2], p[3]) = (rgb[0] as f64, rgb[1] as f64, rgb[2] as f64);
                changed = true;
            }
        });
        changed
    }

    fn residency(&mut self, ui: &mut egui::Ui, shown: &Shown, actions: &mut Vec<Action>) {
        let m = shown.memory;
        let budget = m.budget.max(1) as f32;
        ui.strong("Residency");
        ui.add(egui::ProgressBar::new(m.held as f32 / budget).text(format!(
            "{} of {}",
            format_bytes(m.held),
            format_bytes(m.budget)
        )));
        for &(category, bytes) in m.by_category.iter().filter(|(_, b)| *b > 0) {
            ui.horizontal(|ui| {
                ui.add_sized([70.0, 14.0], egui::Label::new(category.name()));
                ui.add(
                    egui::ProgressBar::new(bytes as f32 / budget)
                        .desired_width(PANEL_WIDTH - 90.0)
                        .text(format_bytes(bytes)),
                );
            });
        }
        ui.label(format!(
            "blocks per level {:?}, {} images resident",
            shown.per_level, shown.resident_images
        ));
        if let Some((name, bytes)) = shown.fixed.iter().find(|(n, _)| n.contains("transient")) {
            ui.label(format!("{name}: {}", format_bytes(*bytes)));
        }
        let mut mib = self
            .budget_mib
            .unwrap_or(m.budget as f64 / (1 << 20) as f64);
        let slider = egui::Slider::new(&mut mib, 1.0..=16384.0)
            .logarithmic(true)
            .text("budget MiB");
        let response = ui.add(slider);
        if response.changed() {
            self.budget_mib = Some(mib);
        }
        // Applied when the drag ends (or at once for a click or a typed value).
        if response.drag_stopped() || (response.changed() && !response.dragged()) {
            let bytes = (mib * (1 << 20) as f64) as u64;
            actions.push(Action::Budget(BudgetChange::To(bytes)));
            self.budget_mib = None;
        }
    }
}

/// The recent frame times as a line, with the last one.
fn frame_graph(ui: &mut egui::Ui, frame_ms: &[f64]) {
    let recent = &frame_ms[frame_ms.len().saturating_sub(FRAMES_SHOWN)..];
    let last = recent.last().copied().unwrap_or(0.0);
    let top = recent.iter().copied().fold(1.0, f64::max);
    ui.label(format!("{last:.1} ms a frame (graph up to {top:.0} ms)"));
    let (response, painter) =
        ui.allocate_painter(egui::vec2(ui.available_width(), 36.0), Sense::hover());
    let r = response.rect;
    painter.rect_filled(r, 0.0, Color32::from_gray(20));
    let line: Vec<Pos2> = recent
        .iter()
        .enumerate()
        .map(|(i, &ms)| {
            let x = r.left() + i as f32 / FRAMES_SHOWN as f32 * r.width();
            egui::pos2(x, r.bottom() - (ms / top) as f32 * r.height())
        })
        .collect();
    painter.add(egui::Shape::line(
        line,
        Stroke::new(1.0, Color32::LIGHT_GREEN),
    ));
}

/// The TF's points over the editor: the opacity line and a handle per point in its colour.
fn draw_points(painter: &egui::Painter, rect: Rect, points: &[[f64; 5]], selected: Option<usize>) {
    let on_screen = |p: &[f64; 5]| {
        egui::pos2(
            rect.left() + p[0] as f32 * rect.width(),
            rect.bottom() - p[4] as f32 * rect.height(),
        )
    };
    let line: Vec<Pos2> = points.iter().map(on_screen).collect();
    painter.add(egui::Shape::line(line, Stroke::new(1.5, Color32::WHITE)));
    for (i, p) in points.iter().enumerate() {
        let [r, g, b] = [p[1], p[2], p[3]].map(|c| (c.clamp(0.0, 1.0) * 255.0) as u8);
        let outline = match Some(i) == selected {
            true => Color32::YELLOW,
            false => Color32::WHITE,
        };
        painter.circle(
            on_screen(p),
            4.5,
            Color32::from_rgb(r, g, b),
            Stroke::new(1.0, outline),
        );
    }
}

/// Window/level of the value range, as numbers: what maps to v = 0 and v = 1. Returns the new
/// range if an end was changed (and the two stay ordered).
fn window_level(ui: &mut egui::Ui, (lo, hi): (f64, f64)) -> Option<(f64, f64)> {
    let (mut new_lo, mut new_hi) = (lo, hi);
    let speed = (hi - lo).abs().max(1e-6) * 0.005;
    ui.horizontal(|ui| {
        ui.label("range");
        ui.add(egui::DragValue::new(&mut new_lo).speed(speed));
        ui.add(egui::DragValue::new(&mut new_hi).speed(speed));
    });
    ((new_lo, new_hi) != (lo, hi) && new_hi > new_lo).then_some((new_lo, new_hi))
}

/// Several channels drawn together: each one shown or hidden, its colour and its TF preset (a
/// change re-classifies and re-plans, as `channel C …` does). The TF editor above edits the
/// TF and range (contrast limits) of the channel it names.
fn channel_controls(ui: &mut egui::Ui, shown: &Shown, actions: &mut Vec<Action>) {
    ui.strong("Channels");
    egui::Grid::new("channels").num_columns(3).show(ui, |ui| {
        for (c, channel) in shown.view.channels.iter().enumerate() {
            let mut visible = channel.visible;
            if ui.checkbox(&mut visible, format!("{c}")).changed() {
                actions.push(Action::Edit(Edit::Channel(
                    c,
                    ChannelEdit::Visible(visible),
                )));
            }
            let mut colour = channel.colour.map(|v| v as f32);
            if ui.color_edit_button_rgb(&mut colour).changed() {
                let colour = colour.map(|v| v as f64);
                actions.push(Action::Edit(Edit::Channel(c, ChannelEdit::Colour(colour))));
            }
            let current = TransferFunction::PRESETS
                .iter()
                .find(|name| TransferFunction::preset(name).as_ref() == Some(&channel.tf))
                .copied()
                .unwrap_or("(edited)");
            egui::ComboBox::from_id_salt(("channel tf", c))
                .selected_text(current)
                .show_ui(ui, |ui| {
                    for name in TransferFunction::PRESETS {
                        if ui.selectable_label(name == current, name).clicked() && name != current {
                            let tf = TransferFunction::preset(name).expect("a preset");
                            actions.push(Action::Edit(Edit::Channel(c, ChannelEdit::Tf(tf))));
                        }
                    }
                });
            ui.end_row();
        }
    });
}

/// A time series: play and pause, the time point as a slider, and the rate.
fn time_controls(ui: &mut egui::Ui, time: TimeState, actions: &mut Vec<Action>) {
    ui.strong("Time");
    ui.horizontal(|ui| {
        let label = if time.playing { "pause" } else { "play" };
        if ui.button(label).clicked() {
            actions.push(Action::Play(Switch::Toggle));
        }
        let mut t = time.shown;
        let slider = egui::Slider::new(&mut t, 0..=time.count - 1).text("t");
        if ui.add(slider).changed() && t != time.shown {
            actions.push(Action::Time(TimeChange::To(t)));
        }
    });
    ui.horizontal(|ui| {
        let mut fps = time.fps;
        let rate = egui::DragValue::new(&mut fps)
            .range(0.1..=240.0)
            .speed(0.5)
            .suffix(" time points/s");
        if ui.add(rate).changed() && fps != time.fps {
            actions.push(Action::Fps(fps));
        }
    });
}

/// Blend, mode, drawing, classification and shading.
fn settings(ui: &mut egui::Ui, shown: &Shown, actions: &mut Vec<Action>) {
    let o = shown.options;
    ui.strong("Rendering");
    egui::Grid::new("settings").num_columns(2).show(ui, |ui| {
        ui.label("blend");
        ui.horizontal(|ui| {
            for blend in [Blend::Composite, Blend::Max, Blend::Min] {
                if ui
                    .selectable_label(o.blend == blend, blend.label())
                    .clicked()
                    && o.blend != blend
                {
                    actions.push(Action::Edit(Edit::Blend(Some(blend))));
                }
            }
        });
        ui.end_row();
        ui.label("mode");
        ui.horizontal(|ui| {
            for (mode, name) in [
                (Mode::ImageAligned, "image"),
                (Mode::ObjectAligned, "object"),
            ] {
                if ui.selectable_label(o.mode == mode, name).clicked() && o.mode != mode {
                    actions.push(Action::Mode(mode));
                }
            }
        });
        ui.end_row();
        ui.label("drawing");
        ui.horizontal(|ui| {
            for drawing in [Drawing::Marched, Drawing::SinglePass, Drawing::Slices] {
                let name = drawing.label();
                if ui.selectable_label(o.drawing == drawing, name).clicked() && o.drawing != drawing
                {
                    actions.push(Action::Drawing(DrawingChange::To(drawing)));
                }
            }
        });
        ui.end_row();
        ui.label("classification");
        ui.horizontal(|ui| {
            for c in [TfClassification::Post, TfClassification::PreIntegrated] {
                if ui
                    .selectable_label(o.classification == c, c.label())
                    .clicked()
                    && o.classification != c
                {
                    actions.push(Action::Edit(Edit::Classification(c)));
                }
            }
        });
        ui.end_row();
        ui.label("shading");
        let mut shaded = shown.view.shading.enabled;
        if ui.checkbox(&mut shaded, "").changed() {
            let switch = if shaded { Switch::On } else { Switch::Off };
            actions.push(Action::Shading(switch));
        }
        ui.end_row();
    });
    sampling_and_light(ui, shown, actions);
}

impl Panel {
    /// The crop box as six sliders over the volume's box (applied when a drag ends, as it
    /// re-plans), and the clip plane on or off with its normal and offset.
    fn clipping(&mut self, ui: &mut egui::Ui, shown: &Shown, actions: &mut Vec<Action>) {
        ui.strong("Clipping");
        let half = shown.extent.map(|e| e / 2.0);
        let current = shown
            .view
            .clip_box
            .map_or([half.map(|h| -h), half], |(lo, hi)| {
                [lo.to_array(), hi.to_array()]
            });
        let mut crop = self.crop.unwrap_or(current);
        let mut released = false;
        for (axis, name) in ["x", "y", "z"].into_iter().enumerate() {
            let range = -half[axis]..=half[axis];
            ui.horizontal(|ui| {
                ui.label(name);
                for end in 0..2 {
                    let slider =
                        egui::Slider::new(&mut crop[end][axis], range.clone()).show_value(false);
                    let r = ui.add_sized([(PANEL_WIDTH - 40.0) / 2.0, 16.0], slider);
                    released |= r.drag_stopped() || (r.changed() && !r.dragged());
                    if r.changed() {
                        self.crop = Some(crop);
                    }
                }
            });
        }
        if released {
            self.crop = None;
            if (0..3).all(|a| crop[0][a] < crop[1][a]) {
                let (lo, hi) = (crop[0].into(), crop[1].into());
                actions.push(Action::Edit(Edit::ClipBox(lo, hi)));
            }
        }
        let plane = shown.view.clip_plane;
        let mut on = plane.is_some();
        let [mut nx, mut ny, mut nz, mut d] = plane.unwrap_or([1.0, 0.0, 0.0, 0.0]);
        let mut changed = false;
        ui.horizontal(|ui| {
            changed |= ui.checkbox(&mut on, "plane").changed();
            for value in [&mut nx, &mut ny, &mut nz] {
                changed |= ui
                    .add(egui::DragValue::new(value).speed(0.02).range(-1.0..=1.0))
                    .changed();
            }
            changed |= ui.add(egui::DragValue::new(&mut d).speed(0.5)).changed();
        });
        let normal_ok = (nx * nx + ny * ny + nz * nz) > 1e-12;
        match (changed, on) {
            (true, true) if normal_ok => {
                actions.push(Action::Edit(Edit::ClipPlane([nx, ny, nz, d])))
            }
            // Off takes the box too, as the script's `clip off` does; the box comes back with
            // its sliders.
            (true, false) => actions.push(Action::Edit(Edit::ClipOff)),
            _ => {}
        }
    }
}

/// The step, early termination and (shaded) the light's direction.
fn sampling_and_light(ui: &mut egui::Ui, shown: &Shown, actions: &mut Vec<Action>) {
    let mut step = shown.view.step_voxels;
    let r = ui.add(
        egui::Slider::new(&mut step, 0.1..=4.0)
            .logarithmic(true)
            .text("step (voxels)"),
    );
    if r.drag_stopped() || (r.changed() && !r.dragged()) {
        actions.push(Action::Edit(Edit::Step(step)));
    }
    let mut early = shown.options.compositing.early_termination().is_some();
    if ui.checkbox(&mut early, "early termination").changed() {
        actions.push(Action::Edit(Edit::EarlyTermination(early)));
    }
    if !shown.view.shading.enabled {
        return;
    }
    let cam = &shown.view.camera;
    let mut light = shown.view.shading.light(cam.eye, cam.target).to_array();
    let mut changed = false;
    ui.horizontal(|ui| {
        ui.label("light");
        for c in light.iter_mut() {
            changed |= ui
                .add(egui::DragValue::new(c).speed(0.02).range(-1.0..=1.0))
                .changed();
        }
    });
    if changed {
        actions.push(Action::Edit(Edit::Light(light)));
    }
}
