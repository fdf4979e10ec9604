//! Proxy geometry, ordered back to front. Pure CPU.
//!
//! * Image-aligned: planes perpendicular to the view direction, cut against the volume's box
//!   into convex 3–6-vertex polygons. Plane k is the set of points p with n·p = k·Δ, where n is
//!   the unit view direction and Δ the slice spacing: the planes are counted from the box centre
//!   (or, pre-integrated, from the voxel centre nearest it: `image_aligned_in`'s origin), so they
//!   stay put in the volume as the camera moves and only the set of k in view changes.
//! * Object-aligned: quads at the stored slices of the stack most parallel to the view, and
//!   k − 1 intermediate quads between each pair at layer i + j/k (paper §3, eq. 8).

use glam::DVec3;

/// One slice: its plane offset, its polygon, and (object-aligned) its fractional layer in the
/// stack; image-aligned slices have layer 0.
#[derive(Clone, Debug)]
pub struct Slice {
    pub offset: f64,
    pub polygon: Vec<DVec3>,
    pub layer: f64,
}

/// The slices through the box [−extent/2, extent/2] perpendicular to `view_dir`, farthest first.
/// Planes at or behind `near_limit` (a plane offset along n, usually the eye's plus the near
/// distance) are left out.
pub fn image_aligned(
    extent: [f64; 3],
    view_dir: DVec3,
    spacing: f64,
    near_limit: f64,
) -> Vec<Slice> {
    let n = view_dir.normalize();
    let half = DVec3::from(extent) * 0.5;
    let reach = n.abs().dot(half);
    let first = (-reach / spacing).ceil() as i64;
    let last = (reach / spacing).floor() as i64;
    let mut slices = Vec::with_capacity((last - first + 1).max(0) as usize);
    for k in (first..=last).rev() {
        let offset = k as f64 * spacing;
        if offset <= near_limit {
            break;
        }
        let polygon = cut_box(half, n, offset);
        if polygon.len() >= 3 {
            slices.push(Slice {
                offset,
                polygon,
                layer: 0.0,
            });
        }
    }
    slices
}

/// The slices of the planes n·p = o + k·Δ through the box [lo, hi], farthest first (`origin` o
/// is plane 0's offset along n: 0 counts from the box centre). Each plane belongs to the box
/// whose range along n holds it half-open (lo ≤ o + k·Δ < hi), so a plane through a face shared
/// by two boxes is drawn once. Planes at or behind `near_limit` are left out.
pub fn image_aligned_in(
    lo: DVec3,
    hi: DVec3,
    view_dir: DVec3,
    (spacing, origin): (f64, f64),
    near_limit: f64,
    out: &mut Vec<Slice>,
) {
    let n = view_dir.normalize();
    let corners = [0, 1, 2, 3, 4, 5, 6, 7].map(|i| box_corner(lo, hi, i));
    let t_min = corners
        .iter()
        .map(|c| n.dot(*c))
        .fold(f64::INFINITY, f64::min);
    let t_max = corners
        .iter()
        .map(|c| n.dot(*c))
        .fold(f64::NEG_INFINITY, f64::max);
    let first = ((t_min - origin) / spacing).ceil() as i64;
    let last = ((t_max - origin) / spacing).ceil() as i64 - 1;
    for k in (first..=last).rev() {
        let offset = origin + k as f64 * spacing;
        if offset <= near_limit {
            break;
        }
        let polygon = cut_between(lo, hi, n, offset);
        if polygon.len() >= 3 {
            out.push(Slice {
                offset,
                polygon,
                layer: 0.0,
            });
        }
    }
}

/// The 12 edges of a box as pairs of `box_corner` indices, each from its lower corner.
pub const BOX_EDGES: [(usize, usize); 12] = [
    (0, 1),
    (2, 3),
    (4, 5),
    (6, 7),
    (0, 2),
    (1, 3),
    (4, 6),
    (5, 7),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// Corner `i` of the box [lo, hi]: bit 0 picks x, bit 1 y, bit 2 z.
pub fn box_corner(lo: DVec3, hi: DVec3, i: usize) -> DVec3 {
    DVec3::new(
        if i & 1 == 0 { lo.x } else { hi.x },
        if i & 2 == 0 { lo.y } else { hi.y },
        if i & 4 == 0 { lo.z } else { hi.z },
    )
}

/// The quad perpendicular to `axis` at `coordinate`, spanning [lo, hi] in the other two axes,
/// counter-clockwise about +axis; `layer` is carried to the vertices.
pub fn axis_quad(lo: DVec3, hi: DVec3, axis: usize, coordinate: f64, layer: f64) -> Slice {
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let corner = |cu: f64, cv: f64| {
        let mut p = DVec3::ZERO;
        p[axis] = coordinate;
        p[u] = cu;
        p[v] = cv;
        p
    };
    Slice {
        offset: coordinate,
        polygon: vec![
            corner(lo[u], lo[v]),
            corner(hi[u], lo[v]),
            corner(hi[u], hi[v]),
            corner(lo[u], hi[v]),
        ],
        layer,
    }
}

/// The convex polygon where the plane n·p = offset meets the box [−half, half].
pub fn cut_box(half: DVec3, n: DVec3, offset: f64) -> Vec<DVec3> {
    cut_between(-half, half, n, offset)
}

/// The convex polygon where the plane n·p = offset meets the box [lo, hi]. Boxes that share a
/// face compute identical points on it (the same corners, the same edge direction), so their
/// polygons meet without gaps.
pub fn cut_between(lo: DVec3, hi: DVec3, n: DVec3, offset: f64) -> Vec<DVec3> {
    let corner = |i: usize| box_corner(lo, hi, i);
    let half = (hi - lo) * 0.5;
    const EDGES: [(usize, usize); 12] = BOX_EDGES;
    let scale = half.length().max(f64::MIN_POSITIVE);
    let mut points: Vec<DVec3> = Vec::with_capacity(6);
    for (a, b) in EDGES {
        let (pa, pb) = (corner(a), corner(b));
        let (da, db) = (n.dot(pa) - offset, n.dot(pb) - offset);
        if (da < 0.0) == (db < 0.0) && da != 0.0 && db != 0.0 {
            continue;
        }
        let t = if (da - db).abs() < f64::EPSILON {
            0.0
        } else {
            da / (da - db)
        };
        let p = pa + (pb - pa) * t.clamp(0.0, 1.0);
        if points.iter().all(|q| (*q - p).length() > 1e-9 * scale) {
            points.push(p);
        }
    }
    if points.len() < 3 {
        return Vec::new();
    }
    let centroid = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    let u = (points[0] - centroid).normalize();
    let v = n.cross(u);
    points.sort_by(|a, b| {
        let angle = |p: &DVec3| (*p - centroid).dot(v).atan2((*p - centroid).dot(u));
        angle(a).total_cmp(&angle(b))
    });
    points
}

/// Fan-triangulates polygons into a triangle list, appending `vertex(point, layer)` for each
/// corner to `out`.
pub fn triangulate<V>(slices: &[Slice], out: &mut Vec<V>, mut vertex: impl FnMut(DVec3, f64) -> V) {
    for slice in slices {
        let p = &slice.polygon;
        for i in 1..p.len() - 1 {
            for q in [p[0], p[i], p[i + 1]] {
                out.push(vertex(q, slice.layer));
            }
        }
    }
}

/// How many slices to draw per stored slice in object-aligned mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Intermediate {
    /// Enough that the spacing between drawn slices is about one pixel's footprint on screen
    /// (and no coarser than the scene's step).
    #[default]
    Auto,
    /// This many intermediate slices between each pair of stored slices (0 = none).
    Fixed(u32),
}

/// The most slices drawn per stored slice: 15 intermediate slices.
pub const MAX_SUBDIVISION: u32 = 16;

impl Intermediate {
    /// Parses `auto` or a count 0..=15.
    pub fn parse(text: &str) -> Result<Self, String> {
        if text == "auto" {
            return Ok(Intermediate::Auto);
        }
        match text.parse::<u32>() {
            Ok(n) if n < MAX_SUBDIVISION => Ok(Intermediate::Fixed(n)),
            _ => Err(format!("'{text}': auto or 0..={}", MAX_SUBDIVISION - 1)),
        }
    }
}

/// k, the number of drawn slices per stored slice along an axis of `axis_spacing`.
/// `pixel_footprint` is the world size of one pixel at the volume's centre and `step` the
/// scene's largest wanted distance between samples (step_voxels × smallest spacing).
pub fn subdivision(
    choice: Intermediate,
    axis_spacing: f64,
    pixel_footprint: f64,
    step: f64,
) -> u32 {
    match choice {
        Intermediate::Fixed(n) => n + 1,
        Intermediate::Auto => {
            // A small tolerance keeps exact 1× and 2× magnifications at 1 and 2.
            let by_screen = (axis_spacing / pixel_footprint - 0.05).ceil();
            let by_step = (axis_spacing / step - 0.05).ceil();
            (by_screen.max(by_step).max(1.0) as u32).min(MAX_SUBDIVISION)
        }
    }
}

/// The most image-aligned planes a frame may cut: far more than any real scene needs (a 2048³
/// volume at step 0.25 cuts about 14 000), so that an absurd spacing ratio or step is an error
/// before any geometry is allocated.
pub const MAX_PLANES: f64 = 65536.0;

/// Checks that image-aligned slicing of a box of `extent` at `step_voxels` × the smallest
/// spacing cuts at most `MAX_PLANES` planes (the box's diagonal over the plane distance).
pub fn check_plane_count(
    extent: [f64; 3],
    spacing: [f64; 3],
    step_voxels: f64,
) -> Result<(), String> {
    let smallest = spacing.iter().copied().fold(f64::INFINITY, f64::min);
    let largest = spacing.iter().copied().fold(0.0, f64::max);
    let planes = DVec3::from(extent).length() / (step_voxels * smallest);
    if planes.is_finite() && planes <= MAX_PLANES {
        return Ok(());
    }
    Err(format!(
        "spacing {} × {} × {} at step {step_voxels} cuts {planes:.3e} slices a frame, over the {MAX_PLANES} the renderer draws: the spacing ratio between axes ({:.3e}) or the smallness of the step is beyond what slicing can do",
        spacing[0],
        spacing[1],
        spacing[2],
        largest / smallest
    ))
}

/// The stack (0 = x, 1 = y, 2 = z) whose axis is most parallel to `view_dir`. The `previous`
/// stack is kept unless another axis is more parallel by more than `hysteresis` (relative), so
/// that the choice does not flicker between two nearly equal axes.
pub fn choose_axis(view_dir: DVec3, previous: Option<usize>, hysteresis: f64) -> usize {
    let a = view_dir.normalize().abs().to_array();
    let best = (0..3)
        .max_by(|&i, &j| a[i].total_cmp(&a[j]))
        .expect("three axes");
    match previous {
        Some(p) if a[best] <= a[p] * (1.0 + hysteresis) => p,
        _ => best,
    }
}

/// The quads of stack `axis`: stored slices at voxel centres, layer l ∈ [0, n − 1] at
/// coordinate (l + ½)·s − E/2, with `k − 1` intermediate quads between neighbours, drawn far to
/// near as seen from `eye` looking along `view_dir`. Each quad spans the box in the other axes.
pub fn object_aligned(
    dims: [usize; 3],
    spacing: [f64; 3],
    axis: usize,
    k: u32,
    eye: DVec3,
    view_dir: DVec3,
) -> Vec<Slice> {
    let extent = [0, 1, 2].map(|a| dims[a] as f64 * spacing[a]);
    let half = DVec3::from(extent) * 0.5;
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let count = (dims[axis] - 1) * k as usize + 1;
    let direction = if view_dir[axis] >= 0.0 { 1.0 } else { -1.0 };
    let mut slices: Vec<Slice> = (0..count)
        .map(|i| {
            let layer = i as f64 / k as f64;
            let coordinate = (layer + 0.5) * spacing[axis] - half[axis];
            let corner = |su: f64, sv: f64| {
                let mut p = DVec3::ZERO;
                p[axis] = coordinate;
                p[u] = su * half[u];
                p[v] = sv * half[v];
                p
            };
            Slice {
                offset: (coordinate - eye[axis]) * direction,
                polygon: vec![
                    corner(-1.0, -1.0),
                    corner(1.0, -1.0),
                    corner(1.0, 1.0),
                    corner(-1.0, 1.0),
                ],
                layer,
            }
        })
        .collect();
    slices.sort_by(|a, b| b.offset.total_cmp(&a.offset));
    slices
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn axis_aligned_cut_is_a_rectangle() {
        let p = cut_box(DVec3::new(1.0, 2.0, 3.0), DVec3::Z, 0.5);
        assert_eq!(p.len(), 4);
        assert!(p.iter().all(|q| (q.z - 0.5).abs() < 1e-12));
    }

    #[test]
    fn a_plane_on_a_shared_face_belongs_to_one_box() {
        let (a_lo, a_hi) = (DVec3::new(-1.0, -1.0, -1.0), DVec3::new(1.0, 1.0, 0.0));
        let (b_lo, b_hi) = (DVec3::new(-1.0, -1.0, 0.0), DVec3::new(1.0, 1.0, 1.0));
        let (mut a, mut b) = (Vec::new(), Vec::new());
        image_aligned_in(a_lo, a_hi, DVec3::Z, (0.25, 0.0), f64::NEG_INFINITY, &mut a);
        image_aligned_in(b_lo, b_hi, DVec3::Z, (0.25, 0.0), f64::NEG_INFINITY, &mut b);
        let offsets: Vec<f64> = a.iter().chain(&b).map(|s| s.offset).collect();
        assert_eq!(
            offsets.len(),
            8,
            "planes -1, -0.75, …, 0.75 once each: {offsets:?}"
        );
        assert!(b.iter().any(|s| s.offset == 0.0) && !a.iter().any(|s| s.offset == 0.0));
        // Counted from an origin of 0.125: the planes −0.875, −0.625, …, 0.875, farthest first.
        let mut shifted = Vec::new();
        image_aligned_in(
            a_lo,
            b_hi,
            DVec3::Z,
            (0.25, 0.125),
            f64::NEG_INFINITY,
            &mut shifted,
        );
        let offsets: Vec<f64> = shifted.iter().map(|s| s.offset).collect();
        let expected: Vec<f64> = (-4..=3).rev().map(|k| 0.125 + k as f64 * 0.25).collect();
        assert_eq!(offsets, expected);
    }

    #[test]
    fn slices_are_back_to_front_and_fixed_in_the_volume() {
        let dir = DVec3::new(0.3, -0.2, 1.0);
        let s = image_aligned([2.0, 2.0, 2.0], dir, 0.1, f64::NEG_INFINITY);
        assert!(s.windows(2).all(|w| w[0].offset > w[1].offset));
        assert!(s
            .iter()
            .all(|x| (x.offset / 0.1 - (x.offset / 0.1).round()).abs() < 1e-9));
    }

    #[test]
    fn object_stack_has_intermediate_layers_far_to_near() {
        let eye = DVec3::new(0.0, 0.0, -50.0);
        let s = object_aligned([4, 5, 6], [1.0, 1.0, 2.0], 2, 3, eye, DVec3::Z);
        assert_eq!(s.len(), 5 * 3 + 1);
        // Looking along +z from below: the far slice is the highest layer.
        assert_eq!(s[0].layer, 5.0);
        assert_eq!(s.last().unwrap().layer, 0.0);
        assert!((s[1].layer - (5.0 - 1.0 / 3.0)).abs() < 1e-12);
        // Layer 0 sits at the first voxel centre: z = 0.5·2 − 6.
        assert!(s
            .last()
            .unwrap()
            .polygon
            .iter()
            .all(|p| (p.z + 5.0).abs() < 1e-12));
    }

    #[test]
    fn image_aligned_planes_sit_at_multiples_of_the_spacing_across_the_box() {
        let slices = image_aligned([10.0; 3], DVec3::Z, 0.5, f64::NEG_INFINITY);
        let offsets: Vec<f64> = slices.iter().map(|s| s.offset).collect();
        assert_eq!(offsets.len(), 21, "{offsets:?}");
        assert_eq!(
            (offsets[0], offsets[20]),
            (5.0, -5.0),
            "farthest (along +z) first"
        );
    }

    #[test]
    fn axis_quads_lie_on_their_axis_and_span_the_others() {
        let (lo, hi) = (DVec3::new(-1.0, -2.0, -3.0), DVec3::new(1.0, 2.0, 3.0));
        for axis in 0..3 {
            let q = axis_quad(lo, hi, axis, 0.25, 7.0);
            assert!(q.polygon.iter().all(|p| p[axis] == 0.25) && q.layer == 7.0);
            for other in (0..3).filter(|&a| a != axis) {
                let values: Vec<f64> = q.polygon.iter().map(|p| p[other]).collect();
                assert!(values.contains(&lo[other]) && values.contains(&hi[other]));
            }
        }
    }

    #[test]
    fn triangulation_covers_the_polygon() {
        let square = Slice {
            offset: 0.0,
            polygon: vec![
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(2.0, 0.0, 0.0),
                DVec3::new(2.0, 3.0, 0.0),
                DVec3::new(0.0, 3.0, 0.0),
            ],
            layer: 0.0,
        };
        let mut points = Vec::new();
        triangulate(&[square], &mut points, |p, _| p);
        assert_eq!(points.len(), 6);
        let area: f64 = points
            .chunks(3)
            .map(|t| (t[1] - t[0]).cross(t[2] - t[0]).length() / 2.0)
            .sum();
        assert!((area - 6.0).abs() < 1e-12, "{area}");
    }

    #[test]
    fn object_aligned_draws_stored_and_intermediate_quads() {
        let slices = object_aligned(
            [4, 4, 5],
            [1.0, 1.0, 2.0],
            2,
            3,
            DVec3::new(0.0, 0.0, 20.0),
            -DVec3::Z,
        );
        assert_eq!(slices.len(), 4 * 3 + 1);
        let mut layers: Vec<f64> = slices.iter().map(|s| s.layer).collect();
        layers.sort_by(f64::total_cmp);
        assert_eq!((layers[0], layers[12]), (0.0, 4.0));
        // Stored slice l at (l + ½)·s − E/2 along z.
        let first = slices.iter().find(|s| s.layer == 0.0).unwrap();
        assert!(first
            .polygon
            .iter()
            .all(|p| (p.z - (1.0 - 5.0)).abs() < 1e-12));
    }

    #[test]
    fn absurd_spacing_ratios_are_refused_before_slicing() {
        assert!(check_plane_count([256.0; 3], [1.0; 3], 0.25).is_ok());
        let e = check_plane_count([1e-18, 64.0, 64.0], [1e-20, 1.0, 1.0], 1.0).unwrap_err();
        assert!(
            e.contains("1.000e20") && e.contains("slices a frame"),
            "{e}"
        );
        assert!(check_plane_count([64.0; 3], [1.0; 3], f64::MIN_POSITIVE).is_err());
    }

    #[test]
    fn axis_choice_has_hysteresis() {
        let d = DVec3::new(1.0, 1.02, 0.1);
        assert_eq!(choose_axis(d, None, 0.05), 1);
        assert_eq!(
            choose_axis(d, Some(0), 0.05),
            0,
            "within the hysteresis: keep x"
        );
        assert_eq!(choose_axis(DVec3::new(1.0, 1.2, 0.1), Some(0), 0.05), 1);
    }

    #[test]
    fn auto_subdivision_follows_magnification() {
        assert_eq!(subdivision(Intermediate::Auto, 1.0, 1.0, 1.0), 1);
        assert_eq!(
            subdivision(Intermediate::Auto, 1.0, 0.5, 1.0),
            2,
            "2× magnification"
        );
        assert_eq!(subdivision(Intermediate::Auto, 1.0, 0.3, 1.0), 4);
        assert_eq!(
            subdivision(Intermediate::Auto, 1.0, 4.0, 0.5),
            2,
            "the scene's step still holds"
        );
        assert_eq!(subdivision(Intermediate::Fixed(0), 1.0, 0.1, 1.0), 1);
        assert_eq!(
            subdivision(Intermediate::Auto, 1.0, 1e-6, 1.0),
            MAX_SUBDIVISION
        );
        assert!(Intermediate::parse("16").is_err());
        assert_eq!(Intermediate::parse("3"), Ok(Intermediate::Fixed(3)));
    }

    proptest! {
        #[test]
        fn polygons_lie_in_their_plane_inside_the_box(
            nx in -1.0f64..1.0, ny in -1.0f64..1.0, nz in -1.0f64..1.0,
            hx in 0.1f64..3.0, hy in 0.1f64..3.0, hz in 0.1f64..3.0, t in -1.0f64..1.0,
        ) {
            let n = DVec3::new(nx, ny, nz);
            prop_assume!(n.length() > 1e-3);
            let n = n.normalize();
            let half = DVec3::new(hx, hy, hz);
            let offset = t * n.abs().dot(half);
            let p = cut_box(half, n, offset);
            prop_assert!(p.is_empty() || (3..=6).contains(&p.len()));
            for q in &p {
                prop_assert!((n.dot(*q) - offset).abs() < 1e-9);
                prop_assert!(q.abs().cmple(half * (1.0 + 1e-9)).all());
            }
            // Convex and counter-clockwise about n.
            for i in 0..p.len() {
                let (a, b, c) = (p[i], p[(i + 1) % p.len()], p[(i + 2) % p.len()]);
                prop_assert!((b - a).cross(c - b).dot(n) > -1e-9);
            }
        }
    }
}
