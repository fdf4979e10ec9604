//! The paper's 2^{2N} option for object-aligned mode (`--blocking 2n`) on lavapipe: with room
//! for everything it renders as 3D blocks do; mixed tile levels leave no seam; constant regions
//! reduce losslessly; budgets of 50 % and 15 % hold, with quality floors; a TF change re-plans.

mod common;

use common::{u16_volume, with_gpu};
use glam::DVec3;
use std::sync::Arc;
use volslice::camera::Camera;
use volslice::config::*;
use volslice::metrics::{max_abs_diff, psnr};
use volslice::reference;
use volslice::render::{BlockSummary, SliceRenderer};
use volslice::scene::{Mode, Scene, View};
use volslice::transfer::TransferFunction;
use volslice::vk::Gpu;
use volslice::volume::{synthetic, Volume};

fn view_of(volume: &Volume, tf: &str, size: u32) -> View {
    let scene = Scene {
        tf: TransferFunction::preset(tf).unwrap(),
        image: [size, size],
        ..Scene::default()
    };
    let mut view = scene.view(volume);
    let framing = Camera::framing(volume.extent(), size, size);
    view.camera.eye = DVec3::new(0.6, -0.8, 0.5).normalize() * framing.eye.length();
    view
}

fn tiles(log2: u32) -> RenderConfig {
    RenderConfig {
        mode: Mode::ObjectAligned,
        units: Units::Tiles2n {
            log2,
            decimate: true,
        },
        drawing: Drawing::Slices,
        ..RenderConfig::default()
    }
}

fn draw(
    gpu: &Arc<Gpu>,
    volume: &Volume,
    view: &View,
    options: RenderConfig,
) -> (image::RgbImage, BlockSummary) {
    let mut r = SliceRenderer::new(gpu, volume, view, options).unwrap();
    r.render(view).unwrap();
    (r.read_back(view.background).unwrap(), r.block_summary())
}

#[test]
fn with_room_for_everything_tiles_render_as_blocks_do() {
    with_gpu(512 << 20, |gpu| {
        for (spec, tf) in [("marschner-lobb:64", "ramp"), ("shepp-logan:64", "phantom")] {
            let volume = synthetic::from_spec(spec).unwrap();
            let view = view_of(&volume, tf, 160);
            let (blocks, _) = draw(
                gpu,
                &volume,
                &view,
                RenderConfig {
                    mode: Mode::ObjectAligned,
                    units: Units::Whole,
                    ..RenderConfig::default()
                },
            );
            let (tiled, s) = draw(
                gpu,
                &volume,
                &view,
                RenderConfig {
                    units: Units::Tiles2n {
                        log2: 4,
                        decimate: false,
                    },
                    ..tiles(4)
                },
            );
            let db = psnr(&tiled, &blocks);
            println!(
                "{spec}: 2^2N tiles {:?} in {} images vs unblocked: {db:.2} dB",
                s.per_level, s.resident_images
            );
            // Two blank images would agree perfectly.
            assert!(
                volslice::metrics::mean_brightness(&blocks) > 5.0,
                "{spec}: a blank image"
            );
            assert!(db >= 50.0, "{spec}: {db:.2} dB");
        }
    });
}

#[test]
fn no_seams_across_mixed_tile_levels_and_constant_regions_are_lossless() {
    let tf = TransferFunction::new(vec![[0.0, 0.2, 0.4, 0.9, 0.02], [1.0, 1.0, 0.8, 0.3, 0.08]])
        .unwrap();
    // A ramp: interior tiles are exact at level 0, the partial ones at the far faces are not.
    let ramp = u16_volume([61, 50, 37], |i, j, k| {
        (5000 + 400 * i + 300 * j + 200 * k) as u16
    });
    // Constant but for a detailed ball: most tiles go to level 0 for free.
    let ball = u16_volume([64, 56, 48], |i, j, k| {
        let (x, y, z) = (i as f64 - 32.0, j as f64 - 28.0, k as f64 - 24.0);
        if (x * x + y * y + z * z).sqrt() < 10.0 {
            (20000.0 + 9000.0 * (x * 0.9).sin() * (y * 0.7).cos()) as u16
        } else {
            12000
        }
    });
    with_gpu(256 << 20, |gpu| {
        for (name, volume) in [("ramp", &ramp), ("ball", &ball)] {
            let mut view = view_of(volume, "grayscale", 144);
            view.tf = tf.clone();
            view.range = (0.0, 65535.0);
            let (full, _) = draw(
                gpu,
                volume,
                &view,
                RenderConfig {
                    units: Units::Tiles2n {
                        log2: 4,
                        decimate: false,
                    },
                    ..tiles(4)
                },
            );
            let (mixed, s) = draw(gpu, volume, &view, tiles(4));
            let diff = max_abs_diff(&mixed, &full);
            println!("{name}: tiles per level {:?} ({} images), mixed vs full-resolution tiles {diff}/255, rms {}", s.per_level, s.resident_images, s.rms_error);
            assert!(
                s.per_level.iter().filter(|&&n| n > 0).count() >= 2,
                "{name}: levels should mix"
            );
            assert_eq!(
                s.rms_error, 0.0,
                "{name}: only lossless reductions with room to spare"
            );
            assert!(
                diff <= 2,
                "{name}: mixing tile levels changed a pixel by {diff}/255"
            );
        }
    });
}

/// Every slice of every stack keeps at least a 2×2 tile per column (and lavapipe pads each
/// tile row to 64 bytes), so 2^{2N} cannot go as low as 3D blocks: budgets here are 50 % and
/// 40 % of the raw size, with 64-voxel tiles (the coarsest plan of Marschner–Lobb 96³ is 33 %).
#[test]
fn budgets_hold_with_tiles() {
    // Floors about 1 dB under lavapipe's measurement (128², against the reference at step 0.25):
    // Marschner–Lobb 32.02 / 30.77 dB, phantom 21.21 / 20.81 dB.
    for (spec, tf, floors) in [
        ("marschner-lobb:96", "ramp", [31.0, 29.7]),
        ("shepp-logan:96", "phantom", [20.2, 19.8]),
    ] {
        let volume = synthetic::from_spec(spec).unwrap();
        let view = view_of(&volume, tf, 128);
        let truth = reference::render(&volume, &view, 0.25);
        let fixed = with_gpu(4 << 30, |gpu| {
            SliceRenderer::new(gpu, &volume, &view, tiles(6))
                .unwrap()
                .block_summary()
                .fixed_bytes
        });
        for (fraction, floor) in [(0.5, floors[0]), (0.4, floors[1])] {
            let budget = fixed + (fraction * volume.bytes() as f64) as u64;
            with_gpu(budget, |gpu| {
                let (image, s) = draw(gpu, &volume, &view, tiles(6));
                let stats = gpu.memory_stats();
                let db = psnr(&image, &truth);
                println!("{spec} {:.0}%: budget {budget}, peak {}, tiles {} B in {} images, per level {:?}, {db:.2} dB", fraction * 100.0, stats.peak, s.resident_bytes, s.resident_images, s.per_level);
                assert!(
                    stats.peak <= budget && stats.allocator_reserved_peak <= budget,
                    "over budget"
                );
                let label = format!("{spec} at {fraction}");
                common::assert_psnr_floor(&label, &image, &truth, [0; 3], floor);
            });
        }
    }
}

#[test]
fn a_tf_change_replans_the_tiles() {
    let volume = synthetic::from_spec("shepp-logan:64").unwrap();
    let view = view_of(&volume, "phantom", 112);
    let mut skull = view.clone();
    skull.tf = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.6, 0.0, 0.0, 0.0, 0.0],
        [1.0, 1.0, 1.0, 0.9, 0.3],
    ])
    .unwrap();
    with_gpu(512 << 20, |gpu| {
        // A budget that lowers tiles, so that the bytes the new TF frees raise others.
        let full = draw(gpu, &volume, &view, tiles(4)).1;
        assert!(gpu.set_budget(full.fixed_bytes + full.resident_bytes * 6 / 10));
        let mut r = SliceRenderer::new(gpu, &volume, &view, tiles(4)).unwrap();
        let before = r.block_summary();
        let uploaded = r.set_transfer_function(&volume, &skull).unwrap();
        let after = r.block_summary();
        r.render(&skull).unwrap();
        let image = r.read_back(skull.background).unwrap();
        println!(
            "tiles empty {} → {}, images {} → {}, uploaded {uploaded}",
            before.empty, after.empty, before.resident_images, after.resident_images
        );
        assert!(after.empty > before.empty);
        assert!(
            uploaded > 0 && uploaded < after.resident_images,
            "only changed tile images are uploaded, and some did change: {uploaded} of {}",
            after.resident_images
        );
        drop(r);
        let (expected, _) = draw(gpu, &volume, &skull, tiles(4));
        assert_eq!(max_abs_diff(&image, &expected), 0);
    });
}
