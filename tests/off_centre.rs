//! The viewer's off-centre projection (issue 34: the volume centred in the area the panel
//! leaves): a W×H frame whose projection centre sits P/2 left of the image centre, cut to its
//! first W − P columns, is the (W − P)×H frame of the same camera centred, for every drawing
//! and for the CPU reference, which computes its own rays; and the shifted GPU frame matches
//! the shifted reference.

mod common;

use common::{assert_psnr_floor, view_from, with_gpu};
use volslice::config::*;
use volslice::metrics::psnr;
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::scene::{Blend, Mode, View};
use volslice::volume::synthetic;

const ROOM: u64 = 256 << 20;
/// The free area's width, the panel's (half of it a whole number of pixels) and the height.
const FREE: u32 = 72;
const PANEL: u32 = 60;
const HEIGHT: u32 = 64;

/// The view at FREE × HEIGHT, centred, and at (FREE + PANEL) × HEIGHT, its centre moved left by
/// half the panel.
fn views(blend: Blend) -> (View, View) {
    let volume = synthetic::from_spec("marschner-lobb:32").unwrap();
    let mut centred = view_from(&volume, "band", [0.5, 1.0, 0.3], [0.0, 0.0, 1.0], 64, 0.5);
    centred.blend = blend;
    centred.camera.width = FREE;
    centred.camera.height = HEIGHT;
    let mut shifted = centred.clone();
    shifted.camera.width = FREE + PANEL;
    shifted.camera.shift_px = [-(PANEL as f64) / 2.0, 0.0];
    (centred, shifted)
}

fn left(image: &image::RgbImage) -> image::RgbImage {
    image::imageops::crop_imm(image, 0, 0, FREE, HEIGHT).to_image()
}

#[test]
fn a_shifted_centre_draws_the_centred_view_beside_the_panel() {
    let volume = synthetic::from_spec("marschner-lobb:32").unwrap();
    for blend in [Blend::Composite, Blend::Max] {
        let (centred, shifted) = views(blend);
        // The reference alone: its own rays, shifted, give its own centred image.
        let truth = reference::render(&volume, &centred, 0.25);
        let truth_shifted = reference::render(&volume, &shifted, 0.25);
        assert_eq!(truth_shifted.dimensions(), (FREE + PANEL, HEIGHT));
        let cut = left(&truth_shifted);
        assert_psnr_floor(&format!("{blend:?} reference"), &cut, &truth, [0; 3], 60.0);
        // The right of the shifted reference is past the volume: background only.
        let past = image::imageops::crop_imm(&truth_shifted, FREE + 8, 0, PANEL - 8, HEIGHT);
        assert!(
            past.to_image().pixels().all(|p| p.0 == [0, 0, 0]),
            "{blend:?}"
        );
        with_gpu(ROOM, |gpu| {
            for (mode, drawing) in [
                (Mode::ImageAligned, Drawing::Slices),
                (Mode::ImageAligned, Drawing::Marched),
                (Mode::ObjectAligned, Drawing::Slices),
                (Mode::ObjectAligned, Drawing::Marched),
            ] {
                if blend != Blend::Composite && drawing == Drawing::Slices {
                    continue;
                }
                let config = RenderConfig {
                    mode,
                    drawing,
                    blend,
                    units: Units::blocks(3),
                    ..RenderConfig::default()
                };
                let draw = |view: &View| {
                    let mut r = SliceRenderer::new(gpu, &volume, view, config).unwrap();
                    r.render(view).unwrap();
                    r.read_back(view.background).unwrap()
                };
                let (plain, moved) = (draw(&centred), draw(&shifted));
                let label = format!("{blend:?} {mode:?} {drawing:?}");
                let same = assert_psnr_floor(&label, &left(&moved), &plain, [0; 3], 60.0);
                let db = psnr(&moved, &truth_shifted);
                println!(
                    "{label}: cut vs centred {same:.2} dB, shifted vs shifted reference {db:.2} dB"
                );
                assert_psnr_floor(&label, &moved, &truth_shifted, [0; 3], 40.0);
            }
        });
    }
}
