//! Scenes of several channels shared by the channel tests: offset balls and a Marschner–Lobb,
//! each channel with a TF, range and colour of its own, and how they are drawn and compared.

use super::view_from;
use volslice::config::*;
use volslice::render::SliceRenderer;
use volslice::scene::{Blend, ChannelView, Mode, View};
use volslice::source::channels::ChannelVolumes;
use volslice::transfer::TransferFunction;
use volslice::volume::{ScalarType, Volume, VoxelData};

pub const N: usize = 32;
pub const SIZE: u32 = 96;

/// An n³ u8 volume of `field` over [−1, 1]³ at voxel centres, 255·clamp(ρ, 0, 1).
pub fn field_volume(label: &str, n: usize, field: impl Fn(f64, f64, f64) -> f64) -> Volume {
    let coord = |i: usize| -1.0 + 2.0 * (i as f64 + 0.5) / n as f64;
    let mut data = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let rho = field(coord(i), coord(j), coord(k));
                data.push((255.0 * rho.clamp(0.0, 1.0)).round() as u8);
            }
        }
    }
    Volume::new(
        label,
        [n; 3],
        [1.0; 3],
        VoxelData::U8(data.into()),
        ScalarType::U8,
    )
    .unwrap()
}

/// A ball of radius `r` at `c`, falling off linearly from its centre.
pub fn ball(c: [f64; 3], r: f64) -> impl Fn(f64, f64, f64) -> f64 {
    move |x, y, z| 1.0 - ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2)).sqrt() / r
}

/// Offset balls in channels 0 and 1, a Marschner–Lobb in channel 2 (when asked for three).
/// For min, the balls are inverted (low at their centres), so that each ray's minimum is how
/// near it passes a centre.
pub fn channels(count: usize, blend: Blend) -> Vec<Volume> {
    let inverted = blend == Blend::Min;
    let shape = move |f: Box<dyn Fn(f64, f64, f64) -> f64>| {
        move |x, y, z| match inverted {
            true => 1.0 - f(x, y, z).clamp(0.0, 1.0),
            false => f(x, y, z),
        }
    };
    let mut list = vec![
        field_volume("ball a", N, shape(Box::new(ball([-0.3, 0.15, 0.0], 0.8)))),
        field_volume("ball b", N, shape(Box::new(ball([0.3, -0.15, 0.1], 0.7)))),
    ];
    if count == 3 {
        list.push(field_volume(
            "marschner-lobb",
            N,
            volslice::volume::synthetic::marschner_lobb,
        ));
    }
    list
}

pub fn tf(points: &[[f64; 5]]) -> TransferFunction {
    TransferFunction::new(points.to_vec()).unwrap()
}

/// Each channel's own TF, range and colour: different enough that a channel drawn through
/// another's row, or colours combined another way, shows. For min, each TF is mirrored (opaque
/// at low values).
pub fn channel_views(count: usize, blend: Blend) -> Vec<ChannelView> {
    let mut views = [
        ChannelView {
            tf: tf(&[
                [0.0, 1.0, 0.2, 0.2, 0.0],
                [0.3, 1.0, 0.3, 0.2, 0.02],
                [1.0, 1.0, 1.0, 0.5, 0.6],
            ]),
            range: (0.0, 255.0),
            colour: [1.0, 0.0, 1.0],
            visible: true,
        },
        ChannelView {
            tf: tf(&[
                [0.0, 0.2, 1.0, 0.2, 0.0],
                [0.4, 0.2, 1.0, 0.4, 0.05],
                [1.0, 0.8, 1.0, 0.8, 0.5],
            ]),
            range: (20.0, 230.0),
            colour: [0.0, 1.0, 0.0],
            visible: true,
        },
        ChannelView {
            tf: tf(&[
                [0.0, 0.2, 0.2, 1.0, 0.0],
                [0.5, 0.2, 0.4, 1.0, 0.0],
                [0.7, 0.3, 0.6, 1.0, 0.06],
                [1.0, 0.9, 0.9, 1.0, 0.1],
            ]),
            range: (0.0, 255.0),
            colour: [0.0, 1.0, 1.0],
            visible: true,
        },
    ];
    if blend == Blend::Min {
        for view in &mut views {
            let mirrored: Vec<[f64; 5]> = view
                .tf
                .points()
                .iter()
                .rev()
                .map(|&[v, r, g, b, a]| [1.0 - v, r, g, b, a])
                .collect();
            view.tf = tf(&mirrored);
        }
    }
    views[..count].to_vec()
}

/// A view of `source` from an oblique direction with `channels`.
pub fn channel_view(source: &ChannelVolumes, channels: Vec<ChannelView>, blend: Blend) -> View {
    let mut view = view_from(
        source.volumes().unwrap()[0],
        "ramp",
        [0.6, -0.9, 0.5],
        [0.0, 0.0, 1.0],
        SIZE,
        0.5,
    );
    view.range = volslice::source::VolumeSource::value_range(source);
    view.channels = channels;
    view.blend = blend;
    view
}

pub fn config(mode: Mode, drawing: Drawing, blend: Blend) -> RenderConfig {
    RenderConfig {
        mode,
        drawing,
        blend,
        units: Units::blocks(4),
        ..RenderConfig::default()
    }
}

pub fn draw(
    gpu: &std::sync::Arc<volslice::vk::Gpu>,
    source: &ChannelVolumes,
    view: &View,
    config: RenderConfig,
) -> image::RgbImage {
    let mut r = SliceRenderer::new(gpu, source, view, config).unwrap();
    r.render(view).unwrap();
    r.read_back(view.background).unwrap()
}

/// The largest difference of any colour component between two images of one size.
pub fn max_difference(a: &image::RgbImage, b: &image::RgbImage) -> u8 {
    a.as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0)
}

/// Three balls; far from the others, channel 1 holds a small one of its own, so that the
/// blocks only it shows are resident while it is visible and go when it is hidden.
pub fn three_balls(lone: bool) -> Vec<Volume> {
    let corner = ball([0.75, 0.75, -0.75], 0.2);
    let own = ball([0.3, -0.15, 0.1], 0.7);
    vec![
        field_volume("ball a", N, ball([-0.3, 0.15, 0.0], 0.8)),
        field_volume("ball b and a lone one", N, move |x, y, z| match lone {
            true => own(x, y, z).max(corner(x, y, z)),
            false => own(x, y, z),
        }),
        field_volume("ball c", N, ball([0.0, 0.4, -0.4], 0.5)),
    ]
}
