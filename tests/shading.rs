//! Shaded volume rendering with gradient images (paper §5.2, eq. 13) on lavapipe: both modes
//! against the shaded CPU reference from three viewpoints, a light that moves without uploads,
//! and the budget with the gradient images counted.

mod common;

use common::{output_dir, with_gpu};
use glam::DVec3;
use volslice::camera::Camera;
use volslice::config::*;
use volslice::gradient::Shading;
use volslice::metrics::{mean_brightness, psnr};
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::residency::Category;
use volslice::scene::{Mode, Scene, View};
use volslice::transfer::TransferFunction;
use volslice::volume::{synthetic, Volume};

fn shaded_view(volume: &Volume, tf: &str, direction: [f64; 3], size: u32) -> View {
    let scene = Scene {
        tf: TransferFunction::preset(tf).unwrap(),
        image: [size, size],
        step_voxels: 0.5,
        shading: Some(Shading::default()),
        ..Scene::default()
    };
    let mut view = scene.view(volume);
    let framing = Camera::framing(volume.extent(), size, size);
    view.camera.eye = DVec3::from(direction).normalize() * framing.eye.length();
    view.camera.up = if direction[2].abs() > 0.9 {
        DVec3::Y
    } else {
        DVec3::Z
    };
    view
}

const MODES: [Mode; 2] = [Mode::ImageAligned, Mode::ObjectAligned];
const VIEWS: [(&str, [f64; 3]); 3] = [
    ("front", [0.2, 1.0, 0.15]),
    ("oblique", [0.7, -0.6, 0.5]),
    ("below", [0.2, 0.3, -1.0]),
];

/// Floors about 1 dB under lavapipe's measurement (144², step 0.5, reference at 0.1), shown
/// beside each.
fn floor(label: &str) -> f64 {
    const FLOORS: [(&str, f64); 12] = [
        ("marschner-lobb:64 front ImageAligned", 46.6), // 47.68
        ("marschner-lobb:64 front ObjectAligned", 41.5), // 42.55
        ("marschner-lobb:64 oblique ImageAligned", 46.0), // 47.03
        ("marschner-lobb:64 oblique ObjectAligned", 39.8), // 40.87
        ("marschner-lobb:64 below ImageAligned", 51.7), // 52.73
        ("marschner-lobb:64 below ObjectAligned", 51.2), // 52.29
        ("shepp-logan:64 front ImageAligned", 41.1),    // 42.19
        ("shepp-logan:64 front ObjectAligned", 40.7),   // 41.70
        ("shepp-logan:64 oblique ImageAligned", 40.0),  // 41.08
        ("shepp-logan:64 oblique ObjectAligned", 35.5), // 36.52
        ("shepp-logan:64 below ImageAligned", 39.6),    // 40.64
        ("shepp-logan:64 below ObjectAligned", 38.1),   // 39.18
    ];
    FLOORS
        .iter()
        .find(|(name, _)| *name == label)
        .unwrap_or_else(|| panic!("no floor for {label}"))
        .1
}

#[test]
fn shaded_renders_meet_the_shaded_reference() {
    with_gpu(512 << 20, |gpu| {
        for (spec, tf) in [("marschner-lobb:64", "band"), ("shepp-logan:64", "phantom")] {
            let volume = synthetic::from_spec(spec).unwrap();
            for (name, direction) in VIEWS {
                let view = shaded_view(&volume, tf, direction, 144);
                let truth = reference::render(&volume, &view, 0.1);
                let mut unshaded = view.clone();
                unshaded.shading.enabled = false;
                let plain = reference::render(&volume, &unshaded, 0.1);
                for mode in MODES {
                    let mut r = SliceRenderer::new(
                        gpu,
                        &volume,
                        &view,
                        RenderConfig {
                            mode,
                            ..Default::default()
                        },
                    )
                    .unwrap();
                    r.render(&view).unwrap();
                    let image = r.read_back(view.background).unwrap();
                    let db = psnr(&image, &truth);
                    let against_unshaded = psnr(&image, &plain);
                    println!("{spec} {name} {mode:?}: {db:.2} dB against the shaded reference, {against_unshaded:.2} dB against the unshaded one");
                    image
                        .save(output_dir().join(format!(
                            "shaded_{}_{name}_{mode:?}.png",
                            spec.replace(':', "_")
                        )))
                        .unwrap();
                    let label = format!("{spec} {name} {mode:?}");
                    common::assert_psnr_floor(&label, &image, &truth, [0; 3], floor(&label));
                    assert!(
                        db > against_unshaded + 3.0,
                        "{spec} {name} {mode:?}: shading must matter"
                    );
                    let held = gpu
                        .memory_stats()
                        .by_category
                        .iter()
                        .find(|(c, _)| *c == Category::Gradients)
                        .unwrap()
                        .1;
                    assert!(held > 0, "gradient images are resident");
                }
            }
        }
    });
}

#[test]
fn moving_the_light_changes_the_image_and_uploads_nothing() {
    let volume = synthetic::from_spec("marschner-lobb:48").unwrap();
    with_gpu(256 << 20, |gpu| {
        for mode in MODES {
            let mut view = shaded_view(&volume, "band", [0.6, 0.5, 0.6], 128);
            let mut r = SliceRenderer::new(
                gpu,
                &volume,
                &view,
                RenderConfig {
                    mode,
                    ..Default::default()
                },
            )
            .unwrap();
            r.render(&view).unwrap();
            let first = r.read_back(view.background).unwrap();
            let before = gpu.memory_stats();
            view.shading.light_dir = Some([-1.0, 0.2, 0.1]);
            view.shading.specular = 0.6;
            r.render(&view).unwrap();
            let after = gpu.memory_stats();
            let second = r.read_back(view.background).unwrap();
            assert_eq!(
                (before.held, before.allocations),
                (after.held, after.allocations),
                "{mode:?}: the ledger changed"
            );
            assert_eq!(
                before.peak, after.peak,
                "{mode:?}: something was allocated for the new light"
            );
            let db = psnr(&first, &second);
            println!(
                "{mode:?}: light moved, {db:.2} dB between the two frames, mean {:.2} → {:.2}",
                mean_brightness(&first),
                mean_brightness(&second)
            );
            assert!(
                db < 35.0,
                "{mode:?}: moving the light should change the image ({db:.2} dB)"
            );
        }
    });
}

#[test]
fn the_budget_holds_with_gradients_counted() {
    let volume = synthetic::from_spec("marschner-lobb:96").unwrap();
    for mode in MODES {
        let view = shaded_view(&volume, "band", [0.6, 0.5, 0.6], 128);
        let (fixed, full_blocks) = with_gpu(4 << 30, |gpu| {
            let r = SliceRenderer::new(
                gpu,
                &volume,
                &view,
                RenderConfig {
                    mode,
                    ..Default::default()
                },
            )
            .unwrap();
            (r.plan().fixed.total(), r.block_summary().resident_bytes)
        });
        let budget = fixed + full_blocks / 3;
        let truth = reference::render(&volume, &view, 0.25);
        with_gpu(budget, |gpu| {
            let mut r = SliceRenderer::new(
                gpu,
                &volume,
                &view,
                RenderConfig {
                    mode,
                    ..Default::default()
                },
            )
            .unwrap();
            r.render(&view).unwrap();
            let image = r.read_back(view.background).unwrap();
            let stats = gpu.memory_stats();
            let s = r.block_summary();
            let by = |c: Category| stats.by_category.iter().find(|(k, _)| *k == c).unwrap().1;
            println!(
                "{mode:?}: budget {budget}, peak {}, reserved peak {}, gradients {} B, scalars {} B, levels {:?}, {:.2} dB",
                stats.peak, stats.allocator_reserved_peak, by(Category::Gradients), by(Category::Volume) + by(Category::Stacks), s.per_level, psnr(&image, &truth)
            );
            assert!(stats.peak <= budget && stats.allocator_reserved_peak <= budget);
            assert_eq!(
                stats.held, stats.allocator_reserved,
                "ledger against gpu-allocator"
            );
            // A third of the blocks' bytes still draws the scene: about 1 dB under what lavapipe
            // measured (33.09 dB image-aligned, 32.73 dB object-aligned).
            let db = psnr(&image, &truth);
            assert!(db >= 32.0, "{mode:?}: {db:.2} dB at a third of the budget");
            // RGBA8 gradients outweigh the R8 scalars (by less than 4× on lavapipe, whose 64-byte
            // row padding costs R8 rows more).
            assert!(
                by(Category::Gradients) >= by(Category::Volume) + by(Category::Stacks),
                "gradients are resident and counted"
            );
            assert!(
                s.per_level
                    .iter()
                    .take(s.per_level.len() - 1)
                    .sum::<usize>()
                    > 0,
                "the plan had to lower blocks to fit"
            );
        });
    }
}

/// Thick slices: Marschner–Lobb 41³ at spacing 1 × 1 × 3, shaded, against the independent
/// reference, which derives its gradients from the voxels and the spacing itself. Gradients
/// scaled by the spacing instead of divided by it (a bug that once passed every test) drop the
/// image-aligned render to about 22 dB.
#[test]
fn anisotropic_spacing_is_shaded_as_the_contract_says() {
    let mut volume = synthetic::from_spec("marschner-lobb:41").unwrap();
    volume.set_spacing([1.0, 1.0, 3.0]).unwrap();
    let view = shaded_view(&volume, "band", [0.7, -0.6, 0.5], 128);
    let truth = reference::render(&volume, &view, 0.1);
    assert!(mean_brightness(&truth) > 5.0, "a blank reference");
    with_gpu(256 << 20, |gpu| {
        for (mode, floor) in [
            (Mode::ImageAligned, FLOOR_1_1_3[0]),
            (Mode::ObjectAligned, FLOOR_1_1_3[1]),
        ] {
            let config = RenderConfig {
                mode,
                ..Default::default()
            };
            let mut r = SliceRenderer::new(gpu, &volume, &view, config).unwrap();
            r.render(&view).unwrap();
            let image = r.read_back(view.background).unwrap();
            let db = psnr(&image, &truth);
            println!("marschner-lobb:41 at 1 × 1 × 3, shaded, {mode:?}: {db:.2} dB");
            assert!(db >= floor, "{mode:?}: {db:.2} dB against the reference");
        }
    });
}

/// About 1 dB under what lavapipe measured (image-aligned 47.05 dB, object-aligned 40.36 dB).
const FLOOR_1_1_3: [f64; 2] = [46.0, 39.4];
