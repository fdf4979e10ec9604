//! The two layouts of several channels drawn together (issue 35): layout B (one image a
//! channel, `ChannelLayout::Separate`) draws layout A's image (the channels packed as one
//! image's components) to the bit in both modes, slices and marched, composite, max and min,
//! holding exactly what the plan predicted; hiding a channel frees its images and uploads no
//! more than A does; and under a budget a hidden channel's bytes go to the others.

mod common;

use common::channel_scenes::*;
use common::with_gpu;
use volslice::config::*;
use volslice::render::SliceRenderer;
use volslice::residency::Category;
use volslice::scene::{Blend, Mode, View};
use volslice::source::channels::ChannelVolumes;
use volslice::vk::Gpu;
use volslice::volume::Volume;

const ROOM: u64 = 512 << 20;

fn with_layout(config: RenderConfig, channel_layout: ChannelLayout) -> RenderConfig {
    RenderConfig {
        channel_layout,
        ..config
    }
}

/// The ledger's bytes of block images (3D images and stacks).
fn block_bytes_held(gpu: &Gpu) -> u64 {
    gpu.memory_stats()
        .by_category
        .iter()
        .filter(|(c, _)| matches!(c, Category::Volume | Category::Stacks))
        .map(|&(_, bytes)| bytes)
        .sum()
}

/// Draws `view` in `config`, and returns the image, the plan's block bytes and the ledger's.
fn draw_counted(
    gpu: &std::sync::Arc<Gpu>,
    source: &ChannelVolumes,
    view: &View,
    config: RenderConfig,
) -> (image::RgbImage, u64, u64) {
    let mut r = SliceRenderer::new(gpu, source, view, config).unwrap();
    r.render(view).unwrap();
    let image = r.read_back(view.background).unwrap();
    (image, r.plan().block_bytes, block_bytes_held(gpu))
}

#[test]
fn separate_images_draw_the_packed_image_to_the_bit_in_every_drawing_and_blend() {
    with_gpu(ROOM, |gpu| {
        for count in [2, 3] {
            for blend in [Blend::Composite, Blend::Max, Blend::Min] {
                let source = ChannelVolumes::of_volumes("test", channels(count, blend)).unwrap();
                let view = channel_view(&source, channel_views(count, blend), blend);
                for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
                    for drawing in [Drawing::Slices, Drawing::Marched] {
                        let label =
                            format!("{count} channels {} {mode:?} {drawing:?}", blend.label());
                        let base = config(mode, drawing, blend);
                        let (packed, packed_plan, packed_held) = draw_counted(
                            gpu,
                            &source,
                            &view,
                            with_layout(base, ChannelLayout::Packed),
                        );
                        let (separate, separate_plan, separate_held) = draw_counted(
                            gpu,
                            &source,
                            &view,
                            with_layout(base, ChannelLayout::Separate),
                        );
                        assert!(
                            max_difference(&packed, &image::RgbImage::new(SIZE, SIZE)) > 40,
                            "{label}: it draws something"
                        );
                        assert!(
                            packed.as_raw() == separate.as_raw(),
                            "{label}: separate images differ from packed by {}/255",
                            max_difference(&packed, &separate)
                        );
                        // The plan charged what the device holds, in both layouts.
                        assert_eq!(
                            packed_plan, packed_held,
                            "{label}: packed plan against ledger"
                        );
                        assert_eq!(
                            separate_plan, separate_held,
                            "{label}: separate plan against ledger"
                        );
                        println!("{label}: identical; block bytes packed {packed_held}, separate {separate_held}");
                    }
                }
                // Channel 0 hidden: the one at the volume binding is neither held nor fetched.
                let mut hidden = view.clone();
                hidden.channels[0].visible = false;
                let base = config(Mode::ImageAligned, Drawing::Marched, blend);
                let (packed, ..) = draw_counted(
                    gpu,
                    &source,
                    &hidden,
                    with_layout(base, ChannelLayout::Packed),
                );
                let (separate, ..) = draw_counted(
                    gpu,
                    &source,
                    &hidden,
                    with_layout(base, ChannelLayout::Separate),
                );
                assert!(
                    max_difference(&packed, &image::RgbImage::new(SIZE, SIZE)) > 40,
                    "channel 0 hidden: it draws something"
                );
                assert!(
                    packed.as_raw() == separate.as_raw(),
                    "{count} channels {}, channel 0 hidden: separate differs from packed by {}/255",
                    blend.label(),
                    max_difference(&packed, &separate)
                );
            }
        }
    });
}

/// `config`'s renderer of `three` draws with every channel shown, then with channel 1
/// hidden: the two images, block bytes held and images resident, and what the hiding uploaded.
struct Hidden {
    shown: (image::RgbImage, u64, usize),
    hidden: (image::RgbImage, u64, usize),
    uploaded: usize,
    /// Shown again: the image, the blocks uploaded to, and the texel bytes uploaded against
    /// those of the first upload.
    again: Option<(image::RgbImage, usize, (u64, u64))>,
}

fn hide_channel_1(
    gpu: &std::sync::Arc<Gpu>,
    three: &ChannelVolumes,
    config: RenderConfig,
    show_again: bool,
) -> Hidden {
    let mut view = channel_view(three, channel_views(3, Blend::Composite), Blend::Composite);
    let mut r = SliceRenderer::new(gpu, three, &view, config).unwrap();
    let state = |r: &mut SliceRenderer, view: &View| {
        r.render(view).unwrap();
        let image = r.read_back(view.background).unwrap();
        assert_eq!(
            block_bytes_held(gpu),
            r.plan().block_bytes,
            "plan against ledger"
        );
        (
            image,
            block_bytes_held(gpu),
            r.block_summary().resident_images,
        )
    };
    let shown = state(&mut r, &view);
    let first_upload = r.uploaded_bytes();
    view.channels[1].visible = false;
    let uploaded = r.set_transfer_function(three, &view).unwrap();
    let hidden = state(&mut r, &view);
    let again = show_again.then(|| {
        view.channels[1].visible = true;
        let before = r.uploaded_bytes();
        let uploaded = r.set_transfer_function(three, &view).unwrap();
        let bytes = r.uploaded_bytes() - before;
        (state(&mut r, &view).0, uploaded, (bytes, first_upload))
    });
    Hidden {
        shown,
        hidden,
        uploaded,
        again,
    }
}

#[test]
fn hiding_a_channel_frees_its_images_uploads_no_more_than_packed_and_draws_its_image() {
    with_gpu(ROOM, |gpu| {
        for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
            let three = ChannelVolumes::of_volumes("three", three_balls(true)).unwrap();
            let base = RenderConfig {
                units: Units::blocks(3),
                ..config(mode, Drawing::Marched, Blend::Composite)
            };
            let b = hide_channel_1(
                gpu,
                &three,
                with_layout(base, ChannelLayout::Separate),
                true,
            );
            let a = hide_channel_1(gpu, &three, with_layout(base, ChannelLayout::Packed), false);
            let ((_, shown_bytes, shown_images), (_, hidden_bytes, hidden_images)) =
                (&b.shown, &b.hidden);
            // Each block kept two of its three images (and the lone ball's blocks went); the
            // packed blocks kept all their bytes but the lone ball's.
            assert!(
                hidden_images * 3 <= shown_images * 2 && hidden_bytes * 3 <= shown_bytes * 2,
                "{mode:?}: channel 1 hidden holds {hidden_images} images, {hidden_bytes} bytes; shown {shown_images}, {shown_bytes}"
            );
            // Hiding uploads only the blocks whose neighbours changed level or emptiness,
            // as the packed layout does: a kept block keeps its other channels' images.
            assert_eq!(
                b.uploaded, a.uploaded,
                "{mode:?}: blocks uploaded on hiding"
            );
            assert!(
                max_difference(&a.shown.0, &a.hidden.0) > 10,
                "{mode:?}: hiding channel 1 changes the image"
            );
            for (what, x, y) in [
                ("shown", &a.shown.0, &b.shown.0),
                ("hidden", &a.hidden.0, &b.hidden.0),
            ] {
                assert!(
                    x.as_raw() == y.as_raw(),
                    "{mode:?}: separate with channel 1 {what} differs from packed by {}/255",
                    max_difference(x, y)
                );
            }
            // Shown again: its images come back, and so does the image.
            let (again, uploaded, (bytes, first)) = b.again.expect("shown again");
            assert!(
                uploaded > 0,
                "{mode:?}: showing a channel uploads its images"
            );
            // A kept block gets channel 1's images alone (the blocks whose neighbours change, by
            // the lone ball's, are made anew whole), so showing it again uploads less than the
            // first upload of all three channels did; remaking every block uploads as much.
            println!("{mode:?}: shown again: {bytes} bytes uploaded, the first upload {first}");
            assert!(
                bytes < first,
                "{mode:?}: showing channel 1 again uploaded {bytes} bytes, the first upload {first}"
            );
            assert!(
                again.as_raw() == b.shown.0.as_raw(),
                "{mode:?}: shown again differs"
            );
            println!(
                "{mode:?}: hidden: separate {hidden_images} of {shown_images} images, {hidden_bytes} of {shown_bytes} bytes; packed {} of {} bytes; {} blocks uploaded in both",
                a.hidden.1, a.shown.1, b.uploaded
            );
        }
    });
}

#[test]
fn under_one_budget_a_hidden_channel_gives_its_bytes_to_the_others_only_when_separate() {
    // 64³, 32³ blocks (33³ images with the shared border), three channels with channel 1
    // hidden: packed, each block still holds four components; separate, two images.
    let volumes: Vec<Volume> = vec![
        field_volume("ball a", 64, ball([-0.3, 0.15, 0.0], 0.8)),
        field_volume("ball b", 64, ball([0.3, -0.15, 0.1], 0.7)),
        field_volume("ball c", 64, ball([0.0, 0.4, -0.4], 0.5)),
    ];
    let three = ChannelVolumes::of_volumes("three", volumes).unwrap();
    let mut view = channel_view(&three, channel_views(3, Blend::Composite), Blend::Composite);
    view.channels[1].visible = false;
    let base = RenderConfig {
        units: Units::blocks(5),
        ..config(Mode::ImageAligned, Drawing::Marched, Blend::Composite)
    };
    // Room for half the separate blocks at full resolution.
    let budget = with_gpu(ROOM, |gpu| {
        let r = SliceRenderer::new(
            gpu,
            &three,
            &view,
            with_layout(base, ChannelLayout::Separate),
        )
        .unwrap();
        r.plan().fixed.total() + r.plan().block_bytes * 2 / 3
    });
    let plan_of = |layout| {
        with_gpu(budget, |gpu| {
            let mut r = SliceRenderer::new(gpu, &three, &view, with_layout(base, layout)).unwrap();
            r.render(&view).unwrap();
            assert!(
                gpu.memory_stats().peak <= budget,
                "{layout:?}: the ledger's peak passes the budget"
            );
            let plan = r.plan();
            (plan.error, plan.per_level.clone(), plan.block_bytes)
        })
    };
    let (packed_error, packed_levels, packed_bytes) = plan_of(ChannelLayout::Packed);
    let (separate_error, separate_levels, separate_bytes) = plan_of(ChannelLayout::Separate);
    println!("budget {budget}: packed error {packed_error:.1} {packed_levels:?} {packed_bytes} B; separate {separate_error:.1} {separate_levels:?} {separate_bytes} B");
    assert!(separate_error > 0.0, "the budget lowers some blocks");
    assert!(
        separate_error < packed_error,
        "the hidden channel's bytes go to the others when separate: error {separate_error} against packed {packed_error}"
    );
}
