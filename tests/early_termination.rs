//! Early termination, sliced and marched: front-to-back compositing with a depth mask marked every few
//! slices where the accumulated opacity passed the threshold. At 0.99 the image stays within the
//! bound the threshold implies; at a very low threshold later slices must visibly be rejected,
//! which proves the mask is written and tested; and the fragments shaded (samples past the depth
//! test, from occlusion queries) must fall, which proves the saving. (lavapipe's
//! fragment-invocation statistic counts fragments before the early depth test, so it cannot.)

mod common;

use common::with_gpu;
use glam::DVec3;
use volslice::camera::Camera;
use volslice::config::*;
use volslice::metrics::{max_abs_diff, psnr};
use volslice::render::SliceRenderer;
use volslice::scene::{Mode, Scene};
use volslice::transfer::TransferFunction;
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
        for (mode, drawing) in [
            (Mode::ImageAligned, Drawing::Slices),
            (Mode::ObjectAligned, Drawing::Slices),
            (Mode::ImageAligned, Drawing::Marched),
            (Mode::ObjectAligned, Drawing::Marched),
        ] {
            let plain = RenderConfig {
                mode,
                drawing,
                compositing: Compositing::FrontToBack { early: None },
                ..RenderConfig::default()
            };
            let mut r = SliceRenderer::new(gpu, &volume, &view, plain).unwrap();
            let full = r.render(&view).unwrap();
            let expected = r.read_back(view.background).unwrap();
            drop(r);
            let all = full
                .fragments_shaded
                .expect("occlusion queries are core Vulkan");
            let mut results = Vec::new();
            // The share of fragments still shaded may be at most 5 points over lavapipe's
            // measurement: sliced 37.9 % at 0.99 and 14.8 % at 0.05 image-aligned, 37.1 % and
            // 12.7 % object-aligned; marched 55.6 % and 45.1 %, 55.8 % and 45.3 % (one fragment
            // per block and pixel, so the mask saves less of a smaller count).
            let shares = match drawing {
                Drawing::Slices => [0.43, 0.20],
                Drawing::Marched => [0.61, 0.51],
                Drawing::SinglePass => unreachable!("the single pass has no mask to test"),
            };
            for (threshold, share) in [(0.99f32, shares[0]), (0.05, shares[1])] {
                let early = RenderConfig {
                    compositing: Compositing::early(threshold, true),
                    ..plain
                };
                let mut r = SliceRenderer::new(gpu, &volume, &view, early).unwrap();
                let stats = r.render(&view).unwrap();
                let image = r.read_back(view.background).unwrap();
                let diff = max_abs_diff(&image, &expected);
                let db = psnr(&image, &expected);
                let shaded = stats
                    .fragments_shaded
                    .expect("occlusion queries are core Vulkan");
                println!("{mode:?} {drawing:?} threshold {threshold}: {} passes, {shaded} of {all} fragments shaded, max difference {diff}/255, {db:.1} dB", stats.passes);
                assert!(
                    (shaded as f64) < share * all as f64,
                    "{mode:?}: at {threshold} {shaded} of {all} fragments were still shaded"
                );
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

/// Block occlusion culling: with an opaque TF, blocks behind the saturated front are found by
/// the box queries and never drawn, and the image stays within the early-termination bound of
/// the plain front-to-back render; with a faint TF nothing saturates, so only blocks off the
/// image may be culled, the image is exactly the one without culling, and the waves grow.
#[test]
fn occlusion_culling_skips_blocks_behind_opaque_pixels() {
    let volume = synthetic::from_spec("marschner-lobb:96").unwrap();
    let opaque = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.3, 0.9, 0.6, 0.3, 0.6],
        [1.0, 1.0, 1.0, 1.0, 0.9],
    ])
    .unwrap();
    let faint =
        TransferFunction::new(vec![[0.0, 0.2, 0.4, 0.8, 0.0], [1.0, 1.0, 1.0, 1.0, 0.01]]).unwrap();
    with_gpu(256 << 20, |gpu| {
        for (name, tf) in [("opaque", opaque), ("faint", faint)] {
            let scene = Scene {
                tf,
                image: [160, 160],
                step_voxels: 1.0,
                ..Scene::default()
            };
            let mut view = scene.view(&volume);
            view.camera =
                Camera::at_magnification(DVec3::new(0.4, -0.8, 0.5), DVec3::Z, 1.0, 1.5, 160, 160);
            for (mode, marched) in [
                (Mode::ImageAligned, false),
                (Mode::ImageAligned, true),
                (Mode::ObjectAligned, false),
            ] {
                let plain = RenderConfig {
                    mode,
                    units: Units::blocks(4),
                    compositing: Compositing::FrontToBack { early: None },
                    drawing: if marched {
                        Drawing::Marched
                    } else {
                        Drawing::Slices
                    },
                    ..RenderConfig::default()
                };
                let mut r = SliceRenderer::new(gpu, &volume, &view, plain).unwrap();
                let full = r.render(&view).unwrap();
                let expected = r.read_back(view.background).unwrap();
                drop(r);
                let run = |culling: bool| {
                    let options = RenderConfig {
                        compositing: Compositing::early(0.99, culling),
                        ..plain
                    };
                    let mut r = SliceRenderer::new(gpu, &volume, &view, options).unwrap();
                    let stats = r.render(&view).unwrap();
                    (stats, r.read_back(view.background).unwrap())
                };
                let (unculled, unculled_image) = run(false);
                let (culled, culled_image) = run(true);
                let diff = max_abs_diff(&culled_image, &expected);
                println!(
                    "{name} {mode:?} marched {marched}: {} blocks drawn, {} occluded in {} waves; {} → {} slices; max difference {diff}/255 ({:.1} dB)",
                    culled.blocks_drawn,
                    culled.blocks_occluded,
                    culled.waves,
                    full.slices,
                    culled.slices,
                    psnr(&culled_image, &expected)
                );
                assert_eq!(unculled.blocks_occluded, 0);
                assert!(culled.waves > 1, "culling must draw in waves");
                assert_eq!(
                    culled.blocks_drawn + culled.blocks_occluded,
                    unculled.blocks_drawn,
                    "every block is either drawn or occluded"
                );
                assert!(
                    diff <= 3,
                    "{name} {mode:?}: culling changed a pixel by {diff}/255"
                );
                if name == "opaque" {
                    assert!(
                        culled.blocks_occluded * 5 >= unculled.blocks_drawn,
                        "{mode:?}: only {} of {} blocks culled behind an opaque front",
                        culled.blocks_occluded,
                        unculled.blocks_drawn
                    );
                    assert!(culled.slices < unculled.slices);
                } else {
                    // Nothing saturates: the only blocks culled are those whose boxes fall
                    // outside the image, so the image is the unculled one (to the bit with
                    // slices; marched blocks are split at the 8 slab planes only without
                    // culling, and sum those pieces in the target rather than in the shader:
                    // a rounding apart); and waves grow while almost nothing is opaque, so the
                    // frame takes fewer than the 8.
                    assert!(culled.waves < 8, "{mode:?}: {} waves", culled.waves);
                    assert!(culled.blocks_occluded * 20 <= unculled.blocks_drawn);
                    let rounding = u8::from(marched);
                    assert!(max_abs_diff(&culled_image, &unculled_image) <= rounding);
                }
            }
        }
    });
}
