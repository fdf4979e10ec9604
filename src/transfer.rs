//! Transfer functions: control points [v, r, g, b, a] → colour and opacity, presets, LUT baking,
//! and the opacity correction of eq. 4. Pure CPU.
//!
//! Colours are not premultiplied. `a` is the opacity of one length of the smallest spacing; over
//! a step of `d` such lengths the opacity is 1 − (1 − a)^d.

/// How many entries a baked LUT has: the device samples it with linear filtering at texel
/// centres, so between entries it is exactly linear, and 4096 entries (the smallest 1D image
/// limit Vulkan guarantees) keep control points within 1/8190 of a grid point.
pub const LUT_ENTRIES: usize = 4096;

#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    points: Vec<[f64; 5]>,
}

impl TransferFunction {
    /// Control points, sorted by `v` (stable, so equal `v`s make a step). Each component must
    /// be finite and in [0, 1].
    pub fn new(mut points: Vec<[f64; 5]>) -> Result<Self, String> {
        if points.is_empty() {
            return Err("a transfer function needs at least one control point".into());
        }
        for p in &points {
            if p.iter().any(|c| !c.is_finite() || *c < 0.0 || *c > 1.0) {
                return Err(format!(
                    "control point {p:?}: every component of [v, r, g, b, a] must be in [0, 1]"
                ));
            }
        }
        points.sort_by(|a, b| a[0].total_cmp(&b[0]));
        Ok(TransferFunction { points })
    }

    /// The named presets (`tf: "ramp"` in a scene, `--tf ramp` on the command line).
    pub fn preset(name: &str) -> Option<Self> {
        let points: Vec<[f64; 5]> = match name {
            // The benchmark's TF (bench issue): dark below 0.1, a linear ramp to white above.
            "ramp" => vec![
                [0.0, 0.0, 0.0, 0.0, 0.0],
                [0.1, 0.1, 0.1, 0.1, 0.0],
                [1.0, 1.0, 1.0, 1.0, 0.6],
            ],
            "grayscale" => vec![[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 0.2]],
            // Shepp–Logan: air 0, brain 0.2, features 0.3, skull 1.0.
            "phantom" => vec![
                [0.0, 0.0, 0.0, 0.0, 0.0],
                [0.1, 0.2, 0.3, 0.8, 0.0],
                [0.2, 0.35, 0.55, 0.95, 0.03],
                [0.3, 1.0, 0.75, 0.25, 0.35],
                [0.5, 1.0, 0.55, 0.2, 0.05],
                [1.0, 0.95, 0.95, 0.9, 0.12],
            ],
            // CT in HU over −1024..≈3000: skin faint, bone opaque.
            "ct-bone" => vec![
                [0.0, 0.0, 0.0, 0.0, 0.0],
                [0.2, 0.0, 0.0, 0.0, 0.0],
                [0.22, 0.8, 0.5, 0.4, 0.02],
                [0.3, 0.8, 0.5, 0.4, 0.01],
                [0.34, 0.95, 0.9, 0.8, 0.4],
                [1.0, 1.0, 1.0, 1.0, 0.9],
            ],
            // A band around v = 0.5 (Marschner–Lobb's iso-value): iso-surface-like, so that
            // missing interpolation between slices shows, as in the paper's Figure 4.
            "band" => vec![
                [0.0, 0.0, 0.0, 0.0, 0.0],
                [0.35, 0.9, 0.5, 0.2, 0.0],
                [0.5, 1.0, 0.8, 0.4, 0.5],
                [0.65, 0.9, 0.9, 0.8, 0.0],
                [1.0, 0.0, 0.0, 0.0, 0.0],
            ],
            "mri" => vec![
                [0.0, 0.0, 0.0, 0.0, 0.0],
                [0.15, 0.0, 0.0, 0.0, 0.0],
                [0.5, 0.8, 0.6, 0.5, 0.05],
                [1.0, 1.0, 1.0, 0.95, 0.3],
            ],
            _ => return None,
        };
        Some(TransferFunction::new(points).expect("presets are valid"))
    }

    pub const PRESETS: [&'static str; 6] =
        ["ramp", "grayscale", "phantom", "ct-bone", "mri", "band"];

    pub fn points(&self) -> &[[f64; 5]] {
        &self.points
    }

    /// [r, g, b, a] at normalised value `v`: piecewise linear, constant past the ends.
    pub fn eval(&self, v: f64) -> [f64; 4] {
        let first = self.points[0];
        let last = self.points[self.points.len() - 1];
        let rgba = |p: [f64; 5]| [p[1], p[2], p[3], p[4]];
        if v <= first[0] {
            return rgba(first);
        }
        if v >= last[0] {
            return rgba(last);
        }
        let upper = self.points.partition_point(|p| p[0] <= v);
        let (p0, p1) = (self.points[upper - 1], self.points[upper]);
        let t = (v - p0[0]) / (p1[0] - p0[0]);
        std::array::from_fn(|c| p0[c + 1] + t * (p1[c + 1] - p0[c + 1]))
    }

    /// The largest opacity anywhere in [v0, v1]: at the ends or at a control point between them
    /// (the TF is piecewise linear, so its maximum is at one of those).
    pub fn max_alpha(&self, v0: f64, v1: f64) -> f64 {
        let (lo, hi) = (v0.min(v1), v0.max(v1));
        let inner = self
            .points
            .iter()
            .filter(|p| p[0] > lo && p[0] < hi)
            .map(|p| p[4]);
        inner
            .chain([self.eval(lo)[3], self.eval(hi)[3]])
            .fold(0.0, f64::max)
    }

    /// Entry i holds the TF at v = i / (n − 1).
    pub fn bake_lut(&self, entries: usize) -> Vec<[f32; 4]> {
        (0..entries)
            .map(|i| self.eval(i as f64 / (entries - 1) as f64).map(|c| c as f32))
            .collect()
    }
}

/// The GPU's LUT: colour, and in place of alpha the optical depth of one step,
/// tau = −log2(1 − alpha) (alpha capped at 1 − 1e-7), so that a fragment's opacity for `d` steps is
/// 1 − 2^(−tau·d) without a logarithm per fragment.
pub fn bake_optical_lut(tf: &TransferFunction, entries: usize) -> Vec<[f32; 4]> {
    tf.bake_lut(entries)
        .into_iter()
        .map(|[r, g, b, a]| [r, g, b, optical_depth(a as f64) as f32])
        .collect()
}

/// −log2(1 − a), with a capped at 1 − 1e-7 (an opaque entry stays finite).
pub fn optical_depth(a: f64) -> f64 {
    -(1.0 - a.clamp(0.0, 1.0 - 1e-7)).log2()
}

/// Eq. 4 for a step of `d` smallest-spacing lengths: 1 − (1 − a)^d.
pub fn corrected_alpha(a: f64, d: f64) -> f64 {
    1.0 - (1.0 - a.clamp(0.0, 1.0)).powf(d)
}

/// Entries on each axis of the pre-integration table: 256² RGBA16F, 512 KiB on the device.
pub const PREINTEGRATION_ENTRIES: usize = 256;
/// TF samples between two table entries in the prefix integrals (trapezoid rule).
const PREINTEGRATION_SUBSTEPS: usize = 16;

/// The pre-integration table (Engel, Kraus & Ertl 2001). Entry `b * n + f` is a segment one
/// smallest spacing long whose value runs linearly from v_f = f/(n − 1) at its front to
/// v_b = b/(n − 1) at its back:
/// - w: its mean optical depth per smallest spacing, ∫τ(v)dv / (v_b − v_f), in the LUT's
///   log2 units, so a segment of d spacings has opacity 1 − 2^(−τ·d): eq. 4 is exact for it;
/// - rgb: its colour, the TF's colour weighted by optical depth, ∫c·τ / ∫τ (Engel's
///   approximation: no attenuation inside the segment; the plain mean colour where τ is 0).
///
/// Built from prefix integrals of the TF, so O(n²) whatever the TF. Where v_f = v_b it is
/// the post-classification LUT's entry.
pub fn preintegration_table(tf: &TransferFunction, n: usize) -> Vec<[f32; 4]> {
    let n = n.max(2);
    let samples = (n - 1) * PREINTEGRATION_SUBSTEPS + 1;
    let tf_at = |k: usize| {
        let [r, g, b, a] = tf.eval(k as f64 / (samples - 1) as f64);
        let tau = optical_depth(a);
        (tau, [r, g, b])
    };
    // Prefix integrals in units of one sample step: of τ, of c·τ and of c.
    let mut depth = vec![0.0f64; samples];
    let mut weighted = vec![[0.0f64; 3]; samples];
    let mut colour = vec![[0.0f64; 3]; samples];
    let mut previous = tf_at(0);
    for k in 1..samples {
        let next = tf_at(k);
        depth[k] = depth[k - 1] + 0.5 * (previous.0 + next.0);
        for c in 0..3 {
            weighted[k][c] =
                weighted[k - 1][c] + 0.5 * (previous.0 * previous.1[c] + next.0 * next.1[c]);
            colour[k][c] = colour[k - 1][c] + 0.5 * (previous.1[c] + next.1[c]);
        }
        previous = next;
    }
    let mut table = Vec::with_capacity(n * n);
    for back in 0..n {
        for front in 0..n {
            let (lo, hi) = (
                front.min(back) * PREINTEGRATION_SUBSTEPS,
                front.max(back) * PREINTEGRATION_SUBSTEPS,
            );
            if lo == hi {
                let (tau, rgb) = tf_at(lo);
                table.push([rgb[0] as f32, rgb[1] as f32, rgb[2] as f32, tau as f32]);
                continue;
            }
            let span = (hi - lo) as f64;
            let integral = depth[hi] - depth[lo];
            let rgb: [f64; 3] = std::array::from_fn(|c| match integral > 1e-12 {
                true => (weighted[hi][c] - weighted[lo][c]) / integral,
                false => (colour[hi][c] - colour[lo][c]) / span,
            });
            table.push([
                rgb[0] as f32,
                rgb[1] as f32,
                rgb[2] as f32,
                (integral / span) as f32,
            ]);
        }
    }
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preintegration_table_is_the_lut_on_its_diagonal_and_the_mean_off_it() {
        let tf = TransferFunction::preset("ramp").unwrap();
        let n = 65;
        let table = preintegration_table(&tf, n);
        assert_eq!(table.len(), n * n);
        for i in 0..n {
            let [r, g, b, a] = tf.eval(i as f64 / (n - 1) as f64);
            let entry = table[i * n + i];
            assert!((entry[0] as f64 - r).abs() < 1e-6 && (entry[1] as f64 - g).abs() < 1e-6);
            assert!((entry[2] as f64 - b).abs() < 1e-6);
            assert!((entry[3] as f64 - optical_depth(a)).abs() < 1e-5, "{i}");
        }
        // Optical depth is the same whichever end is in front.
        for (f, b) in [(3, 60), (10, 40), (0, 64)] {
            assert_eq!(table[b * n + f][3], table[f * n + b][3]);
        }
        // A segment across the ramp's linear part (v 0.1 → 1, a 0 → 0.6): its mean optical
        // depth is the closed form of ∫ −log2(1 − a(v)) dv over the segment.
        let a = |v: f64| 0.6 * (v - 0.1) / 0.9;
        // ∫ −log2(1 − a) dv with a linear in v: (1/ln2)·[(1 − a)ln(1 − a) − (1 − a)] / a'.
        let slope = 0.6 / 0.9;
        let antiderivative = |v: f64| {
            let u = 1.0 - a(v);
            (u * u.ln() - u) / (slope * std::f64::consts::LN_2)
        };
        let (vf, vb) = (16.0 / 64.0, 56.0 / 64.0);
        let expected = (antiderivative(vb) - antiderivative(vf)) / (vb - vf);
        let got = table[56 * n + 16][3] as f64;
        assert!(
            (got - expected).abs() < 1e-4 * expected,
            "{got} vs {expected}"
        );
        // Across a step into opacity the colour is weighted towards the opaque end.
        let step = TransferFunction::new(vec![
            [0.0, 1.0, 0.0, 0.0, 0.0],
            [0.5, 1.0, 0.0, 0.0, 0.0],
            [0.5001, 0.0, 0.0, 1.0, 0.5],
            [1.0, 0.0, 0.0, 1.0, 0.5],
        ])
        .unwrap();
        let t = preintegration_table(&step, n);
        let across = t[60 * n + 4];
        assert!(across[2] > 0.99 && across[0] < 0.01, "{across:?}");
        // Wholly transparent: the plain mean colour, zero depth.
        let clear = t[20 * n + 4];
        assert!(
            clear[3] == 0.0 && (clear[0] - 1.0).abs() < 1e-6,
            "{clear:?}"
        );
    }

    #[test]
    fn lut_matches_control_points() {
        let tf = TransferFunction::preset("ramp").unwrap();
        assert_eq!(tf.eval(-1.0), [0.0; 4]);
        assert_eq!(tf.eval(0.1), [0.1, 0.1, 0.1, 0.0]);
        let mid = tf.eval(0.55);
        assert!((mid[0] - 0.55).abs() < 1e-12 && (mid[3] - 0.3).abs() < 1e-12);
        assert_eq!(tf.eval(2.0), [1.0, 1.0, 1.0, 0.6]);
        let lut = tf.bake_lut(11);
        assert_eq!(lut[10], [1.0, 1.0, 1.0, 0.6]);
        assert!((lut[5][3] - 0.6 * 0.4 / 0.9).abs() < 1e-6);
    }

    #[test]
    fn max_alpha_over_an_interval() {
        let tf = TransferFunction::preset("band").unwrap();
        assert_eq!(tf.max_alpha(0.0, 0.35), 0.0);
        assert_eq!(tf.max_alpha(0.4, 0.45), tf.eval(0.45)[3]);
        assert_eq!(tf.max_alpha(0.2, 0.9), 0.5);
        assert_eq!(tf.max_alpha(0.7, 1.0), 0.0);
    }

    #[test]
    fn rejects_bad_points_and_sorts() {
        assert!(TransferFunction::new(vec![]).is_err());
        assert!(TransferFunction::new(vec![[0.0, 2.0, 0.0, 0.0, 0.0]]).is_err());
        let tf = TransferFunction::new(vec![[1.0, 1.0, 1.0, 1.0, 1.0], [0.0; 5]]).unwrap();
        assert_eq!(tf.points()[0], [0.0; 5]);
    }

    #[test]
    fn opacity_correction_composes() {
        // Two half steps make one whole step.
        let a = 0.3;
        let half = corrected_alpha(a, 0.5);
        assert!((1.0 - (1.0 - half) * (1.0 - half) - a).abs() < 1e-12);
        assert!((corrected_alpha(a, 1.0) - a).abs() < 1e-15);
    }
}
