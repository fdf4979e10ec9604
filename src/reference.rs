//! The CPU reference ray caster: the scene contract evaluated directly, in f64, for the tests to
//! compare the Vulkan renderer with. Pure CPU (rayon over rows).
//!
//! It is written from the scene contract (docs/scene-format.md) alone and shares no code with the GPU path:
//! only the voxel array and the parsed scene values (the TF's control points, the camera, the
//! range, the shading constants). Its camera rays, TF evaluation, opacity correction, gradients
//! and lighting are its own, so an error in any of the renderer's pieces cannot pass both sides.
//!
//! Rays through pixel centres; samples at the midpoints of equal steps of at most
//! `step_voxels` × smallest spacing between the ray's box entry and exit; trilinear
//! interpolation with clamp-to-edge; the piecewise-linear TF (post-classification); eq. 4
//! opacity correction for the step; with shading on, the contract's lighting on the contract's
//! gradient texels (unit direction and ⁴√magnitude of voxel central differences) interpolated
//! trilinearly in full precision, where the device stores them as RGBA8; front-to-back
//! compositing of premultiplied colour; rgb = C + (1 − A)·background. With `"blend": "max"`
//! ("min") the same samples give the largest (smallest) value v along the ray and the pixel is
//! the TF's a·rgb + (1 − a)·background at v, uncorrected; a ray that misses stays background.
//! Several channels drawn together follow the contract's own formulas (`render_channels`).

use crate::scene::{Blend, View};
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

/// The TF at `v`: piecewise linear between control points [v, r, g, b, a] sorted by v, constant
/// past the ends.
fn tf_at(points: &[[f64; 5]], v: f64) -> [f64; 4] {
    let rgba = |p: &[f64; 5]| [p[1], p[2], p[3], p[4]];
    let (first, last) = (&points[0], &points[points.len() - 1]);
    if v <= first[0] {
        return rgba(first);
    }
    if v >= last[0] {
        return rgba(last);
    }
    for pair in points.windows(2) {
        let (p0, p1) = (&pair[0], &pair[1]);
        if v <= p1[0] {
            let t = if p1[0] > p0[0] {
                (v - p0[0]) / (p1[0] - p0[0])
            } else {
                1.0
            };
            return std::array::from_fn(|c| p0[c + 1] * (1.0 - t) + p1[c + 1] * t);
        }
    }
    rgba(last)
}

/// The ray through the centre of pixel (px, py), row 0 at the top, unit length.
fn pixel_ray(view: &View, px: u32, py: u32) -> DVec3 {
    let c = &view.camera;
    let forward = (c.target - c.eye).normalize();
    let right = forward.cross(c.up).normalize();
    let up = right.cross(forward);
    let half_height = (c.fov_y_deg.to_radians() * 0.5).tan();
    let half_width = half_height * c.width as f64 / c.height as f64;
    // The projection's centre sits `shift_px` from the image centre.
    let (sx, sy) = (c.shift_px[0], c.shift_px[1]);
    let x = ((px as f64 + 0.5 - sx) / c.width as f64 * 2.0 - 1.0) * half_width;
    let y = (1.0 - (py as f64 + 0.5 - sy) / c.height as f64 * 2.0) * half_height;
    (forward + right * x + up * y).normalize()
}

/// Per voxel, the contract's gradient texel in full precision: the world-space unit direction
/// of ∇v (central differences of the normalised value, one-sided at the borders, per world
/// length) and w = (|∇v| / √3)^¼ with |∇v| per index step.
fn voxel_gradients(volume: &Volume, range: (f64, f64)) -> Vec<[f64; 4]> {
    let [nx, ny, nz] = volume.dims();
    let s = volume.spacing();
    let values = volume.data().to_f32();
    let span = range.1 - range.0;
    (0..nx * ny * nz)
        .into_par_iter()
        .map(|n| {
            let p = [n % nx, (n / nx) % ny, n / (nx * ny)];
            let dims = [nx, ny, nz];
            let value = |q: [usize; 3]| values[q[0] + nx * (q[1] + ny * q[2])] as f64 / span;
            let per_index: [f64; 3] = std::array::from_fn(|a| {
                let (lo, hi) = (p[a].saturating_sub(1), (p[a] + 1).min(dims[a] - 1));
                if hi == lo {
                    return 0.0;
                }
                let (mut q0, mut q1) = (p, p);
                q0[a] = lo;
                q1[a] = hi;
                (value(q1) - value(q0)) / (hi - lo) as f64
            });
            let magnitude = per_index.iter().map(|g| g * g).sum::<f64>().sqrt();
            let world = DVec3::new(
                per_index[0] / s[0],
                per_index[1] / s[1],
                per_index[2] / s[2],
            );
            let d = world.normalize_or_zero();
            [d.x, d.y, d.z, (magnitude / 3f64.sqrt()).powf(0.25).min(1.0)]
        })
        .collect()
}

/// The contract's lighting: rgb · (ambient + diffuse·|n·l|) + specular·|n·h|^shininess with h
/// the half vector of the light and the eye; without a usable normal, rgb · (ambient + diffuse).
fn lit(view: &View, rgb: DVec3, gradient: [f64; 4], p: DVec3) -> DVec3 {
    let s = &view.shading;
    let c = &view.camera;
    let light = match s.light_dir {
        Some(l) if DVec3::from(l).length() > 0.0 => DVec3::from(l).normalize(),
        _ => (c.eye - c.target).normalize(),
    };
    let g = DVec3::new(gradient[0], gradient[1], gradient[2]);
    // Below 1e-4 normalised units per voxel there is no direction to light by.
    let magnitude = gradient[3].max(0.0).powi(4) * 3f64.sqrt();
    if magnitude < 1e-4 || g.length() <= 1e-6 {
        return rgb * (s.ambient + s.diffuse);
    }
    let n = g.normalize();
    let to_eye = (c.eye - p).normalize();
    let h = (light + to_eye).normalize_or_zero();
    rgb * (s.ambient + s.diffuse * n.dot(light).abs())
        + DVec3::splat(s.specular * n.dot(h).abs().powf(s.shininess))
}

/// Renders `view` of `volume` with samples at most `step_voxels` smallest spacings apart.
pub fn render(volume: &Volume, view: &View, step_voxels: f64) -> RgbImage {
    over_background(view, render_premultiplied(volume, view, step_voxels))
}

/// Several channels of one lattice drawn together, `view.channels[c]` for `channels[c]`, by
/// the contract's own formulas. Composite: per sample, each channel's opacity a_c corrected
/// for the step (eq. 4, zero where it is hidden); the sample's opacity 1 − Π(1 − a_c) and its
/// colour Σ a_c·rgb_c / Σ a_c, rgb_c the TF's colour times the channel's; composited front to
/// back. Max and min: each channel's own extreme value along the ray, each its TF's a·rgb and
/// a uncorrected, summed over the channels and clamped to 1.
pub fn render_channels(channels: &[&Volume], view: &View, step_voxels: f64) -> RgbImage {
    // Channel 0's sampler is the tracer's own; the others beside it.
    let others: Vec<Sampler> = channels[1..].iter().map(|v| Sampler::new(v)).collect();
    let tracer = Tracer {
        sampler: Sampler::new(channels[0]),
        gradients: Vec::new(),
        half: DVec3::from(channels[0].extent()) * 0.5,
        unit: channels[0]
            .spacing()
            .into_iter()
            .fold(f64::INFINITY, f64::min),
        step_voxels,
        view,
    };
    let (width, height) = (view.camera.width, view.camera.height);
    let pixels = (0..width * height)
        .into_par_iter()
        .map(|n| tracer.trace_channels(&others, n % width, n / width))
        .collect();
    over_background(view, pixels)
}

/// Premultiplied pixels over the view's background, as 8-bit RGB.
fn over_background(view: &View, premultiplied: Vec<[f64; 4]>) -> RgbImage {
    let (width, height) = (view.camera.width, view.camera.height);
    let bg = DVec3::from(view.background);
    let pixels: Vec<u8> = premultiplied
        .into_iter()
        .flat_map(|[r, g, b, a]| {
            let rgb = DVec3::new(r, g, b) + bg * (1.0 - a);
            rgb.to_array()
                .map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)
        })
        .collect();
    RgbImage::from_raw(width, height, pixels).expect("buffer sized to the image")
}

/// Each pixel's composited premultiplied colour and opacity (before the background), row 0 at
/// the top, in f64.
pub fn render_premultiplied(volume: &Volume, view: &View, step_voxels: f64) -> Vec<[f64; 4]> {
    let tracer = Tracer {
        sampler: Sampler::new(volume),
        gradients: match view.shading.enabled {
            true => voxel_gradients(volume, view.range),
            false => Vec::new(),
        },
        half: DVec3::from(volume.extent()) * 0.5,
        unit: volume.spacing().into_iter().fold(f64::INFINITY, f64::min),
        step_voxels,
        view,
    };
    let (width, height) = (view.camera.width, view.camera.height);
    (0..width * height)
        .into_par_iter()
        .map(|n| tracer.trace(n % width, n / width))
        .collect()
}

/// What pixel (px, py) picks (the viewer's status line): the world point where the ray's
/// opacity first reaches one half, or (max, min) its extreme sample, with samples at most
/// `step_voxels` apart, and the voxel nearest it (its index by this module's own formula).
pub fn pick(
    volume: &Volume,
    view: &View,
    (px, py): (u32, u32),
    step_voxels: f64,
) -> Option<(DVec3, [usize; 3])> {
    let tracer = Tracer {
        sampler: Sampler::new(volume),
        gradients: Vec::new(),
        half: DVec3::from(volume.extent()) * 0.5,
        unit: volume.spacing().into_iter().fold(f64::INFINITY, f64::min),
        step_voxels,
        view,
    };
    let p = tracer.pick(px, py, 0.5)?;
    let dims = volume.dims();
    let spacing = DVec3::from(volume.spacing());
    let q = (p + tracer.half) / spacing;
    Some((
        p,
        std::array::from_fn(|a| (q[a].floor().max(0.0) as usize).min(dims[a] - 1)),
    ))
}

/// What one render's rays share.
struct Tracer<'a> {
    sampler: Sampler,
    gradients: Vec<[f64; 4]>,
    half: DVec3,
    /// The smallest spacing: the length `a` is the opacity of.
    unit: f64,
    step_voxels: f64,
    view: &'a View,
}

impl Tracer<'_> {
    /// Where the ray eye + t·dir is inside the box, the crop box and the clip plane's side.
    fn span(&self, eye: DVec3, dir: DVec3) -> Option<(f64, f64)> {
        let view = self.view;
        let (t0, t1) = ray_box(eye, dir, self.half)?;
        // The crop box keeps what is inside it: the same slab test, about the box's centre.
        let (t0, t1) = match view.clip_box {
            None => (t0, t1),
            Some((lo, hi)) => {
                let centre = (lo + hi) * 0.5;
                let (c0, c1) = ray_box(eye - centre, dir, (hi - lo) * 0.5)?;
                (t0.max(c0), t1.min(c1))
            }
        };
        // The clip plane keeps n·(eye + t·dir) ≥ d: a half-line of t.
        let (t0, t1) = match view.clip_plane {
            None => (t0, t1),
            Some([x, y, z, d]) => {
                let n = DVec3::new(x, y, z);
                let (toward, need) = (n.dot(dir), d - n.dot(eye));
                match toward {
                    s if s > 0.0 => (t0.max(need / s), t1),
                    s if s < 0.0 => (t0, t1.min(need / s)),
                    _ if need > 0.0 => return None,
                    _ => (t0, t1),
                }
            }
        };
        (t1 > t0).then_some((t0, t1))
    }

    /// Front-to-back compositing along the ray through pixel (px, py).
    fn trace(&self, px: u32, py: u32) -> [f64; 4] {
        let view = self.view;
        let eye = view.camera.eye;
        let dir = pixel_ray(view, px, py);
        let (mut colour, mut alpha) = (DVec3::ZERO, 0.0f64);
        let Some((t0, t1)) = self.span(eye, dir) else {
            return [0.0; 4];
        };
        let steps = ((t1 - t0) / (self.step_voxels * self.unit)).ceil().max(1.0);
        let h = (t1 - t0) / steps;
        let (lo, hi) = view.range;
        if view.blend.projects() {
            return self.project(eye + dir * (t0 + 0.5 * h), dir * h, steps as usize);
        }
        for i in 0..steps as usize {
            let p = eye + dir * (t0 + (i as f64 + 0.5) * h);
            let v = ((self.sampler.sample(p) - lo) / (hi - lo)).clamp(0.0, 1.0);
            let [r, g, b, a] = tf_at(view.tf.points(), v);
            // Eq. 4: `a` is the opacity of one smallest spacing.
            let a = 1.0 - (1.0 - a.clamp(0.0, 1.0)).powf(h / self.unit);
            let weight = (1.0 - alpha) * a;
            let mut rgb = DVec3::new(r, g, b);
            if view.shading.enabled && weight > 0.0 {
                let (index, w) = self.sampler.corners(p);
                let mut gradient = [0.0f64; 4];
                for c in 0..8 {
                    for (t, g) in gradient.iter_mut().zip(self.gradients[index[c]]) {
                        *t += w[c] * g;
                    }
                }
                rgb = lit(view, rgb, gradient, p);
            }
            colour += rgb * weight;
            alpha += weight;
            if alpha > 0.9999 {
                break;
            }
        }
        [colour.x, colour.y, colour.z, alpha]
    }

    /// The point the pixel's ray picks: where its composited opacity first reaches `opacity`,
    /// or its extreme sample under max and min.
    fn pick(&self, px: u32, py: u32, opacity: f64) -> Option<DVec3> {
        let (eye, dir) = (self.view.camera.eye, pixel_ray(self.view, px, py));
        let (t0, t1) = self.span(eye, dir)?;
        let steps = ((t1 - t0) / (self.step_voxels * self.unit)).ceil().max(1.0);
        let h = (t1 - t0) / steps;
        let (lo, hi) = self.view.range;
        let at = |i: usize| eye + dir * (t0 + (i as f64 + 0.5) * h);
        let value = |p: DVec3| self.sampler.sample(p);
        let samples = 0..steps as usize;
        match self.view.blend {
            Blend::Composite => {
                let mut alpha = 0.0f64;
                samples.map(at).find(|&p| {
                    let v = ((value(p) - lo) / (hi - lo)).clamp(0.0, 1.0);
                    let a = tf_at(self.view.tf.points(), v)[3].clamp(0.0, 1.0);
                    alpha += (1.0 - alpha) * (1.0 - (1.0 - a).powf(h / self.unit));
                    alpha >= opacity
                })
            }
            blend => {
                let better = |a: f64, b: f64| match blend {
                    Blend::Min => a < b,
                    _ => a > b,
                };
                let mut best: Option<(DVec3, f64)> = None;
                for p in samples.map(at) {
                    let v = value(p);
                    if best.is_none_or(|(_, b)| better(v, b)) {
                        best = Some((p, v));
                    }
                }
                best.map(|(p, _)| p)
            }
        }
    }

    /// The pixel (px, py) of several channels (`render_channels`): channel 0 through the
    /// tracer's sampler, channel c > 0 through `others[c − 1]`.
    fn trace_channels(&self, others: &[Sampler], px: u32, py: u32) -> [f64; 4] {
        let view = self.view;
        let count = others.len() + 1;
        let sampler = |c: usize| match c {
            0 => &self.sampler,
            _ => &others[c - 1],
        };
        let eye = view.camera.eye;
        let dir = pixel_ray(view, px, py);
        let Some((t0, t1)) = self.span(eye, dir) else {
            return [0.0; 4];
        };
        let steps = ((t1 - t0) / (self.step_voxels * self.unit)).ceil().max(1.0);
        let h = (t1 - t0) / steps;
        let at = |i: usize| eye + dir * (t0 + (i as f64 + 0.5) * h);
        // Channel c's normalised value at p and its TF there, tinted and hidden as it says.
        let classify = |c: usize, v: f64| {
            let channel = &view.channels[c];
            let [r, g, b, a] = tf_at(channel.tf.points(), v);
            let k = channel.colour;
            let a = if channel.visible {
                a.clamp(0.0, 1.0)
            } else {
                0.0
            };
            (DVec3::new(r * k[0], g * k[1], b * k[2]), a)
        };
        let value = |c: usize, p: DVec3| {
            let (lo, hi) = view.channels[c].range;
            ((sampler(c).sample(p) - lo) / (hi - lo)).clamp(0.0, 1.0)
        };
        if view.blend.projects() {
            let mut sum = [0.0f64; 4];
            for c in 0..count {
                let values = (0..steps as usize).map(|i| value(c, at(i)));
                let extreme = match view.blend {
                    Blend::Min => values.fold(f64::INFINITY, f64::min),
                    _ => values.fold(f64::NEG_INFINITY, f64::max),
                };
                let (rgb, a) = classify(c, extreme);
                for (s, x) in sum.iter_mut().zip([rgb.x * a, rgb.y * a, rgb.z * a, a]) {
                    *s += x;
                }
            }
            return sum.map(|x| x.min(1.0));
        }
        let (mut colour, mut alpha) = (DVec3::ZERO, 0.0f64);
        for i in 0..steps as usize {
            let p = at(i);
            let (mut weighted, mut weights, mut clear) = (DVec3::ZERO, 0.0, 1.0);
            for c in 0..count {
                let (rgb, a) = classify(c, value(c, p));
                let a = 1.0 - (1.0 - a).powf(h / self.unit);
                weighted += rgb * a;
                weights += a;
                clear *= 1.0 - a;
            }
            let a = 1.0 - clear;
            if weights > 0.0 {
                colour += weighted / weights * (1.0 - alpha) * a;
            }
            alpha += (1.0 - alpha) * a;
            if alpha > 0.9999 {
                break;
            }
        }
        [colour.x, colour.y, colour.z, alpha]
    }

    /// Max or min: the TF at the extreme of the `count` samples `first + i·step`, its colour
    /// premultiplied by its own opacity.
    fn project(&self, first: DVec3, step: DVec3, count: usize) -> [f64; 4] {
        let (lo, hi) = self.view.range;
        let values = (0..count).map(|i| {
            let v = (self.sampler.sample(first + step * i as f64) - lo) / (hi - lo);
            v.clamp(0.0, 1.0)
        });
        let extreme = match self.view.blend {
            Blend::Min => values.fold(f64::INFINITY, f64::min),
            _ => values.fold(f64::NEG_INFINITY, f64::max),
        };
        let [r, g, b, a] = tf_at(self.view.tf.points(), extreme);
        let a = a.clamp(0.0, 1.0);
        [r * a, g * a, b * a, a]
    }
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
            VoxelData::U8(vec![10, 30].into()),
            ScalarType::U8,
        )
        .unwrap();
        let s = Sampler::new(&v);
        assert_eq!(s.sample(DVec3::new(-0.5, 0.0, 0.0)), 10.0);
        assert_eq!(s.sample(DVec3::new(0.0, 0.0, 0.0)), 20.0);
        assert_eq!(s.sample(DVec3::new(0.9, 0.3, -0.4)), 30.0);
    }

    /// A view straight down −z onto the centre of `volume`, `size`² pixels, white-on-black TF
    /// of constant opacity `a`.
    fn straight_view(volume: &Volume, a: f64, size: u32) -> View {
        let scene = crate::scene::Scene {
            tf: crate::transfer::TransferFunction::new(vec![
                [0.0, 1.0, 1.0, 1.0, a],
                [1.0, 1.0, 1.0, 1.0, a],
            ])
            .unwrap(),
            image: [size, size],
            range: Some([0.0, 1.0]),
            step_voxels: 0.1,
            camera: Some(crate::scene::CameraSpec {
                eye: [0.0, 0.0, 400.0],
                target: [0.0; 3],
                up: [0.0, 1.0, 0.0],
                fov_y_deg: 0.5,
            }),
            ..crate::scene::Scene::default()
        };
        scene.view(volume)
    }

    #[test]
    fn a_constant_slab_attenuates_as_eq_4_says() {
        // 8 × 8 × L voxels of spacing 1 × 1.5 × s: along the centre ray the path is L·s long, in
        // units of the smallest spacing (1): opacity 1 − (1 − a)^(L·s).
        for (depth, sz, a) in [(10usize, 1.0, 0.05), (6, 3.0, 0.2), (20, 0.5, 0.01)] {
            let v = Volume::new(
                "slab",
                [8, 8, depth],
                [1.0, 1.5, sz],
                VoxelData::U8(vec![200; 64 * depth].into()),
                ScalarType::U8,
            )
            .unwrap();
            let view = straight_view(&v, a, 4);
            let unit = 1.0f64.min(sz);
            let expected = 1.0 - (1.0f64 - a).powf(depth as f64 * sz / unit);
            for [r, _, _, alpha] in render_premultiplied(&v, &view, 0.1) {
                assert!(
                    (alpha - expected).abs() < 1e-3,
                    "{depth}×{sz}: {alpha} vs {expected}"
                );
                // White emission: premultiplied colour equals opacity.
                assert!((r - alpha).abs() < 1e-9);
            }
        }
    }

    /// The one ray through the centre of `volume` (odd dims: through a column of voxel centres),
    /// straight down −z, with `tf`; premultiplied RGBA.
    fn centre_ray(volume: &Volume, tf: Vec<[f64; 5]>, step: f64) -> [f64; 4] {
        let mut view = straight_view(volume, 0.0, 1);
        view.tf = crate::transfer::TransferFunction::new(tf).unwrap();
        render_premultiplied(volume, &view, step)[0]
    }

    #[test]
    fn a_constant_sphere_attenuates_along_its_chord() {
        // A sphere of radius 10 voxels in 33³, value 1 inside and 0 outside, under a step TF at
        // 0.5. On the centre column the interpolated value crosses 0.5 halfway between the last
        // voxel inside and the first outside, so the chord is the 21 voxels inside.
        let n = 33usize;
        let c = (n / 2) as f64;
        let mut data = Vec::with_capacity(n * n * n);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let d2 = [i, j, k].map(|v| (v as f64 - c).powi(2));
                    data.push(if d2.iter().sum::<f64>() <= 100.0 {
                        1.0
                    } else {
                        0.0
                    });
                }
            }
        }
        let v = Volume::new(
            "sphere",
            [n; 3],
            [1.0; 3],
            VoxelData::F32(data.into()),
            ScalarType::F32,
        )
        .unwrap();
        for a in [0.02, 0.1, 0.3] {
            let step_tf = vec![
                [0.0, 1.0, 1.0, 1.0, 0.0],
                [0.4999, 1.0, 1.0, 1.0, 0.0],
                [0.5, 1.0, 1.0, 1.0, a],
                [1.0, 1.0, 1.0, 1.0, a],
            ];
            let [r, _, _, alpha] = centre_ray(&v, step_tf, 0.1);
            let expected = 1.0 - (1.0f64 - a).powi(21);
            assert!(
                (alpha - expected).abs() < 1e-3,
                "a = {a}: {alpha} vs {expected}"
            );
            assert!((r - alpha).abs() < 1e-9, "white emission");
        }
    }

    #[test]
    fn an_emission_absorption_ramp_integrates_in_closed_form() {
        // Values k/(n − 1) along z (constant in x, y), seen from +z: half a voxel of colour 1
        // (clamped to the last voxel), a linear fall to 0 over n − 1 voxels, half a voxel of 0.
        // Colour c(v) = v, constant opacity a per unit length: κ = −ln(1 − a), and
        // C = ∫ c(t) κ e^(−κt) dt in closed form over the three pieces.
        let n = 21usize;
        let data: Vec<f32> = (0..n * 25)
            .map(|i| (i / 25) as f32 / (n - 1) as f32)
            .collect();
        let v = Volume::new(
            "ramp",
            [5, 5, n],
            [1.0; 3],
            VoxelData::F32(data.into()),
            ScalarType::F32,
        )
        .unwrap();
        for a in [1e-4, 0.03, 0.15] {
            let kappa = -(1.0f64 - a).ln();
            let (h, d) = (0.5, (n - 1) as f64);
            let linear = (1.0 - (-kappa * d).exp())
                - (1.0 - (-kappa * d).exp() * (1.0 + kappa * d)) / (kappa * d);
            let colour = (1.0 - (-kappa * h).exp()) + (-kappa * h).exp() * linear;
            let alpha = 1.0 - (-kappa * (2.0 * h + d)).exp();
            let ramp_tf = vec![[0.0, 0.0, 0.0, 0.0, a], [1.0, 1.0, 1.0, 1.0, a]];
            let [r, g, _, got_alpha] = centre_ray(&v, ramp_tf, 0.1);
            // Relative for the nearly emission-only case, whose colour is ~1e-3.
            let tolerance = 1e-3 * colour.clamp(1e-3, 1.0);
            assert!(
                (r - colour).abs() < tolerance,
                "a = {a}: colour {r} vs {colour}"
            );
            assert!((g - r).abs() < 1e-12);
            assert!(
                (got_alpha - alpha).abs() < 1e-3,
                "a = {a}: {got_alpha} vs {alpha}"
            );
        }
    }

    #[test]
    fn corner_weights_reconstruct_the_trilinear_sample() {
        // A field linear in each axis is reproduced exactly by trilinear weights, which sum to 1.
        let dims = [4usize, 3, 5];
        let data: Vec<f32> = (0..60)
            .map(|n| {
                let (i, j, k) = (n % 4, (n / 4) % 3, n / 12);
                (2 * i + 3 * j + 5 * k) as f32
            })
            .collect();
        let v = Volume::new(
            "lin",
            dims,
            [1.0, 2.0, 0.5],
            VoxelData::F32(data.clone().into()),
            ScalarType::F32,
        )
        .unwrap();
        let s = Sampler::new(&v);
        for p in [
            DVec3::new(0.3, -1.1, 0.4),
            DVec3::new(-1.2, 2.0, -0.9),
            DVec3::new(1.0, 0.0, 0.2),
        ] {
            let (index, weight) = s.corners(p);
            assert!((weight.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let value: f64 = index
                .iter()
                .zip(weight)
                .map(|(&i, w)| data[i] as f64 * w)
                .sum();
            // Voxel coordinates of p, clamped: q = p / s + dims / 2 − ½.
            let q = [p.x / 1.0 + 1.5, p.y / 2.0 + 1.0, p.z / 0.5 + 2.0];
            let q = [
                q[0].clamp(0.0, 3.0),
                q[1].clamp(0.0, 2.0),
                q[2].clamp(0.0, 4.0),
            ];
            let expected = 2.0 * q[0] + 3.0 * q[1] + 5.0 * q[2];
            assert!(
                (value - expected).abs() < 1e-9,
                "{p}: {value} vs {expected}"
            );
            assert!((s.sample(p) - expected).abs() < 1e-9);
        }
    }

    #[test]
    fn gradient_texels_follow_the_contract() {
        // v = 2i + 3j + 5k over a range of 10 at spacing 1 × 2 × 0.5: per index (0.2, 0.3, 0.5)
        // (one-sided at the faces, the same slope), world direction ∝ (0.2, 0.15, 1.0).
        let dims = [4usize, 3, 5];
        let data: Vec<f32> = (0..60)
            .map(|n| (2 * (n % 4) + 3 * ((n / 4) % 3) + 5 * (n / 12)) as f32)
            .collect();
        let v = Volume::new(
            "lin",
            dims,
            [1.0, 2.0, 0.5],
            VoxelData::F32(data.into()),
            ScalarType::F32,
        )
        .unwrap();
        let texels = voxel_gradients(&v, (0.0, 10.0));
        let direction = DVec3::new(0.2, 0.15, 1.0).normalize();
        let w = ((0.04f64 + 0.09 + 0.25).sqrt() / 3f64.sqrt()).powf(0.25);
        for t in [texels[0], texels[17], texels[59]] {
            assert!(
                (DVec3::new(t[0], t[1], t[2]) - direction).length() < 1e-9,
                "{t:?}"
            );
            assert!((t[3] - w).abs() < 1e-9, "{t:?}");
        }
    }

    #[test]
    fn lighting_follows_the_contract() {
        let v = Volume::new(
            "one",
            [1, 1, 1],
            [1.0; 3],
            VoxelData::U8(vec![0].into()),
            ScalarType::U8,
        )
        .unwrap();
        let mut view = straight_view(&v, 0.5, 1);
        let s = &mut view.shading;
        (s.enabled, s.ambient, s.diffuse, s.specular, s.shininess) = (true, 0.25, 0.5, 0.125, 2.0);
        s.light_dir = Some([0.0, 0.0, 1.0]);
        let rgb = DVec3::new(1.0, 0.5, 0.0);
        // A normal 60° from the light (and from the eye, on +z): |n·l| = ½, h = +z, |n·h| = ½.
        let n = [3f64.sqrt() / 2.0, 0.0, 0.5];
        let strong = [n[0], n[1], n[2], 1.0];
        let got = lit(&view, rgb, strong, DVec3::ZERO);
        let expected = rgb * (0.25 + 0.5 * 0.5) + DVec3::splat(0.125 * 0.25);
        assert!((got - expected).length() < 1e-9, "{got} vs {expected}");
        // Below the threshold: ambient + diffuse, no specular.
        let weak = [n[0], n[1], n[2], 0.05];
        assert!((lit(&view, rgb, weak, DVec3::ZERO) - rgb * 0.75).length() < 1e-12);
    }

    #[test]
    fn the_tf_is_piecewise_linear_and_constant_past_its_ends() {
        let points = [
            [0.2, 0.0, 0.0, 0.0, 0.0],
            [0.6, 1.0, 0.5, 0.0, 0.8],
            [1.0, 0.0, 1.0, 1.0, 0.4],
        ];
        assert_eq!(tf_at(&points, 0.0), [0.0, 0.0, 0.0, 0.0]);
        let mid = tf_at(&points, 0.4);
        assert!((mid[0] - 0.5).abs() < 1e-12 && (mid[3] - 0.4).abs() < 1e-12);
        let upper = tf_at(&points, 0.8);
        assert!((upper[1] - 0.75).abs() < 1e-12 && (upper[3] - 0.6).abs() < 1e-12);
        assert_eq!(tf_at(&points, 1.5), [0.0, 1.0, 1.0, 0.4]);
    }

    #[test]
    fn ray_box_enters_and_exits() {
        let (t0, t1) = ray_box(DVec3::new(0.0, 0.0, -5.0), DVec3::Z, DVec3::ONE).unwrap();
        assert!((t0 - 4.0).abs() < 1e-12 && (t1 - 6.0).abs() < 1e-12);
        assert!(ray_box(DVec3::new(3.0, 0.0, -5.0), DVec3::Z, DVec3::ONE).is_none());
    }
}
