//! Marched blocks: each block's slices (image-aligned, or object-aligned with intermediate
//! ones) composited in the fragment shader must give the slices' image (the same plane samples, summed in 32-bit floats instead of the target) in
//! both compositing orders, shaded too, from an oblique view and from one whose planes lie
//! exactly on block faces (every sample at a shared face must belong to one box, not both or
//! neither); from inside the volume it must match the reference (where slices, which take eq.
//! 4's spacing per vertex, fall short); and it must take far fewer fragments to do it.

mod common;

use common::{edges, view_from, with_gpu};
use glam::DVec3;
use volslice::config::*;
use volslice::metrics::{max_abs_diff, psnr};
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::scene::{Mode, View};
use volslice::vk::Gpu;
use volslice::volume::{synthetic, Volume};

fn draw(
    gpu: &std::sync::Arc<Gpu>,
    volume: &Volume,
    view: &View,
    options: RenderConfig,
) -> (image::RgbImage, u64) {
    let mut r = SliceRenderer::new(gpu, volume, view, options).unwrap();
    let stats = r.render(view).unwrap();
    let image = r.read_back(view.background).unwrap();
    (image, stats.fragments_shaded.expect("occlusion queries"))
}

#[test]
fn marched_blocks_draw_the_slices_image() {
    // 41³: odd, so the planes through the centre sit on voxel centres, where block faces are.
    let volume = synthetic::from_spec("marschner-lobb:41").unwrap();
    let oblique = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 128, 1.0);
    // Looking straight down z: every plane is parallel to the blocks' z faces, and those faces
    // lie on planes.
    let on_faces = view_from(&volume, "ramp", [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], 128, 1.0);
    let mut inside = view_from(&volume, "ramp", [0.3, 0.2, 1.0], [0.0, 1.0, 0.0], 128, 1.0);
    inside.camera.eye = DVec3::new(3.0, -2.0, 9.0);
    inside.camera.target = DVec3::new(-3.0, 1.0, -9.0);
    let mut shaded = oblique.clone();
    shaded.shading.enabled = true;
    with_gpu(256 << 20, |gpu| {
        for (name, view) in [
            ("oblique", &oblique),
            ("on faces", &on_faces),
            ("inside", &inside),
            ("shaded", &shaded),
        ] {
            let truth = reference::render(&volume, view, 0.25);
            let mut undecided = None;
            for (mode, compositing) in [
                (Mode::ImageAligned, Compositing::BackToFront),
                (Mode::ImageAligned, Compositing::FrontToBack { early: None }),
                (Mode::ObjectAligned, Compositing::BackToFront),
                (
                    Mode::ObjectAligned,
                    Compositing::FrontToBack { early: None },
                ),
            ] {
                let sliced = RenderConfig {
                    mode,
                    units: Units::blocks(3),
                    compositing,
                    drawing: Drawing::Slices,
                    ..RenderConfig::default()
                };
                let marched = RenderConfig {
                    drawing: Drawing::Marched,
                    ..sliced
                };
                let (slices, slice_fragments) = draw(gpu, &volume, view, sliced);
                let (blocks, block_fragments) = draw(gpu, &volume, view, marched);
                let diff = max_abs_diff(&blocks, &slices);

                let (p_slices, p_blocks) = (psnr(&slices, &truth), psnr(&blocks, &truth));
                println!(
                    "{name} {mode:?} {compositing:?}: max difference {diff}/255; PSNR slices {p_slices:.2}, marched {p_blocks:.2} dB; fragments {slice_fragments} → {block_fragments}"
                );
                if name == "inside" {
                    // Slices interpolate the ray's spacing (eq. 4) between their vertices,
                    // which near the eye are far apart in angle; marched blocks take it per
                    // pixel, and so match the reference where slices do not.
                    assert!(
                        p_blocks > 40.0 && p_blocks > p_slices,
                        "inside {mode:?} {compositing:?}: marched {p_blocks:.2} dB, slices {p_slices:.2}"
                    );
                } else if mode == Mode::ImageAligned {
                    assert!(
                        diff <= 2,
                        "{name} {mode:?} {compositing:?}: marched differs from slices by {diff}/255"
                    );
                } else {
                    // Object-aligned: 0 pixels over 2/255, except where a plane sample lies
                    // within the rasteriser's sub-pixel precision of the silhouette edge of a
                    // drawn box (computed in f64 from the scene, `common::edges`). There slices
                    // count the sample by the snapped quad's coverage and marched blocks by the
                    // ray's box interval, and at a grazing angle one sample can weigh 66/255;
                    // nudging the eye by 0.003 voxel moves such pixels elsewhere, with the
                    // reference between the two answers, so neither is the wrong one. Everywhere
                    // else, shared faces included, the two agree within rounding.
                    let precision = 0.5f64.powi(gpu.info().sub_pixel_precision_bits as i32);
                    let undecided = undecided.get_or_insert_with(|| {
                        edges::edge_decided_pixels(&volume, view, 3, precision)
                    });
                    let mut off = Vec::new();
                    for (x, y, a) in blocks.enumerate_pixels() {
                        let b = slices.get_pixel(x, y);
                        if a.0.iter().zip(b.0).any(|(p, q)| p.abs_diff(q) > 2) {
                            let edge = undecided.contains(&(x, y));
                            println!(
                                "  off pixel ({x}, {y}): marched {:?} sliced {:?} truth {:?}; sample on a silhouette edge: {edge}",
                                a.0,
                                b.0,
                                truth.get_pixel(x, y).0
                            );
                            if !edge {
                                off.push((x, y));
                            }
                        }
                    }
                    assert!(
                        off.is_empty(),
                        "{name} {mode:?} {compositing:?}: pixels {off:?} differ by more than 2/255 away from any silhouette edge"
                    );
                    // The exemption must stay a thin set of edge pixels, not the image.
                    let share = undecided.len() as f64 / (blocks.width() * blocks.height()) as f64;
                    assert!(
                        share < 0.02,
                        "{name}: {} pixels ({:.1} %) have a sample on an edge",
                        undecided.len(),
                        share * 100.0
                    );
                }
                assert!(
                    p_blocks >= p_slices - 0.3,
                    "{name} {mode:?} {compositing:?}: marched {p_blocks:.2} dB against slices {p_slices:.2}"
                );
                assert!(
                    block_fragments * 4 < slice_fragments,
                    "{name}: {block_fragments} fragments marched against {slice_fragments} sliced"
                );
            }
        }
    });
}
