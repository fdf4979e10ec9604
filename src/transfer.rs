//! Transfer functions: control points [v, r, g, b, a] → colour and opacity, presets, LUT baking,
//! and the opacity correction of eq. 4. Pure CPU.
//!
//! Colours are not premultiplied. `a` is the opacity of one length of the smallest spacing; over
//! a step of `d` such lengths the opacity is 1 − (1 − a)^d.

/// How many entries a baked LUT has: the device samples it with linear filtering at texel
/// centres, so between entries it is exactly linear, and 4096 entries (the smallest 1D image
/// limit Vulkan guarantees) keep control points within 1/8190 of a grid point.
pub const LUT_ENTRIES: usize = 4096;

/// Which intervals of integer data values a TF shows (`TransferFunction::shown_integers`): a
/// value interval is shown where either end is, or a control point of nonzero opacity lies
/// strictly inside it, which is what `max_alpha`'s breakpoints test.
pub struct ShownIntegers {
    least: f32,
    /// Per value from `least`: its opacity is nonzero.
    shown: Vec<bool>,
    /// Per value: the control points of nonzero opacity at or below it, and below it.
    at_or_below: Vec<u32>,
    below: Vec<u32>,
}

impl ShownIntegers {
    /// Whether the TF shows some value of [a, b] (integers in the table's range, a ≤ b).
    #[inline]
    pub fn shows(&self, a: f32, b: f32) -> bool {
        let (i, j) = ((a - self.least) as usize, (b - self.least) as usize);
        self.shown[i] || self.shown[j] || self.below[j] > self.at_or_below[i]
    }
}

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
            _ => return crate::colour_maps::colour_map(name).map(|map| with_opacity_ramp(&map)),
        };
        Some(TransferFunction::new(points).expect("presets are valid"))
    }

    /// Every preset with what it is for (`volslice tf list`).
    pub const PRESET_TABLE: [(&'static str, &'static str); 15] = [
        (
            "ramp",
            "grey, transparent below 10 %, then more opaque to 0.6: the benchmarks' TF",
        ),
        (
            "grayscale",
            "black to white, opacity 0 to 0.2: a faint X-ray-like look",
        ),
        (
            "phantom",
            "the Shepp-Logan phantom's tissues in colour (the demo)",
        ),
        ("ct-bone", "CT over -1024..3000 HU: skin faint, bone opaque"),
        (
            "mri",
            "T1 MRI: background clear, tissue warm grey, white matter bright",
        ),
        (
            "band",
            "a band about the middle value, iso-surface-like (the paper's Figure 4)",
        ),
        (
            "viridis",
            "matplotlib's perceptually uniform viridis, with the ramp's opacity",
        ),
        (
            "magma",
            "matplotlib's magma (black, purple, orange, white), with the ramp's opacity",
        ),
        (
            "inferno",
            "matplotlib's inferno (black, red, yellow), with the ramp's opacity",
        ),
        (
            "plasma",
            "matplotlib's plasma (blue, magenta, yellow), with the ramp's opacity",
        ),
        (
            "cividis",
            "cividis, uniform for colour-vision deficiency, with the ramp's opacity",
        ),
        (
            "turbo",
            "Google's turbo rainbow, smooth in lightness, with the ramp's opacity",
        ),
        (
            "cool-to-warm",
            "ParaView's default, Moreland's blue-grey-red diverging map, with the ramp's opacity",
        ),
        (
            "black-body",
            "ParaView's Black-Body Radiation (black, red, yellow, white), with the ramp's opacity",
        ),
        (
            "x-ray",
            "ParaView's X Ray, white to black (for a light --background), with the ramp's opacity",
        ),
    ];

    /// The presets' names, in `PRESET_TABLE`'s order.
    pub const PRESETS: [&'static str; 15] = {
        let mut names = [""; 15];
        let mut i = 0;
        while i < names.len() {
            names[i] = Self::PRESET_TABLE[i].0;
            i += 1;
        }
        names
    };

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

    /// The largest opacity anywhere in [v0, v1].
    pub fn max_alpha(&self, v0: f64, v1: f64) -> f64 {
        self.alphas_at_breaks(v0, v1).fold(0.0, f64::max)
    }

    /// The smallest opacity anywhere in [v0, v1].
    pub fn min_alpha(&self, v0: f64, v1: f64) -> f64 {
        self.alphas_at_breaks(v0, v1).fold(1.0, f64::min)
    }

    /// `max_alpha(to_v(a), to_v(b)) > 0` for every integer pair `least ≤ a ≤ b ≤ most`, as a
    /// table (`to_v` non-decreasing): `None` where the values are not integers or more than
    /// `max_entries` of them, when the table would cost more than the tests it saves.
    pub fn shown_integers(
        &self,
        (least, most): (f32, f32),
        to_v: impl Fn(f32) -> f64,
        max_entries: usize,
    ) -> Option<ShownIntegers> {
        let integral = |x: f32| x.fract() == 0.0 && x.abs() <= (1 << 24) as f32;
        if !(integral(least) && integral(most) && least <= most)
            || (most - least) as usize >= max_entries
        {
            return None;
        }
        let positive: Vec<f64> = self
            .points
            .iter()
            .filter(|p| p[4] > 0.0)
            .map(|p| p[0])
            .collect();
        let n = (most - least) as usize + 1;
        let mut table = ShownIntegers {
            least,
            shown: Vec::with_capacity(n),
            at_or_below: Vec::with_capacity(n),
            below: Vec::with_capacity(n),
        };
        for i in 0..n {
            let v = to_v(least + i as f32);
            table.shown.push(self.eval(v)[3] > 0.0);
            table
                .at_or_below
                .push(positive.partition_point(|&x| x <= v) as u32);
            table
                .below
                .push(positive.partition_point(|&x| x < v) as u32);
        }
        Some(table)
    }

    /// The opacities at the ends of [v0, v1] and at the control points between them: the TF is
    /// piecewise linear, so its extremes over the interval are among these.
    fn alphas_at_breaks(&self, v0: f64, v1: f64) -> impl Iterator<Item = f64> + '_ {
        let (lo, hi) = (v0.min(v1), v0.max(v1));
        self.points
            .iter()
            .filter(move |p| p[0] > lo && p[0] < hi)
            .map(|p| p[4])
            .chain([self.eval(lo)[3], self.eval(hi)[3]])
    }

    /// The same TF with its colours multiplied by `colour` (a channel's), and every opacity 0
    /// where it is hidden.
    pub fn tinted(&self, colour: [f64; 3], visible: bool) -> TransferFunction {
        let points = self
            .points
            .iter()
            .map(|&[v, r, g, b, a]| {
                let a = if visible { a } else { 0.0 };
                [v, r * colour[0], g * colour[1], b * colour[2], a]
            })
            .collect();
        TransferFunction { points }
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

/// One channel of a view: its TF over its own range (contrast limits), the colour its TF's
/// colours are multiplied by, and whether it is drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelView {
    pub tf: TransferFunction,
    pub range: (f64, f64),
    pub colour: [f64; 3],
    pub visible: bool,
}

/// Several channels' LUT rows, `rows` of `entries` each (row c for channel c; rows past the
/// channels are zero: no colour, no optical depth). Entry i of every row is data value
/// lo + (hi − lo)·i/(n − 1) of `domain` (the union of the channels' ranges, which the shader's
/// value map covers), taken through the channel's own range and its TF tinted by its colour;
/// a hidden channel's row has no optical depth.
pub fn bake_channel_luts(
    channels: &[ChannelView],
    domain: (f64, f64),
    entries: usize,
    rows: usize,
) -> Vec<[f32; 4]> {
    let (lo, hi) = domain;
    let mut out = vec![[0.0f32; 4]; entries * rows];
    for (c, channel) in channels.iter().enumerate().take(rows) {
        let tf = channel.tf.tinted(channel.colour, channel.visible);
        let (clo, chi) = channel.range;
        for (i, entry) in out[c * entries..(c + 1) * entries].iter_mut().enumerate() {
            let value = lo + (hi - lo) * i as f64 / (entries - 1) as f64;
            let v = ((value - clo) / (chi - clo)).clamp(0.0, 1.0);
            let [r, g, b, a] = tf.eval(v);
            *entry = [r as f32, g as f32, b as f32, optical_depth(a) as f32];
        }
    }
    out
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
/// - rgb: its colour with attenuation inside the segment, the premultiplied colour of the
///   |b − f| pieces one table entry wide composited front to back, over the segment's opacity.
///   Each piece takes its exact optical depth and its depth-weighted mean colour from prefix
///   integrals of the TF (sampled 16 times between entries), so the table is exact for the
///   TF at that resolution; the colour is exact for a segment of one spacing and an
///   approximation (the same attenuation profile, scaled) for other lengths.
///
/// O(n²) for the opacity and O(n³/3) multiply-adds for the colour, in parallel over rows: 256²
/// takes a few ms on two cores (`cargo bench --bench cpu -- pre-integration`). Where
/// v_f = v_b it is the post-classification LUT's entry.
pub fn preintegration_table(tf: &TransferFunction, n: usize) -> Vec<[f32; 4]> {
    use rayon::prelude::*;
    let n = n.max(2);
    let prefix = TfPrefix::new(tf, n);
    let pieces = Pieces::new(&prefix, n);
    (0..n)
        .into_par_iter()
        .flat_map_iter(|back| {
            let (prefix, pieces) = (&prefix, &pieces);
            (0..n).map(move |front| prefix.segment(front, back, pieces))
        })
        .collect()
}

/// Prefix integrals of the TF over value, sampled `PREINTEGRATION_SUBSTEPS` times between two
/// table entries (trapezoid rule), in units of one sample step.
struct TfPrefix {
    /// ∫τ, ∫c·τ and ∫c at each sample.
    depth: Vec<f64>,
    weighted: Vec<[f64; 3]>,
    colour: Vec<[f64; 3]>,
    /// The TF at each table entry: optical depth and colour.
    entries: Vec<(f64, [f64; 3])>,
}

impl TfPrefix {
    fn new(tf: &TransferFunction, n: usize) -> TfPrefix {
        let samples = (n - 1) * PREINTEGRATION_SUBSTEPS + 1;
        let tf_at = |k: usize| {
            let [r, g, b, a] = tf.eval(k as f64 / (samples - 1) as f64);
            (optical_depth(a), [r, g, b])
        };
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
        let entries = (0..n).map(|i| tf_at(i * PREINTEGRATION_SUBSTEPS)).collect();
        TfPrefix {
            depth,
            weighted,
            colour,
            entries,
        }
    }

    /// The optical depth (in sample steps) and depth-weighted colour between table entries
    /// `i` and `j` (either order).
    fn between(&self, i: usize, j: usize) -> (f64, [f64; 3]) {
        let (lo, hi) = (
            i.min(j) * PREINTEGRATION_SUBSTEPS,
            i.max(j) * PREINTEGRATION_SUBSTEPS,
        );
        let integral = self.depth[hi] - self.depth[lo];
        let rgb = std::array::from_fn(|c| match integral > 1e-12 {
            true => (self.weighted[hi][c] - self.weighted[lo][c]) / integral,
            false => (self.colour[hi][c] - self.colour[lo][c]) / (hi - lo) as f64,
        });
        (integral, rgb)
    }

    /// The table entry of the segment from entry `front` to entry `back`; `pieces` holds each
    /// piece's transmittance for every segment length.
    fn segment(&self, front: usize, back: usize, pieces: &Pieces) -> [f32; 4] {
        if front == back {
            let (tau, rgb) = self.entries[front];
            return [rgb[0] as f32, rgb[1] as f32, rgb[2] as f32, tau as f32];
        }
        let count = front.abs_diff(back);
        let (total, mean_rgb) = self.between(front, back);
        let tau = total / (count * PREINTEGRATION_SUBSTEPS) as f64;
        // Composite the pieces front to back; piece p (between entries p and p + 1) covers
        // 1/count of the segment.
        let transmittance = &pieces.transmittance[(count - 1) * pieces.rgb.len()..];
        let (mut colour, mut through) = ([0.0f64; 3], 1.0f64);
        let mut visit = |p: usize| {
            let weight = through * (1.0 - transmittance[p]);
            for (c, piece) in colour.iter_mut().zip(pieces.rgb[p]) {
                *c += weight * piece;
            }
            through *= transmittance[p];
        };
        match back > front {
            true => (front..back).for_each(&mut visit),
            false => (back..front).rev().for_each(&mut visit),
        }
        let opacity = 1.0 - through;
        // Not premultiplied: the shader multiplies by the opacity for the actual length.
        let rgb: [f64; 3] = match opacity > 1e-9 {
            true => colour.map(|c| c / opacity),
            false => mean_rgb,
        };
        [rgb[0] as f32, rgb[1] as f32, rgb[2] as f32, tau as f32]
    }
}

/// The pieces one table entry wide: each one's depth-weighted colour, and its transmittance
/// 2^(−depth / length) for a segment of every length (1..n − 1 pieces), computed once so that
/// the O(n³) composite does no exponentials.
struct Pieces {
    rgb: Vec<[f64; 3]>,
    /// Row `count − 1` for segments of `count` pieces, one column per piece.
    transmittance: Vec<f64>,
}

impl Pieces {
    fn new(prefix: &TfPrefix, n: usize) -> Pieces {
        let (depth, rgb): (Vec<f64>, Vec<[f64; 3]>) =
            (0..n - 1).map(|p| prefix.between(p, p + 1)).unzip();
        let transmittance = (1..n)
            .flat_map(|count| {
                let span = (count * PREINTEGRATION_SUBSTEPS) as f64;
                depth.iter().map(move |d| (-d / span).exp2())
            })
            .collect();
        Pieces { rgb, transmittance }
    }
}

/// The colour maps scientists use, as the `colorous` crate publishes them.
/// The map's colours at its knots and at the opacity's knee, with the `ramp` preset's opacity:
/// none below 0.1, then linear to 0.6 at 1.
fn with_opacity_ramp(map: &crate::colour_maps::ColourMap) -> TransferFunction {
    let mut knots = map.knots();
    knots.push(0.1);
    knots.sort_by(f64::total_cmp);
    knots.dedup();
    let points = knots
        .into_iter()
        .map(|v| {
            let [r, g, b] = map.eval(v);
            [v, r, g, b, 0.6 * ((v - 0.1) / 0.9).max(0.0)]
        })
        .collect();
    TransferFunction::new(points).expect("a colour map's points are valid")
}

#[cfg(test)]
mod tests {
    #[test]
    fn colour_maps_are_matplotlibs_and_their_points_follow_the_map() {
        // The published ends of viridis (#440154 to #fde725) and magma (#000004 to #fcfdbf).
        let ends = |name: &str| {
            let tf = TransferFunction::preset(name).unwrap();
            let to8 = |c: [f64; 4]| [c[0], c[1], c[2]].map(|x| (x * 255.0).round() as u8);
            (to8(tf.eval(0.0)), to8(tf.eval(1.0)))
        };
        assert_eq!(ends("viridis"), ([0x44, 0x01, 0x54], [0xfd, 0xe7, 0x25]));
        assert_eq!(ends("magma"), ([0x00, 0x00, 0x04], [0xfc, 0xfd, 0xbf]));
        for name in [
            "viridis",
            "magma",
            "inferno",
            "plasma",
            "cividis",
            "turbo",
            "cool-to-warm",
            "black-body",
            "x-ray",
        ] {
            let (tf, map) = (
                TransferFunction::preset(name).unwrap(),
                crate::colour_maps::colour_map(name).unwrap(),
            );
            let worst = (0..=1000)
                .map(|i| {
                    let v = i as f64 / 1000.0;
                    let (ours, theirs) = (tf.eval(v), map.eval(v));
                    (0..3)
                        .map(|c| (ours[c] - theirs[c]).abs())
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
            assert!(
                worst <= 2.5 / 255.0,
                "{name}: {:.2} units of 8 bits off",
                worst * 255.0
            );
            assert_eq!(tf.eval(0.05)[3], 0.0, "{name}: clear below 0.1");
            assert!((tf.eval(1.0)[3] - 0.6).abs() < 1e-12, "{name}");
        }
        for (name, what) in TransferFunction::PRESET_TABLE {
            assert!(
                TransferFunction::preset(name).is_some() && !what.is_empty(),
                "{name}"
            );
        }
    }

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
        // Attenuation inside the segment: from opaque red to opaque blue the front (red) hides
        // the back, and the other way round.
        let two = TransferFunction::new(vec![[0.0, 1.0, 0.0, 0.0, 0.9], [1.0, 0.0, 0.0, 1.0, 0.9]])
            .unwrap();
        let opaque = preintegration_table(&two, n);
        let (red_first, blue_first) = (opaque[(n - 1) * n], opaque[n - 1]);
        assert!(red_first[0] > 0.6 && red_first[2] < 0.4, "{red_first:?}");
        assert!(blue_first[2] > 0.6 && blue_first[0] < 0.4, "{blue_first:?}");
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
    fn the_table_of_shown_integer_intervals_answers_as_max_alpha_does() {
        // Presets, a step (two points at one value) and a spike that only a point inside an
        // interval reveals; a range that clamps values at both ends.
        let mut tfs: Vec<TransferFunction> = TransferFunction::PRESETS
            .iter()
            .map(|n| TransferFunction::preset(n).unwrap())
            .collect();
        tfs.push(
            TransferFunction::new(vec![
                [0.0, 0.0, 0.0, 0.0, 0.0],
                [0.4, 0.0, 0.0, 0.0, 0.0],
                [0.4, 1.0, 1.0, 1.0, 0.7],
                [1.0, 1.0, 1.0, 1.0, 0.7],
            ])
            .unwrap(),
        );
        tfs.push(
            TransferFunction::new(vec![
                [0.0, 0.0, 0.0, 0.0, 0.0],
                [0.5011, 0.0, 0.0, 0.0, 0.0],
                [0.5012, 1.0, 1.0, 1.0, 0.9],
                [0.5013, 0.0, 0.0, 0.0, 0.0],
            ])
            .unwrap(),
        );
        let (lo, hi) = (10.0, 240.0);
        let to_v = |x: f32| ((x as f64 - lo) / (hi - lo)).clamp(0.0, 1.0);
        let mut differ = 0;
        for tf in &tfs {
            let table = tf.shown_integers((0.0, 255.0), to_v, 1000).unwrap();
            for a in 0..=255 {
                for b in a..=255 {
                    let (a, b) = (a as f32, b as f32);
                    let expected = tf.max_alpha(to_v(a), to_v(b)) > 0.0;
                    assert_eq!(table.shows(a, b), expected, "{a}..{b} under {tf:?}");
                    differ += usize::from(!expected);
                }
            }
        }
        assert!(differ > 1000, "the test needs hidden intervals: {differ}");
        let spike = tfs.last().unwrap();
        // Between the values 125 (v = 0.5) and 126 (v ≈ 0.5043), both transparent.
        let spiked = spike.shown_integers((0.0, 255.0), to_v, 1000).unwrap();
        assert!(spiked.shows(125.0, 126.0) && !spiked.shows(125.0, 125.0));
        assert!(!spiked.shows(126.0, 255.0) && !spiked.shows(0.0, 125.0));
        assert!(
            spike.shown_integers((0.0, 255.0), to_v, 255).is_none(),
            "over max_entries"
        );
        assert!(
            spike.shown_integers((0.5, 2.0), to_v, 1000).is_none(),
            "not integers"
        );
    }

    #[test]
    fn min_alpha_over_an_interval() {
        let tf = TransferFunction::preset("band").unwrap();
        assert_eq!(tf.min_alpha(0.2, 0.9), 0.0);
        assert_eq!(
            tf.min_alpha(0.45, 0.55),
            0.5f64.min(tf.eval(0.45)[3]).min(tf.eval(0.55)[3])
        );
        assert!(tf.min_alpha(0.45, 0.55) > 0.0);
        assert_eq!(tf.min_alpha(0.5, 0.5), tf.eval(0.5)[3]);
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
