//! Transfer functions from other tools and back: ParaView colour-map presets (JSON with
//! `RGBPoints`, `Points` and `ColorSpace`) and 3D Slicer volume properties (`.vp`), whose x
//! values are data values, mapped through the scene's range into volslice's normalised points;
//! and ParaView JSON written from a volslice TF, so that it opens in ParaView. Pure CPU.
//!
//! Opacity is taken as volslice's `a`, the opacity of one smallest-spacing length (ParaView's
//! scalar opacity unit distance of 1 voxel). Colours between points are interpolated in the
//! preset's colour space (RGB, HSV, Lab or Diverging, as vtkColorTransferFunction does) by
//! resampling each interval at `RESAMPLES` points, since volslice interpolates in RGB.

use crate::transfer::TransferFunction;
use serde_json::{json, Value};
use std::path::Path;

/// Points added inside each colour interval of a non-RGB colour space.
const RESAMPLES: usize = 16;

/// A TF in data values: [x, r, g, b, a] with x a data value.
#[derive(Clone, Debug, PartialEq)]
pub struct DataTf {
    pub points: Vec<[f64; 5]>,
}

/// Whether `spec` names a TF file (rather than a preset or inline JSON).
pub fn is_tf_file(spec: &str) -> bool {
    let lower = spec.to_ascii_lowercase();
    !spec.trim_start().starts_with('{') && (lower.ends_with(".json") || lower.ends_with(".vp"))
}

/// Reads a ParaView preset (`.json`) or a Slicer volume property (`.vp`).
pub fn read(path: &Path) -> Result<DataTf, String> {
    let fail = |e: String| format!("{}: {e}", path.display());
    let (mut file, length) = crate::volume::input::open_regular(path).map_err(&fail)?;
    if length > 16 << 20 {
        return Err(fail(format!("{length} bytes: not a transfer function")));
    }
    let mut text = String::new();
    std::io::Read::read_to_string(&mut file, &mut text).map_err(|e| fail(e.to_string()))?;
    let lower = path.to_string_lossy().to_ascii_lowercase();
    match lower.ends_with(".vp") {
        true => parse_slicer(&text),
        false => parse_paraview(&text),
    }
    .map_err(fail)
}

/// A ParaView preset: one object, or a list of them (the first is taken).
pub fn parse_paraview(text: &str) -> Result<DataTf, String> {
    let value: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let preset = match &value {
        Value::Array(list) => list.first().ok_or("an empty list of presets")?,
        object => object,
    };
    let numbers = |key: &str| -> Result<Option<Vec<f64>>, String> {
        match preset.get(key) {
            None => Ok(None),
            Some(Value::Array(list)) => list
                .iter()
                .map(|v| v.as_f64().filter(|x| x.is_finite()))
                .collect::<Option<Vec<f64>>>()
                .map(Some)
                .ok_or_else(|| format!("{key} holds something other than finite numbers")),
            Some(_) => Err(format!("{key} is not a list of numbers")),
        }
    };
    let rgb = numbers("RGBPoints")?.ok_or("no RGBPoints: not a ParaView colour map")?;
    if rgb.is_empty() || rgb.len() % 4 != 0 {
        return Err(format!(
            "RGBPoints has {} numbers: groups of x, r, g, b",
            rgb.len()
        ));
    }
    let colours: Vec<[f64; 4]> = rgb.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
    let opacity: Vec<[f64; 2]> = match numbers("Points")? {
        None => vec![[colours[0][0], 1.0]],
        Some(p) if !p.is_empty() && p.len() % 4 == 0 => {
            if p.chunks(4).any(|c| c[2] != 0.5 || c[3] != 0.0) {
                log::warn!("ParaView opacity midpoints and sharpness other than 0.5 and 0 are read as linear");
            }
            p.chunks(4).map(|c| [c[0], c[1]]).collect()
        }
        Some(p) => {
            return Err(format!(
                "Points has {} numbers: groups of x, opacity, midpoint, sharpness",
                p.len()
            ))
        }
    };
    let space = preset
        .get("ColorSpace")
        .and_then(Value::as_str)
        .unwrap_or("RGB");
    let colours = resample(&colours, space)?;
    combine(&colours, &opacity)
}

/// A Slicer `.vp`: six lines of lighting, then scalar opacity (count, x y pairs), gradient
/// opacity (ignored), colour (count, x r g b quadruples).
pub fn parse_slicer(text: &str) -> Result<DataTf, String> {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if lines.len() < 9 {
        return Err(format!(
            "{} lines: a Slicer volume property has 9",
            lines.len()
        ));
    }
    let list = |line: &str, group: usize, what: &str| -> Result<Vec<f64>, String> {
        let values: Vec<f64> = line
            .split_whitespace()
            .map(|v| {
                v.parse::<f64>()
                    .map_err(|_| format!("{what}: '{v}' is not a number"))
            })
            .collect::<Result<_, _>>()?;
        let (count, rest) = values.split_first().ok_or(format!("{what}: empty"))?;
        if *count as usize != rest.len() || rest.is_empty() || rest.len() % group != 0 {
            return Err(format!(
                "{what}: count {count} for {} values in groups of {group}",
                rest.len()
            ));
        }
        Ok(rest.to_vec())
    };
    let opacity = list(lines[6], 2, "scalar opacity")?;
    let colour = list(lines[8], 4, "colour")?;
    let opacity: Vec<[f64; 2]> = opacity.chunks(2).map(|c| [c[0], c[1]]).collect();
    let colours: Vec<[f64; 4]> = colour.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
    combine(&colours, &opacity)
}

/// Points at every x of either list, each list interpolated linearly at the other's x.
fn combine(colours: &[[f64; 4]], opacity: &[[f64; 2]]) -> Result<DataTf, String> {
    let mut xs: Vec<f64> = colours
        .iter()
        .map(|c| c[0])
        .chain(opacity.iter().map(|o| o[0]))
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let [red, green, blue] = [1, 2, 3].map(|k| channel(colours, k));
    let alpha = channel(opacity, 1);
    let points = xs
        .iter()
        .map(|&x| {
            let [r, g, b] = [&red, &green, &blue].map(|c| linear(c, x));
            let a = linear(&alpha, x);
            let [r, g, b, a] = [r, g, b, a].map(|c| c.clamp(0.0, 1.0));
            [x, r, g, b, a]
        })
        .collect();
    Ok(DataTf { points })
}

/// Component `k` of each point against its x (component 0), sorted by x once (stable, so
/// equal x make a step).
fn channel<const N: usize>(points: &[[f64; N]], k: usize) -> Vec<(f64, f64)> {
    let mut sorted: Vec<(f64, f64)> = points.iter().map(|p| (p[0], p[k])).collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    sorted
}

/// Piecewise-linear interpolation through `sorted` (x, y), constant past the ends.
fn linear(sorted: &[(f64, f64)], x: f64) -> f64 {
    let (first, last) = (sorted[0], sorted[sorted.len() - 1]);
    if x <= first.0 {
        return first.1;
    }
    if x >= last.0 {
        return last.1;
    }
    let i = sorted.partition_point(|p| p.0 <= x);
    let (a, b) = (sorted[i - 1], sorted[i]);
    a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0)
}

impl DataTf {
    /// The TF over normalised values v = (x − lo)/(hi − lo), cut to [0, 1] (the values there
    /// interpolated), as the scene's range maps data to v.
    pub fn normalised(&self, (lo, hi): (f64, f64)) -> Result<TransferFunction, String> {
        let width = hi - lo;
        if !(width.is_finite() && width > 0.0) {
            return Err(format!("the range {lo}..{hi} is empty"));
        }
        let channels = [1, 2, 3, 4].map(|k| channel(&self.points, k));
        let at = |x: f64| -> [f64; 5] {
            let [r, g, b, a] = channels.each_ref().map(|c| linear(c, x));
            [(x - lo) / width, r, g, b, a]
        };
        let mut points: Vec<[f64; 5]> = vec![at(lo)];
        points.extend(
            self.points
                .iter()
                .filter(|p| p[0] > lo && p[0] < hi)
                .map(|p| {
                    let mut q = *p;
                    q[0] = (p[0] - lo) / width;
                    q
                }),
        );
        points.push(at(hi));
        TransferFunction::new(points)
    }
}

/// The TF as a ParaView preset list, over data values `range`; opacity points carry ParaView's
/// default midpoint 0.5 and sharpness 0.
pub fn to_paraview(tf: &TransferFunction, (lo, hi): (f64, f64), name: &str) -> String {
    let x = |v: f64| lo + v * (hi - lo);
    let rgb: Vec<f64> = tf
        .points()
        .iter()
        .flat_map(|p| [x(p[0]), p[1], p[2], p[3]])
        .collect();
    let opacity: Vec<f64> = tf
        .points()
        .iter()
        .flat_map(|p| [x(p[0]), p[4], 0.5, 0.0])
        .collect();
    let preset = json!([{
        "Name": name,
        "ColorSpace": "RGB",
        "Creator": "volslice",
        "RGBPoints": rgb,
        "Points": opacity,
    }]);
    serde_json::to_string_pretty(&preset).expect("a preset serialises")
}

/// The colour points with `RESAMPLES` points added inside every interval, interpolated in
/// `space`; RGB needs none.
fn resample(colours: &[[f64; 4]], space: &str) -> Result<Vec<[f64; 4]>, String> {
    let interpolate: fn([f64; 3], [f64; 3], f64) -> [f64; 3] = match space {
        "RGB" => return Ok(colours.to_vec()),
        "HSV" => |a, b, t| hsv_to_rgb(mix(rgb_to_hsv(a), rgb_to_hsv(b), t)),
        "Lab" | "CIELAB" => |a, b, t| lab_to_rgb(mix(rgb_to_lab(a), rgb_to_lab(b), t)),
        "Diverging" => diverging,
        other => return Err(format!("ColorSpace {other}: RGB, HSV, Lab or Diverging")),
    };
    let mut out = vec![colours[0]];
    for pair in colours.windows(2) {
        let ([x0, r0, g0, b0], [x1, r1, g1, b1]) = (pair[0], pair[1]);
        for k in 1..=RESAMPLES {
            let t = k as f64 / RESAMPLES as f64;
            let [r, g, b] = interpolate([r0, g0, b0], [r1, g1, b1], t);
            out.push([x0 + t * (x1 - x0), r, g, b]);
        }
    }
    Ok(out)
}

fn mix(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * t)
}

fn rgb_to_hsv([r, g, b]: [f64; 3]) -> [f64; 3] {
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = max - min;
    let h = if delta == 0.0 {
        0.0
    } else if max == r {
        ((g - b) / delta).rem_euclid(6.0) / 6.0
    } else if max == g {
        ((b - r) / delta + 2.0) / 6.0
    } else {
        ((r - g) / delta + 4.0) / 6.0
    };
    [h, if max > 0.0 { delta / max } else { 0.0 }, max]
}

fn hsv_to_rgb([h, s, v]: [f64; 3]) -> [f64; 3] {
    let h6 = h.rem_euclid(1.0) * 6.0;
    let f = h6 - h6.floor();
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    match h6 as u32 {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    }
}

/// sRGB (gamma-encoded, as ParaView's colours) to CIE L*a*b* under D65.
fn rgb_to_lab(rgb: [f64; 3]) -> [f64; 3] {
    let linear = rgb.map(|c| {
        if c > 0.04045 {
            ((c + 0.055) / 1.055).powf(2.4)
        } else {
            c / 12.92
        }
    });
    let [r, g, b] = linear;
    let xyz = [
        (0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.9505,
        0.2126 * r + 0.7152 * g + 0.0722 * b,
        (0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.089,
    ];
    let f = xyz.map(|t| {
        if t > 0.008856 {
            t.cbrt()
        } else {
            7.787 * t + 16.0 / 116.0
        }
    });
    [
        116.0 * f[1] - 16.0,
        500.0 * (f[0] - f[1]),
        200.0 * (f[1] - f[2]),
    ]
}

fn lab_to_rgb([l, a, b]: [f64; 3]) -> [f64; 3] {
    let fy = (l + 16.0) / 116.0;
    let f = [fy + a / 500.0, fy, fy - b / 200.0];
    let t = f.map(|v| {
        if v.powi(3) > 0.008856 {
            v.powi(3)
        } else {
            (v - 16.0 / 116.0) / 7.787
        }
    });
    let [x, y, z] = [t[0] * 0.9505, t[1], t[2] * 1.089];
    let linear = [
        3.2406 * x - 1.5372 * y - 0.4986 * z,
        -0.9689 * x + 1.8758 * y + 0.0415 * z,
        0.0557 * x - 0.2040 * y + 1.0570 * z,
    ];
    linear.map(|c| {
        let s = if c > 0.0031308 {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        } else {
            12.92 * c
        };
        s.clamp(0.0, 1.0)
    })
}

/// Moreland's diverging interpolation ("Diverging Color Maps for Scientific Visualization",
/// 2009) in Msh space: through white when both ends are saturated and far apart in hue.
fn diverging(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    let msh = |rgb| {
        let [l, a, b] = rgb_to_lab(rgb);
        let m = (l * l + a * a + b * b).sqrt();
        [m, if m > 0.0 { (l / m).acos() } else { 0.0 }, b.atan2(a)]
    };
    let to_rgb = |[m, s, h]: [f64; 3]| {
        lab_to_rgb([m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin()])
    };
    let adjust_hue = |[m, s, h]: [f64; 3], unsaturated: f64| {
        if m >= unsaturated {
            return h;
        }
        let spin = s * (unsaturated * unsaturated - m * m).sqrt() / (m * s.sin());
        if h > -std::f64::consts::FRAC_PI_3 {
            h + spin
        } else {
            h - spin
        }
    };
    let (mut c1, mut c2, mut t) = (msh(a), msh(b), t);
    let hue_gap = {
        let d = (c1[2] - c2[2]).abs();
        d.min(2.0 * std::f64::consts::PI - d)
    };
    if c1[1] > 0.05 && c2[1] > 0.05 && hue_gap > std::f64::consts::FRAC_PI_3 {
        let white = c1[0].max(c2[0]).max(88.0);
        if t < 0.5 {
            c2 = [white, 0.0, 0.0];
            t *= 2.0;
        } else {
            c1 = [white, 0.0, 0.0];
            t = 2.0 * t - 1.0;
        }
    }
    if c1[1] < 0.05 && c2[1] > 0.05 {
        c1[2] = adjust_hue(c2, c1[0]);
    } else if c2[1] < 0.05 && c1[1] > 0.05 {
        c2[2] = adjust_hue(c1, c2[0]);
    }
    to_rgb(mix(c1, c2, t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_spaces_round_trip() {
        for rgb in [
            [0.2, 0.4, 0.9],
            [1.0, 0.0, 0.0],
            [0.5, 0.5, 0.5],
            [0.0, 0.0, 0.0],
        ] {
            let back = hsv_to_rgb(rgb_to_hsv(rgb));
            let lab = lab_to_rgb(rgb_to_lab(rgb));
            for k in 0..3 {
                assert!((back[k] - rgb[k]).abs() < 1e-9, "hsv {rgb:?} → {back:?}");
                assert!((lab[k] - rgb[k]).abs() < 2e-3, "lab {rgb:?} → {lab:?}");
            }
        }
        // White is L* 100, a* = b* = 0.
        let white = rgb_to_lab([1.0; 3]);
        assert!((white[0] - 100.0).abs() < 0.05 && white[1].abs() < 0.05 && white[2].abs() < 0.05);
    }

    #[test]
    fn cool_to_warm_passes_through_near_white() {
        // ParaView's default map: its middle is a light grey, not the purple RGB would give.
        let middle = diverging([0.23, 0.299, 0.754], [0.706, 0.016, 0.15], 0.5);
        assert!(middle.iter().all(|c| *c > 0.8), "{middle:?}");
        let rgb_middle = mix([0.23, 0.299, 0.754], [0.706, 0.016, 0.15], 0.5);
        assert!(rgb_middle[1] < 0.2, "{rgb_middle:?}");
    }

    #[test]
    fn data_values_map_through_the_range() {
        let text = r#"[{"ColorSpace": "RGB", "Name": "t",
            "RGBPoints": [-1000, 0, 0, 0, 0, 1, 0, 0, 1000, 1, 1, 1],
            "Points": [-1000, 0, 0.5, 0, 500, 0.8, 0.5, 0]}]"#;
        let tf = parse_paraview(text).unwrap();
        assert_eq!(tf.points.len(), 4, "{:?}", tf.points);
        // Over 0..1000 the first point is at data 0: red.
        let n = tf.normalised((0.0, 1000.0)).unwrap();
        let p = n.points();
        // Opacity at data 0 is two thirds of the way from −1000's 0 to 500's 0.8.
        assert_eq!(p[0][..4], [0.0, 1.0, 0.0, 0.0]);
        assert!((p[0][4] - 0.8 * 2.0 / 3.0).abs() < 1e-12, "{:?}", p[0]);
        assert_eq!(p[1], [0.5, 1.0, 0.5, 0.5, 0.8]);
        assert_eq!(p[p.len() - 1], [1.0, 1.0, 1.0, 1.0, 0.8]);
        // And back: exported over the same range, read again, the same points.
        let again = parse_paraview(&to_paraview(&n, (0.0, 1000.0), "t")).unwrap();
        assert_eq!(again.normalised((0.0, 1000.0)).unwrap(), n);
    }

    #[test]
    fn slicer_volume_properties_are_read() {
        let vp =
            "1\n0\n0.1\n0.9\n0.2\n10\n4 -1000 0 1000 0.5\n4 0 1 255 1\n8 -1000 0 0 1 1000 1 1 0\n";
        let tf = parse_slicer(vp).unwrap();
        assert_eq!(
            tf.points,
            vec![[-1000.0, 0.0, 0.0, 1.0, 0.0], [1000.0, 1.0, 1.0, 0.0, 0.5]]
        );
        assert!(parse_slicer("1\n2\n").unwrap_err().contains("9"));
        let bad = vp.replace("4 -1000 0 1000 0.5", "5 -1000 0 1000 0.5");
        assert!(parse_slicer(&bad).unwrap_err().contains("scalar opacity"));
    }

    #[test]
    fn malformed_presets_say_what_is_wrong() {
        assert!(parse_paraview("{").unwrap_err().contains("not JSON"));
        assert!(parse_paraview("[]").unwrap_err().contains("empty"));
        assert!(parse_paraview(r#"{"Points": [0, 1, 0.5, 0]}"#)
            .unwrap_err()
            .contains("RGBPoints"));
        assert!(parse_paraview(r#"{"RGBPoints": [0, 1, 0]}"#)
            .unwrap_err()
            .contains("groups"));
        let space = r#"{"RGBPoints": [0, 1, 0, 0, 1, 0, 0, 1], "ColorSpace": "XYZ"}"#;
        assert!(parse_paraview(space).unwrap_err().contains("ColorSpace"));
    }
}
