//! Colour maps and colour spaces: matplotlib's perceptual maps (sampled from colorous),
//! ParaView's defaults (their control points from ParaView's `ColorMaps.json`), and the colour
//! spaces ParaView interpolates in between points (RGB, HSV, CIELAB, and Moreland's diverging
//! Msh). Pure CPU; `transfer` turns a map into a TF preset, `tf_file` reads presets with them.

use palette::{white_point::D65, FromColor, Hsv, IntoColor, Lab, Srgb};

/// How colours between two control points are interpolated (ParaView's `ColorSpace`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColourSpace {
    Rgb,
    Hsv,
    Lab,
    /// Moreland's diverging interpolation in Msh ("Diverging Color Maps for Scientific
    /// Visualization", 2009).
    Diverging,
}

impl ColourSpace {
    /// ParaView's name for it.
    pub fn from_paraview(name: &str) -> Result<Self, String> {
        Ok(match name {
            "RGB" => ColourSpace::Rgb,
            "HSV" => ColourSpace::Hsv,
            "Lab" | "CIELAB" => ColourSpace::Lab,
            "Diverging" => ColourSpace::Diverging,
            other => return Err(format!("ColorSpace {other}: RGB, HSV, Lab or Diverging")),
        })
    }

    /// The colour `t` of the way from `a` to `b` (sRGB, gamma-encoded, in [0, 1]).
    pub fn interpolate(self, a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
        let srgb = |[r, g, b]: [f64; 3]| Srgb::new(r, g, b);
        let clamped = |c: Srgb<f64>| [c.red, c.green, c.blue].map(|x| x.clamp(0.0, 1.0));
        match self {
            ColourSpace::Rgb => mix(a, b, t),
            ColourSpace::Hsv => {
                // Hue as a plain number in [0, 1), as vtkColorTransferFunction without wrap.
                let hsv = |c| {
                    let h = Hsv::<_, f64>::from_color(srgb(c));
                    [h.hue.into_positive_degrees() / 360.0, h.saturation, h.value]
                };
                let [h, s, v] = mix(hsv(a), hsv(b), t);
                clamped(Srgb::from_color(Hsv::new(h * 360.0, s, v)))
            }
            ColourSpace::Lab => {
                let lab = |c| {
                    let l: Lab<D65, f64> = srgb(c).into_color();
                    [l.l, l.a, l.b]
                };
                let [l, x, y] = mix(lab(a), lab(b), t);
                clamped(Lab::<D65, f64>::new(l, x, y).into_color())
            }
            ColourSpace::Diverging => diverging(a, b, t),
        }
    }
}

fn mix(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    std::array::from_fn(|c| a[c] + t * (b[c] - a[c]))
}

/// A colour map over [0, 1] → sRGB in [0, 1].
pub enum ColourMap {
    /// A sampled gradient (matplotlib's maps, via colorous).
    Sampled(colorous::Gradient),
    /// Control points, interpolated in a colour space.
    Points(&'static [(f64, [f64; 3])], ColourSpace),
}

/// ParaView's "Cool to Warm" (its default map): blue, a grey of L* 88, red.
const COOL_TO_WARM: [(f64, [f64; 3]); 3] = [
    (0.0, [0.23137254902, 0.298039215686, 0.752941176471]),
    (0.5, [0.865, 0.865, 0.865]),
    (1.0, [0.705882352941, 0.0156862745098, 0.149019607843]),
];

/// ParaView's "Black-Body Radiation": black, red, yellow, white.
const BLACK_BODY: [(f64, [f64; 3]); 4] = [
    (0.0, [0.0, 0.0, 0.0]),
    (0.4, [0.901960784314, 0.0, 0.0]),
    (0.8, [0.901960784314, 0.901960784314, 0.0]),
    (1.0, [1.0, 1.0, 1.0]),
];

/// ParaView's "X Ray": white to black, so that dense matter is dark, as on film.
const X_RAY: [(f64, [f64; 3]); 2] = [(0.0, [1.0, 1.0, 1.0]), (1.0, [0.0, 0.0, 0.0])];

/// The map a preset name stands for.
pub fn colour_map(name: &str) -> Option<ColourMap> {
    Some(match name {
        "viridis" => ColourMap::Sampled(colorous::VIRIDIS),
        "magma" => ColourMap::Sampled(colorous::MAGMA),
        "inferno" => ColourMap::Sampled(colorous::INFERNO),
        "plasma" => ColourMap::Sampled(colorous::PLASMA),
        "cividis" => ColourMap::Sampled(colorous::CIVIDIS),
        "turbo" => ColourMap::Sampled(colorous::TURBO),
        "cool-to-warm" => ColourMap::Points(&COOL_TO_WARM, ColourSpace::Diverging),
        "black-body" => ColourMap::Points(&BLACK_BODY, ColourSpace::Rgb),
        "x-ray" => ColourMap::Points(&X_RAY, ColourSpace::Rgb),
        _ => return None,
    })
}

impl ColourMap {
    /// The map's colour at `v` (clamped to [0, 1]).
    pub fn eval(&self, v: f64) -> [f64; 3] {
        let v = v.clamp(0.0, 1.0);
        match self {
            ColourMap::Sampled(gradient) => {
                let c = gradient.eval_continuous(v);
                [c.r, c.g, c.b].map(|x| x as f64 / 255.0)
            }
            ColourMap::Points(points, space) => {
                let (a, b, t) = segment(points, v);
                space.interpolate(a, b, t)
            }
        }
    }

    /// The values at which a piecewise-linear TF reproduces the map: its control points where
    /// it is linear in RGB, otherwise every 1/64, within 2.5 units of 8 bits (1 %) of the map
    /// between them (few enough points to edit).
    pub fn knots(&self) -> Vec<f64> {
        match self {
            ColourMap::Points(points, ColourSpace::Rgb) => points.iter().map(|p| p.0).collect(),
            _ => (0..=64).map(|i| i as f64 / 64.0).collect(),
        }
    }
}

/// The two control points about `v` and how far `v` lies between them.
fn segment(points: &[(f64, [f64; 3])], v: f64) -> ([f64; 3], [f64; 3], f64) {
    let upper = points
        .partition_point(|p| p.0 <= v)
        .clamp(1, points.len() - 1);
    let ((v0, a), (v1, b)) = (points[upper - 1], points[upper]);
    (a, b, ((v - v0) / (v1 - v0)).clamp(0.0, 1.0))
}

/// Moreland's Msh: the polar form of CIELAB, magnitude M, saturation s (angle from the L axis)
/// and hue h.
fn to_msh(rgb: [f64; 3]) -> [f64; 3] {
    let lab: Lab<D65, f64> = Srgb::new(rgb[0], rgb[1], rgb[2]).into_color();
    let m = (lab.l * lab.l + lab.a * lab.a + lab.b * lab.b).sqrt();
    let s = if m > 0.0 {
        (lab.l / m).clamp(-1.0, 1.0).acos()
    } else {
        0.0
    };
    [m, s, lab.b.atan2(lab.a)]
}

fn from_msh([m, s, h]: [f64; 3]) -> [f64; 3] {
    let lab = Lab::<D65, f64>::new(m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin());
    let rgb: Srgb<f64> = lab.into_color();
    [rgb.red, rgb.green, rgb.blue].map(|c| c.clamp(0.0, 1.0))
}

/// Moreland's interpolation from `a` to `b` at `t`: through white of M = max(M_a, M_b, 88)
/// between two saturated colours of distant hue, and with the hue of an unsaturated end turned
/// ("spun") towards the saturated one, so that lightness changes smoothly through the middle.
fn diverging(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    const SATURATED: f64 = 0.05;
    let (mut p, mut q, mut t) = (to_msh(a), to_msh(b), t);
    let hue_gap = {
        let d = (p[2] - q[2]).abs() % std::f64::consts::TAU;
        d.min(std::f64::consts::TAU - d)
    };
    if p[1] > SATURATED && q[1] > SATURATED && hue_gap > std::f64::consts::FRAC_PI_3 {
        let white = p[0].max(q[0]).max(88.0);
        if t < 0.5 {
            q = [white, 0.0, 0.0];
            t *= 2.0;
        } else {
            p = [white, 0.0, 0.0];
            t = 2.0 * t - 1.0;
        }
    }
    if p[1] < SATURATED && q[1] > SATURATED {
        p[2] = spun_hue(q, p[0]);
    } else if q[1] < SATURATED && p[1] > SATURATED {
        q[2] = spun_hue(p, q[0]);
    }
    from_msh(mix(p, q, t))
}

/// The hue an unsaturated colour of magnitude `m_unsaturated` takes when it meets the
/// saturated `saturated` (Moreland's AdjustHue).
fn spun_hue([m, s, h]: [f64; 3], m_unsaturated: f64) -> f64 {
    if m >= m_unsaturated {
        return h;
    }
    let spin = s * (m_unsaturated * m_unsaturated - m * m).sqrt() / (m * s.sin());
    if h > -std::f64::consts::FRAC_PI_3 {
        h + spin
    } else {
        h - spin
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_gap(a: [f64; 3], b: [f64; 3]) -> f64 {
        (0..3).map(|c| (a[c] - b[c]).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn cool_to_warm_is_morelands_published_table() {
        let map = colour_map("cool-to-warm").unwrap();
        // Moreland's CoolWarmFloat33 table (as matplotlib ships it as `coolwarm`), at 1/4 and
        // its middle: the interpolation in Msh, not in RGB (which gives 0.39, 0.44, 0.78 at 1/4).
        for (v, published) in [
            (0.25, [0.552953156, 0.688929332, 0.995375608]),
            (0.5, [0.865395197, 0.86541021, 0.865395561]),
        ] {
            let ours = map.eval(v);
            assert!(
                max_gap(ours, published) < 0.01,
                "{v}: {ours:?} vs {published:?}"
            );
        }
        // Its green and blue at 3/4 (the warm half, where the grey's hue is spun to red's).
        let warm = map.eval(0.75);
        assert!((warm[1] - 0.602842431).abs() < 0.01 && (warm[2] - 0.481775914).abs() < 0.01);
        // ParaView's own control points at the ends.
        assert!(max_gap(map.eval(0.0), COOL_TO_WARM[0].1) < 1e-6);
        assert!(max_gap(map.eval(1.0), COOL_TO_WARM[2].1) < 1e-6);
        // CIELAB lightness rises to the middle and falls after it.
        let lightness = |v: f64| to_msh(map.eval(v))[0] * to_msh(map.eval(v))[1].cos();
        for i in 0..64 {
            let (v0, v1) = (i as f64 / 64.0, (i + 1) as f64 / 64.0);
            assert_eq!(
                lightness(v1) > lightness(v0),
                v1 <= 0.5,
                "between {v0} and {v1}"
            );
        }
    }

    #[test]
    fn every_colour_space_meets_its_ends_and_differs_between() {
        let (blue, red) = ([0.2, 0.4, 0.9], [0.9, 0.1, 0.05]);
        let mut middles = Vec::new();
        for space in [
            ColourSpace::Rgb,
            ColourSpace::Hsv,
            ColourSpace::Lab,
            ColourSpace::Diverging,
        ] {
            assert!(
                max_gap(space.interpolate(blue, red, 0.0), blue) < 1e-6,
                "{space:?}"
            );
            assert!(
                max_gap(space.interpolate(blue, red, 1.0), red) < 1e-6,
                "{space:?}"
            );
            middles.push(space.interpolate(blue, red, 0.5));
        }
        for i in 0..middles.len() {
            for j in 0..i {
                assert!(max_gap(middles[i], middles[j]) > 0.02, "{middles:?}");
            }
        }
        // HSV's hue runs 0.62 → 0.01 the long way through green: the middle is green-cyan.
        assert!(middles[1][1] > middles[1][0], "{:?}", middles[1]);
        // CIELAB white is L* 100.
        assert!((to_msh([1.0; 3])[0] - 100.0).abs() < 0.05);
        assert!(ColourSpace::from_paraview("Step")
            .unwrap_err()
            .contains("RGB, HSV"));
    }

    #[test]
    fn paraviews_rgb_maps_are_linear_between_their_points() {
        let black_body = colour_map("black-body").unwrap();
        assert!(max_gap(black_body.eval(0.6), [0.901960784314, 0.450980392157, 0.0]) < 1e-9);
        assert!(max_gap(black_body.eval(0.2), [0.450980392157, 0.0, 0.0]) < 1e-9);
        assert_eq!(black_body.knots(), vec![0.0, 0.4, 0.8, 1.0]);
        let x_ray = colour_map("x-ray").unwrap();
        assert!(max_gap(x_ray.eval(0.25), [0.75; 3]) < 1e-12);
        assert_eq!(x_ray.eval(2.0), [0.0; 3]);
    }
}
