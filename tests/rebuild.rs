//! One residency path: a resize, shading turned on or off, and a budget change keep every
//! resident block the new plan keeps and upload only what changed (counted in texel bytes),
//! and draw the same image as a renderer made fresh for the new state.

mod common;

use common::{view_from, with_gpu};
use volslice::config::*;
use volslice::metrics::{max_abs_diff, mean_brightness};
use volslice::render::SliceRenderer;
use volslice::scene::{Mode, View};
use volslice::vk::Gpu;
use volslice::volume::{synthetic, Volume};

fn fresh_image(
    gpu: &std::sync::Arc<Gpu>,
    volume: &Volume,
    view: &View,
    c: RenderConfig,
) -> image::RgbImage {
    let mut r = SliceRenderer::new(gpu, volume, view, c).unwrap();
    r.render(view).unwrap();
    r.read_back(view.background).unwrap()
}

/// Draws a frame, then checks that the ledger and gpu-allocator agree on what is resident and
/// that what the allocator holds is within the budget now (the ledger refuses to pass it, so
/// only the allocator's figures can show a breach; its peak is over the whole run, which may
/// have had a larger budget).
fn drawn(r: &mut SliceRenderer, view: &View) -> image::RgbImage {
    r.render(view).unwrap();
    let image = r.read_back(view.background).unwrap();
    let m = r.gpu().memory_stats();
    assert_eq!(m.held, m.allocator_reserved, "ledger against gpu-allocator");
    assert!(
        m.allocator_reserved <= m.budget,
        "gpu-allocator holds {} over the budget {}",
        m.allocator_reserved,
        m.budget
    );
    image
}

#[test]
fn rebuilds_and_re_plans_upload_only_what_changed() {
    let volume = synthetic::from_spec("marschner-lobb:40").unwrap();
    let voxel_bytes = volume.data().bytes_per_voxel() as u64;
    for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
        let config = RenderConfig {
            mode,
            units: Units::blocks(4),
            ..RenderConfig::default()
        };
        let view = view_from(&volume, "band", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 96, 1.0);
        with_gpu(64 << 20, |gpu| {
            let mut r = SliceRenderer::new(gpu, &volume, &view, config).unwrap();
            let scalar = r.uploaded_bytes();
            let texels: u64 = scalar / voxel_bytes;
            let stacks = if mode == Mode::ObjectAligned { 3 } else { 1 };
            assert!(
                texels > 0 && texels.is_multiple_of(stacks),
                "{mode:?}: {scalar} bytes"
            );
            let first = drawn(&mut r, &view);
            assert!(mean_brightness(&first) > 5.0, "{mode:?}: a blank image");

            // A new image size: every block stays, no texel moves.
            let mut wide = view.clone();
            wide.camera.width = 120;
            wide.camera.height = 80;
            let mut r = r.rebuild(&volume, &wide, config).unwrap();
            assert_eq!(
                r.uploaded_bytes(),
                scalar,
                "{mode:?}: a resize uploaded texels"
            );
            let resized = drawn(&mut r, &wide);
            assert_eq!(resized.dimensions(), (120, 80));
            assert_eq!(
                max_abs_diff(&resized, &fresh_image(gpu, &volume, &wide, config)),
                0
            );

            // Shading on: only the gradient images (RGBA8, one texel per scalar texel).
            let mut shaded = wide.clone();
            shaded.shading.enabled = true;
            let mut r = r.rebuild(&volume, &shaded, config).unwrap();
            assert_eq!(
                r.uploaded_bytes() - scalar,
                4 * texels,
                "{mode:?}: shading on uploads exactly the gradients"
            );
            let lit = drawn(&mut r, &shaded);
            assert_eq!(
                max_abs_diff(&lit, &fresh_image(gpu, &volume, &shaded, config)),
                0
            );
            assert!(
                max_abs_diff(&lit, &resized) > 10,
                "{mode:?}: shading changed nothing"
            );

            // Shading off again: the gradients are freed, nothing is uploaded.
            let before = r.uploaded_bytes();
            let bytes_shaded = gpu.memory_stats().held;
            let mut r = r.rebuild(&volume, &wide, config).unwrap();
            assert_eq!(r.uploaded_bytes(), before);
            assert!(gpu.memory_stats().held < bytes_shaded);
            assert_eq!(max_abs_diff(&drawn(&mut r, &wide), &resized), 0);

            // A lower budget: only blocks whose level changes are uploaded, and the image is
            // the one a renderer made at that budget draws.
            let full = r.block_summary();
            let budget = full.fixed_bytes + full.resident_bytes / 3;
            let before = r.uploaded_bytes();
            r.set_budget(&volume, &wide, budget).unwrap();
            let moved = r.uploaded_bytes() - before;
            assert!(moved > 0 && moved < scalar, "{mode:?}: {moved} of {scalar}");
            let low = drawn(&mut r, &wide);
            drop(r);
            let fresh = with_budget(gpu, budget, || fresh_image(gpu, &volume, &wide, config));
            assert_eq!(max_abs_diff(&low, &fresh), 0, "{mode:?}: re-planned image");
        });
    }
}

/// Runs `body` with the GPU's budget set to `budget`, then restores it.
fn with_budget<R>(gpu: &Gpu, budget: u64, body: impl FnOnce() -> R) -> R {
    let old = gpu.memory_stats().budget;
    assert!(gpu.set_budget(budget));
    let result = body();
    assert!(gpu.set_budget(old));
    result
}

/// Live re-plans in every drawing the viewer can switch to (image- and object-aligned 2^{3N}
/// blocks, object-aligned 2^{2N} tiles): a budget too small is refused with its minimum and
/// changes nothing, a lower budget and a new TF each draw what a fresh renderer draws, and the
/// ledger agrees with gpu-allocator after every step and across an orbit.
#[test]
fn live_re_plans_in_every_mode_and_a_budget_too_small() {
    let volume = synthetic::from_spec("marschner-lobb:40").unwrap();
    let tiles = Units::Tiles2n {
        log2: 4,
        decimate: true,
    };
    let configs = [
        (Mode::ImageAligned, Drawing::Marched, Units::blocks(4)),
        (Mode::ObjectAligned, Drawing::Marched, Units::blocks(4)),
        (Mode::ObjectAligned, Drawing::Slices, tiles),
    ];
    for (mode, drawing, units) in configs {
        let config = RenderConfig {
            mode,
            drawing,
            units,
            ..RenderConfig::default()
        };
        let label = format!("{mode:?} {drawing:?} {units:?}");
        let view = view_from(&volume, "band", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 96, 1.0);
        let mut ramp = view.clone();
        ramp.tf = volslice::transfer::TransferFunction::preset("ramp").unwrap();
        with_gpu(64 << 20, |gpu| {
            // What fresh renderers draw at the lower budget, made first: two renderers at once
            // would not fit it.
            let summary = SliceRenderer::new(gpu, &volume, &view, config)
                .unwrap()
                .block_summary();
            let budget = summary.fixed_bytes + summary.resident_bytes / 2;
            let fresh_low = with_budget(gpu, budget, || fresh_image(gpu, &volume, &view, config));
            let fresh_ramp = with_budget(gpu, budget, || fresh_image(gpu, &volume, &ramp, config));

            let mut r = SliceRenderer::new(gpu, &volume, &view, config).unwrap();
            let first = drawn(&mut r, &view);
            assert!(mean_brightness(&first) > 5.0, "{label}: a blank image");

            // Too small: refused with the minimum, and the renderer goes on as it was.
            let error = r.set_budget(&volume, &view, 16 << 10).unwrap_err();
            let text = error.to_string();
            println!("{label}: {text}");
            assert!(
                matches!(error, volslice::error::Error::BudgetTooSmall { minimum, .. } if minimum > 16 << 10),
                "{label}: {text}"
            );
            assert_eq!(
                gpu.memory_stats().budget,
                64 << 20,
                "{label}: the budget moved"
            );
            assert_eq!(max_abs_diff(&drawn(&mut r, &view), &first), 0, "{label}");

            // Lower: fewer bytes, the fresh renderer's image.
            r.set_budget(&volume, &view, budget).unwrap();
            let low = drawn(&mut r, &view);
            assert!(gpu.memory_stats().held <= budget, "{label}");
            assert_eq!(
                max_abs_diff(&low, &fresh_low),
                0,
                "{label}: re-planned at {budget}"
            );
            assert!(
                max_abs_diff(&low, &first) > 0,
                "{label}: the lower budget changed nothing"
            );

            // A new TF under the lower budget.
            r.set_transfer_function(&volume, &ramp).unwrap();
            let recoloured = drawn(&mut r, &ramp);
            assert_eq!(
                max_abs_diff(&recoloured, &fresh_ramp),
                0,
                "{label}: after the TF change"
            );

            // An orbit: every frame's residency agrees.
            for degrees in [20.0, 40.0, 60.0] {
                let mut turned = ramp.clone();
                turned.camera = ramp.camera.orbited(glam::DVec3::Z, degrees);
                drawn(&mut r, &turned);
            }
        });
    }
}

/// What the viewer's recovery rests on: a rebuild that fails (here a window too large for the
/// budget) leaves nothing of either renderer allocated, and a renderer made again for the old
/// state draws the old image.
#[test]
fn a_failed_rebuild_leaves_nothing_and_the_old_state_can_be_made_again() {
    let volume = synthetic::from_spec("marschner-lobb:32").unwrap();
    let view = view_from(&volume, "band", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 96, 1.0);
    let config = RenderConfig::default();
    with_gpu(64 << 20, |gpu| {
        let mut r = SliceRenderer::new(gpu, &volume, &view, config).unwrap();
        let before = drawn(&mut r, &view);
        let mut huge = view.clone();
        (huge.camera.width, huge.camera.height) = (4096, 4096);
        let error = match r.rebuild(&volume, &huge, config) {
            Ok(_) => panic!("a 4096² RGBA32F target cannot fit 64 MiB"),
            Err(e) => e,
        };
        assert!(error.to_string().contains("below the minimum"), "{error}");
        // What the renderer had submitted is freed once the device is done with it.
        gpu.wait_idle().expect("the device finishes its work");
        let m = gpu.memory_stats();
        assert_eq!(
            (m.held, m.allocator_reserved),
            (0, 0),
            "left allocated after the failure"
        );
        let mut again = SliceRenderer::new(gpu, &volume, &view, config).unwrap();
        assert_eq!(max_abs_diff(&drawn(&mut again, &view), &before), 0);
    });
}
