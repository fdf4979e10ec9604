//! How one frame is drawn, from its view: the slicing direction, the stack and its
//! subdivision, the planes marched blocks walk, the depth slabs of early termination, the
//! pixel-ray basis and the push constants every slice pipeline reads.

use super::DrawLayout;
use crate::config::Order;
use crate::scene::{Blend, Mode, View};
use crate::slicing;
use crate::transfer::LUT_ENTRIES;
use glam::{DVec3, DVec4, Mat4};

/// Early termination over blocks draws the frame in this many depth slabs, a mark after each:
/// finer slabs stop rays sooner but each mark costs about one slice (8 measured best on
/// lavapipe, against 2, 4, 16, 32 and 64).
pub const SLABS_PER_FRAME: f64 = 8.0;

/// How a frame cuts its slices.
pub struct SliceSetup {
    /// Object-aligned: the stack.
    pub axis: Option<usize>,
    pub subdivision: u32,
    pub forward: DVec3,
    pub eye: DVec3,
    /// World distance between image-aligned slices.
    pub step: f64,
    /// Slices nearer than this (along `forward`) are dropped.
    pub near_limit: f64,
    /// Early termination: the depth (world units from the eye along the slicing direction) of
    /// the slabs the frame is drawn in, a mark after each.
    pub slab: Option<f64>,
    /// Marched blocks: the pixel ray's change per unit of NDC x and y (y down), each with
    /// 2 / the image's side in pixels in w.
    pub ray_right: [f32; 4],
    pub ray_down: [f32; 4],
    /// Marched blocks: the (unnormalised) ray at NDC (0, 0); `forward` unless the camera's
    /// centre is shifted.
    pub ray_centre: DVec3,
    /// Marched blocks: which planes exist.
    pub planes: MarchPlanes,
}

/// The planes marched blocks sample: plane k at offset `origin + k·spacing` along `normal`
/// (which points away from the eye), for k in `range`.
#[derive(Clone, Copy, Debug)]
pub struct MarchPlanes {
    pub normal: DVec3,
    pub spacing: f64,
    pub origin: f64,
    pub range: (i64, i64),
}

impl SliceSetup {
    /// Pre-integrated slices: where the ray from the eye through `p` (on a plane) meets the
    /// next plane behind it. Its distance is the plane spacing over the cosine, which the
    /// shaders' `ray_steps` bounds below by 1e-3 the same way.
    pub fn back_point(&self, p: DVec3) -> DVec3 {
        let ray = (p - self.eye).normalize_or_zero();
        let cos = ray.dot(self.planes.normal).abs().max(1e-3);
        p + ray * (self.planes.spacing / cos)
    }
}

/// Mirrors `SlicePush` in shaders-glsl/include/slice_common.glsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SlicePushConstants {
    pub view_proj: [[f32; 4]; 4],
    pub eye: [f32; 4],
    pub step_axis: [f32; 4],
    pub value_map: [f32; 4],
    /// The clip plane (n, d): points with n·p ≥ d are drawn; (0, 0, 0, −1) keeps all.
    pub clip: [f32; 4],
}

/// How much more parallel another axis must be before object-aligned mode switches stacks.
pub const STACK_HYSTERESIS: f64 = 0.05;

/// What a frame's setup depends on besides the layout and the view: what the renderer holds.
#[derive(Clone, Copy, Debug)]
pub struct SetupInputs {
    /// Max and min: the slices draw projected values into an image that starts at 0.
    pub projects: bool,
    /// Early termination is on (front to back, with a mask).
    pub early_termination: bool,
    /// 2^{2N} tiles are drawn instead of blocks.
    pub tiles: bool,
    /// Blocks are culled between waves behind the mask.
    pub culls: bool,
    /// How texels map back to data values: value = texel · scale + offset.
    pub texel_scale: f64,
    pub texel_offset: f64,
}

/// How one frame is drawn, from its view.
pub struct FrameSetup {
    pub slices: SliceSetup,
    pub push: SlicePushConstants,
    /// What the frame's first pass clears the target to.
    pub clear: [f32; 4],
    pub view_proj: Mat4,
}

impl FrameSetup {
    /// The stack, subdivision, slicing direction and planes of `view`; `last_axis` is the
    /// stack the previous frame drew (object-aligned mode keeps it within the hysteresis) and
    /// becomes this frame's.
    pub fn new(
        layout: &DrawLayout,
        view: &View,
        inputs: &SetupInputs,
        last_axis: &mut Option<usize>,
    ) -> FrameSetup {
        let cam = &view.camera;
        let basis = cam.basis();
        let voxels = layout.voxels;
        let min_spacing = voxels.min_spacing();
        let step = view.step_voxels * min_spacing;
        let radius = 0.5 * DVec3::from(voxels.extent).length();
        let (axis, subdivision, step_axis) = match layout.mode() {
            Mode::ImageAligned => (None, 1, basis.forward.extend(view.step_voxels)),
            Mode::ObjectAligned => {
                let axis = slicing::choose_axis(basis.forward, *last_axis, STACK_HYSTERESIS);
                *last_axis = Some(axis);
                let s = voxels.spacing[axis];
                // A stack of one layer is one slice for the whole slab: it has no neighbour to
                // interpolate towards, so its opacity is corrected for the voxel's thickness.
                let k = match voxels.dims[axis] {
                    1 => 1,
                    _ => slicing::subdivision(view.inter, s, cam.pixel_footprint(), step),
                };
                // Signed to point away from the eye: marched blocks walk along it. (Slices
                // take |cos| against it, so they do not mind.)
                let mut unit = DVec3::ZERO;
                unit[axis] = if basis.forward[axis] < 0.0 { -1.0 } else { 1.0 };
                (Some(axis), k, unit.extend(s / k as f64 / min_spacing))
            }
        };
        let near_limit = basis.forward.dot(cam.eye) + 1e-6 * radius;
        let tan_half = (cam.fov_y_deg.to_radians() / 2.0).tan();
        let aspect = cam.width as f64 / cam.height as f64;
        let right = basis.right * (tan_half * aspect);
        let down = -basis.up * tan_half;
        // The ray at NDC (x, y) is ray_centre + x·right + y·down: the projection's centre, where
        // the ray is `forward`, sits at the camera's centre_ndc.
        let [cx, cy] = cam.centre_ndc();
        let ray_centre = basis.forward - right * cx - down * cy;
        let slices = SliceSetup {
            planes: march_planes(layout, axis, subdivision, step_axis, step, near_limit),
            ray_right: right.extend(2.0 / cam.width as f64).as_vec4().to_array(),
            ray_down: down.extend(2.0 / cam.height as f64).as_vec4().to_array(),
            axis,
            subdivision,
            forward: basis.forward,
            ray_centre,
            eye: cam.eye,
            step,
            near_limit,
            slab: slab_thickness(layout, inputs, axis, basis.forward),
        };
        let view_proj = cam.view_projection(radius);
        FrameSetup {
            push: push_constants(layout, inputs, view, view_proj, (axis, step_axis)),
            clear: match layout.order {
                // Max and min start from "no sample" (alpha 0), below every projected value.
                _ if inputs.projects => [0.0; 4],
                // Back to front, the target starts as the opaque background: "over" then
                // leaves C + (1 − A)·background in it, what the window shows and what
                // read_back returns. Front to back ("under") must start transparent;
                // read_back composites the background then.
                Order::BackToFront => {
                    let [r, g, b] = view.background.map(|c| c as f32);
                    [r, g, b, 1.0]
                }
                Order::FrontToBack => [0.0; 4],
            },
            slices,
            view_proj,
        }
    }
}

/// The planes marched blocks walk: image-aligned planes along the view direction, or the
/// stack's stored and intermediate planes.
fn march_planes(
    layout: &DrawLayout,
    axis: Option<usize>,
    subdivision: u32,
    step_axis: DVec4,
    step: f64,
    near_limit: f64,
) -> MarchPlanes {
    let voxels = &layout.voxels;
    match axis {
        None => {
            // Pre-integrated, the planes pass through a voxel centre: along an axis-aligned
            // ray at a whole step the trilinear values then run linearly between samples,
            // as a segment's table entry assumes (colin27 seen along z at step 1: 43.9 dB
            // against the reference from the box centre, 54.3 dB from a voxel centre).
            let normal = step_axis.truncate();
            let origin = match layout.preintegrated() {
                true => normal.dot(voxels.central_voxel()),
                false => 0.0,
            };
            MarchPlanes {
                normal,
                spacing: step,
                origin,
                range: (((near_limit - origin) / step).floor() as i64 + 1, i64::MAX),
            }
        }
        Some(a) => {
            // Stored and intermediate planes at voxel index i + j/k, from the first voxel
            // centre to the last; plane k' = sign·p for p = (i + j/k)·k. Behind the eye a
            // ray's t < 0 leaves them out.
            let sign = step_axis[a];
            let last = ((voxels.dims[a] - 1) * subdivision as usize) as i64;
            // Pre-integrated, plane k owns the segment from plane k − 1 to it, so the
            // segment past the last plane (to the volume's far face) needs one index more.
            let tail = layout.preintegrated() as i64;
            MarchPlanes {
                normal: step_axis.truncate(),
                spacing: voxels.spacing[a] / subdivision as f64,
                origin: sign * voxels.world(a, 0.0),
                range: if sign > 0.0 {
                    (0, last + tail)
                } else {
                    (-last, tail)
                },
            }
        }
    }
}

/// Early termination over blocks: the thickness of the frame's `SLABS_PER_FRAME` depth
/// slabs. Marched blocks with culling are marked only between waves: a ray stops inside a
/// block by itself, and more marks cost more than they save (measured: 1 or 2 slabs a
/// frame were best, 4 to 32 slower).
fn slab_thickness(
    layout: &DrawLayout,
    inputs: &SetupInputs,
    axis: Option<usize>,
    forward: DVec3,
) -> Option<f64> {
    if !inputs.early_termination || inputs.tiles || (layout.marched() && inputs.culls) {
        return None;
    }
    let along = match axis {
        None => forward,
        Some(a) => DVec3::from(std::array::from_fn(|i| f64::from(u8::from(i == a)))),
    };
    let extent = layout.voxels.extent;
    let depth: f64 = (0..3).map(|a| along[a].abs() * extent[a]).sum();
    Some((depth / SLABS_PER_FRAME).max(1e-9))
}

fn push_constants(
    layout: &DrawLayout,
    inputs: &SetupInputs,
    view: &View,
    view_proj: Mat4,
    (axis, step_axis): (Option<usize>, DVec4),
) -> SlicePushConstants {
    let (lo, hi) = view.range;
    let span = hi - lo;
    let (scale, offset) = (
        (inputs.texel_scale / span) as f32,
        ((inputs.texel_offset - lo) / span) as f32,
    );
    // Min is drawn as the max of 1 − v (`projected_value` in slice_common.glsl).
    let (scale, offset) = match layout.config.blend {
        Blend::Min => (-scale, 1.0 - offset),
        Blend::Composite | Blend::Max => (scale, offset),
    };
    SlicePushConstants {
        view_proj: view_proj.to_cols_array_2d(),
        eye: view
            .camera
            .eye
            .as_vec3()
            .extend(axis.unwrap_or(0) as f32)
            .to_array(),
        step_axis: step_axis.as_vec4().to_array(),
        value_map: [
            scale,
            offset,
            // The nearest LUT entry: round(v · (entries − 1)).
            (LUT_ENTRIES - 1) as f32,
            0.5,
        ],
        clip: view
            .clip_plane
            .map_or([0.0, 0.0, 0.0, -1.0], |p| p.map(|c| c as f32)),
    }
}

/// The lighting uniform's values (shading.glsl): the light's direction, then the ambient,
/// diffuse and specular terms and the shininess.
pub fn lighting(view: &View) -> [f32; 8] {
    let cam = &view.camera;
    let light = view.shading.light(cam.eye, cam.target);
    let s = &view.shading;
    [
        light.x as f32,
        light.y as f32,
        light.z as f32,
        0.0,
        s.ambient as f32,
        s.diffuse as f32,
        s.specular as f32,
        s.shininess as f32,
    ]
}
