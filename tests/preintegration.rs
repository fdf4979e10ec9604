//! Pre-integrated classification (Engel, Kraus & Ertl 2001), marched and sliced: at step 1 on
//! Marschner–Lobb 41³, the oblique view of the tests, it is far closer to the CPU reference
//! (step 0.25) than post-classification at the same step, in both modes, both drawings and both
//! compositing orders, shaded too; the two orders give the same image, and early termination
//! (in depth slabs, or in culling waves) a close one; slices and marched blocks draw nearly the
//! same image; across a block face it leaves no seam; its planes pass through voxel centres; its
//! table is in the ledger; and 2^{2N} tiles are refused it.

mod common;

use common::{assert_psnr_floor, view_from, with_gpu};
use volslice::config::*;
use volslice::metrics::{max_abs_diff, psnr};
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::scene::{Mode, TfClassification, View};
use volslice::vk::Gpu;
use volslice::volume::{synthetic, ScalarType, Volume, VoxelData};

fn draw(
    gpu: &std::sync::Arc<Gpu>,
    volume: &Volume,
    view: &View,
    config: RenderConfig,
) -> image::RgbImage {
    let mut r = SliceRenderer::new(gpu, volume, view, config).unwrap();
    r.render(view).unwrap();
    r.read_back(view.background).unwrap()
}

fn config(mode: Mode, classification: TfClassification, compositing: Compositing) -> RenderConfig {
    drawn(Drawing::Marched, mode, classification, compositing)
}

fn drawn(
    drawing: Drawing,
    mode: Mode,
    classification: TfClassification,
    compositing: Compositing,
) -> RenderConfig {
    RenderConfig {
        mode,
        classification,
        compositing,
        units: Units::blocks(3),
        drawing,
        ..RenderConfig::default()
    }
}

#[test]
fn preintegrated_beats_post_classification_at_step_one() {
    let volume = synthetic::from_spec("marschner-lobb:41").unwrap();
    let oblique = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 128, 1.0);
    let mut shaded = oblique.clone();
    shaded.shading.enabled = true;
    with_gpu(256 << 20, |gpu| {
        for (name, view) in [("oblique", &oblique), ("shaded", &shaded)] {
            let truth = reference::render(&volume, view, 0.25);
            for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
                let draw_as = |classification, compositing| {
                    draw(
                        gpu,
                        &volume,
                        view,
                        config(mode, classification, compositing),
                    )
                };
                let pre = TfClassification::PreIntegrated;
                let post = draw_as(TfClassification::Post, Compositing::BackToFront);
                let pre_ftb = draw_as(pre, Compositing::FrontToBack { early: None });
                // Early termination: in depth slabs with marks between them, and with block
                // culling in waves.
                let pre_early =
                    [false, true].map(|cull| draw_as(pre, Compositing::early(0.99, cull)));
                let pre = draw_as(pre, Compositing::BackToFront);
                let (p_post, p_pre) = (psnr(&post, &truth), psnr(&pre, &truth));
                let orders = max_abs_diff(&pre, &pre_ftb);
                println!("{name} {mode:?}: post {p_post:.2} dB, pre-integrated {p_pre:.2} dB; orders differ by {orders}/255");
                assert_psnr_floor(
                    &format!("{name} {mode:?} pre-integrated"),
                    &pre,
                    &truth,
                    [0; 3],
                    20.0,
                );
                assert!(
                    p_pre > p_post + 3.0,
                    "{name} {mode:?}: pre {p_pre:.2} dB, post {p_post:.2} dB"
                );
                assert!(
                    orders <= 2,
                    "{name} {mode:?}: the two orders differ by {orders}/255"
                );
                for (image, how) in pre_early.iter().zip(["in slabs", "with culling"]) {
                    let db = psnr(image, &pre);
                    println!("  early termination {how} against back to front: {db:.2} dB");
                    assert!(
                        db >= 40.0,
                        "{name} {mode:?}: early termination {how} {db:.2} dB"
                    );
                }
            }
        }
    });
}

/// Every stretch of a ray is integrated once: 8³ blocks draw what the whole volume as one block
/// draws, within rounding (the segments that cross a block face are cut there and each piece is
/// taken by one block), in both modes.
#[test]
fn preintegrated_blocks_leave_no_seam() {
    let volume = synthetic::from_spec("marschner-lobb:41").unwrap();
    let view = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 128, 1.0);
    with_gpu(256 << 20, |gpu| {
        for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
            let pre = config(
                mode,
                TfClassification::PreIntegrated,
                Compositing::BackToFront,
            );
            let blocks = draw(gpu, &volume, &view, pre);
            let whole = draw(
                gpu,
                &volume,
                &view,
                RenderConfig {
                    units: Units::Whole,
                    ..pre
                },
            );
            let lit = whole.pixels().filter(|p| p.0[0] > 8).count();
            assert!(
                lit > 128 * 128 / 10,
                "{mode:?}: the whole-volume image is blank"
            );
            let diff = max_abs_diff(&blocks, &whole);
            let off = blocks
                .pixels()
                .zip(whole.pixels())
                .filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 2))
                .count();
            println!("{mode:?}: 8³ blocks against one block: {diff}/255, {off} pixels over 2/255");
            // Not identical by design: a segment that crosses a face is cut there, and the two
            // pieces take the trilinear value at the face instead of the straight line from
            // front to back. A piece lost or taken twice would show along every face.
            assert!(
                diff <= 4 && off <= 8,
                "{mode:?}: blocks differ from the whole volume by {diff}/255 at {off} pixels"
            );
        }
    });
}

/// The table is a 256² RGBA16F image in the ledger's LUT category (the 1D LUT's 32 KiB for
/// post-classification), and a TF change re-uploads it.
#[test]
fn the_table_is_charged_and_follows_the_tf() {
    use volslice::residency::Category;
    let volume = synthetic::from_spec("marschner-lobb:24").unwrap();
    let mut view = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 64, 1.0);
    with_gpu(64 << 20, |gpu| {
        let lut_bytes = |classification| {
            let r = SliceRenderer::new(
                gpu,
                &volume,
                &view,
                config(Mode::ImageAligned, classification, Compositing::BackToFront),
            )
            .unwrap();
            let held = gpu
                .memory_stats()
                .by_category
                .iter()
                .find(|c| c.0 == Category::Lut)
                .map_or(0, |c| c.1);
            drop(r);
            held
        };
        let (post, pre) = (
            lut_bytes(TfClassification::Post),
            lut_bytes(TfClassification::PreIntegrated),
        );
        println!("LUT bytes: post {post}, pre-integrated {pre}");
        assert!((4096 * 8..256 * 256 * 8).contains(&post), "{post}");
        assert!(pre >= 256 * 256 * 8, "{pre}");

        let pre = config(
            Mode::ImageAligned,
            TfClassification::PreIntegrated,
            Compositing::BackToFront,
        );
        let mut r = SliceRenderer::new(gpu, &volume, &view, pre).unwrap();
        r.render(&view).unwrap();
        let ramp = r.read_back(view.background).unwrap();
        view.tf = volslice::transfer::TransferFunction::preset("band").unwrap();
        r.set_transfer_function(&volume, &view).unwrap();
        r.render(&view).unwrap();
        let band = r.read_back(view.background).unwrap();
        let fresh = draw(gpu, &volume, &view, pre);
        assert!(
            max_abs_diff(&band, &ramp) > 20,
            "the TF change did not show"
        );
        assert_eq!(
            max_abs_diff(&band, &fresh),
            0,
            "a re-planned renderer draws what a new one does"
        );
    });
}

/// Slices pre-integrate the segment behind each plane, to where the pixel's ray meets the next
/// plane, its back value sampled in the slice's own block (clamped to the block's faces where
/// the segment leaves it). Unlike marched blocks they do not cut segments at faces: the piece
/// between where a ray enters a block's visible box and its first plane is not drawn, and the
/// last plane's segment runs a whole spacing. So on the phantom, whose edges are empty, sliced
/// pre-integration is far closer to the reference than sliced post-classification and close to
/// marched pre-integration, in both modes, both orders and shaded; early termination and 8³
/// blocks against one block change it little.
#[test]
fn slices_preintegrate_nearly_as_marched_blocks_do() {
    let volume = synthetic::from_spec("shepp-logan:64").unwrap();
    let plain = view_from(
        &volume,
        "phantom",
        [0.6, -0.7, 0.4],
        [0.0, 0.0, 1.0],
        128,
        1.0,
    );
    let mut shaded = plain.clone();
    shaded.shading.enabled = true;
    let (pre, post) = (TfClassification::PreIntegrated, TfClassification::Post);
    with_gpu(256 << 20, |gpu| {
        for (name, view) in [("plain", &plain), ("shaded", &shaded)] {
            let truth = reference::render(&volume, view, 0.25);
            for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
                let draw_as = |drawing, classification, compositing, units| {
                    let config = RenderConfig {
                        units,
                        ..drawn(drawing, mode, classification, compositing)
                    };
                    draw(gpu, &volume, view, config)
                };
                let (back, early) = (Compositing::BackToFront, Compositing::early(0.99, true));
                let blocks = Units::blocks(3);
                let sliced = draw_as(Drawing::Slices, pre, back, blocks);
                let label = format!("{name} {mode:?} sliced pre-integrated");
                let p_pre = assert_psnr_floor(&label, &sliced, &truth, [0; 3], 25.0);
                let p_post = psnr(&draw_as(Drawing::Slices, post, back, blocks), &truth);
                let p_marched = psnr(&draw_as(Drawing::Marched, pre, back, blocks), &truth);
                let ftb = draw_as(
                    Drawing::Slices,
                    pre,
                    Compositing::FrontToBack { early: None },
                    blocks,
                );
                let orders = max_abs_diff(&sliced, &ftb);
                let early_db = psnr(&draw_as(Drawing::Slices, pre, early, blocks), &sliced);
                let whole_db = psnr(&draw_as(Drawing::Slices, pre, back, Units::Whole), &sliced);
                println!("{label}: {p_pre:.2} dB (post {p_post:.2}, marched {p_marched:.2}); orders {orders}/255; early termination {early_db:.2} dB, one block {whole_db:.2} dB against it");
                assert!(
                    p_pre > p_post + 2.5,
                    "{label}: {p_pre:.2} dB, post {p_post:.2} dB"
                );
                assert!(
                    p_pre > p_marched - 1.5,
                    "{label}: {p_pre:.2} dB, marched {p_marched:.2} dB"
                );
                assert!(
                    orders <= 2,
                    "{label}: the two orders differ by {orders}/255"
                );
                assert!(
                    early_db >= 40.0,
                    "{label}: early termination {early_db:.2} dB"
                );
                assert!(
                    whole_db >= 40.0,
                    "{label}: one block against 8³ blocks {whole_db:.2} dB"
                );
            }
        }
    });
}

/// Pre-integrated image-aligned planes pass through voxel centres (the one nearest the box
/// centre, `VoxelFrame::central_voxel`): seen along an axis of a volume with an even number of
/// voxels, where planes from the box centre would fall halfway between voxel centres, they take
/// the object-aligned stack's planes, so both modes draw the same image, and the linear
/// segments pre-integration assumes are exact, so it beats post-classification by far.
#[test]
fn preintegrated_planes_pass_through_voxel_centres() {
    let volume = layered_ball(32);
    let along_z = view_from(&volume, "ramp", [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], 128, 1.0);
    let (pre, post) = (TfClassification::PreIntegrated, TfClassification::Post);
    with_gpu(256 << 20, |gpu| {
        let truth = reference::render(&volume, &along_z, 0.25);
        let back = Compositing::BackToFront;
        let stack = draw(
            gpu,
            &volume,
            &along_z,
            drawn(Drawing::Marched, Mode::ObjectAligned, pre, back),
        );
        for drawing in [Drawing::Marched, Drawing::Slices] {
            let draw_as = |classification| {
                let config = drawn(drawing, Mode::ImageAligned, classification, back);
                draw(gpu, &volume, &along_z, config)
            };
            let image = draw_as(pre);
            let label = format!("{drawing:?} pre-integrated along z");
            let p_pre = assert_psnr_floor(&label, &image, &truth, [0; 3], 45.0);
            let p_post = psnr(&draw_as(post), &truth);
            let modes = max_abs_diff(&image, &stack);
            println!("{label}: {p_pre:.2} dB (post {p_post:.2}); {modes}/255 from the object-aligned stack");
            // Slices: their segments past a lateral block face are clamped to it (the README's
            // limitation), 3/255 here.
            assert!(
                modes <= 3,
                "{label}: {modes}/255 from the object-aligned stack"
            );
            assert!(
                p_pre > p_post + 20.0,
                "{label}: {p_pre:.2} dB, post {p_post:.2} dB"
            );
        }
    });
}

/// A ball whose voxels alternate between two values from one z layer to the next: along z the
/// trilinear values zigzag between voxel centres, so where a ray samples them (on the centres,
/// or halfway between, where every sample is the mean) changes the image.
fn layered_ball(side: usize) -> Volume {
    let centre = (side as f64 - 1.0) / 2.0;
    let radius = 0.4 * side as f64;
    let mut data = Vec::with_capacity(side * side * side);
    for z in 0..side {
        for y in 0..side {
            for x in 0..side {
                let r = [x, y, z].map(|i| i as f64 - centre);
                let inside = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt() < radius;
                data.push(match inside {
                    true => 60 + 120 * (z % 2) as u8,
                    false => 0,
                });
            }
        }
    }
    let dims = [side; 3];
    Volume::new(
        "layered ball",
        dims,
        [1.0; 3],
        VoxelData::U8(data.into()),
        ScalarType::U8,
    )
    .unwrap()
}

/// 2^{2N} tiles take post-classification only; asking them for pre-integration is an error that
/// says what works. Sliced and marched 3D blocks take it.
#[test]
fn preintegrated_tiles_are_refused() {
    let tiles = RenderConfig {
        drawing: Drawing::Slices,
        units: Units::Tiles2n {
            log2: 4,
            decimate: true,
        },
        ..config(
            Mode::ObjectAligned,
            TfClassification::PreIntegrated,
            Compositing::BackToFront,
        )
    };
    let error = tiles.validate(false).unwrap_err().to_string();
    assert!(error.contains("--blocking 3n"), "{error}");
    for drawing in [Drawing::Marched, Drawing::Slices] {
        let config = drawn(
            drawing,
            Mode::ObjectAligned,
            TfClassification::PreIntegrated,
            Compositing::BackToFront,
        );
        assert!(config.validate(true).is_ok(), "{drawing:?}");
    }
}
