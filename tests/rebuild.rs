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
                texels > 0 && texels % stacks == 0,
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
