//! Proxy geometry for image-aligned slicing: planes perpendicular to the view direction, cut
//! against the volume's box into convex 3–6-vertex polygons, ordered back to front. Pure CPU.
//!
//! Plane k is the set of points p with n·p = k·Δ, where n is the unit view direction and Δ the
//! slice spacing: the planes are counted from the box centre, so they stay put in the volume as
//! the camera moves along n and only the set of k in view changes.

use glam::DVec3;

/// One slice: its plane offset k·Δ and its polygon, counter-clockwise about n.
#[derive(Clone, Debug)]
pub struct Slice {
    pub offset: f64,
    pub polygon: Vec<DVec3>,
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
            slices.push(Slice { offset, polygon });
        }
    }
    slices
}

/// The convex polygon where the plane n·p = offset meets the box [−half, half].
pub fn cut_box(half: DVec3, n: DVec3, offset: f64) -> Vec<DVec3> {
    let corner = |i: usize| {
        DVec3::new(
            if i & 1 == 0 { -half.x } else { half.x },
            if i & 2 == 0 { -half.y } else { half.y },
            if i & 4 == 0 { -half.z } else { half.z },
        )
    };
    const EDGES: [(usize, usize); 12] = [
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
    let scale = half.length();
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

/// Fan-triangulates polygons into a triangle list of f32 positions.
pub fn triangulate(slices: &[Slice], out: &mut Vec<[f32; 3]>) {
    out.clear();
    for slice in slices {
        let p = &slice.polygon;
        for i in 1..p.len() - 1 {
            for q in [p[0], p[i], p[i + 1]] {
                out.push(q.as_vec3().to_array());
            }
        }
    }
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
    fn slices_are_back_to_front_and_fixed_in_the_volume() {
        let dir = DVec3::new(0.3, -0.2, 1.0);
        let s = image_aligned([2.0, 2.0, 2.0], dir, 0.1, f64::NEG_INFINITY);
        assert!(s.windows(2).all(|w| w[0].offset > w[1].offset));
        assert!(s
            .iter()
            .all(|x| (x.offset / 0.1 - (x.offset / 0.1).round()).abs() < 1e-9));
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
