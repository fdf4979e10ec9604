//! Maximum- and minimum-intensity projection (issue 17, `"blend": "max" | "min"`): every
//! 3D-block drawing against the CPU reference, which takes the extreme of its own fine samples
//! and maps it through the TF with no opacity correction. Also: the projections differ from the
//! composite and from each other (so a test cannot pass on the wrong blend), blocks the TF hides
//! still count (MinIP's minimum often lies in them), the crop box and clip plane cut them as
//! they cut composites, and a shared scan matches too.

mod common;

use common::{assert_psnr_floor, shared_data, view_from, with_gpu};
use glam::DVec3;
use volslice::config::*;
use volslice::metrics::psnr;
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::scene::{Blend, Mode, View};
use volslice::volume::{self, synthetic, LoadOptions, Volume};

/// One drawing of a projection and the floor it must reach, in dB.
struct Drawn {
    mode: Mode,
    drawing: Drawing,
    sampling: Sampling,
    /// Blocks lowered to fit this share of the volume's bytes (beside the fixed costs).
    share: Option<f64>,
    floor: f64,
}

const fn drawn(mode: Mode, drawing: Drawing, sampling: Sampling, floor: f64) -> Drawn {
    Drawn {
        mode,
        drawing,
        sampling,
        share: None,
        floor,
    }
}

/// Renders `view` (its blend set) in each of `drawings` and checks it against the reference at
/// step 0.25, on blocks of side 2^`log2`; returns the reference and the images.
fn projects_as_the_reference(
    volume: &Volume,
    view: &View,
    log2: u32,
    drawings: &[Drawn],
) -> (image::RgbImage, Vec<image::RgbImage>) {
    let truth = reference::render(volume, view, 0.25);
    let mut images = Vec::new();
    with_gpu(ROOM, |gpu| {
        for d in drawings {
            let config = RenderConfig {
                mode: d.mode,
                drawing: d.drawing,
                sampling: d.sampling,
                blend: view.blend,
                units: Units::blocks(log2),
                ..RenderConfig::default()
            };
            let mut r = SliceRenderer::new(gpu, volume, view, config).unwrap();
            if let Some(share) = d.share {
                let budget = r.block_summary().fixed_bytes + (share * volume.bytes() as f64) as u64;
                r.set_budget(volume, view, budget).unwrap();
            }
            r.render(view).unwrap();
            let image = r.read_back(view.background).unwrap();
            let label = format!(
                "{:?} {:?} {:?} {:?} {:?}",
                view.blend, d.mode, d.drawing, d.sampling, d.share
            );
            let db = assert_psnr_floor(&label, &image, &truth, [0; 3], d.floor);
            println!("{label}: {db:.2} dB");
            images.push(image);
            drop(r);
            // The budget is the device's: give the next renderer room again.
            assert!(gpu.set_budget(ROOM));
        }
    });
    (truth, images)
}

const ROOM: u64 = 512 << 20;

fn oblique(blend: Blend) -> (Volume, View) {
    let volume = synthetic::from_spec("marschner-lobb:41").unwrap();
    let mut view = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 128, 1.0);
    view.blend = blend;
    (volume, view)
}

/// Marched blocks also sample where the ray enters and leaves each box, and slices draw each
/// box's faces, so a ray that grazes the volume between two planes still finds it (without
/// them the silhouette costs slices 10 dB: 31.7 instead of 41.2 on Marschner–Lobb).
/// The last two are marched at 30 % of the volume's bytes, sampled uniformly and per block.
fn drawings(floors: [f64; 6]) -> [Drawn; 6] {
    use Drawing::*;
    use Mode::*;
    use Sampling::*;
    [
        drawn(ImageAligned, Marched, Uniform, floors[0]),
        drawn(ObjectAligned, Marched, Uniform, floors[1]),
        drawn(ImageAligned, Slices, Uniform, floors[2]),
        drawn(ObjectAligned, Slices, Uniform, floors[3]),
        Drawn {
            share: Some(0.3),
            ..drawn(ImageAligned, Marched, Uniform, floors[4])
        },
        Drawn {
            share: Some(0.3),
            ..drawn(ImageAligned, Marched, PerBlock, floors[5])
        },
    ]
}

#[test]
fn max_and_min_match_the_reference_on_marschner_lobb() {
    let (volume, composite) = oblique(Blend::Composite);
    let composite_truth = reference::render(&volume, &composite, 0.25);
    // Floors 1 dB under what lavapipe measured (41.2, 46.6, 41.2, 46.6, 26.6, 26.5 dB for max;
    // 45.6, 50.7, 45.6, 50.7, 32.7, 32.7 for min). At 30 % the blocks are lowered, and the
    // reference is of the full volume.
    let (_, max_view) = oblique(Blend::Max);
    let max_floors = [40.2, 45.6, 40.2, 45.6, 25.6, 25.5];
    let (max, max_images) = projects_as_the_reference(&volume, &max_view, 4, &drawings(max_floors));
    let (_, min_view) = oblique(Blend::Min);
    let min_floors = [44.5, 49.6, 44.5, 49.6, 31.7, 31.6];
    let (min, min_images) = projects_as_the_reference(&volume, &min_view, 4, &drawings(min_floors));
    // At 30 % per-block sampling takes fewer planes in the lowered blocks: the images differ.
    for images in [&max_images, &min_images] {
        assert!(
            images[4] != images[5],
            "per-block sampling drew the uniform image"
        );
    }
    for (a, b, what) in [
        (&max, &composite_truth, "max and composite"),
        (&min, &composite_truth, "min and composite"),
        (&max, &min, "max and min"),
    ] {
        let db = psnr(a, b);
        assert!(db < 25.0, "{what} are alike in the reference ({db:.2} dB)");
    }
}

#[test]
fn a_crop_box_and_a_clip_plane_cut_projections_as_the_reference() {
    let n = DVec3::new(1.0, 0.5, -0.3).normalize();
    // Floors 1 dB under what lavapipe measured (48.5, 52.5, 48.1, 52.2, 32.7, 32.4 dB for max;
    // 51.7, 55.2, 51.5, 55.2, 40.8, 40.8 for min).
    for (blend, floors) in [
        (Blend::Max, [47.4, 51.4, 47.1, 51.1, 31.6, 31.4]),
        (Blend::Min, [50.7, 54.2, 50.4, 54.1, 39.7, 39.7]),
    ] {
        let (volume, whole) = oblique(blend);
        let mut view = whole.clone();
        view.clip_box = Some((DVec3::new(-4.0, -14.0, -12.0), DVec3::new(30.0, 14.0, 16.0)));
        view.clip_plane = Some([n.x, n.y, n.z, 2.0]);
        let whole_truth = reference::render(&volume, &whole, 0.25);
        let (cut, _) = projects_as_the_reference(&volume, &view, 4, &drawings(floors));
        let db = psnr(&cut, &whole_truth);
        assert!(db < 25.0, "{blend:?}: the cut took little ({db:.2} dB)");
    }
}

#[test]
fn max_and_min_match_the_reference_on_a_shared_scan() {
    let Some(dir) = shared_data() else {
        eprintln!("skipped: ../shared/data is not present");
        return;
    };
    let path = dir.join("ct_head_invesalius.nrrd");
    let volume = volume::load(path.to_str().unwrap(), &LoadOptions::default()).unwrap();
    // MIP of the skull; MinIP inside a box within the head (over the whole box, every ray's
    // minimum would be the air around the head, which the TF hides). Floors 1 dB under what
    // lavapipe measured (47.4, 53.9, 47.4, 53.9, 25.0, 23.1 dB for max; 67.8, 72.1, 67.8, 72.1,
    // 61.0, 60.5 for min, mostly background around the box).
    let inner = (
        DVec3::new(-35.0, -35.0, -25.0),
        DVec3::new(35.0, 35.0, 25.0),
    );
    for (blend, tf, crop, floors) in [
        (
            Blend::Max,
            "ct-bone",
            None,
            [46.4, 52.8, 46.4, 52.8, 24.0, 22.0],
        ),
        (
            Blend::Min,
            "ramp",
            Some(inner),
            [66.7, 71.0, 66.7, 71.0, 60.0, 59.4],
        ),
    ] {
        let mut view = view_from(&volume, tf, [0.3, -1.0, 0.2], [0.0, 0.0, 1.0], 128, 1.0);
        view.blend = blend;
        view.clip_box = crop;
        if blend == Blend::Min {
            // A soft-tissue window, as a MinIP of the brain is looked at.
            view.range = (-200.0, 200.0);
        }
        projects_as_the_reference(&volume, &view, 5, &drawings(floors));
    }
}

#[test]
fn blocks_the_tf_hides_still_count() {
    // A 64³ field of 1000 with a slab of 0 (x < 16, y < 32: whole 8³ blocks) where the rays
    // from −y enter, and a TF that hides 0: MinIP shows the background where the rays cross the
    // slab, not the TF of the 1000 behind it. (Composited, the slab's blocks are empty; MinIP
    // keeps every block. Here their neighbours' shared border texels hold the slab's 0 too, so
    // this does not tell the two apart; the plan keeps them so that nothing rests on that.)
    let volume = common::u16_volume([64; 3], |i, j, _| if i < 16 && j < 32 { 0 } else { 1000 });
    let mut view = view_from(&volume, "ramp", [0.1, -1.0, 0.15], [0.0, 0.0, 1.0], 96, 1.0);
    view.range = (0.0, 1000.0);
    view.tf = volslice::transfer::TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0, 0.0, 0.0],
        [0.2, 1.0, 0.9, 0.7, 1.0],
    ])
    .unwrap();
    view.blend = Blend::Min;
    // 1 dB under what lavapipe measured (38.6 dB).
    let drawings = [drawn(
        Mode::ImageAligned,
        Drawing::Marched,
        Sampling::Uniform,
        37.5,
    )];
    projects_as_the_reference(&volume, &view, 3, &drawings);
}
