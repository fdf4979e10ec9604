//! Per-block sampling (`Sampling::PerBlock`): a marched block at a coarser level takes every
//! 2^L-th global plane with its opacity corrected for the planes each sample stands for. Where
//! levels mix, shared faces stay seamless (a field whose coarse blocks are exact must draw the
//! same as uniform sampling, in both modes, orders and classifications); on a detailed field at
//! a small budget the sampling is really used (the images differ) and costs little PSNR.

mod common;

use common::{u16_volume, view_from, with_gpu};
use std::sync::Arc;
use volslice::config::*;
use volslice::metrics::{max_abs_diff, mean_brightness, psnr};
use volslice::reference;
use volslice::render::{BlockSummary, SliceRenderer};
use volslice::scene::{Mode, TfClassification, View};
use volslice::transfer::TransferFunction;
use volslice::vk::Gpu;
use volslice::volume::{synthetic, Volume};

fn draw(
    gpu: &Arc<Gpu>,
    volume: &Volume,
    view: &View,
    config: RenderConfig,
    // Of the raw size (per stack) for the blocks, besides what the renderer holds anyway.
    budget_share: Option<f64>,
) -> (image::RgbImage, BlockSummary) {
    let mut r = SliceRenderer::new(gpu, volume, view, config).unwrap();
    if let Some(share) = budget_share {
        // Object-aligned blocks hold three stacks.
        let share = share
            * if config.mode == Mode::ObjectAligned {
                3.0
            } else {
                1.0
            };
        let budget = r.block_summary().fixed_bytes + (share * volume.bytes() as f64) as u64;
        r.set_budget(volume, view, budget).unwrap();
    }
    r.render(view).unwrap();
    let drawn = (r.read_back(view.background).unwrap(), r.block_summary());
    drop(r);
    // The budget is the device's: give the next renderer room again.
    assert!(gpu.set_budget(ROOM));
    drawn
}

const ROOM: u64 = 256 << 20;

fn marched(mode: Mode, classification: TfClassification, compositing: Compositing) -> RenderConfig {
    RenderConfig {
        mode,
        classification,
        units: Units::blocks(4),
        drawing: Drawing::Marched,
        compositing,
        sampling: Sampling::Uniform,
        ..RenderConfig::default()
    }
}

const CASES: [(Mode, TfClassification, Compositing); 4] = [
    (
        Mode::ImageAligned,
        TfClassification::Post,
        Compositing::BackToFront,
    ),
    (
        Mode::ImageAligned,
        TfClassification::PreIntegrated,
        Compositing::FrontToBack { early: None },
    ),
    (
        Mode::ObjectAligned,
        TfClassification::Post,
        Compositing::FrontToBack { early: None },
    ),
    (
        Mode::ObjectAligned,
        TfClassification::PreIntegrated,
        Compositing::BackToFront,
    ),
];

#[test]
fn per_block_sampling_keeps_shared_faces_seamless() {
    // Constant but for sparse ±1 noise in the blocks whose index sum is odd: the clean blocks
    // drop losslessly to coarse levels, the noisy ones stay fine, so levels mix block by block,
    // and a coarse block's every-2^L-th plane sees the same value as every plane would. A plane
    // lost or counted twice at a face would show as a step of one sample's opacity.
    let volume = u16_volume([61, 50, 37], |i, j, k| {
        let noisy = (i / 16 + j / 16 + k / 16) % 2 == 1 && (i * 7 + j * 13 + k * 3) % 5 == 0;
        30000 + noisy as u16
    });
    let tf = TransferFunction::new(vec![[0.0, 0.2, 0.4, 0.9, 0.02], [1.0, 1.0, 0.8, 0.3, 0.08]])
        .unwrap();
    let mut view = view_from(
        &volume,
        "ramp",
        [0.7, -0.5, 0.45],
        [0.0, 0.0, 1.0],
        144,
        1.0,
    );
    view.tf = tf;
    view.range = (0.0, 65535.0);
    with_gpu(ROOM, |gpu| {
        for (mode, classification, compositing) in CASES {
            let uniform = marched(mode, classification, compositing);
            let per_block = RenderConfig {
                sampling: Sampling::PerBlock,
                ..uniform
            };
            // 60 % of the raw size: the clean blocks drop (at no error) and the noisy stay.
            let (a, summary) = draw(gpu, &volume, &view, uniform, Some(0.6));
            let (b, _) = draw(gpu, &volume, &view, per_block, Some(0.6));
            let diff = max_abs_diff(&a, &b);
            let label = format!("{mode:?} {classification:?} {compositing:?}");
            println!(
                "{label}: levels {:?}; per-block against uniform {diff}/255",
                summary.per_level
            );
            assert!(mean_brightness(&a) > 5.0, "{label}: a blank image");
            let (full, coarse) = summary.per_level.split_last().unwrap();
            assert!(
                *full >= 5 && coarse.iter().sum::<usize>() >= 10,
                "{label}: levels do not mix: {:?}",
                summary.per_level
            );
            assert!(
                diff <= 2,
                "{label}: per-block sampling changed a pixel by {diff}/255"
            );
        }
    });
}

#[test]
fn per_block_sampling_is_used_and_costs_little_quality_at_a_small_budget() {
    let volume = synthetic::from_spec("marschner-lobb:64").unwrap();
    let view = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 128, 1.0);
    let truth = reference::render(&volume, &view, 0.25);
    with_gpu(ROOM, |gpu| {
        for (mode, classification, compositing) in CASES {
            let uniform = marched(mode, classification, compositing);
            let per_block = RenderConfig {
                sampling: Sampling::PerBlock,
                ..uniform
            };
            let (a, summary) = draw(gpu, &volume, &view, uniform, Some(0.2));
            let (b, _) = draw(gpu, &volume, &view, per_block, Some(0.2));
            let (p_uniform, p_block) = (psnr(&a, &truth), psnr(&b, &truth));
            let diff = max_abs_diff(&a, &b);
            let label = format!("{mode:?} {classification:?} {compositing:?}");
            println!(
                "{label}: levels {:?}; PSNR uniform {p_uniform:.2} dB, per-block {p_block:.2} dB; max difference {diff}/255",
                summary.per_level
            );
            assert!(mean_brightness(&b) > 5.0, "{label}: a blank image");
            assert!(
                summary
                    .per_level
                    .split_last()
                    .unwrap()
                    .1
                    .iter()
                    .sum::<usize>()
                    > 0,
                "{label}: no coarse block at 20 %: {:?}",
                summary.per_level
            );
            // Coarse blocks really take fewer samples: the images are not the same.
            assert!(diff > 2, "{label}: per-block sampling changed nothing");
            assert!(
                p_block >= p_uniform - 1.5,
                "{label}: per-block {p_block:.2} dB against uniform {p_uniform:.2}"
            );
        }
    });
}
