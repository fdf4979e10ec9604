//! The draw module's tests, without a device: every plane (and every stored or intermediate
//! slice) owned by exactly one block, each block cutting exactly the planes that cross it, the
//! depth slabs labelled as their geometry lies, footprints that hold what they bound, and a
//! vertex capacity no view exceeds. The checks are written from the geometry (brute-force plane
//! counts, point-in-triangle, the shader's half-open ownership rule), not from the cutter.

use super::*;
use crate::blocking::{Analysis, BlockGrid};
use crate::camera::Camera;
use crate::classify::Classification;
use crate::config::{Compositing, Drawing, RenderConfig, Sampling};
use crate::scene::{Blend, Mode, Scene, View};
use crate::transfer::TransferFunction;
use crate::volume::{ScalarType, Volume, VoxelData};
use glam::{DVec3, Vec4Swizzles};

/// A volume whose every voxel the scene's TF shows: every block is visible whole.
const DIMS: [usize; 3] = [33, 25, 17];
const SPACING: [f64; 3] = [1.0, 1.25, 0.8];

fn volume() -> Volume {
    let n = DIMS.iter().product::<usize>();
    let data: Vec<u16> = (0..n).map(|i| 1000 + (i % 97) as u16).collect();
    Volume::new(
        "test",
        DIMS,
        SPACING,
        VoxelData::U16(data.into()),
        ScalarType::U16,
    )
    .unwrap()
}

/// Everything a cut needs, for one drawing, mode and view direction.
struct Case {
    grid: BlockGrid,
    classes: Classification,
    layout: DrawLayout,
    view: View,
    refs: Vec<BlockRef>,
}

impl Case {
    fn new(mode: Mode, drawing: Drawing, compositing: Compositing, eye: DVec3) -> Case {
        let volume = volume();
        let scene = Scene {
            tf: TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0, 0.3], [1.0, 1.0, 1.0, 1.0, 0.3]])
                .unwrap(),
            image: [96, 80],
            step_voxels: 0.7,
            ..Scene::default()
        };
        let mut view = scene.view(&volume);
        let framing = Camera::framing(volume.extent(), 96, 80);
        view.camera = Camera {
            eye: eye.normalize() * framing.eye.length(),
            target: DVec3::ZERO,
            up: DVec3::new(0.0, 0.0, 1.0),
            ..framing
        };
        let config = RenderConfig {
            mode,
            drawing,
            compositing,
            sampling: Sampling::Uniform,
            ..RenderConfig::default()
        };
        let grid = BlockGrid::new(DIMS, 3);
        let analysis = Analysis::new(&volume, &grid, false);
        let voxels = crate::voxel_frame::VoxelFrame::new(DIMS, SPACING);
        let marched = drawing == Drawing::Marched;
        let classes = Classification::new(&grid, &analysis, &view, &voxels, marched);
        let layout = DrawLayout {
            config,
            order: compositing.order(),
            march_stop: marched.then(|| match compositing {
                Compositing::BackToFront => 2.0,
                Compositing::FrontToBack { early } => early.map_or(1.0, |e| e.threshold),
            }),
            voxels,
            size: [96, 80],
            shaded: false,
            gradient_range: view.range,
        };
        let refs = (0..grid.len())
            .map(|id| BlockRef {
                id,
                level: grid.log2(),
            })
            .collect();
        Case {
            grid,
            classes,
            layout,
            view,
            refs,
        }
    }

    fn inputs(&self) -> SetupInputs {
        SetupInputs {
            projects: false,
            early_termination: self.layout.config.early_termination().is_some(),
            tiles: false,
            culls: false,
            texel_scale: 65535.0,
            texel_offset: 0.0,
        }
    }

    /// The frame's setup and its draw list, every block in id order.
    fn cut(&self) -> (FrameSetup, DrawList) {
        let setup = FrameSetup::new(&self.layout, &self.view, &self.inputs(), &mut None);
        let cutter = Cutter {
            grid: &self.grid,
            blocks: &self.refs,
            classes: &self.classes,
            layout: &self.layout,
            setup: &setup.slices,
        };
        let mut list = DrawList::default();
        let order: Vec<usize> = (0..self.refs.len()).collect();
        let (pieces, with_slices) = cutter.cut(&order, &mut CutScratch::default(), &mut list);
        assert!(pieces > 0 && with_slices > 0, "nothing was cut");
        (setup, list)
    }

    /// The world box of block `id` (every block is visible whole here).
    fn block_box(&self, id: usize) -> (DVec3, DVec3) {
        self.classes.occupied[id].expect("every block is visible")
    }

    fn volume_box(&self) -> (DVec3, DVec3) {
        let half = DVec3::from(self.layout.voxels.extent) / 2.0;
        (-half, half)
    }
}

const VIEWS: [[f64; 3]; 4] = [
    [1.0, 0.6, 0.45],
    [-0.3, 1.0, -0.7],
    [0.2, -0.25, 1.0],
    [-1.0, -0.9, 0.3],
];

fn corners((lo, hi): (DVec3, DVec3)) -> [DVec3; 8] {
    std::array::from_fn(|i| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// A small deterministic generator (xorshift), so failures reproduce.
struct Random(u64);

impl Random {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn in_box(&mut self, (lo, hi): (DVec3, DVec3)) -> DVec3 {
        DVec3::new(
            lo.x + (hi.x - lo.x) * self.unit(),
            lo.y + (hi.y - lo.y) * self.unit(),
            lo.z + (hi.z - lo.z) * self.unit(),
        )
    }
}

/// The triangles of a sliced draw list, each with the block it belongs to.
fn triangles(list: &DrawList, axes: usize) -> Vec<(usize, [DVec3; 3])> {
    let mut out = Vec::new();
    for &(set, first, count) in &list.draws {
        let vertices = &list.vertices[first as usize..(first + count) as usize];
        for t in vertices.chunks_exact(3) {
            let p = |v: &Slot| DVec3::from(slot_position(v).map(f64::from));
            out.push((set / axes, [p(&t[0]), p(&t[1]), p(&t[2])]));
        }
    }
    out
}

/// Whether `p` (on the triangle's plane) lies inside the triangle, by the signs of the three
/// edge cross products along its normal.
fn in_triangle(p: DVec3, [a, b, c]: [DVec3; 3]) -> bool {
    let n = (b - a).cross(c - a);
    let side = |u: DVec3, v: DVec3| (v - u).cross(p - u).dot(n);
    side(a, b) > 0.0 && side(b, c) > 0.0 && side(c, a) > 0.0
}

/// The plane offsets (along `normal`) that cross the open box, by trying every index near it:
/// no floor or ceil arithmetic shared with the cutter.
fn planes_crossing(
    (lo, hi): (DVec3, DVec3),
    normal: DVec3,
    (origin, spacing): (f64, f64),
) -> Vec<i64> {
    let depths = corners((lo, hi)).map(|c| normal.dot(c));
    let (min, max) = depths
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &d| {
            (a.min(d), b.max(d))
        });
    let around = ((min - origin) / spacing) as i64;
    (around - 3..around + ((max - min) / spacing) as i64 + 4)
        .filter(|&k| {
            let offset = origin + k as f64 * spacing;
            offset > min && offset < max
        })
        .collect()
}

/// Image-aligned slices: each block cuts exactly the planes that cross its box, and every
/// point of every plane inside the volume lies in exactly one block's triangles.
#[test]
fn every_image_aligned_plane_point_has_one_owner() {
    let mut random = Random(0x9e3779b97f4a7c15);
    for eye in VIEWS {
        let case = Case::new(
            Mode::ImageAligned,
            Drawing::Slices,
            Compositing::BackToFront,
            eye.into(),
        );
        let (setup, list) = case.cut();
        let s = &setup.slices;
        let plane_of = |p: DVec3| ((s.forward.dot(p) - s.planes.origin) / s.step).round() as i64;
        let tris = triangles(&list, 1);
        for id in 0..case.grid.len() {
            let mut cut: Vec<i64> = tris
                .iter()
                .filter(|(b, _)| *b == id)
                .map(|(_, t)| plane_of(t[0]))
                .collect();
            cut.sort_unstable();
            cut.dedup();
            let expected =
                planes_crossing(case.block_box(id), s.forward, (s.planes.origin, s.step));
            assert_eq!(cut, expected, "block {id}, eye {eye:?}: the planes cut");
        }
        let volume = case.volume_box();
        let mut checked = 0;
        for _ in 0..3000 {
            let q = random.in_box(volume);
            let k = plane_of(q);
            let offset = s.planes.origin + k as f64 * s.step;
            let p = q - s.forward * (s.forward.dot(q) - offset);
            let inside = (0..3).all(|a| p[a] > volume.0[a] + 1e-6 && p[a] < volume.1[a] - 1e-6);
            if !inside {
                continue;
            }
            let owners = tris
                .iter()
                .filter(|(_, t)| plane_of(t[0]) == k && in_triangle(p, *t))
                .count();
            assert_eq!(owners, 1, "plane {k} at {p:?}, eye {eye:?}");
            checked += 1;
        }
        assert!(checked > 1000, "only {checked} points fell inside");
    }
}

/// Object-aligned quads: every stored and intermediate slice position of the stack is owned
/// by exactly one block at every point inside the volume (half-open, the last block closed).
#[test]
fn every_object_aligned_slice_point_has_one_owner() {
    let mut random = Random(0x2545f4914f6cdd1d);
    for eye in VIEWS {
        let case = Case::new(
            Mode::ObjectAligned,
            Drawing::Slices,
            Compositing::BackToFront,
            eye.into(),
        );
        let (setup, list) = case.cut();
        let axis = setup.slices.axis.expect("object-aligned");
        let k = setup.slices.subdivision as f64;
        let voxels = &case.layout.voxels;
        let tris = triangles(&list, 3);
        // Every draw samples the stack of the frame's axis.
        assert!(list.draws.iter().all(|d| d.0 % 3 == axis));
        let position = |p: DVec3| (p[axis] - voxels.world(axis, 0.0)) / voxels.spacing[axis] * k;
        let volume = case.volume_box();
        let positions = ((DIMS[axis] - 1) as f64 * k) as i64;
        let mut checked = 0;
        for _ in 0..2000 {
            let mut p = random.in_box(volume);
            let n = (random.unit() * (positions + 1) as f64) as i64;
            p[axis] = voxels.world(axis, n as f64 / k);
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let inside = [u, v]
                .iter()
                .all(|&a| p[a] > volume.0[a] + 1e-6 && p[a] < volume.1[a] - 1e-6);
            if !inside {
                continue;
            }
            let owners = tris
                .iter()
                .filter(|(_, t)| (position(t[0]) - n as f64).abs() < 1e-6 && in_triangle(p, *t))
                .count();
            assert_eq!(owners, 1, "slice position {n} at {p:?}, eye {eye:?}");
            checked += 1;
        }
        assert!(checked > 1000, "only {checked} points fell inside");
    }
}

/// The planes a marched record's box owns along one ray, by the fragment shader's rule: the
/// ray is inside the box on [t_in, t_out), and plane k (clamped to the record's range) is at
/// t = (k·spacing − eye·n + origin) / (dir·n).
fn owned_planes(record: &MarchRecord, eye: DVec3, dir: DVec3, normal: DVec3) -> Vec<i64> {
    let lo = DVec3::from(record.box_lo.map(f64::from));
    let hi = DVec3::from(record.box_hi.map(f64::from));
    let (t_in, t_out) = ray_box(eye, dir, (lo, hi));
    let along = dir.dot(normal);
    let spacing = record.plane_spacing as f64;
    let eye_n = eye.dot(normal) - record.plane_origin as f64;
    let k_in = ((eye_n + t_in * along) / spacing).ceil() as i64;
    let k_out = ((eye_n + t_out * along) / spacing).ceil() as i64 - 1;
    let first = k_in.max(record.first_plane as i64);
    let last = k_out.min(record.last_plane as i64);
    (first..=last).collect()
}

fn ray_box(eye: DVec3, dir: DVec3, (lo, hi): (DVec3, DVec3)) -> (f64, f64) {
    let (mut t_in, mut t_out) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        let (ta, tb) = ((lo[a] - eye[a]) / dir[a], (hi[a] - eye[a]) / dir[a]);
        t_in = t_in.max(ta.min(tb));
        t_out = t_out.min(ta.max(tb));
    }
    (t_in, t_out)
}

/// Marched blocks, with and without depth slabs, in both modes: along every pixel's ray each
/// plane inside the volume is owned by exactly one record, and none outside it.
#[test]
fn every_marched_plane_sample_has_one_owner() {
    let mut random = Random(0xd1b54a32d192ed03);
    let compositing = [Compositing::BackToFront, Compositing::early(0.95, false)];
    for (mode, compositing, eye) in [Mode::ImageAligned, Mode::ObjectAligned]
        .into_iter()
        .flat_map(|m| compositing.map(|c| (m, c)))
        .flat_map(|(m, c)| VIEWS.map(|e| (m, c, e)))
    {
        let case = Case::new(mode, Drawing::Marched, compositing, eye.into());
        let (setup, list) = case.cut();
        let slabs = setup.slices.slab.is_some();
        assert_eq!(
            slabs,
            matches!(compositing, Compositing::FrontToBack { .. })
        );
        let records: &[MarchRecord] = bytemuck::cast_slice(&list.vertices);
        let normal = setup.slices.planes.normal;
        let cam = &case.view.camera;
        let planes = setup.slices.planes;
        let mut crossing = 0;
        for _ in 0..300 {
            let target = random.in_box(case.volume_box());
            let dir = (target - cam.eye).normalize();
            let along = dir.dot(normal);
            let (t_in, t_out) = ray_box(cam.eye, dir, case.volume_box());
            if t_in >= t_out || along <= 1e-6 {
                continue;
            }
            let mut owners = std::collections::BTreeMap::<i64, usize>::new();
            for k in records
                .iter()
                .flat_map(|r| owned_planes(r, cam.eye, dir, normal))
            {
                *owners.entry(k).or_default() += 1;
            }
            let t_of = |k: i64| {
                (k as f64 * planes.spacing - (cam.eye.dot(normal) - planes.origin)) / along
            };
            let slack = 1e-4 * (t_out - t_in);
            for (&k, &n) in &owners {
                assert_eq!(
                    n, 1,
                    "{mode:?} {compositing:?} eye {eye:?}: plane {k} owned {n} times"
                );
                let t = t_of(k);
                assert!(
                    t >= t_in - slack && t <= t_out + slack,
                    "plane {k} outside the volume"
                );
            }
            let in_range = |k: i64| (planes.range.0..=planes.range.1).contains(&k);
            let k_lo = ((cam.eye.dot(normal) - planes.origin + t_in * along) / planes.spacing)
                .floor() as i64;
            let k_hi = ((cam.eye.dot(normal) - planes.origin + t_out * along) / planes.spacing)
                .ceil() as i64;
            for k in (k_lo..=k_hi).filter(|&k| in_range(k)) {
                let t = t_of(k);
                if t > t_in + slack && t < t_out - slack {
                    assert!(
                        owners.contains_key(&k),
                        "{mode:?} {compositing:?} eye {eye:?}: plane {k} has no owner"
                    );
                    crossing += 1;
                }
            }
        }
        assert!(
            crossing > 1000,
            "only {crossing} plane crossings were checked"
        );
    }
}

/// Early termination over blocks: every draw's geometry lies in the depth slab it is labelled
/// with, and the slabs are as thick as the frame's setup says.
#[test]
fn the_slab_split_labels_each_draw_with_the_slab_it_lies_in() {
    for (mode, drawing, eye) in [Mode::ImageAligned, Mode::ObjectAligned]
        .into_iter()
        .flat_map(|m| [Drawing::Slices, Drawing::Marched].map(|d| (m, d)))
        .flat_map(|(m, d)| VIEWS.map(|e| (m, d, e)))
    {
        let case = Case::new(mode, drawing, Compositing::early(0.95, false), eye.into());
        let (setup, list) = case.cut();
        let s = &setup.slices;
        let thickness = s.slab.expect("slabs with early termination and no culling");
        let extent = DVec3::from(case.layout.voxels.extent);
        let along = match s.axis {
            None => s.forward,
            Some(a) => DVec3::from(std::array::from_fn(|i| f64::from(u8::from(i == a)))),
        };
        let depth: f64 = (0..3).map(|a| along[a].abs() * extent[a]).sum();
        assert!((thickness - depth / SLABS_PER_FRAME).abs() < 1e-9);
        let mut seen = std::collections::BTreeSet::new();
        for (n, &(_, first, count)) in list.draws.iter().enumerate() {
            let slab = list.slabs[n];
            seen.insert(slab);
            let vertices = &list.vertices[first as usize..(first + count) as usize];
            match drawing {
                Drawing::Slices => {
                    for v in vertices {
                        let p = DVec3::from(slot_position(v).map(f64::from));
                        // A slice's depth from the eye along the slicing direction (stacks:
                        // the stack's signed coordinate, as the cutter counts it).
                        let d = match s.axis {
                            None => s.forward.dot(p) - s.forward.dot(s.eye),
                            Some(a) => (p[a] - s.eye[a]) * s.forward[a].signum(),
                        };
                        let at = d / thickness;
                        assert!(
                            at >= slab as f64 - 1e-4 && at <= slab as f64 + 1.0 + 1e-4,
                            "{mode:?} {drawing:?}: a vertex at depth {d} in slab {slab}"
                        );
                    }
                }
                _ => {
                    let records: &[MarchRecord] = bytemuck::cast_slice(vertices);
                    for r in records {
                        let p = &s.planes;
                        let eye_depth = p.normal.dot(s.eye) - p.origin;
                        for k in [r.first_plane as i64, r.last_plane as i64] {
                            let d = k as f64 * p.spacing - eye_depth;
                            assert_eq!(
                                (d / thickness).floor() as i64,
                                slab,
                                "{mode:?}: plane {k} of a record in slab {slab}"
                            );
                        }
                    }
                }
            }
        }
        assert!(seen.len() >= 4, "{mode:?} {drawing:?}: only slabs {seen:?}");
    }
}

/// A pixel's (x, y) for a world point, as Vulkan's viewport maps clip space (row 0 on top).
fn pixel(view_proj: &glam::Mat4, p: DVec3, [w, h]: [u32; 2]) -> (f64, f64) {
    let c = *view_proj * p.as_vec3().extend(1.0);
    let ndc = c.xy() / c.w;
    (
        (ndc.x as f64 + 1.0) * 0.5 * w as f64,
        (ndc.y as f64 + 1.0) * 0.5 * h as f64,
    )
}

/// A run's footprint holds every pixel its vertices (or records' boxes) reach, within the image,
/// and is no larger than their bounds; the volume's scissor holds every run's.
#[test]
fn footprints_hold_what_they_bound_and_no_more() {
    for (drawing, eye) in [Drawing::Slices, Drawing::Marched]
        .into_iter()
        .flat_map(|d| VIEWS.map(|e| (d, e)))
    {
        let case = Case::new(
            Mode::ImageAligned,
            drawing,
            Compositing::BackToFront,
            eye.into(),
        );
        let (setup, list) = case.cut();
        let size = case.layout.size;
        let screen = Screen {
            view_proj: setup.view_proj,
            size,
            marched: drawing == Drawing::Marched,
        };
        let whole = volume_scissor(&setup.view_proj, case.layout.voxels.extent, size);
        for &(_, first, count) in &list.draws {
            let vertices = &list.vertices[first as usize..(first + count) as usize];
            let points: Vec<DVec3> = match drawing {
                Drawing::Slices => vertices
                    .iter()
                    .map(|v| DVec3::from(slot_position(v).map(f64::from)))
                    .collect(),
                _ => bytemuck::cast_slice::<Slot, MarchRecord>(vertices)
                    .iter()
                    .flat_map(|r| {
                        corners((
                            DVec3::from(r.box_lo.map(f64::from)),
                            DVec3::from(r.box_hi.map(f64::from)),
                        ))
                    })
                    .collect(),
            };
            let [x, y, w, h] = footprint(vertices, &screen);
            assert!(x + w <= size[0] && y + h <= size[1] && w > 0 && h > 0);
            let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (0.0f64, 0.0f64));
            for &p in &points {
                let (px, py) = pixel(&setup.view_proj, p, size);
                let (cx, cy) = (px.clamp(0.0, size[0] as f64), py.clamp(0.0, size[1] as f64));
                assert!(
                    cx >= x as f64 - 0.01
                        && cx <= (x + w) as f64 + 0.01
                        && cy >= y as f64 - 0.01
                        && cy <= (y + h) as f64 + 0.01,
                    "{drawing:?}: pixel ({px:.2}, {py:.2}) outside the footprint {:?}",
                    [x, y, w, h]
                );
                lo = (lo.0.min(cx), lo.1.min(cy));
                hi = (hi.0.max(cx), hi.1.max(cy));
            }
            // No larger than the points' bounds, but for a pixel of rounding each way.
            assert!(x as f64 >= lo.0.floor() - 1.0 && y as f64 >= lo.1.floor() - 1.0);
            assert!(((x + w) as f64) <= hi.0.ceil() + 1.0 && ((y + h) as f64) <= hi.1.ceil() + 1.0);
            let [vx, vy, vw, vh] = whole;
            assert!(vx <= x && vy <= y && x + w <= vx + vw && y + h <= vy + vh);
        }
    }
}

/// No view needs more vertex slots than `vertex_capacity` counts for the plan.
#[test]
fn no_view_cuts_more_than_the_capacity() {
    for (mode, drawing, compositing) in [
        (
            Mode::ImageAligned,
            Drawing::Slices,
            Compositing::BackToFront,
        ),
        (
            Mode::ObjectAligned,
            Drawing::Slices,
            Compositing::BackToFront,
        ),
        (
            Mode::ImageAligned,
            Drawing::Marched,
            Compositing::early(0.95, false),
        ),
        (
            Mode::ObjectAligned,
            Drawing::Marched,
            Compositing::early(0.95, false),
        ),
    ] {
        for eye in VIEWS {
            let mut case = Case::new(mode, drawing, compositing, eye.into());
            case.layout.config.max_geometry_bytes = u64::MAX;
            let (setup, list) = case.cut();
            let capacity = vertex_capacity(
                &case.grid,
                &case.classes.empty,
                &case.layout,
                setup.slices.step,
            );
            let used = list.vertices.len() as u64;
            assert!(
                used > 0 && used <= capacity,
                "{mode:?} {drawing:?}: {used} > {capacity}"
            );
        }
    }
}

/// The value map of the push constants takes texels to the TF's 0..1 over the view's range,
/// and min is drawn as the max of 1 − v.
#[test]
fn push_constants_map_texels_to_the_range() {
    let mut case = Case::new(
        Mode::ImageAligned,
        Drawing::Slices,
        Compositing::BackToFront,
        VIEWS[0].into(),
    );
    case.view.range = (1000.0, 1096.0);
    let inputs = case.inputs();
    let value =
        |texel: f32, push: &SlicePushConstants| push.value_map[0] * texel + push.value_map[1];
    let setup = FrameSetup::new(&case.layout, &case.view, &inputs, &mut None);
    let texel = |v: f64| (v / 65535.0) as f32;
    assert!((value(texel(1000.0), &setup.push) - 0.0).abs() < 1e-5);
    assert!((value(texel(1096.0), &setup.push) - 1.0).abs() < 1e-5);
    case.layout.config.blend = Blend::Min;
    let setup = FrameSetup::new(&case.layout, &case.view, &inputs, &mut None);
    assert!((value(texel(1024.0), &setup.push) - (1.0 - 24.0 / 96.0)).abs() < 1e-5);
    // Back to front starts from the opaque background; front to back from nothing.
    assert_eq!(setup.clear[3], 1.0);
}
