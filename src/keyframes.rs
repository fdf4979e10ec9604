//! Keyframe animation (`render --keyframes`): a view between two resolved scenes — the camera
//! moved on its orbit about the target (the eye's direction slerped, its distance, the target,
//! the up vector and the field of view interpolated), the TF's points, the value range, the
//! background, the step, the crop box and the clip plane. Pure CPU.

use crate::camera::Camera;
use crate::scene::View;
use crate::transfer::TransferFunction;
use glam::DVec3;

/// Which two keyframes frame `k` lies between, and how far (0 at the first, 1 at the second),
/// for `between` frames from each keyframe to the next; the last frame is the last keyframe.
pub fn segment(k: u32, between: u32, keyframes: usize) -> (usize, f64) {
    let between = between.max(1);
    let i = (k / between) as usize;
    if i + 1 >= keyframes {
        return (keyframes.saturating_sub(2), 1.0);
    }
    (i, (k % between) as f64 / between as f64)
}

/// How many frames `keyframes` keyframes give with `between` frames from each to the next.
pub fn frame_count(between: u32, keyframes: usize) -> u32 {
    between.max(1) * (keyframes.max(1) as u32 - 1) + 1
}

fn lerp(a: f64, b: f64, s: f64) -> f64 {
    a + (b - a) * s
}

fn lerp3(a: DVec3, b: DVec3, s: f64) -> DVec3 {
    a + (b - a) * s
}

/// The unit vector a fraction `s` of the way from `u` to `v` along the great circle (both unit
/// length). Opposite vectors turn about any axis perpendicular to `u`.
pub fn slerp(u: DVec3, v: DVec3, s: f64) -> DVec3 {
    let cos = u.dot(v).clamp(-1.0, 1.0);
    let angle = cos.acos();
    if angle < 1e-9 {
        return lerp3(u, v, s).normalize();
    }
    // The direction perpendicular to u in the plane of u and v (or any, when opposite).
    let across = v - u * cos;
    let perpendicular = match across.length() > 1e-9 {
        true => across.normalize(),
        false => u.any_orthonormal_vector(),
    };
    let turned = angle * s;
    u * turned.cos() + perpendicular * turned.sin()
}

/// The camera a fraction `s` of the way from `a` to `b`: the eye's direction from the target
/// slerped and its distance interpolated, so that two views of one target orbit it.
pub fn camera(a: &Camera, b: &Camera, s: f64) -> Camera {
    let (offset_a, offset_b) = (a.eye - a.target, b.eye - b.target);
    let target = lerp3(a.target, b.target, s);
    let direction = slerp(offset_a.normalize(), offset_b.normalize(), s);
    let distance = lerp(offset_a.length(), offset_b.length(), s);
    Camera {
        eye: target + direction * distance,
        target,
        up: slerp(a.up.normalize(), b.up.normalize(), s),
        fov_y_deg: lerp(a.fov_y_deg, b.fov_y_deg, s),
        ..*a
    }
}

/// The TF a fraction `s` of the way from `a` to `b`: point by point where both have as many
/// points (steps stay steps), else both sampled at every point of either and interpolated
/// there (exactly `a` at 0 and `b` at 1, as each is piecewise linear between its points).
pub fn tf(a: &TransferFunction, b: &TransferFunction, s: f64) -> TransferFunction {
    let points: Vec<[f64; 5]> = match a.points().len() == b.points().len() {
        true => a
            .points()
            .iter()
            .zip(b.points())
            .map(|(p, q)| std::array::from_fn(|c| lerp(p[c], q[c], s)))
            .collect(),
        false => {
            let mut xs: Vec<f64> = a.points().iter().chain(b.points()).map(|p| p[0]).collect();
            xs.sort_by(f64::total_cmp);
            xs.dedup();
            xs.into_iter()
                .map(|x| {
                    let (p, q) = (a.eval(x), b.eval(x));
                    let rgba: [f64; 4] = std::array::from_fn(|c| lerp(p[c], q[c], s));
                    [x, rgba[0], rgba[1], rgba[2], rgba[3]]
                })
                .collect()
        }
    };
    TransferFunction::new(points).unwrap_or_else(|_| a.clone())
}

/// The view a fraction `s` of the way from `a` to `b`. A crop box or clip plane that only one
/// of the two has, the shading and the channels are the nearer keyframe's (`a`'s below ½).
pub fn between(a: &View, b: &View, s: f64) -> View {
    // The keyframes themselves, to the bit (the camera's eye is not rebuilt from its parts).
    if s <= 0.0 {
        return a.clone();
    }
    if s >= 1.0 {
        return b.clone();
    }
    let nearer = if s < 0.5 { a } else { b };
    let clip_box = match (a.clip_box, b.clip_box) {
        (Some((lo_a, hi_a)), Some((lo_b, hi_b))) => {
            Some((lerp3(lo_a, lo_b, s), lerp3(hi_a, hi_b, s)))
        }
        _ => nearer.clip_box,
    };
    let clip_plane = match (a.clip_plane, b.clip_plane) {
        (Some(p), Some(q)) => {
            let normal = slerp(
                DVec3::new(p[0], p[1], p[2]).normalize(),
                DVec3::new(q[0], q[1], q[2]).normalize(),
                s,
            );
            Some([normal.x, normal.y, normal.z, lerp(p[3], q[3], s)])
        }
        _ => nearer.clip_plane,
    };
    View {
        camera: camera(&a.camera, &b.camera, s),
        range: (lerp(a.range.0, b.range.0, s), lerp(a.range.1, b.range.1, s)),
        tf: tf(&a.tf, &b.tf, s),
        background: std::array::from_fn(|c| lerp(a.background[c], b.background[c], s)),
        step_voxels: lerp(a.step_voxels, b.step_voxels, s),
        clip_box,
        clip_plane,
        ..nearer.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_cover_every_keyframe_and_end_on_the_last() {
        assert_eq!(frame_count(4, 3), 9);
        assert_eq!(segment(0, 4, 3), (0, 0.0));
        assert_eq!(segment(2, 4, 3), (0, 0.5));
        assert_eq!(segment(4, 4, 3), (1, 0.0));
        assert_eq!(segment(8, 4, 3), (1, 1.0));
    }

    #[test]
    fn slerp_keeps_unit_length_and_halves_the_angle() {
        let (x, y) = (DVec3::X, DVec3::Y);
        let half = slerp(x, y, 0.5);
        assert!((half.length() - 1.0).abs() < 1e-12);
        assert!((half.angle_between(x) - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        let opposite = slerp(x, -x, 0.5);
        assert!(opposite.dot(x).abs() < 1e-12, "{opposite}");
        assert_eq!(slerp(x, y, 0.0), x);
        assert!((slerp(x, y, 1.0) - y).length() < 1e-12);
    }

    #[test]
    fn the_camera_orbits_at_an_interpolated_distance() {
        let a = Camera::framing([10.0; 3], 64, 64);
        let b = Camera {
            eye: DVec3::new(0.0, 0.0, 3.0) * a.eye.length(),
            ..a
        };
        let mid = camera(&a, &b, 0.5);
        let (da, db) = (a.eye.length(), b.eye.length());
        assert!((mid.eye.length() - (da + db) / 2.0).abs() < 1e-9);
        let half = a.eye.angle_between(b.eye) / 2.0;
        assert!((mid.eye.angle_between(a.eye) - half).abs() < 1e-9);
    }

    #[test]
    fn tfs_of_other_point_counts_meet_both_ends_exactly() {
        let a = TransferFunction::preset("ramp").unwrap();
        let b = TransferFunction::preset("grayscale").unwrap();
        for v in [0.0, 0.05, 0.1, 0.5, 0.9, 1.0] {
            assert_eq!(tf(&a, &b, 0.0).eval(v), a.eval(v));
            let end = tf(&a, &b, 1.0).eval(v);
            let want = b.eval(v);
            assert!((0..4).all(|c| (end[c] - want[c]).abs() < 1e-12), "{v}");
        }
        let mid = tf(&a, &b, 0.5).eval(0.5);
        let (p, q) = (a.eval(0.5), b.eval(0.5));
        assert!((0..4).all(|c| (mid[c] - (p[c] + q[c]) / 2.0).abs() < 1e-12));
    }
}
