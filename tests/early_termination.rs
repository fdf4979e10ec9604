//! Early termination for slices: front-to-back compositing with a depth mask marked every few
//! slices where the accumulated opacity passed the threshold. At 0.99 the image stays within the
//! bound the threshold implies; at a very low threshold later slices must visibly be rejected,
//! which proves the mask is written and tested. (lavapipe's fragment-invocation statistic counts
//! fragments before the early depth test, so it cannot show the saving; the closing note has
//! the measured frame times.)

mod common;

use common::with_gpu;
use glam::DVec3;
use volslice::camera::Camera;
use volslice::metrics::{max_abs_diff, psnr};
use volslice::render::{RenderOptions, SliceRenderer};
use volslice::scene::{Mode, Scene};
use volslice::transfer::TransferFunction;
use volslice::vk::Compositing;
use volslice::volume::synthetic;

#[test]
fn early_termination_keeps_the_image_and_skips_fragments() {
    let volume = synthetic::from_spec("marschner-lobb:64").unwrap();
    // Nearly opaque: rays saturate a few voxels into the volume.
    let tf = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.3, 0.9, 0.6, 0.3, 0.5],
        [1.0, 1.0, 1.0, 1.0, 0.9],
    ])
    .unwrap();
    let scene = Scene {
        tf,
        image: [160, 160],
        step_voxels: 1.0,
        ..Scene::default()
    };
    let mut view = scene.view(&volume);
    view.camera =
        Camera::at_magnification(DVec3::new(0.5, -0.7, 0.6), DVec3::Z, 1.0, 2.0, 160, 160);
    with_gpu(256 << 20, |gpu| {
        for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
            let plain = RenderOptions {
                mode,
                compositing: Compositing::FrontToBack,
                ..RenderOptions::default()
            };
            let mut r = SliceRenderer::new(gpu, &volume, &view, plain).unwrap();
            let full = r.render(&view).unwrap();
            let expected = r.read_back(view.background).unwrap();
            drop(r);
            let _ = full;
            let mut results = Vec::new();
            for threshold in [0.99f32, 0.05] {
                let early = RenderOptions {
                    early_termination: Some(threshold),
                    ..plain
                };
                let mut r = SliceRenderer::new(gpu, &volume, &view, early).unwrap();
                let stats = r.render(&view).unwrap();
                let image = r.read_back(view.background).unwrap();
                let diff = max_abs_diff(&image, &expected);
                let db = psnr(&image, &expected);
                println!("{mode:?} threshold {threshold}: {} passes, max difference {diff}/255, {db:.1} dB", stats.passes);
                results.push((diff, db));
            }
            // What is left behind a 0.99-opaque pixel contributes at most 1 % of full scale.
            assert!(
                results[0].0 <= 3,
                "{mode:?}: early termination at 0.99 changed a pixel by {}/255",
                results[0].0
            );
            assert!(
                results[1].1 < 35.0,
                "{mode:?}: at 0.05 later slices must be rejected ({:.1} dB)",
                results[1].1
            );
        }
    });
}
