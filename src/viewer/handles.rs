//! Handles for the crop box in the view: its twelve edges drawn over the volume and a handle at
//! the centre of each face; dragging a handle moves that face along its axis (by the drag's
//! length along the axis as the screen shows it), applied when the drag ends as the sliders'
//! changes are.

use super::actions::{Action, Edit};
use super::shown::Shown;
use egui::{Color32, Pos2, Stroke};
use glam::{DVec3, Vec4};

/// The faces in handle order: (axis, which end: 0 the low face, 1 the high one).
pub const FACES: [(usize, usize); 6] = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)];
const HANDLE_RADIUS: f32 = 6.0;

/// The crop box while a handle is dragged, and which.
#[derive(Default)]
pub(super) struct CropHandles {
    dragging: Option<(usize, [[f64; 3]; 2])>,
    /// Where each handle was last drawn (points), for a script's `pointer crop FACE`.
    at: [Option<Pos2>; 6],
}

impl CropHandles {
    /// Where handle `face` was last drawn (the origin before any).
    pub(super) fn handle_on_screen(&self, face: usize) -> Pos2 {
        self.at.get(face).copied().flatten().unwrap_or(Pos2::ZERO)
    }

    pub(super) fn show(&mut self, ctx: &egui::Context, shown: &Shown, actions: &mut Vec<Action>) {
        let Some((lo, hi)) = shown.view.clip_box else {
            self.at = [None; 6];
            return;
        };
        let mut crop = match self.dragging {
            Some((_, crop)) => crop,
            None => [lo.to_array(), hi.to_array()],
        };
        let project = projector(ctx, shown);
        // What the panel leaves of the window: the handles and edges stay out of the panel.
        let free = ctx.available_rect();
        let layer = egui::LayerId::new(egui::Order::Background, "crop box".into());
        let painter = ctx.layer_painter(layer).with_clip_rect(free);
        draw_edges(&painter, &crop, &project);
        for (face, &(axis, end)) in FACES.iter().enumerate() {
            let centre = face_centre(&crop, axis, end);
            let inside = |at: &Pos2| free.shrink(HANDLE_RADIUS).contains(*at);
            let Some(at) = project(centre).filter(inside) else {
                self.at[face] = None;
                continue;
            };
            self.at[face] = Some(at);
            let response = egui::Area::new(egui::Id::new(("crop handle", face)))
                .fixed_pos(at - egui::vec2(HANDLE_RADIUS, HANDLE_RADIUS))
                .show(ctx, |ui| {
                    let size = egui::vec2(2.0 * HANDLE_RADIUS, 2.0 * HANDLE_RADIUS);
                    let (rect, response) = ui.allocate_exact_size(size, egui::Sense::drag());
                    let colour = [
                        Color32::LIGHT_RED,
                        Color32::LIGHT_GREEN,
                        Color32::LIGHT_BLUE,
                    ][axis];
                    ui.painter().circle(
                        rect.center(),
                        HANDLE_RADIUS - 1.0,
                        colour,
                        Stroke::new(1.0, Color32::WHITE),
                    );
                    response
                })
                .inner;
            let mut axis_point = centre;
            axis_point[axis] += 1.0;
            if let (true, Some(on_axis)) = (response.dragged(), project(axis_point)) {
                // World units per point along the axis as it is seen.
                let direction = on_axis - at;
                let along = response.drag_delta().dot(direction) / direction.length_sq().max(1e-6);
                let other = crop[1 - end][axis];
                let moved = crop[end][axis] + along as f64;
                let half = shown.extent[axis] / 2.0;
                crop[end][axis] = match end {
                    0 => moved.clamp(-half, other - 1e-3),
                    _ => moved.clamp(other + 1e-3, half),
                };
                self.dragging = Some((face, crop));
            }
            if response.drag_stopped() {
                self.dragging = None;
                let (lo, hi) = (DVec3::from(crop[0]), DVec3::from(crop[1]));
                actions.push(Action::Edit(Edit::ClipBox(lo, hi)));
            }
        }
    }
}

/// World point → window point (egui's points), or `None` behind the eye.
fn projector(ctx: &egui::Context, shown: &Shown) -> impl Fn(DVec3) -> Option<Pos2> {
    let cam = &shown.view.camera;
    let radius = 0.5 * DVec3::from(shown.extent).length();
    let view_proj = cam.view_projection(radius);
    let ppp = ctx.pixels_per_point();
    let (w, h) = (cam.width as f32 / ppp, cam.height as f32 / ppp);
    move |p: DVec3| {
        let clip = view_proj * Vec4::new(p.x as f32, p.y as f32, p.z as f32, 1.0);
        (clip.w > 1e-6).then(|| {
            let (x, y) = (clip.x / clip.w, clip.y / clip.w);
            egui::pos2((x + 1.0) * 0.5 * w, (y + 1.0) * 0.5 * h)
        })
    }
}

fn face_centre(crop: &[[f64; 3]; 2], axis: usize, end: usize) -> DVec3 {
    let mut c = (DVec3::from(crop[0]) + DVec3::from(crop[1])) * 0.5;
    c[axis] = crop[end][axis];
    c
}

/// The box's twelve edges, thin and grey.
fn draw_edges(
    painter: &egui::Painter,
    crop: &[[f64; 3]; 2],
    project: &impl Fn(DVec3) -> Option<Pos2>,
) {
    let corner = |bits: usize| {
        DVec3::from(std::array::from_fn::<f64, 3, _>(|a| {
            crop[(bits >> a) & 1][a]
        }))
    };
    for bits in 0..8usize {
        for axis in 0..3 {
            if bits & (1 << axis) != 0 {
                continue;
            }
            if let (Some(a), Some(b)) = (project(corner(bits)), project(corner(bits | 1 << axis))) {
                painter.line_segment([a, b], Stroke::new(1.0, Color32::from_gray(170)));
            }
        }
    }
}
