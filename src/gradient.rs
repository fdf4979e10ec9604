//! Gradients for shading (paper §5.2): central differences of the normalised value on the
//! full-resolution data (one-sided at the borders), encoded as a world-space unit direction and a
//! magnitude, and the lighting model both the GPU and the CPU reference evaluate. Pure CPU.
//!
//! A gradient texel is four numbers in [−1, 1] (stored as RGBA8_SNORM): xyz the unit direction of
//! ∇v in world space, w = (|∇v| / √3)^¼ with |∇v| in normalised units per voxel, a curve that
//! keeps the 1e-4 threshold of the lighting model about ten quantisation steps from zero.
//! Filtering interpolates the four numbers; the direction is renormalised after.

use crate::volume::{Volume, Voxels};
use glam::DVec3;

/// Below this gradient magnitude (normalised units per voxel) there is no directional term.
pub const MIN_MAGNITUDE: f64 = 1e-4;

/// The constants of the lighting model (the scene's `"shading"`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Shading {
    #[serde(default = "yes")]
    pub enabled: bool,
    #[serde(default = "default_ambient")]
    pub ambient: f64,
    #[serde(default = "default_diffuse")]
    pub diffuse: f64,
    #[serde(default = "default_specular")]
    pub specular: f64,
    #[serde(default = "default_shininess")]
    pub shininess: f64,
    /// Towards the light, in world space; `None` is a headlight (from the target towards the eye).
    #[serde(default)]
    pub light_dir: Option<[f64; 3]>,
}

fn yes() -> bool {
    true
}
fn default_ambient() -> f64 {
    0.3
}
fn default_diffuse() -> f64 {
    0.7
}
fn default_specular() -> f64 {
    0.2
}
fn default_shininess() -> f64 {
    32.0
}

impl Shading {
    /// The brightest colour a lit sample can take in any component, for a TF colour of at most
    /// 1: ambient + diffuse·|n·l| + specular·|n·h|^s ≤ ambient + diffuse + specular. Counted
    /// whether shading is on or off, so that turning it on needs no new early-termination stop.
    pub fn brightest(&self) -> f64 {
        self.ambient + self.diffuse + self.specular
    }
}

impl Default for Shading {
    fn default() -> Self {
        Shading {
            enabled: true,
            ambient: default_ambient(),
            diffuse: default_diffuse(),
            specular: default_specular(),
            shininess: default_shininess(),
            light_dir: None,
        }
    }
}

impl Shading {
    /// The unit direction towards the light for a camera at `eye` looking at `target`.
    pub fn light(&self, eye: DVec3, target: DVec3) -> DVec3 {
        match self.light_dir {
            Some(l) if DVec3::from(l).length() > 0.0 => DVec3::from(l).normalize(),
            _ => (eye - target).normalize(),
        }
    }

    /// rgb_TF · (ambient + diffuse·|n·l|) + specular·|n·h|^shininess, with h the half vector of
    /// the light and the direction to the eye; without a usable normal, rgb_TF · (ambient + diffuse).
    pub fn shade(&self, rgb: DVec3, normal: Option<DVec3>, light: DVec3, to_eye: DVec3) -> DVec3 {
        match normal {
            Some(n) => {
                let h = (light + to_eye).normalize_or_zero();
                rgb * (self.ambient + self.diffuse * n.dot(light).abs())
                    + DVec3::splat(self.specular * n.dot(h).abs().powf(self.shininess))
            }
            None => rgb * (self.ambient + self.diffuse),
        }
    }
}

/// ∇v at voxel `p` by central differences (one-sided at the borders), in normalised units per
/// voxel along each index axis; `range` is the scene's [lo, hi].
pub fn voxel_gradient<V: Voxels + ?Sized>(
    volume: &V,
    p: [usize; 3],
    range: (f64, f64),
) -> [f64; 3] {
    let dims = volume.dims();
    let scale = 1.0 / (range.1 - range.0);
    let value = |q: [usize; 3]| volume.at(q) as f64 * scale;
    std::array::from_fn(|a| {
        let (lo, hi) = (p[a].saturating_sub(1), (p[a] + 1).min(dims[a] - 1));
        if hi == lo {
            return 0.0;
        }
        let (mut q0, mut q1) = (p, p);
        q0[a] = lo;
        q1[a] = hi;
        (value(q1) - value(q0)) / (hi - lo) as f64
    })
}

/// The texel of voxel `p` (clamped into the volume): [direction xyz in world space, w].
pub fn encode(volume: &Volume, p: [usize; 3], range: (f64, f64)) -> [f64; 4] {
    encode_at(volume, volume.spacing(), p, range)
}

/// `encode` of any `Voxels` at `spacing`.
pub fn encode_at<V: Voxels + ?Sized>(
    volume: &V,
    spacing: [f64; 3],
    p: [usize; 3],
    range: (f64, f64),
) -> [f64; 4] {
    let d = volume.dims();
    let p = [p[0].min(d[0] - 1), p[1].min(d[1] - 1), p[2].min(d[2] - 1)];
    let g = voxel_gradient(volume, p, range);
    let magnitude = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    let s = spacing;
    // Per index step to per world length: divide by the spacing.
    let world = DVec3::new(g[0] / s[0], g[1] / s[1], g[2] / s[2]).normalize_or_zero();
    [
        world.x,
        world.y,
        world.z,
        (magnitude / 3f64.sqrt()).powf(0.25).min(1.0),
    ]
}

/// The normal an interpolated texel gives, or `None` where the magnitude is below
/// `MIN_MAGNITUDE` (or the direction vanished).
pub fn decode(texel: [f64; 4]) -> Option<DVec3> {
    let magnitude = texel[3].max(0.0).powi(4) * 3f64.sqrt();
    let direction = DVec3::new(texel[0], texel[1], texel[2]);
    (magnitude >= MIN_MAGNITUDE && direction.length() > 1e-6).then(|| direction.normalize())
}

/// Rounds a texel to RGBA8_SNORM, as the device stores it.
pub fn quantise(texel: [f64; 4]) -> [i8; 4] {
    texel.map(|c| (c.clamp(-1.0, 1.0) * 127.0).round() as i8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{ScalarType, VoxelData};

    #[test]
    fn gradient_of_a_ramp_and_its_borders() {
        let data: Vec<u8> = (0..4 * 3 * 2).map(|n| ((n % 4) * 10) as u8).collect();
        let v = Volume::new(
            "ramp",
            [4, 3, 2],
            [2.0, 1.0, 1.0],
            VoxelData::U8(data.into()),
            ScalarType::U8,
        )
        .unwrap();
        let range = (0.0, 100.0);
        let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-12);
        assert!(close(voxel_gradient(&v, [1, 1, 0], range), [0.1, 0.0, 0.0]));
        assert!(
            close(voxel_gradient(&v, [0, 0, 1], range), [0.1, 0.0, 0.0]),
            "one-sided at the border"
        );
        let t = encode(&v, [2, 1, 1], range);
        assert!((t[0] - 1.0).abs() < 1e-12 && t[1] == 0.0);
        let n = decode(t).unwrap();
        assert!((n - DVec3::X).length() < 1e-12);
        assert!(
            decode([0.0, 0.0, 1.0, 0.0]).is_none(),
            "no magnitude, no normal"
        );
        assert!(
            decode([0.0, 0.0, 1.0, 0.1]).is_some(),
            "(0.1)^4·√3 ≈ 1.7e-4 is above the threshold"
        );
    }

    #[test]
    fn lighting_model() {
        let s = Shading::default();
        let rgb = DVec3::new(1.0, 0.5, 0.25);
        let flat = s.shade(rgb, None, DVec3::Z, DVec3::Z);
        assert_eq!(flat, rgb * 1.0);
        let lit = s.shade(rgb, Some(DVec3::Z), DVec3::Z, DVec3::Z);
        assert!((lit - (rgb * 1.0 + DVec3::splat(0.2))).length() < 1e-12);
        let grazing = s.shade(rgb, Some(DVec3::X), DVec3::Z, DVec3::Z);
        assert!((grazing - rgb * 0.3).length() < 1e-12);
        assert_eq!(s.light(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO), DVec3::Z);
    }
}
