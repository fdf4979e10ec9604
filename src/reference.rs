//! The CPU reference ray caster: the scene contract evaluated directly, in f64, for the tests to
//! compare the Vulkan renderer with. Pure CPU (rayon over rows).
//!
//! Rays through pixel centres; samples at the midpoints of equal steps of at most
//! `step_voxels` × smallest spacing between the ray's box entry and exit; trilinear
//! interpolation with clamp-to-edge; the exact piecewise-linear TF (post-classification);
//! eq. 4 opacity correction for the step; with shading on, the lighting of `gradient::Shading`
//! on the trilinearly interpolated gradient texels (as the device filters them); front-to-back
//! compositing of premultiplied colour; rgb = C + (1 − A)·background.

use crate::gradient;
use crate::scene::View;
use crate::transfer::corrected_alpha;
use crate::volume::Volume;
use glam::DVec3;
use image::RgbImage;
use rayon::prelude::*;

/// Samples a volume trilinearly in world space (box centred at the origin).
pub struct Sampler {
    values: Vec<f32>,
    dims: [usize; 3],
    spacing: DVec3,
    half: DVec3,
}

impl Sampler {
    pub fn new(volume: &Volume) -> Self {
        Sampler {
            values: volume.data().to_f32(),
            dims: volume.dims(),
            spacing: volume.spacing().into(),
            half: DVec3::from(volume.extent()) * 0.5,
        }
    }

    /// The trilinear weights and corner indices of world point `p` (clamp-to-edge).
    fn corners(&self, p: DVec3) -> ([usize; 8], [f64; 8]) {
        let q = (p + self.half) / self.spacing - DVec3::splat(0.5);
        let mut base = [0usize; 3];
        let mut frac = [0.0f64; 3];
        let mut next = [0usize; 3];
        for axis in 0..3 {
            let c = q[axis].clamp(0.0, (self.dims[axis] - 1) as f64);
            base[axis] = c.floor() as usize;
            frac[axis] = c - c.floor();
            next[axis] = (base[axis] + 1).min(self.dims[axis] - 1);
        }
        let mut index = [0usize; 8];
        let mut weight = [0.0f64; 8];
        for corner in 0..8 {
            let pick = |a: usize| {
                if corner >> a & 1 == 1 {
                    (next[a], frac[a])
                } else {
                    (base[a], 1.0 - frac[a])
                }
            };
            let ((i, wi), (j, wj), (k, wk)) = (pick(0), pick(1), pick(2));
            index[corner] = i + self.dims[0] * (j + self.dims[1] * k);
            weight[corner] = wi * wj * wk;
        }
        (index, weight)
    }

    /// The value at world point `p`, in the data's units.
    pub fn sample(&self, p: DVec3) -> f64 {
        let q = (p + self.half) / self.spacing - DVec3::splat(0.5);
        let mut base = [0usize; 3];
        let mut frac = [0.0f64; 3];
        let mut next = [0usize; 3];
        for axis in 0..3 {
            let max = (self.dims[axis] - 1) as f64;
            let c = q[axis].clamp(0.0, max);
            let f = c.floor();
            base[axis] = f as usize;
            frac[axis] = c - f;
            next[axis] = (base[axis] + 1).min(self.dims[axis] - 1);
        }
        let at = |i: usize, j: usize, k: usize| {
            self.values[i + self.dims[0] * (j + self.dims[1] * k)] as f64
        };
        let [fx, fy, fz] = frac;
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let c00 = lerp(
            at(base[0], base[1], base[2]),
            at(next[0], base[1], base[2]),
            fx,
        );
        let c10 = lerp(
            at(base[0], next[1], base[2]),
            at(next[0], next[1], base[2]),
            fx,
        );
        let c01 = lerp(
            at(base[0], base[1], next[2]),
            at(next[0], base[1], next[2]),
            fx,
        );
        let c11 = lerp(
            at(base[0], next[1], next[2]),
            at(next[0], next[1], next[2]),
            fx,
        );
        lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz)
    }
}

/// Where the ray o + t·d is inside the box [−half, half], as (t_enter, t_exit), if it is.
pub fn ray_box(origin: DVec3, dir: DVec3, half: DVec3) -> Option<(f64, f64)> {
    let mut t0 = 0.0f64;
    let mut t1 = f64::INFINITY;
    for axis in 0..3 {
        let inv = 1.0 / dir[axis];
        let (mut a, mut b) = (
            (-half[axis] - origin[axis]) * inv,
            (half[axis] - origin[axis]) * inv,
        );
        if a > b {
            std::mem::swap(&mut a, &mut b);
        }
        if a.is_nan() || b.is_nan() {
            // Parallel to this slab: inside it or never.
            if origin[axis].abs() > half[axis] {
                return None;
            }
            continue;
        }
        t0 = t0.max(a);
        t1 = t1.min(b);
    }
    (t1 > t0).then_some((t0, t1))
}

/// Renders `view` of `volume` with samples at most `step_voxels` smallest spacings apart.
pub fn render(volume: &Volume, view: &View, step_voxels: f64) -> RgbImage {
    let sampler = Sampler::new(volume);
    let shading = view.shading;
    let gradients: Vec<[f64; 4]> = if shading.enabled {
        let [nx, ny, nz] = volume.dims();
        (0..nx * ny * nz)
            .into_par_iter()
            .map(|n| gradient::encode(volume, [n % nx, (n / nx) % ny, n / (nx * ny)], view.range))
            .collect()
    } else {
        Vec::new()
    };
    let light = shading.light(view.camera.eye, view.camera.target);
    let cam = &view.camera;
    let (width, height) = (cam.width, cam.height);
    let half = DVec3::from(volume.extent()) * 0.5;
    let unit = volume.min_spacing();
    let max_step = step_voxels * unit;
    let (lo, hi) = view.range;
    let lut_free = &view.tf;
    let mut pixels = vec![0u8; (width * height * 3) as usize];
    pixels
        .par_chunks_mut((width * 3) as usize)
        .enumerate()
        .for_each(|(py, row)| {
            for px in 0..width {
                let dir = cam.ray_direction(px, py as u32);
                let mut colour = DVec3::ZERO;
                let mut alpha = 0.0f64;
                if let Some((t0, t1)) = ray_box(cam.eye, dir, half) {
                    let steps = ((t1 - t0) / max_step).ceil().max(1.0);
                    let h = (t1 - t0) / steps;
                    for i in 0..steps as usize {
                        let p = cam.eye + dir * (t0 + (i as f64 + 0.5) * h);
                        let v = ((sampler.sample(p) - lo) / (hi - lo)).clamp(0.0, 1.0);
                        let [r, g, b, a] = lut_free.eval(v);
                        let a = corrected_alpha(a, h / unit);
                        let weight = (1.0 - alpha) * a;
                        let mut rgb = DVec3::new(r, g, b);
                        if shading.enabled && weight > 0.0 {
                            let (index, w) = sampler.corners(p);
                            let mut texel = [0.0f64; 4];
                            for c in 0..8 {
                                for (t, g) in texel.iter_mut().zip(gradients[index[c]]) {
                                    *t += w[c] * g;
                                }
                            }
                            rgb = shading.shade(
                                rgb,
                                gradient::decode(texel),
                                light,
                                (cam.eye - p).normalize(),
                            );
                        }
                        colour += rgb * weight;
                        alpha += weight;
                        if alpha > 0.9999 {
                            break;
                        }
                    }
                }
                let bg = DVec3::from(view.background);
                let rgb = colour + bg * (1.0 - alpha);
                let base = (px * 3) as usize;
                for c in 0..3 {
                    row[base + c] = (rgb[c].clamp(0.0, 1.0) * 255.0).round() as u8;
                }
            }
        });
    RgbImage::from_raw(width, height, pixels).expect("buffer sized to the image")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{ScalarType, VoxelData};

    #[test]
    fn trilinear_hits_voxel_centres_and_clamps() {
        let v = Volume::new(
            "t",
            [2, 1, 1],
            [1.0; 3],
            VoxelData::U8(vec![10, 30]),
            ScalarType::U8,
        )
        .unwrap();
        let s = Sampler::new(&v);
        assert_eq!(s.sample(DVec3::new(-0.5, 0.0, 0.0)), 10.0);
        assert_eq!(s.sample(DVec3::new(0.0, 0.0, 0.0)), 20.0);
        assert_eq!(s.sample(DVec3::new(0.9, 0.3, -0.4)), 30.0);
    }

    #[test]
    fn ray_box_enters_and_exits() {
        let (t0, t1) = ray_box(DVec3::new(0.0, 0.0, -5.0), DVec3::Z, DVec3::ONE).unwrap();
        assert!((t0 - 4.0).abs() < 1e-12 && (t1 - 6.0).abs() < 1e-12);
        assert!(ray_box(DVec3::new(3.0, 0.0, -5.0), DVec3::Z, DVec3::ONE).is_none());
    }
}
