//! The Vulkan renderer against the CPU reference on lavapipe: Marschner–Lobb and the phantom from
//! three viewpoints, at step 0.5 voxel, with the validation layer on.

mod common;

use common::{assert_psnr_floor, output_dir, view_from, with_gpu};
use volslice::config::*;
use volslice::metrics::coverage;
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::volume::synthetic;

const VIEWS: [(&str, [f64; 3], [f64; 3]); 3] = [
    ("face", [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
    ("oblique", [0.6, 0.5, 0.62], [0.0, 0.0, 1.0]),
    ("below", [0.15, -0.2, -1.0], [0.0, 1.0, 0.0]),
];

/// Floors per view about 1 dB under lavapipe's measurement (llvmpipe 22.3, 160×160, step 0.5
/// against a reference at step 0.1), in the order of `VIEWS`: Marschner–Lobb 57.63 / 41.39 /
/// 41.80 dB, the phantom 38.63 / 40.81 / 39.26 dB.
fn check(spec: &str, tf: &str, floors: [f64; 3]) {
    let volume = synthetic::from_spec(spec).unwrap();
    with_gpu(256 << 20, |gpu| {
        for ((name, eye, up), floor) in VIEWS.into_iter().zip(floors) {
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
            let label = format!("{spec} {name}");
            let db = assert_psnr_floor(&label, &gpu_image, &reference_image, [0; 3], floor);
            println!("{label}: PSNR {db:.2} dB");
            assert!(
                coverage(&gpu_image, [0, 0, 0]) > 0.05,
                "{spec} {name}: image is blank"
            );
        }
    });
}

#[test]
fn marschner_lobb_matches_reference() {
    check("marschner-lobb:41", "ramp", [56.6, 40.3, 40.8]);
}

#[test]
fn phantom_matches_reference() {
    check("shepp-logan:64", "phantom", [37.6, 39.8, 38.2]);
}
