//! Leaping inside marched blocks: rays skip the leap cells (4³ per drawn box) whose sub-boxes
//! the TF makes transparent. On a hollow shell, whose parts are drawn whole but whose inside is
//! clear, many cells are skipped, and the image must stay within 1/255 of the image without
//! leaping: both modes, both orders, early termination, shading, uniform and per-block sampling.

mod common;

use common::{u16_volume, view_from, with_gpu};
use volslice::blocking::Analysis;
use volslice::blocking::BlockGrid;
use volslice::classify::Classification;
use volslice::config::*;
use volslice::metrics::{max_abs_diff, mean_brightness};
use volslice::render::SliceRenderer;
use volslice::scene::Mode;
use volslice::transfer::TransferFunction;
use volslice::voxel_frame::VoxelFrame;

#[test]
fn leaping_skips_clear_cells_and_changes_no_pixel() {
    // A shell of radius 22 and half-thickness 3 in 64³, zero inside and out.
    let volume = u16_volume([64, 64, 64], |i, j, k| {
        let d = [i, j, k].map(|v| v as f64 - 31.5);
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        ((1.0 - (r - 22.0).abs() / 3.0).max(0.0) * 60000.0) as u16
    });
    let tf = TransferFunction::new(vec![
        [0.0, 1.0, 1.0, 1.0, 0.0],
        [0.1, 1.0, 1.0, 1.0, 0.0],
        [1.0, 1.0, 0.7, 0.4, 0.6],
    ])
    .unwrap();
    let mut view = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 128, 1.0);
    view.tf = tf;
    view.range = (0.0, 60000.0);

    // What leaping can skip, from the classification alone.
    let grid = BlockGrid::new(volume.dims(), 5);
    let voxels = VoxelFrame::new(volume.dims(), volume.spacing());
    let analysis = Analysis::new(&volume, &grid, false);
    let classes = Classification::new(&grid, &analysis, &view, &voxels, true)
        .with_leaps(&grid, &analysis, &view, &voxels);
    let masks: Vec<u64> = classes.leaps.iter().flatten().copied().collect();
    let clear: u32 = masks.iter().map(|m| m.count_zeros()).sum();
    let share = clear as f64 / (64 * masks.len()) as f64;
    println!(
        "{} drawn boxes, {:.0} % of their leap cells clear",
        masks.len(),
        share * 100.0
    );
    assert!(
        share > 0.2,
        "only {:.0} % of the leap cells are clear",
        share * 100.0
    );

    with_gpu(256 << 20, |gpu| {
        for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
            for compositing in [Compositing::BackToFront, Compositing::early(0.99, true)] {
                for sampling in [Sampling::Uniform, Sampling::PerBlock] {
                    for shaded in [false, true] {
                        let mut view = view.clone();
                        view.shading.enabled = shaded;
                        let leaping = RenderConfig {
                            mode,
                            units: Units::blocks(5),
                            drawing: Drawing::Marched,
                            compositing,
                            sampling,
                            leaping: true,
                            ..RenderConfig::default()
                        };
                        let draw = |config: RenderConfig| {
                            let mut r = SliceRenderer::new(gpu, &volume, &view, config).unwrap();
                            r.render(&view).unwrap();
                            r.read_back(view.background).unwrap()
                        };
                        let with = draw(leaping);
                        let without = draw(RenderConfig {
                            leaping: false,
                            ..leaping
                        });
                        let label =
                            format!("{mode:?} {compositing:?} {sampling:?} shaded {shaded}");
                        let diff = max_abs_diff(&with, &without);
                        println!("{label}: leaping against not {diff}/255");
                        assert!(mean_brightness(&with) > 5.0, "{label}: a blank image");
                        assert!(diff <= 1, "{label}: leaping changed a pixel by {diff}/255");
                    }
                }
            }
        }
    });
}
