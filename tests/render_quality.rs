//! The Vulkan renderer against the CPU reference on lavapipe: Marschner–Lobb and the phantom from
//! three viewpoints, at step 0.5 voxel, with the validation layer on.

mod common;

use common::{output_dir, view_from, with_gpu};
use volslice::config::*;
use volslice::metrics::{coverage, psnr};
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::volume::synthetic;

const VIEWS: [(&str, [f64; 3], [f64; 3]); 3] = [
    ("face", [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
    ("oblique", [0.6, 0.5, 0.62], [0.0, 0.0, 1.0]),
    ("below", [0.15, -0.2, -1.0], [0.0, 1.0, 0.0]),
];

/// Thresholds are set from measurement on lavapipe (llvmpipe 22.3, 160×160, step 0.5 against a
/// reference at step 0.1): the lowest PSNR over the three views was 41.4 dB for Marschner–Lobb
/// and 38.6 dB for the phantom; each floor sits about 2.5 dB under that, above the 30 dB.
fn check(spec: &str, tf: &str, min_psnr_db: f64) {
    let volume = synthetic::from_spec(spec).unwrap();
    with_gpu(256 << 20, |gpu| {
        for (name, eye, up) in VIEWS {
            let view = view_from(&volume, tf, eye, up, 160, 0.5);
            let mut renderer =
                SliceRenderer::new(gpu, &volume, &view, RenderConfig::default()).unwrap();
            renderer.render(&view).unwrap();
            let gpu_image = renderer.read_back(view.background).unwrap();
            let reference_image = reference::render(&volume, &view, 0.1);
            let tag = spec.replace(':', "_");
            gpu_image
                .save(output_dir().join(format!("{tag}_{name}_gpu.png")))
                .unwrap();
            reference_image
                .save(output_dir().join(format!("{tag}_{name}_ref.png")))
                .unwrap();
            let db = psnr(&gpu_image, &reference_image);
            println!("{spec} {name}: PSNR {db:.2} dB");
            assert!(
                coverage(&gpu_image, [0, 0, 0]) > 0.05,
                "{spec} {name}: image is blank"
            );
            assert!(
                db >= min_psnr_db,
                "{spec} {name}: PSNR {db:.2} dB < {min_psnr_db}"
            );
        }
    });
}

#[test]
fn marschner_lobb_matches_reference() {
    check("marschner-lobb:41", "ramp", 39.0);
}

#[test]
fn phantom_matches_reference() {
    check("shepp-logan:64", "phantom", 36.0);
}
