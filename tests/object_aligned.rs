//! Object-aligned slicing with intermediate slices (paper §2.3, §3, §5.1) on lavapipe: the
//! Figure 4 experiment measured against the CPU reference, brightness across the stack switch,
//! and both modes against the reference with the stacks in the residency figures.

mod common;

use common::{output_dir, with_gpu};
use glam::DVec3;
use std::sync::Arc;
use volslice::camera::Camera;
use volslice::config::*;
use volslice::metrics::{mean_brightness, psnr};
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::residency::Category;
use volslice::scene::{Mode, Scene, View};
use volslice::slicing::Intermediate;
use volslice::transfer::TransferFunction;
use volslice::vk::Gpu;
use volslice::volume::{synthetic, Volume};

/// A view from `direction` at the distance where one voxel covers `magnification` pixels at the
/// volume's centre.
fn magnified_view(
    volume: &Volume,
    tf: TransferFunction,
    direction: DVec3,
    up: DVec3,
    size: u32,
    magnification: f64,
) -> View {
    let scene = Scene {
        tf,
        image: [size, size],
        step_voxels: 1.0,
        ..Scene::default()
    };
    let mut view = scene.view(volume);
    view.camera = Camera::at_magnification(
        direction,
        up,
        volume.min_spacing(),
        magnification,
        size,
        size,
    );
    view
}

fn render(gpu: &Arc<Gpu>, volume: &Volume, view: &View, mode: Mode) -> image::RgbImage {
    let mut r = SliceRenderer::new(
        gpu,
        volume,
        view,
        RenderConfig {
            mode,
            ..Default::default()
        },
    )
    .unwrap();
    r.render(view).unwrap();
    r.read_back(view.background).unwrap()
}

fn band_tf() -> TransferFunction {
    TransferFunction::preset("band").unwrap()
}

const OBLIQUE: [f64; 3] = [0.55, 0.35, 1.0];

/// Figure 4: at about 2× magnification, slices without interpolation between them show moiré;
/// `auto` intermediate slices remove it. Returns (PSNR off, PSNR auto).
fn figure4(gpu: &Arc<Gpu>, spec: &str) -> (f64, f64) {
    let volume = synthetic::from_spec(spec).unwrap();
    let view = magnified_view(&volume, band_tf(), DVec3::from(OBLIQUE), DVec3::Y, 192, 2.0);
    let truth = reference::render(&volume, &view, 0.1);
    let mut off_view = view.clone();
    off_view.inter = Intermediate::Fixed(0);
    let off = render(gpu, &volume, &off_view, Mode::ObjectAligned);
    let auto = render(gpu, &volume, &view, Mode::ObjectAligned);
    let tag = spec.replace(':', "_");
    off.save(output_dir().join(format!("fig4_{tag}_off.png")))
        .unwrap();
    auto.save(output_dir().join(format!("fig4_{tag}_auto.png")))
        .unwrap();
    truth
        .save(output_dir().join(format!("fig4_{tag}_ref.png")))
        .unwrap();
    let (p_off, p_auto) = (psnr(&off, &truth), psnr(&auto, &truth));
    println!(
        "{spec}: inter 0 {p_off:.2} dB, auto {p_auto:.2} dB, gain {:.2} dB",
        p_auto - p_off
    );
    (p_off, p_auto)
}

/// Measured on lavapipe (192², 2× magnification, oblique): gains of 6.43 dB (Marschner–Lobb
/// 41³) and 7.10 dB (Shepp–Logan 48³); the floor is 1 dB under the smaller.
const MIN_FIGURE4_GAIN_DB: f64 = 5.4;

#[test]
fn figure4_intermediate_slices_remove_moire() {
    with_gpu(256 << 20, |gpu| {
        for spec in ["marschner-lobb:41", "shepp-logan:48"] {
            let (off, auto) = figure4(gpu, spec);
            assert!(auto > off, "{spec}: inter 0 should score lower than auto");
            assert!(
                auto - off >= MIN_FIGURE4_GAIN_DB,
                "{spec}: auto gains {:.2} dB over inter 0 (≥ {MIN_FIGURE4_GAIN_DB} dB wanted)",
                auto - off
            );
        }
    });
}

#[test]
fn no_brightness_jump_across_the_stack_switch() {
    let volume = synthetic::from_spec("marschner-lobb:41").unwrap();
    with_gpu(256 << 20, |gpu| {
        let base = magnified_view(
            &volume,
            TransferFunction::preset("ramp").unwrap(),
            DVec3::Z,
            DVec3::Y,
            128,
            1.5,
        );
        let mut renderer = SliceRenderer::new(
            gpu,
            &volume,
            &base,
            RenderConfig {
                mode: Mode::ObjectAligned,
                ..Default::default()
            },
        )
        .unwrap();
        let mut means = Vec::new();
        let mut axes = Vec::new();
        // Turn about +y from 35° to 55°: the z stack gives way to the x stack near 45°.
        for step in 0..=20 {
            let degrees = 35.0 + step as f64;
            let mut view = base.clone();
            view.camera = base.camera.orbited(DVec3::Y, degrees);
            let stats = renderer.render(&view).unwrap();
            axes.push(stats.axis.unwrap());
            means.push(mean_brightness(
                &renderer.read_back(view.background).unwrap(),
            ));
        }
        println!("axes {axes:?}\nmeans {means:.2?}");
        assert!(
            axes.first() == Some(&2) && axes.last() == Some(&0),
            "the stack did not switch: {axes:?}"
        );
        let jumps: Vec<f64> = means.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
        let at_switch = axes.windows(2).position(|w| w[0] != w[1]).unwrap();
        assert!(
            at_switch > 10,
            "hysteresis keeps the z stack past 45°: switched at {}°",
            35 + at_switch + 1
        );
        println!("jumps {jumps:.3?}; at the switch {:.3}", jumps[at_switch]);
        // The switch may change the mean no more than an ordinary 1° step of the same orbit
        // does (measured: 0.42/255 at the switch, ordinary steps up to 0.55/255).
        let ordinary = jumps
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != at_switch)
            .map(|(_, &j)| j)
            .fold(0.0, f64::max);
        assert!(
            jumps[at_switch] <= ordinary,
            "mean brightness jumps {:.3}/255 at the switch, ordinary steps at most {ordinary:.3}",
            jumps[at_switch]
        );

        // Back from 55° to 35°: the x stack holds past 45° the other way, so the two switches
        // lie on either side of 45° with the hysteresis band between them.
        let back: Vec<usize> = (0..=20)
            .map(|step| {
                let mut view = base.clone();
                view.camera = base.camera.orbited(DVec3::Y, 55.0 - step as f64);
                renderer.render(&view).unwrap().axis.unwrap()
            })
            .collect();
        println!("back {back:?}");
        assert!(
            back.first() == Some(&0) && back.last() == Some(&2),
            "the stack did not switch back: {back:?}"
        );
        let switch_back = 55 - back.windows(2).position(|w| w[0] != w[1]).unwrap() - 1;
        let switch_forward = 35 + at_switch + 1;
        assert!(
            switch_back < 45 && switch_forward > 45,
            "switched at {switch_forward}° forward and {switch_back}° back: no hysteresis band"
        );
        assert_eq!(
            back.windows(2).filter(|w| w[0] != w[1]).count(),
            1,
            "one switch back: {back:?}"
        );

        // Flapping: a view that wobbles ±1° about 45° keeps whichever stack it has.
        let wobble: Vec<usize> = (0..12)
            .map(|i| {
                let mut view = base.clone();
                view.camera = base
                    .camera
                    .orbited(DVec3::Y, if i % 2 == 0 { 44.0 } else { 46.0 });
                renderer.render(&view).unwrap().axis.unwrap()
            })
            .collect();
        println!("wobble {wobble:?}");
        assert!(
            wobble.iter().all(|&a| a == wobble[0]),
            "the stack flaps: {wobble:?}"
        );
    });
}

#[test]
fn both_modes_meet_the_reference_and_the_stacks_are_resident() {
    let views = [
        ("face", [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ("oblique", OBLIQUE, [0.0, 1.0, 0.0]),
        ("below", [0.2, -0.3, -1.0], [0.0, 1.0, 0.0]),
    ];
    with_gpu(256 << 20, |gpu| {
        for (spec, tf) in [("marschner-lobb:41", "ramp"), ("shepp-logan:64", "phantom")] {
            let volume = synthetic::from_spec(spec).unwrap();
            for (name, dir, up) in views {
                let view = magnified_view(
                    &volume,
                    TransferFunction::preset(tf).unwrap(),
                    DVec3::from(dir),
                    DVec3::from(up),
                    160,
                    1.5,
                );
                let truth = reference::render(&volume, &view, 0.1);
                for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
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
                    let stats = r.render(&view).unwrap();
                    let image = r.read_back(view.background).unwrap();
                    let memory = gpu.memory_stats();
                    let held =
                        |c: Category| memory.by_category.iter().find(|(k, _)| *k == c).unwrap().1;
                    if mode == Mode::ObjectAligned {
                        assert!(
                            held(Category::Stacks) >= 3 * (volume.bytes()),
                            "three stacks resident"
                        );
                        assert_eq!(held(Category::Volume), 0);
                    } else {
                        assert_eq!(held(Category::Stacks), 0);
                    }
                    let label = format!("{spec} {name} {mode:?}");
                    let floor = min_psnr_db(&label);
                    let db = common::assert_psnr_floor(&label, &image, &truth, [0; 3], floor);
                    println!("{label} k={}: {db:.2} dB", stats.subdivision);
                }
            }
        }
    });
}

/// Floors about 1 dB under what lavapipe measured (160², 1.5×, step 1 voxel, against the
/// reference at 0.1), shown beside each.
fn min_psnr_db(label: &str) -> f64 {
    const FLOORS: [(&str, f64); 12] = [
        ("marschner-lobb:41 face ImageAligned", 60.2),  // 61.29
        ("marschner-lobb:41 face ObjectAligned", 61.7), // 62.79
        ("marschner-lobb:41 oblique ImageAligned", 38.9), // 39.93
        ("marschner-lobb:41 oblique ObjectAligned", 41.3), // 42.31
        ("marschner-lobb:41 below ImageAligned", 36.9), // 37.95
        ("marschner-lobb:41 below ObjectAligned", 39.4), // 40.45
        ("shepp-logan:64 face ImageAligned", 31.9),     // 32.99
        ("shepp-logan:64 face ObjectAligned", 36.2),    // 37.23
        ("shepp-logan:64 oblique ImageAligned", 31.7),  // 32.75
        ("shepp-logan:64 oblique ObjectAligned", 34.9), // 35.96
        ("shepp-logan:64 below ImageAligned", 32.7),    // 33.70
        ("shepp-logan:64 below ObjectAligned", 36.1),   // 37.10
    ];
    FLOORS
        .iter()
        .find(|(name, _)| *name == label)
        .unwrap_or_else(|| panic!("no floor for {label}"))
        .1
}

/// Opacity is corrected for the real distance between drawn slices (spacing / k / |cos θ|), so
/// the number of intermediate slices changes the image only by discretisation.
#[test]
fn intermediate_slice_count_does_not_change_brightness() {
    let volume = synthetic::from_spec("sphere:40").unwrap();
    with_gpu(256 << 20, |gpu| {
        let mut view = magnified_view(
            &volume,
            TransferFunction::preset("grayscale").unwrap(),
            DVec3::new(0.3, 0.5, 1.0),
            DVec3::Y,
            128,
            1.5,
        );
        let mut means = Vec::new();
        for n in [0, 1, 3, 7] {
            view.inter = Intermediate::Fixed(n);
            means.push(mean_brightness(&render(
                gpu,
                &volume,
                &view,
                Mode::ObjectAligned,
            )));
        }
        println!("mean brightness for k = 1, 2, 4, 8: {means:.2?}");
        let spread = means.iter().copied().fold(f64::MIN, f64::max)
            - means.iter().copied().fold(f64::MAX, f64::min);
        assert!(
            spread <= 0.01 * means[3],
            "brightness moves with k: {means:.2?}"
        );
        assert!(means[3] > 5.0, "the sphere is visible");
    });
}

/// Compositing order is a choice in the design: front to back ("under": src ONE_MINUS_DST_ALPHA,
/// dst ONE, slices and blocks reversed) gives the back-to-front image within rounding.
#[test]
fn front_to_back_compositing_matches_back_to_front() {
    let volume = synthetic::from_spec("shepp-logan:64").unwrap();
    with_gpu(256 << 20, |gpu| {
        for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
            let view = magnified_view(
                &volume,
                TransferFunction::preset("phantom").unwrap(),
                DVec3::new(0.4, -0.7, 0.6),
                DVec3::Z,
                144,
                1.5,
            );
            let mut images = Vec::new();
            for compositing in [
                Compositing::BackToFront,
                Compositing::FrontToBack { early: None },
            ] {
                let mut r = SliceRenderer::new(
                    gpu,
                    &volume,
                    &view,
                    RenderConfig {
                        mode,
                        compositing,
                        ..Default::default()
                    },
                )
                .unwrap();
                r.render(&view).unwrap();
                images.push(r.read_back(view.background).unwrap());
            }
            let diff = volslice::metrics::max_abs_diff(&images[0], &images[1]);
            // Two blank images would agree perfectly.
            assert!(
                volslice::metrics::mean_brightness(&images[0]) > 5.0,
                "{mode:?}: a blank image"
            );
            println!(
                "{mode:?}: front-to-back vs back-to-front: max {diff}/255, {:.1} dB",
                psnr(&images[0], &images[1])
            );
            assert!(
                diff <= 1,
                "{mode:?}: the compositing orders differ by {diff}/255"
            );
        }
    });
}
