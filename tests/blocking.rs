//! Adaptive 2^{3N} blocking on lavapipe: blocked renders against unblocked ones and the
//! reference, seams across mixed levels, lossless reduction, budgets at 50 % and 15 % of the raw
//! size (synthetic and, when present, the shared scans), and re-planning on a TF change.

mod common;

use common::{flat_like, output_dir, shared_data, u16_volume, with_gpu};
use glam::DVec3;
use std::sync::Arc;
use volslice::camera::Camera;
use volslice::config::*;
use volslice::metrics::{max_abs_diff, psnr};
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::scene::{Mode, Scene, View};
use volslice::transfer::TransferFunction;
use volslice::vk::Gpu;
use volslice::volume::{self, synthetic, LoadOptions, ScalarType, Volume, VoxelData};

fn view_of(volume: &Volume, tf: TransferFunction, size: u32, direction: [f64; 3]) -> View {
    let scene = Scene {
        tf,
        image: [size, size],
        step_voxels: 1.0,
        ..Scene::default()
    };
    let mut view = scene.view(volume);
    let framing = Camera::framing(volume.extent(), size, size);
    view.camera.eye = DVec3::from(direction).normalize() * framing.eye.length();
    view.camera.up = DVec3::Z;
    view
}

fn options(mode: Mode, block_log2: Option<u32>) -> RenderConfig {
    RenderConfig {
        mode,
        units: block_log2.map_or(Units::Whole, Units::blocks),
        ..RenderConfig::default()
    }
}

fn draw(
    gpu: &Arc<Gpu>,
    volume: &Volume,
    view: &View,
    opts: RenderConfig,
) -> (image::RgbImage, volslice::render::BlockSummary) {
    let mut r = SliceRenderer::new(gpu, volume, view, opts).unwrap();
    r.render(view).unwrap();
    (r.read_back(view.background).unwrap(), r.block_summary())
}

const MODES: [Mode; 2] = [Mode::ImageAligned, Mode::ObjectAligned];

#[test]
fn with_room_for_everything_blocked_renders_equal_unblocked() {
    with_gpu(512 << 20, |gpu| {
        for (spec, tf) in [("marschner-lobb:64", "ramp"), ("shepp-logan:64", "phantom")] {
            let volume = synthetic::from_spec(spec).unwrap();
            let view = view_of(
                &volume,
                TransferFunction::preset(tf).unwrap(),
                160,
                [0.6, -0.8, 0.5],
            );
            for mode in MODES {
                let (whole, _) = draw(gpu, &volume, &view, options(mode, None));
                let (blocked, summary) = draw(gpu, &volume, &view, options(mode, Some(4)));
                let db = psnr(&blocked, &whole);
                println!(
                    "{spec} {mode:?} 16³ blocks {:?}: {db:.2} dB against unblocked",
                    summary.per_level
                );
                // Two blank images would agree perfectly.
                assert!(
                    volslice::metrics::mean_brightness(&whole) > 5.0,
                    "{spec} {mode:?}: a blank image"
                );
                assert!(
                    db >= 50.0,
                    "{spec} {mode:?}: blocked vs unblocked {db:.2} dB"
                );
            }
        }
    });
}

/// Sparse ±1/65535 noise in blocks whose index sum is odd: their error keeps them at full
/// resolution while the clean blocks drop, so levels mix block by block.
fn checker_noise(i: usize, j: usize, k: usize) -> u16 {
    ((i / 16 + j / 16 + k / 16) % 2 == 1 && (i * 7 + j * 13 + k * 3).is_multiple_of(5)) as u16
}

/// Where neighbours sit at different levels there is no crack or step: the mixed-level render
/// equals the same blocks at full resolution. Against the single-block render, the only
/// differences are pixels on slice edges that lie on the box's faces, where a blocked slice's
/// edge is split into pieces whose sub-pixel snapping can flip one pixel's coverage: they are
/// few, and bounded here.
#[test]
fn no_seams_across_mixed_levels_for_ramp_and_constant_fields() {
    let dims = [61, 50, 37];
    let tf = TransferFunction::new(vec![[0.0, 0.2, 0.4, 0.9, 0.02], [1.0, 1.0, 0.8, 0.3, 0.08]])
        .unwrap();
    let fields: [(&str, Volume); 2] = [
        // Linear, so every interior block is exact at level 0; the partial blocks at the far faces
        // read clamped samples past the volume and stay finer.
        (
            "ramp",
            u16_volume(dims, |i, j, k| (5000 + 400 * i + 300 * j + 200 * k) as u16),
        ),
        (
            "constant",
            u16_volume(dims, |i, j, k| {
                if (i, j, k) == (0, 0, 0) {
                    0
                } else {
                    30000 + checker_noise(i, j, k)
                }
            }),
        ),
    ];
    with_gpu(256 << 20, |gpu| {
        for (name, volume) in fields {
            for mode in MODES {
                let mut view = view_of(&volume, tf.clone(), 144, [0.7, -0.5, 0.45]);
                view.range = (0.0, 65535.0);
                let (whole, _) = draw(gpu, &volume, &view, options(mode, None));
                let full = RenderConfig {
                    units: Units::Blocks3n {
                        log2: 4,
                        decimate: false,
                    },
                    ..options(mode, Some(4))
                };
                let (same_blocks, _) = draw(gpu, &volume, &view, full);
                let (mixed, summary) = draw(gpu, &volume, &view, options(mode, Some(4)));
                let levels_used = summary.per_level.iter().filter(|&&n| n > 0).count();
                let seam = max_abs_diff(&mixed, &same_blocks);
                let edge_pixels = mixed
                    .pixels()
                    .zip(whole.pixels())
                    .filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 2))
                    .count();
                let db = psnr(&mixed, &whole);
                println!("{name} {mode:?}: levels {:?}; mixed vs full-resolution blocks {seam}/255; vs unblocked {db:.1} dB, {edge_pixels} px > 2/255", summary.per_level);
                mixed
                    .save(output_dir().join(format!("seam_{name}_{mode:?}.png")))
                    .unwrap();
                assert!(
                    levels_used >= 2,
                    "{name}: the plan should mix levels: {:?}",
                    summary.per_level
                );
                assert!(
                    seam <= 2,
                    "{name} {mode:?}: mixing levels changed a pixel by {seam}/255"
                );
                assert!(db >= 50.0, "{name} {mode:?}: {db:.1} dB against unblocked");
                assert!(
                    edge_pixels <= 144 * 144 / 1000,
                    "{name} {mode:?}: {edge_pixels} pixels differ from unblocked"
                );
            }
        }
    });
}

#[test]
fn large_constant_regions_reduce_exactly_losslessly() {
    // Constant everywhere but a detailed ball in the middle.
    let volume = u16_volume([80, 72, 64], |i, j, k| {
        let (x, y, z) = (i as f64 - 40.0, j as f64 - 36.0, k as f64 - 32.0);
        let r = (x * x + y * y + z * z).sqrt();
        if r < 14.0 {
            (20000.0 + 9000.0 * (x * 0.9).sin() * (y * 0.7).cos()) as u16
        } else {
            12000
        }
    });
    let tf = TransferFunction::preset("grayscale").unwrap();
    with_gpu(256 << 20, |gpu| {
        for mode in MODES {
            let view = view_of(&volume, tf.clone(), 128, [0.5, -1.0, 0.4]);
            let (whole, _) = draw(gpu, &volume, &view, options(mode, None));
            let mut r = SliceRenderer::new(gpu, &volume, &view, options(mode, Some(4))).unwrap();
            r.render(&view).unwrap();
            let blocked = r.read_back(view.background).unwrap();
            let summary = r.block_summary();
            let full: usize = summary.per_level.iter().sum();
            println!(
                "{mode:?}: levels {:?}, plan error {}, {} of {} blocks at full resolution",
                summary.per_level, summary.rms_error, summary.per_level[4], full
            );
            assert_eq!(
                summary.rms_error, 0.0,
                "only lossless reductions at this budget"
            );
            assert!(
                summary.per_level[0] > full / 2,
                "most blocks are constant and go to level 0: {:?}",
                summary.per_level
            );
            let diff = max_abs_diff(&blocked, &whole);
            assert!(
                diff <= 1,
                "{mode:?}: lossless blocking changed the image by {diff}/255"
            );
        }
    });
}

/// The budget for a fraction of the raw voxel bytes: that much for the blocks, plus what the
/// renderer holds besides them (target, LUT, geometry, staging) as its plan counts it.
fn budget_for(volume: &Volume, view: &View, mode: Mode, block_log2: u32, fraction: f64) -> u64 {
    let fixed = with_gpu(4 << 30, |gpu| {
        SliceRenderer::new(gpu, volume, view, options(mode, Some(block_log2)))
            .unwrap()
            .plan()
            .fixed
            .total()
    });
    fixed + (fraction * volume.bytes() as f64) as u64
}

struct Case {
    label: String,
    volume: Volume,
    tf: TransferFunction,
}

fn budget_cases() -> Vec<Case> {
    let mut cases = vec![
        Case {
            label: "marschner-lobb:96".into(),
            volume: synthetic::from_spec("marschner-lobb:96").unwrap(),
            tf: TransferFunction::preset("ramp").unwrap(),
        },
        Case {
            label: "shepp-logan:96".into(),
            volume: synthetic::from_spec("shepp-logan:96").unwrap(),
            tf: TransferFunction::preset("phantom").unwrap(),
        },
    ];
    match shared_data() {
        Some(dir) => {
            for (file, tf) in [
                ("ct_head_invesalius.nrrd", "ct-bone"),
                ("mri_mni152_2009a_t1.nrrd", "mri"),
                ("mri_colin27_hires.nrrd", "mri"),
                ("mri_macaque_inia19_t1.nrrd", "mri"),
            ] {
                let volume =
                    volume::load(dir.join(file).to_str().unwrap(), &LoadOptions::default())
                        .unwrap();
                cases.push(Case {
                    label: file.into(),
                    volume,
                    tf: TransferFunction::preset(tf).unwrap(),
                });
            }
        }
        None => eprintln!("skipped the shared scans: ../shared/data is not present"),
    }
    cases
}

/// Floors in dB against the CPU reference (128², GPU step 1 voxel, reference step 0.25), 1 dB
/// under what lavapipe measured on 2026-12-16, for (image-aligned 50 %, 15 %, object-aligned
/// 50 %, 15 %): Marschner–Lobb 34.52, 31.40, 32.09, 28.98; the phantom 26.61, 21.29, 21.85,
/// 18.05; the CT 24.15, 22.00, 23.81, 19.23; MNI152 45.12, 36.46, 37.19, 29.98; Colin 27 39.88,
/// 33.27, 33.91, 27.63; the macaque 64.67, 55.84, 56.22, 48.78. The phantom and the CT have hard
/// edges that slices at one voxel render coarsely even at full resolution.
fn floors(label: &str, mode: Mode, fraction: f64) -> f64 {
    let table = [
        ("marschner", [33.5, 30.4, 31.0, 27.9]),
        ("shepp", [25.6, 20.2, 20.8, 17.0]),
        ("ct_head", [23.1, 21.0, 22.8, 18.2]),
        ("mri_mni152", [44.1, 35.4, 36.1, 28.9]),
        ("mri_colin27", [38.8, 32.2, 32.9, 26.6]),
        ("mri_macaque", [63.6, 54.8, 55.2, 47.7]),
    ];
    let row = table
        .iter()
        .find(|(prefix, _)| label.starts_with(prefix))
        .map(|(_, r)| r)
        .expect("a floor for every case");
    let column = match mode {
        Mode::ImageAligned => 0,
        Mode::ObjectAligned => 2,
    } + usize::from(fraction < 0.3);
    row[column]
}

#[test]
fn budgets_of_50_and_15_percent_hold_and_keep_quality() {
    for case in budget_cases() {
        let view = view_of(&case.volume, case.tf.clone(), 128, [0.45, 1.0, 0.35]);
        let truth = reference::render(&case.volume, &view, 0.25);
        // The blank guard: a render must beat the flat image of the reference's mean colour,
        // which a black or half-bright image would not.
        let flat = flat_like(&truth);
        let flat_db = psnr(&flat, &truth);
        for mode in MODES {
            for fraction in [0.5, 0.15] {
                let floor = floors(&case.label, mode, fraction);
                let budget = budget_for(&case.volume, &view, mode, 5, fraction);
                with_gpu(budget, |gpu| {
                    let mut r =
                        SliceRenderer::new(gpu, &case.volume, &view, options(mode, Some(5)))
                            .unwrap();
                    r.render(&view).unwrap();
                    let image = r.read_back(view.background).unwrap();
                    let stats = gpu.memory_stats();
                    let summary = r.block_summary();
                    let db = psnr(&image, &truth);
                    println!(
                        "{} {mode:?} {:.0}%: budget {budget}, peak {}, reserved peak {}, blocks {} B, levels {:?} ({} empty), {db:.2} dB",
                        case.label, fraction * 100.0, stats.peak, stats.allocator_reserved_peak, summary.resident_bytes, summary.per_level, summary.empty
                    );
                    assert!(
                        stats.peak <= budget && stats.allocator_reserved_peak <= budget,
                        "over budget"
                    );
                    assert!(
                        db >= floor,
                        "{} {mode:?} at {fraction}: {db:.2} dB < {floor}",
                        case.label
                    );
                    assert!(
                        db > flat_db + 1.0,
                        "{} {mode:?} at {fraction}: {db:.2} dB, a flat image scores {flat_db:.2}",
                        case.label
                    );
                });
            }
        }
    }
}

/// A TF change re-plans: blocks that became empty are freed and not drawn; with room for
/// everything only they and the neighbours whose shared faces they constrained are uploaded
/// again, and under a tight budget their bytes go to the blocks that remain. Either way the
/// image equals a renderer made for the new TF from scratch, and the budget holds throughout.
#[test]
fn a_tf_change_replans_and_uploads_only_what_changed() {
    let volume = synthetic::from_spec("shepp-logan:96").unwrap();
    let everything = TransferFunction::preset("phantom").unwrap();
    // Only the skull (v ≈ 1) stays visible: brain and features become empty space.
    let skull_only = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.6, 0.0, 0.0, 0.0, 0.0],
        [1.0, 1.0, 1.0, 0.9, 0.3],
    ])
    .unwrap();
    let view = view_of(&volume, everything.clone(), 128, [0.4, 1.0, 0.3]);
    let mut view2 = view.clone();
    view2.tf = skull_only;
    for mode in MODES {
        for (fraction, roomy) in [(4.0, true), (0.5, false)] {
            let budget = budget_for(&volume, &view, mode, 4, fraction);
            with_gpu(budget, |gpu| {
                let mut r =
                    SliceRenderer::new(gpu, &volume, &view, options(mode, Some(4))).unwrap();
                let before = r.block_summary();
                let uploaded = r.set_transfer_function(&volume, &view2).unwrap();
                let after = r.block_summary();
                r.render(&view2).unwrap();
                let image = r.read_back(view2.background).unwrap();
                let stats = gpu.memory_stats();
                let resident: usize = after.per_level.iter().sum();
                println!(
                    "{mode:?} budget {budget}: empty {} → {}, levels {:?} → {:?}, uploaded {uploaded} of {resident}",
                    before.empty, after.empty, before.per_level, after.per_level
                );
                assert!(
                    after.empty > before.empty,
                    "the skull-only TF empties the interior blocks"
                );
                if roomy {
                    assert!(
                        uploaded > 0 && uploaded < resident,
                        "only changed blocks are uploaded ({uploaded} of {resident})"
                    );
                } else {
                    let mean_level = |s: &volslice::render::BlockSummary| {
                        s.per_level
                            .iter()
                            .enumerate()
                            .map(|(l, n)| l * n)
                            .sum::<usize>() as f64
                            / s.per_level.iter().sum::<usize>() as f64
                    };
                    assert!(
                        mean_level(&after) > mean_level(&before),
                        "freed bytes go to the remaining blocks"
                    );
                }
                assert!(
                    stats.peak <= budget && stats.allocator_reserved_peak <= budget,
                    "over budget during the re-plan"
                );
                drop(r);
                let mut fresh =
                    SliceRenderer::new(gpu, &volume, &view2, options(mode, Some(4))).unwrap();
                fresh.render(&view2).unwrap();
                let expected = fresh.read_back(view2.background).unwrap();
                assert_eq!(
                    max_abs_diff(&image, &expected),
                    0,
                    "{mode:?}: re-planned image differs from a fresh one"
                );
            });
        }
    }
}

/// Noisy air (as in CT, about −1000 HU ± noise) is empty space when the TF makes it transparent.
#[test]
fn noisy_air_is_empty_space() {
    let dims = [96, 96, 64];
    let mut data = Vec::new();
    let mut seed = 12345u32;
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
                let noise = (seed >> 24) as i16 - 128; // ±128 HU
                let (x, y, z) = (i as f64 - 48.0, j as f64 - 48.0, k as f64 - 32.0);
                let inside = x * x + y * y + (z * 1.5).powi(2) < 30.0f64.powi(2);
                data.push(if inside {
                    900 + noise
                } else {
                    -1000 + noise / 4
                });
            }
        }
    }
    let volume = Volume::new(
        "noisy ct",
        dims,
        [1.0; 3],
        VoxelData::I16(data.into()),
        ScalarType::I16,
    )
    .unwrap();
    let mut view = view_of(
        &volume,
        TransferFunction::preset("ct-bone").unwrap(),
        96,
        [0.3, 1.0, 0.4],
    );
    view.range = (-1024.0, 3000.0);
    with_gpu(256 << 20, |gpu| {
        let r =
            SliceRenderer::new(gpu, &volume, &view, options(Mode::ImageAligned, Some(4))).unwrap();
        let summary = r.block_summary();
        println!("{} of {} blocks empty", summary.empty, summary.blocks);
        // The corners of the grid hold only air: at least the 8 corner blocks, in practice far more.
        assert!(
            summary.empty >= summary.blocks / 4,
            "noisy air should be empty: {summary:?}"
        );
    });
    // The shared CT's air is noisy too: with ct-bone, its air blocks are empty.
    if let Some(dir) = shared_data() {
        let ct = volume::load(
            dir.join("ct_head_invesalius.nrrd").to_str().unwrap(),
            &LoadOptions::default(),
        )
        .unwrap();
        let view = view_of(
            &ct,
            TransferFunction::preset("ct-bone").unwrap(),
            96,
            [0.3, 1.0, 0.4],
        );
        with_gpu(256 << 20, |gpu| {
            let r =
                SliceRenderer::new(gpu, &ct, &view, options(Mode::ImageAligned, Some(5))).unwrap();
            let s = r.block_summary();
            println!(
                "ct_head_invesalius: {} of {} 32³ blocks empty under ct-bone",
                s.empty, s.blocks
            );
            assert!(
                s.empty >= 60,
                "the CT's air (manifest: 80 of 256 blocks below 5 % of the range) should be empty"
            );
        });
    } else {
        eprintln!("skipped the shared CT: ../shared/data is not present");
    }
}

/// A frame whose slices outgrow the (capped) vertex buffer is drawn in several passes, in the
/// same back-to-front order: the image is exactly the single-pass one, and the geometry the
/// ledger holds stays at the cap.
#[test]
fn frames_split_into_passes_when_geometry_is_capped() {
    let volume = synthetic::from_spec("marschner-lobb:64").unwrap();
    let view = view_of(
        &volume,
        TransferFunction::preset("ramp").unwrap(),
        128,
        [0.6, -0.8, 0.5],
    );
    with_gpu(256 << 20, |gpu| {
        // Slices in both modes (64 KiB holds a fraction of them), and marched blocks, whose
        // records are fewer (2 KiB holds about 20).
        let cases = [
            (Mode::ObjectAligned, false, 64 << 10),
            (Mode::ImageAligned, false, 64 << 10),
            (Mode::ImageAligned, true, 2 << 10),
        ];
        for (mode, marched, cap) in cases {
            let base = RenderConfig {
                drawing: if marched {
                    Drawing::Marched
                } else {
                    Drawing::Slices
                },
                ..options(mode, Some(4))
            };
            let mut one = SliceRenderer::new(gpu, &volume, &view, base).unwrap();
            let single = one.render(&view).unwrap();
            let expected = one.read_back(view.background).unwrap();
            drop(one);
            let capped = RenderConfig {
                max_geometry_bytes: cap,
                ..base
            };
            let mut many = SliceRenderer::new(gpu, &volume, &view, capped).unwrap();
            let split = many.render(&view).unwrap();
            let image = many.read_back(view.background).unwrap();
            let geometry = gpu
                .memory_stats()
                .by_category
                .iter()
                .find(|(c, _)| *c == volslice::residency::Category::Geometry)
                .unwrap()
                .1;
            println!(
                "{mode:?} marched {marched}: {} pass(es) uncapped, {} capped at {cap} B (geometry held {geometry} B)",
                single.passes, split.passes
            );
            assert_eq!(single.passes, 1);
            assert!(split.passes > 1, "a {cap} B cap must split the frame");
            assert!(geometry <= cap + (16 << 10));
            assert_eq!(
                max_abs_diff(&image, &expected),
                0,
                "{mode:?}: splitting into passes changed the image"
            );
        }
    });
}

/// A plan that needs more block images than the device allows allocations (4096 on many GPUs)
/// moves to a larger block size before anything is allocated. Simulated here with a limit.
#[test]
fn too_many_block_images_move_to_larger_blocks() {
    use volslice::vk::GpuDesc;
    let volume = synthetic::from_spec("marschner-lobb:128").unwrap();
    let view = view_of(
        &volume,
        TransferFunction::preset("ramp").unwrap(),
        64,
        [0.6, -0.8, 0.5],
    );
    let desc = GpuDesc {
        validation: true,
        device: None,
        budget: 256 << 20,
        allocation_limit: Some(600),
        window: None,
        faults: Default::default(),
    };
    common::with_gpu_desc(desc, |gpu| {
        // 8³ blocks: 16³ = 4096 images, over the limit; 16³ blocks: 512, under it.
        let mut r =
            SliceRenderer::new(gpu, &volume, &view, options(Mode::ImageAligned, Some(3))).unwrap();
        r.render(&view).unwrap();
        let s = r.block_summary();
        assert_eq!(s.block_size, Some(16), "{s:?}");
        assert!(s.resident_images <= 600);
    });
}

/// The budget changes in place (the viewer's [ and ]): a re-plan that uploads only what
/// changed, whose image equals a renderer made at the new budget; a lower budget applies once
/// what no longer fits is freed, and nothing allocated after passes it.
#[test]
fn the_budget_changes_live_without_a_new_renderer() {
    let volume = synthetic::from_spec("shepp-logan:96").unwrap();
    let view = view_of(
        &volume,
        TransferFunction::preset("phantom").unwrap(),
        112,
        [0.4, 1.0, 0.3],
    );
    let tight = budget_for(&volume, &view, Mode::ImageAligned, 4, 0.6);
    let roomy = budget_for(&volume, &view, Mode::ImageAligned, 4, 0.66);
    with_gpu(tight, |gpu| {
        let mut r =
            SliceRenderer::new(gpu, &volume, &view, options(Mode::ImageAligned, Some(4))).unwrap();
        let before = r.block_summary();
        let up = r.set_budget(&volume, &view, roomy).unwrap();
        let raised = r.block_summary();
        r.render(&view).unwrap();
        let raised_image = r.read_back(view.background).unwrap();
        let down = r.set_budget(&volume, &view, tight).unwrap();
        let stats = gpu.memory_stats();
        r.render(&view).unwrap();
        let lowered_image = r.read_back(view.background).unwrap();
        let after = gpu.memory_stats();
        println!("levels {:?} → {:?} ({up} uploaded) → back ({down} uploaded); peak after lowering {} ≤ {tight}", before.per_level, raised.per_level, after.peak);
        let resident: usize = raised.per_level.iter().sum();
        assert!(
            up > 0 && up < resident,
            "raising uploads only the blocks that changed ({up} of {resident})"
        );
        assert_eq!(stats.budget, tight);
        assert!(
            after.peak <= tight && after.allocator_reserved <= tight,
            "nothing after the change passes the lower budget"
        );
        drop(r);
        for (budget, image) in [(roomy, raised_image), (tight, lowered_image)] {
            assert!(gpu.set_budget(budget));
            let mut fresh =
                SliceRenderer::new(gpu, &volume, &view, options(Mode::ImageAligned, Some(4)))
                    .unwrap();
            fresh.render(&view).unwrap();
            assert_eq!(
                max_abs_diff(&fresh.read_back(view.background).unwrap(), &image),
                0,
                "re-planned at {budget} differs from fresh"
            );
        }
    });
}

/// Block outlines (the viewer's B) draw over the slices and go away without a trace.
#[test]
fn block_outlines_toggle() {
    let volume = synthetic::from_spec("marschner-lobb:64").unwrap();
    let view = view_of(
        &volume,
        TransferFunction::preset("ramp").unwrap(),
        128,
        [0.6, -0.8, 0.5],
    );
    with_gpu(256 << 20, |gpu| {
        for mode in MODES {
            let mut r = SliceRenderer::new(gpu, &volume, &view, options(mode, Some(4))).unwrap();
            r.render(&view).unwrap();
            let plain = r.read_back(view.background).unwrap();
            r.set_outlines(true).unwrap();
            r.render(&view).unwrap();
            let outlined = r.read_back(view.background).unwrap();
            r.set_outlines(false).unwrap();
            r.render(&view).unwrap();
            let again = r.read_back(view.background).unwrap();
            let changed = plain
                .pixels()
                .zip(outlined.pixels())
                .filter(|(a, b)| a != b)
                .count();
            assert!(
                changed > 500,
                "{mode:?}: outlines changed only {changed} pixels"
            );
            assert_eq!(max_abs_diff(&plain, &again), 0);
        }
    });
}
