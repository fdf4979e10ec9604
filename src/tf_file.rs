//! Transfer functions from other tools and back: ParaView colour-map presets (JSON with
//! `RGBPoints`, `Points` and `ColorSpace`) and 3D Slicer volume properties (`.vp`), whose x
//! values are data values, mapped through the scene's range into volslice's normalised points;
//! and ParaView JSON written from a volslice TF, so that it opens in ParaView. Pure CPU.
//!
//! Opacity is taken as volslice's `a`, the opacity of one smallest-spacing length (ParaView's
//! scalar opacity unit distance of 1 voxel). Colours between points are interpolated in the
//! preset's colour space (RGB, HSV, Lab or Diverging, as vtkColorTransferFunction does) by
//! resampling each interval at `RESAMPLES` points, since volslice interpolates in RGB.

use crate::colour_maps::ColourSpace;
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
    let space = ColourSpace::from_paraview(space)?;
    if space == ColourSpace::Rgb {
        return Ok(colours.to_vec());
    }
    let mut out = vec![colours[0]];
    for pair in colours.windows(2) {
        let ([x0, r0, g0, b0], [x1, r1, g1, b1]) = (pair[0], pair[1]);
        for k in 1..=RESAMPLES {
            let t = k as f64 / RESAMPLES as f64;
            let [r, g, b] = space.interpolate([r0, g0, b0], [r1, g1, b1], t);
            out.push([x0 + t * (x1 - x0), r, g, b]);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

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
