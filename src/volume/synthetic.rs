//! Synthetic volumes named `synthetic:NAME:N` (N³ voxels, u8, unit spacing). Pure CPU.
//!
//! * `marschner-lobb`: the Marschner–Lobb test signal, exactly as the foundation issue states it.
//! * `sphere`: ρ = clamp(1 − |p|, 0, 1), a radial ramp that is 1 at the centre and 0 at the faces'
//!   midpoints.
//! * `shepp-logan`: the 3D modified Shepp–Logan head phantom (ten ellipsoids, Toft's contrasts),
//!   the embedded default of `demo`.
//!
//! All live on [−1, 1]³ and are stored as u8 round(255·clamp(ρ, 0, 1)). The smooth fields are
//! sampled at voxel centres x_i = −1 + 2(i+½)/N. The phantom's ellipsoids have hard edges, and
//! point samples of them turn every edge into a staircase whose steps a TF draws as concentric
//! rings; so each of its voxels is the phantom's mean over the voxel's cube (partial-volume
//! anti-aliasing): an ellipsoid whose surface may cross the cube adds its contrast times the
//! share of 4×4×4 sub-samples (at the sub-cubes' centres) inside it, and one that wholly
//! contains the cube adds all of it.

use super::{ScalarType, Volume, VolumeError, VoxelData};
use rayon::prelude::*;
use std::f64::consts::PI;

/// The names `synthetic:` accepts.
pub const NAMES: [&str; 3] = ["marschner-lobb", "sphere", "shepp-logan"];
/// The largest N accepted (1024³ u8 is 1 GiB of voxels).
pub const MAX_N: usize = 1024;

/// The largest N `convert` streams (a plane at a time, never the whole volume).
pub const MAX_STREAMED_N: usize = 4096;

/// Parses `NAME:N` (the part after `synthetic:`) and makes the volume.
pub fn from_spec(spec: &str) -> Result<Volume, VolumeError> {
    let synthetic = Synthetic::parse(spec, MAX_N)?;
    let n = synthetic.n;
    let mut voxels = vec![0u8; n * n * n];
    voxels
        .par_chunks_mut(n * n)
        .enumerate()
        .for_each(|(k, slab)| {
            for j in 0..n {
                for i in 0..n {
                    slab[i + n * j] = synthetic.value(i, j, k);
                }
            }
        });
    Ok(Volume::new(
        &synthetic.label,
        [n; 3],
        [1.0; 3],
        VoxelData::U8(voxels.into()),
        ScalarType::U8,
    )
    .expect("synthetic volumes are well-formed by construction"))
}

/// A synthetic volume that makes any voxel on demand, so that `convert` can write one far larger
/// than memory a plane at a time.
pub struct Synthetic {
    pub label: String,
    pub n: usize,
    field: Field,
}

enum Field {
    /// Point samples at voxel centres.
    Sampled(fn(f64, f64, f64) -> f64),
    /// The phantom's mean over each voxel's cube.
    SheppLogan(Vec<Ellipsoid>),
}

impl Synthetic {
    /// Parses `NAME:N` with N at most `max_n`.
    pub fn parse(spec: &str, max_n: usize) -> Result<Synthetic, VolumeError> {
        let source = format!("synthetic:{spec}");
        let (name, n) = spec.split_once(':').ok_or_else(|| {
            VolumeError::new(
                &source,
                "expected synthetic:NAME:N, e.g. synthetic:marschner-lobb:41",
            )
        })?;
        let n: usize = n
            .parse()
            .map_err(|_| VolumeError::new(&source, format!("'{n}' is not a size")))?;
        if !(2..=max_n).contains(&n) {
            return Err(VolumeError::new(&source, format!("N must be 2..={max_n}")));
        }
        let field = match name {
            "marschner-lobb" => Field::Sampled(marschner_lobb),
            "sphere" => Field::Sampled(sphere),
            "shepp-logan" => Field::SheppLogan(ellipsoids()),
            other => {
                return Err(VolumeError::new(
                    &source,
                    format!(
                        "unknown synthetic volume '{other}' (one of {})",
                        NAMES.join(", ")
                    ),
                ))
            }
        };
        Ok(Synthetic {
            label: source,
            n,
            field,
        })
    }

    /// Voxel (i, j, k) as stored: round(255·clamp(ρ, 0, 1)).
    pub fn value(&self, i: usize, j: usize, k: usize) -> u8 {
        let n = self.n as f64;
        let rho = match &self.field {
            Field::Sampled(field) => {
                let coord = |i: usize| -1.0 + 2.0 * (i as f64 + 0.5) / n;
                field(coord(i), coord(j), coord(k))
            }
            Field::SheppLogan(shapes) => {
                let side = 2.0 / n;
                let coord = |i: usize| -1.0 + side * (i as f64 + 0.5);
                shepp_logan_mean(shapes, [coord(i), coord(j), coord(k)], side)
            }
        };
        (255.0 * rho.clamp(0.0, 1.0)).round() as u8
    }
}

/// Marschner & Lobb (1994), f_M = 6, α = 0.25.
pub fn marschner_lobb(x: f64, y: f64, z: f64) -> f64 {
    const F_M: f64 = 6.0;
    const ALPHA: f64 = 0.25;
    let r = (x * x + y * y).sqrt();
    let rho_r = (2.0 * PI * F_M * (PI * r / 2.0).cos()).cos();
    (1.0 - (PI * z / 2.0).sin() + ALPHA * (1.0 + rho_r)) / (2.0 * (1.0 + ALPHA))
}

pub fn sphere(x: f64, y: f64, z: f64) -> f64 {
    1.0 - (x * x + y * y + z * z).sqrt()
}

/// (A, a, b, c, x0, y0, z0, φ, θ, ψ) of the modified 3D Shepp–Logan phantom; angles in degrees.
const SHEPP_LOGAN: [[f64; 10]; 10] = [
    [1.0, 0.69, 0.92, 0.81, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-0.8, 0.6624, 0.874, 0.78, 0.0, -0.0184, 0.0, 0.0, 0.0, 0.0],
    [-0.2, 0.11, 0.31, 0.22, 0.22, 0.0, 0.0, -18.0, 0.0, 10.0],
    [-0.2, 0.16, 0.41, 0.28, -0.22, 0.0, 0.0, 18.0, 0.0, 10.0],
    [0.1, 0.21, 0.25, 0.41, 0.0, 0.35, -0.15, 0.0, 0.0, 0.0],
    [0.1, 0.046, 0.046, 0.05, 0.0, 0.1, 0.25, 0.0, 0.0, 0.0],
    [0.1, 0.046, 0.046, 0.05, 0.0, -0.1, 0.25, 0.0, 0.0, 0.0],
    [0.1, 0.046, 0.023, 0.05, -0.08, -0.605, 0.0, 0.0, 0.0, 0.0],
    [0.1, 0.023, 0.023, 0.02, 0.0, -0.606, 0.0, 0.0, 0.0, 0.0],
    [0.1, 0.023, 0.046, 0.02, 0.06, -0.605, 0.0, 0.0, 0.0, 0.0],
];

/// One of the phantom's ellipsoids, with its rotation into the ellipsoid's frame.
struct Ellipsoid {
    amplitude: f64,
    /// Rows of the z-x-z Euler rotation.
    rotation: [[f64; 3]; 3],
    centre: [f64; 3],
    axes: [f64; 3],
}

impl Ellipsoid {
    fn new(e: [f64; 10]) -> Ellipsoid {
        let [amplitude, a, b, c, x0, y0, z0, phi, theta, psi] = e;
        let (sp, cp) = phi.to_radians().sin_cos();
        let (st, ct) = theta.to_radians().sin_cos();
        let (ss, cs) = psi.to_radians().sin_cos();
        Ellipsoid {
            amplitude,
            rotation: [
                [cs * cp - ct * sp * ss, cs * sp + ct * cp * ss, ss * st],
                [-ss * cp - ct * sp * cs, -ss * sp + ct * cp * cs, cs * st],
                [st * sp, -st * cp, ct],
            ],
            centre: [x0, y0, z0],
            axes: [a, b, c],
        }
    }

    /// The point's squared radius in the ellipsoid's unit sphere: ≤ 1 inside.
    fn radius2(&self, p: [f64; 3]) -> f64 {
        (0..3)
            .map(|r| {
                let row = self.rotation[r];
                let along = row[0] * p[0] + row[1] * p[1] + row[2] * p[2];
                ((along - self.centre[r]) / self.axes[r]).powi(2)
            })
            .sum()
    }
}

fn ellipsoids() -> Vec<Ellipsoid> {
    SHEPP_LOGAN.into_iter().map(Ellipsoid::new).collect()
}

/// The phantom at a point.
pub fn shepp_logan(x: f64, y: f64, z: f64) -> f64 {
    ellipsoids()
        .iter()
        .filter(|e| e.radius2([x, y, z]) <= 1.0)
        .map(|e| e.amplitude)
        .sum()
}

/// Sub-samples per axis of a voxel that an ellipsoid's surface may cross.
const SUBSAMPLES: usize = 4;

/// The phantom's mean over the cube of side `side` about `centre`.
fn shepp_logan_mean(shapes: &[Ellipsoid], centre: [f64; 3], side: f64) -> f64 {
    // Within the cube a point is at most half its diagonal from the centre, and the map into an
    // ellipsoid's unit sphere stretches distances by at most 1/(its shortest axis).
    let reach = 0.5 * side * 3f64.sqrt();
    let sub = |i: usize| side * ((i as f64 + 0.5) / SUBSAMPLES as f64 - 0.5);
    shapes
        .iter()
        .map(|e| {
            let r = e.radius2(centre).sqrt();
            let slack = reach / e.axes.iter().copied().fold(f64::INFINITY, f64::min);
            if r - slack > 1.0 {
                return 0.0;
            }
            if r + slack < 1.0 {
                return e.amplitude;
            }
            let mut inside = 0usize;
            for k in 0..SUBSAMPLES {
                for j in 0..SUBSAMPLES {
                    for i in 0..SUBSAMPLES {
                        let p = [centre[0] + sub(i), centre[1] + sub(j), centre[2] + sub(k)];
                        inside += usize::from(e.radius2(p) <= 1.0);
                    }
                }
            }
            e.amplitude * inside as f64 / SUBSAMPLES.pow(3) as f64
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fields_take_their_known_values() {
        // Marschner–Lobb: (1 + α·2) / (2(1 + α)) = 0.6 on the axis at z = 0; 0.2 at z = 1, r = 1.
        assert!((marschner_lobb(0.0, 0.0, 0.0) - 0.6).abs() < 1e-12);
        assert!((marschner_lobb(1.0, 0.0, 1.0) - 0.2).abs() < 1e-12);
        // The sphere falls linearly from 1 at the centre to 0 at radius 1.
        assert!((sphere(0.3, 0.4, 0.0) - 0.5).abs() < 1e-12);
        // Shepp–Logan: the skull (1), its inside (1 − 0.8), a ventricle (0.2 − 0.2), outside 0.
        assert!((shepp_logan(0.0, 0.0, 0.0) - 0.2).abs() < 1e-12);
        assert!((shepp_logan(0.0, 0.89, 0.0) - 1.0).abs() < 1e-12);
        assert!((shepp_logan(0.22, 0.0, 0.0) - 0.0).abs() < 1e-12);
        assert!((shepp_logan(0.0, 0.35, -0.15) - 0.3).abs() < 1e-12);
        assert_eq!(shepp_logan(0.9, 0.9, 0.9), 0.0);
    }

    #[test]
    fn marschner_lobb_matches_formula_at_a_voxel() {
        let v = from_spec("marschner-lobb:41").unwrap();
        let VoxelData::U8(data) = v.data() else {
            panic!()
        };
        // Voxel (20, 20, 20) sits at the origin: ρ = (1 − 0 + 0.25(1 + cos(12π))) / 2.5 = 0.6.
        assert_eq!(data[v.index(20, 20, 20)], (255.0f64 * 0.6).round() as u8);
        let (i, j, k) = (3, 17, 30);
        let c = |i: usize| -1.0 + 2.0 * (i as f64 + 0.5) / 41.0;
        let expected = (255.0 * marschner_lobb(c(i), c(j), c(k)).clamp(0.0, 1.0)).round() as u8;
        assert_eq!(data[v.index(i, j, k)], expected);
    }

    #[test]
    fn phantom_has_skull_brain_and_air() {
        assert!((shepp_logan(0.0, 0.0, 0.0) - 0.2).abs() < 1e-12);
        assert!((shepp_logan(0.0, 0.0, 0.79) - 1.0).abs() < 1e-12);
        assert_eq!(shepp_logan(0.95, 0.95, 0.0), 0.0);
    }

    #[test]
    fn phantom_voxels_are_means_over_their_cubes() {
        let n = 32;
        let v = from_spec(&format!("shepp-logan:{n}")).unwrap();
        let VoxelData::U8(data) = v.data() else {
            panic!()
        };
        // Brute force: every voxel sub-sampled, with none of the shortcut that skips the cubes an
        // ellipsoid's surface cannot cross.
        let side = 2.0 / n as f64;
        let c = |i: usize| -1.0 + side * (i as f64 + 0.5);
        let s = |i: usize| side * ((i as f64 + 0.5) / SUBSAMPLES as f64 - 0.5);
        let (mut blended, mut worst) = (0, 0);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let mut sum = 0.0;
                    for q in 0..SUBSAMPLES.pow(3) {
                        let (a, b, d) = (
                            q % SUBSAMPLES,
                            q / SUBSAMPLES % SUBSAMPLES,
                            q / (SUBSAMPLES * SUBSAMPLES),
                        );
                        sum += shepp_logan(c(i) + s(a), c(j) + s(b), c(k) + s(d));
                    }
                    let mean = sum / SUBSAMPLES.pow(3) as f64;
                    let expected = (255.0 * mean.clamp(0.0, 1.0)).round() as i32;
                    worst = worst.max((data[v.index(i, j, k)] as i32 - expected).abs());
                    let centre = (255.0 * shepp_logan(c(i), c(j), c(k)).clamp(0.0, 1.0)).round();
                    blended += usize::from(expected != centre as i32);
                }
            }
        }
        assert!(
            worst <= 1,
            "a voxel differs from its brute-force mean by {worst}/255"
        );
        assert!(
            blended > 1000,
            "only {blended} voxels differ from a point sample"
        );
        // The whole phantom's mean is its ellipsoids' volumes times their contrasts.
        let volume_of = |e: [f64; 10]| 4.0 / 3.0 * PI * e[1] * e[2] * e[3];
        let exact: f64 = SHEPP_LOGAN
            .iter()
            .map(|&e| e[0] * volume_of(e))
            .sum::<f64>()
            / 8.0;
        let mean = data.iter().map(|&x| x as f64 / 255.0).sum::<f64>() / data.len() as f64;
        assert!((mean - exact).abs() < 2e-3, "mean {mean}, exact {exact}");
    }

    #[test]
    fn bad_specs_are_named() {
        for spec in ["nope:4", "sphere", "sphere:x", "sphere:1"] {
            let e = from_spec(spec).unwrap_err();
            assert!(e.to_string().starts_with("synthetic:"), "{e}");
        }
    }
}
