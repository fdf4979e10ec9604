//! The device-memory ledger on a real device: typed refusals that leave nothing allocated,
//! agreement with gpu-allocator's reserved bytes, and a render at exactly the minimum budget.

mod common;

use common::{view_from, with_gpu};
use volslice::config::*;
use volslice::metrics::max_abs_diff;
use volslice::render::SliceRenderer;
use volslice::residency::Category;
use volslice::vk::{Format, GpuError, ImageDesc};
use volslice::volume::synthetic;
use volslice::Error;

#[test]
fn an_image_over_budget_is_refused_with_the_figures_and_nothing_made() {
    with_gpu(1 << 20, |gpu| {
        let small = gpu
            .create_image(ImageDesc::new_3d(
                Format::R8_UNORM,
                [32, 32, 32],
                Category::Volume,
                "small",
            ))
            .unwrap();
        let held = gpu.memory_stats().held;
        assert_eq!(held, small.bytes());
        let err = gpu
            .create_image(ImageDesc::new_3d(
                Format::R8_UNORM,
                [128, 128, 128],
                Category::Volume,
                "big",
            ))
            .err()
            .expect("2 MiB cannot fit in a 1 MiB budget");
        let GpuError::OverBudget(over) = &err else {
            panic!("expected OverBudget, got {err}")
        };
        assert_eq!(over.held, held);
        assert_eq!(over.budget, 1 << 20);
        assert!(over.requested >= 128 * 128 * 128);
        assert!(err.to_string().contains("big"), "{err}");
        let after = gpu.memory_stats();
        assert_eq!(
            (after.held, after.allocator_reserved),
            (held, held),
            "a refused image left memory behind"
        );
    });
}

#[test]
fn a_budget_below_the_minimum_names_it_and_leaves_nothing_allocated() {
    let volume = synthetic::from_spec("marschner-lobb:41").unwrap();
    let view = view_from(&volume, "ramp", [0.3, 0.4, 1.0], [0.0, 1.0, 0.0], 128, 1.0);
    with_gpu(200 << 10, |gpu| {
        let err = SliceRenderer::new(gpu, &volume, &view, RenderConfig::default())
            .err()
            .expect("200 KiB is too small");
        let Error::BudgetTooSmall {
            budget, minimum, ..
        } = &err
        else {
            panic!("expected BudgetTooSmall, got {err}")
        };
        assert_eq!(*budget, 200 << 10);
        assert!(*minimum > *budget);
        assert!(err.to_string().contains("minimum"), "{err}");
        let stats = gpu.memory_stats();
        assert_eq!(
            (stats.held, stats.allocator_reserved, stats.allocations),
            (0, 0, 0)
        );
    });
}

/// Without blocking (one full-resolution block): parses the minimum out of a refusal, then
/// renders at exactly that budget. The upload must go in chunks, the peak must not pass the
/// budget, and the image must equal an unconstrained one.
#[test]
fn renders_at_exactly_the_minimum_budget_with_chunked_upload() {
    let unblocked = RenderConfig {
        units: Units::Whole,
        ..RenderConfig::default()
    };
    let volume = synthetic::from_spec("marschner-lobb:96").unwrap();
    let view = view_from(&volume, "ramp", [0.5, 0.3, 1.0], [0.0, 1.0, 0.0], 64, 1.0);
    let reference = with_gpu(256 << 20, |gpu| {
        let mut r = SliceRenderer::new(gpu, &volume, &view, unblocked).unwrap();
        r.render(&view).unwrap();
        let stats = gpu.memory_stats();
        assert_eq!(stats.held, stats.allocator_allocated);
        assert_eq!(
            stats.held, stats.allocator_reserved,
            "reserved device memory differs from the ledger"
        );
        r.read_back(view.background).unwrap()
    });
    let minimum = with_gpu(1024, |gpu| {
        match SliceRenderer::new(gpu, &volume, &view, unblocked) {
            Err(Error::BudgetTooSmall { minimum, .. }) => minimum,
            Err(e) => panic!("unexpected {e}"),
            Ok(_) => panic!("1 KiB cannot hold a renderer"),
        }
    });
    assert!(
        minimum < 96 * 96 * 96 + (1 << 20),
        "the minimum {minimum} should not need the whole volume twice"
    );
    with_gpu(minimum, |gpu| {
        let mut r = SliceRenderer::new(gpu, &volume, &view, unblocked).unwrap();
        r.render(&view).unwrap();
        let image = r.read_back(view.background).unwrap();
        let stats = gpu.memory_stats();
        assert!(
            stats.peak <= minimum,
            "peak {} > budget {minimum}",
            stats.peak
        );
        assert!(
            stats.allocator_reserved_peak <= minimum,
            "reserved peak {} > budget {minimum}",
            stats.allocator_reserved_peak
        );
        // The volume (884 KiB) had to be staged in pieces: the whole of it never fit beside the rest.
        let persistent = stats.held;
        assert!(
            persistent + r.volume_bytes() > minimum,
            "the test no longer forces a chunked upload"
        );
        assert_eq!(
            max_abs_diff(&image, &reference),
            0,
            "the tight-budget render differs"
        );
    });
}

/// A lean frame: where only the camera moves, a frame makes no allocation at all (so no
/// staging buffer, so no upload) in every drawing path, and holds the same bytes.
#[test]
fn camera_only_frames_allocate_and_upload_nothing() {
    use volslice::scene::Mode;
    let volume = synthetic::from_spec("marschner-lobb:48").unwrap();
    let view = view_from(&volume, "ramp", [0.3, -1.0, 0.4], [0.0, 0.0, 1.0], 96, 1.0);
    with_gpu(256 << 20, |gpu| {
        for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
            for (early, culling) in [(None, false), (Some(0.99), false), (Some(0.99), true)] {
                let options = RenderConfig {
                    mode,
                    units: Units::blocks(4),
                    compositing: match early {
                        Some(t) => Compositing::early(t, culling),
                        None => Compositing::BackToFront,
                    },
                    ..RenderConfig::default()
                };
                let mut r = SliceRenderer::new(gpu, &volume, &view, options).unwrap();
                r.render(&view).unwrap();
                let before = gpu.memory_stats();
                for k in 1..6 {
                    let mut moved = view.clone();
                    moved.camera = view.camera.orbited(glam::DVec3::Z, 37.0 * k as f64);
                    r.render(&moved).unwrap();
                }
                let after = gpu.memory_stats();
                assert_eq!(
                    (after.allocations_made, after.held, after.peak),
                    (before.allocations_made, before.held, before.peak),
                    "{mode:?}, early termination {early:?}, culling {culling}: camera-only frames allocated"
                );
            }
        }
    });
}
