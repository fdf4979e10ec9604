//! The crop box (issue 17, `"clip": {"box": …}`): every 3D-block drawing keeps exactly the
//! points inside it, as the CPU reference does, blocks wholly outside are neither drawn nor
//! resident, and 2^{2N} tiles refuse it.

mod common;

use common::{assert_psnr_floor, view_from, with_gpu};
use glam::DVec3;
use volslice::config::*;
use volslice::metrics::psnr;
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::scene::{Mode, TfClassification};
use volslice::volume::synthetic;

#[test]
fn a_crop_box_cuts_every_drawing_as_the_reference_does() {
    let volume = synthetic::from_spec("marschner-lobb:41").unwrap();
    let mut view = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 128, 0.5);
    let whole = view.clone();
    // The half with x > −4 and the middle of y, z: a cut through the signal's rings.
    view.clip_box = Some((DVec3::new(-4.0, -14.0, -12.0), DVec3::new(30.0, 14.0, 16.0)));
    let truth = reference::render(&volume, &view, 0.25);
    let uncut_truth = reference::render(&volume, &whole, 0.25);
    assert!(
        psnr(&truth, &uncut_truth) < 25.0,
        "the box cut little from the reference"
    );
    with_gpu(256 << 20, |gpu| {
        // Floors 1 dB under what lavapipe measured (45.0, 38.9 / 39.5, 61.2 dB).
        let drawings = [
            (
                Mode::ImageAligned,
                Drawing::Marched,
                TfClassification::Post,
                44.0,
            ),
            (
                Mode::ImageAligned,
                Drawing::Slices,
                TfClassification::Post,
                44.0,
            ),
            (
                Mode::ObjectAligned,
                Drawing::Marched,
                TfClassification::Post,
                37.9,
            ),
            (
                Mode::ObjectAligned,
                Drawing::Slices,
                TfClassification::Post,
                38.5,
            ),
            (
                Mode::ImageAligned,
                Drawing::Marched,
                TfClassification::PreIntegrated,
                60.1,
            ),
        ];
        for (mode, drawing, classification, floor) in drawings {
            for compositing in [Compositing::BackToFront, Compositing::early(0.99, true)] {
                let config = RenderConfig {
                    mode,
                    drawing,
                    classification,
                    compositing,
                    units: Units::blocks(3),
                    ..RenderConfig::default()
                };
                let mut r = SliceRenderer::new(gpu, &volume, &view, config).unwrap();
                r.render(&view).unwrap();
                let image = r.read_back(view.background).unwrap();
                let label = format!("{mode:?} {drawing:?} {classification:?} {compositing:?}");
                let db = assert_psnr_floor(&label, &image, &truth, [0; 3], floor);
                let uncut = psnr(&image, &uncut_truth);
                println!(
                    "{label}: {db:.2} dB against the cut reference, {uncut:.2} against the whole"
                );
                assert!(
                    uncut < db - 8.0,
                    "{label}: as close to the uncut image ({uncut:.2} dB)"
                );
                // 8³ blocks: those wholly outside the box are not resident.
                let resident = |s: volslice::render::BlockSummary| s.blocks - s.empty;
                let cut = resident(r.block_summary());
                drop(r);
                let uncut_renderer = SliceRenderer::new(gpu, &volume, &whole, config).unwrap();
                let all = resident(uncut_renderer.block_summary());
                assert!(
                    cut * 10 < all * 8,
                    "{label}: {cut} of {all} blocks resident"
                );
            }
        }
    });
}

#[test]
fn tiles_refuse_a_crop_box() {
    let volume = synthetic::from_spec("marschner-lobb:32").unwrap();
    let mut view = view_from(&volume, "ramp", [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], 64, 1.0);
    view.clip_box = Some((DVec3::splat(-5.0), DVec3::splat(5.0)));
    with_gpu(256 << 20, |gpu| {
        let config = RenderConfig {
            mode: Mode::ObjectAligned,
            drawing: Drawing::Slices,
            units: Units::Tiles2n {
                log2: 4,
                decimate: true,
            },
            ..RenderConfig::default()
        };
        let e = SliceRenderer::new(gpu, &volume, &view, config)
            .err()
            .expect("refused");
        assert!(e.to_string().contains("crop box"), "{e}");
    });
}
