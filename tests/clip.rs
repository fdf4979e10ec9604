//! The crop box and the clip plane (issue 17, `"clip": {"box": …, "plane": …}`): every
//! 3D-block drawing keeps exactly the points inside the box and on the plane's kept side, as
//! the CPU reference does; blocks wholly outside the box are neither drawn nor resident; and
//! 2^{2N} tiles refuse both.

mod common;

use common::{assert_psnr_floor, view_from, with_gpu};
use glam::DVec3;
use volslice::config::*;
use volslice::metrics::psnr;
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::scene::{Mode, TfClassification};
use volslice::volume::synthetic;

/// Draws `view` (a cut of `whole`) in every 3D-block drawing and both orders, each against
/// the CPU reference of the same cut at step 0.25, at `floor(drawing)` dB or better, and far from
/// the uncut reference; with a crop box, blocks wholly outside it are not resident.
fn cuts_as_the_reference(
    volume: &volslice::volume::Volume,
    view: &volslice::scene::View,
    whole: &volslice::scene::View,
    floors: [f64; 5],
) {
    let view = view.clone();
    let truth = reference::render(volume, &view, 0.25);
    let uncut_truth = reference::render(volume, whole, 0.25);
    assert!(
        psnr(&truth, &uncut_truth) < 25.0,
        "the cut took little from the reference"
    );
    with_gpu(256 << 20, |gpu| {
        let drawings = [
            (Mode::ImageAligned, Drawing::Marched, TfClassification::Post),
            (Mode::ImageAligned, Drawing::Slices, TfClassification::Post),
            (
                Mode::ObjectAligned,
                Drawing::Marched,
                TfClassification::Post,
            ),
            (Mode::ObjectAligned, Drawing::Slices, TfClassification::Post),
            (
                Mode::ImageAligned,
                Drawing::Marched,
                TfClassification::PreIntegrated,
            ),
        ];
        for ((mode, drawing, classification), floor) in drawings.into_iter().zip(floors) {
            for compositing in [Compositing::BackToFront, Compositing::early(0.99, true)] {
                let config = RenderConfig {
                    mode,
                    drawing,
                    classification,
                    compositing,
                    units: Units::blocks(3),
                    ..RenderConfig::default()
                };
                let mut r = SliceRenderer::new(gpu, volume, &view, config).unwrap();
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
                if view.clip_box.is_none() {
                    continue;
                }
                // 8³ blocks: those wholly outside the box are not resident.
                let resident = |s: volslice::render::BlockSummary| s.blocks - s.empty;
                let cut = resident(r.block_summary());
                drop(r);
                let uncut_renderer = SliceRenderer::new(gpu, volume, whole, config).unwrap();
                let all = resident(uncut_renderer.block_summary());
                assert!(
                    cut * 10 < all * 8,
                    "{label}: {cut} of {all} blocks resident"
                );
            }
        }
    });
}

fn oblique() -> (volslice::volume::Volume, volslice::scene::View) {
    let volume = synthetic::from_spec("marschner-lobb:41").unwrap();
    let view = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 128, 0.5);
    (volume, view)
}

#[test]
fn a_crop_box_cuts_every_drawing_as_the_reference_does() {
    let (volume, whole) = oblique();
    // The half with x > −4 and the middle of y, z: a cut through the signal's rings.
    let mut view = whole.clone();
    view.clip_box = Some((DVec3::new(-4.0, -14.0, -12.0), DVec3::new(30.0, 14.0, 16.0)));
    // Floors 1 dB under what lavapipe measured (45.0, 38.9 / 39.5, 61.2 dB).
    cuts_as_the_reference(&volume, &view, &whole, [44.0, 44.0, 37.9, 38.5, 60.1]);
}

#[test]
fn a_clip_plane_cuts_every_drawing_as_the_reference_does() {
    let (volume, whole) = oblique();
    // An oblique plane through the middle, keeping the side towards (1, 0.5, -0.3), alone and
    // with the box.
    let n = DVec3::new(1.0, 0.5, -0.3).normalize();
    let mut view = whole.clone();
    view.clip_plane = Some([n.x, n.y, n.z, 2.0]);
    // Floors 1 dB under what lavapipe measured (43.9, 43.9, 38.5, 38.6, 56.6 dB).
    cuts_as_the_reference(&volume, &view, &whole, [42.9, 42.9, 37.4, 37.5, 55.6]);
    // The other side: the plane faces the eye, so rays enter the kept half through it.
    let mut other = whole.clone();
    other.clip_plane = Some([-n.x, -n.y, -n.z, -2.0]);
    // Measured 45.4, 45.4, 36.0, 36.0, 57.9 dB.
    cuts_as_the_reference(&volume, &other, &whole, [44.4, 44.4, 35.0, 35.0, 56.9]);
    view.clip_box = Some((DVec3::new(-4.0, -14.0, -12.0), DVec3::new(30.0, 14.0, 16.0)));
    // Measured 46.3, 46.3, 40.4, 41.1, 62.8 dB.
    cuts_as_the_reference(&volume, &view, &whole, [45.2, 45.2, 39.4, 40.1, 61.8]);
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
