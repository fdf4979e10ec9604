//! Several channels drawn together (issue 35): two and three channels against the CPU
//! reference (`reference::render_channels`, its own formulas) in both modes, slices and
//! marched, composite, max and min; a hidden channel gives the others alone and frees the
//! blocks only it showed; one channel listed draws the plain volume to the bit; the planner
//! charges every channel; and what cannot draw several channels says so.

mod common;

use common::channel_scenes::*;
use common::{assert_psnr_floor, view_from, with_gpu};
use volslice::config::*;
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::scene::{Blend, ChannelSpec, Mode, Scene};
use volslice::source::channels::ChannelVolumes;

const ROOM: u64 = 512 << 20;
/// The floor every drawing and blend must reach against the reference. lavapipe measured
/// 45.8 dB (three channels, object-aligned composite) to 71 dB (96², step 0.5 voxel; the
/// reference at step 0.25).
const FLOOR_DB: f64 = 40.0;

#[test]
fn two_and_three_channels_match_the_reference_in_every_drawing_and_blend() {
    with_gpu(ROOM, |gpu| {
        for count in [2, 3] {
            for blend in [Blend::Composite, Blend::Max, Blend::Min] {
                let source = ChannelVolumes::of_volumes("test", channels(count, blend)).unwrap();
                let view = channel_view(&source, channel_views(count, blend), blend);
                let truth = reference::render_channels(&source.volumes().unwrap(), &view, 0.25);
                image::RgbImage::save(
                    &truth,
                    common::output_dir()
                        .join(format!("channels_{count}_{}_reference.png", blend.label())),
                )
                .unwrap();
                for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
                    for drawing in [Drawing::Slices, Drawing::Marched] {
                        let image = draw(gpu, &source, &view, config(mode, drawing, blend));
                        let label =
                            format!("{count} channels {} {mode:?} {drawing:?}", blend.label());
                        image
                            .save(common::output_dir().join(format!(
                                "channels_{count}_{}_{mode:?}_{drawing:?}.png",
                                blend.label()
                            )))
                            .unwrap();
                        let db = assert_psnr_floor(&label, &image, &truth, [0; 3], FLOOR_DB);
                        println!("{label}: {db:.2} dB");
                    }
                }
            }
        }
    });
}

#[test]
fn a_hidden_channel_gives_the_others_alone_and_frees_the_blocks_only_it_showed() {
    with_gpu(ROOM, |gpu| {
        for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
            for drawing in [Drawing::Slices, Drawing::Marched] {
                let three = ChannelVolumes::of_volumes("three", three_balls(true)).unwrap();
                let mut shown = channel_views(3, Blend::Composite);
                let mut view = channel_view(&three, shown.clone(), Blend::Composite);
                let config = RenderConfig {
                    units: Units::blocks(3),
                    ..config(mode, drawing, Blend::Composite)
                };
                let mut r = SliceRenderer::new(gpu, &three, &view, config).unwrap();
                let all_resident = r.block_summary().resident_images;
                shown[1].visible = false;
                view.channels = shown.clone();
                // Hiding re-plans: the lone ball's blocks go, and what is drawn is the others'.
                r.set_transfer_function(&three, &view).unwrap();
                let hidden_resident = r.block_summary().resident_images;
                r.render(&view).unwrap();
                let hidden = r.read_back(view.background).unwrap();
                drop(r);
                assert!(
                    hidden_resident < all_resident,
                    "{mode:?} {drawing:?}: {hidden_resident} block images with channel 1 hidden, {all_resident} with it shown"
                );

                let mut others = three_balls(false);
                others.remove(1);
                let two = ChannelVolumes::of_volumes("two", others).unwrap();
                let mut alone = shown.clone();
                alone.remove(1);
                let mut view_two = channel_view(&two, alone, Blend::Composite);
                view_two.camera = view.camera;
                let expected = draw(gpu, &two, &view_two, config);
                let blank = image::RgbImage::new(SIZE, SIZE);
                assert!(
                    max_difference(&expected, &blank) > 40,
                    "the others alone draw something"
                );
                let diff = max_difference(&hidden, &expected);
                println!("{mode:?} {drawing:?}: hidden vs the others alone: max {diff}/255; {hidden_resident} of {all_resident} block images");
                assert!(diff <= 1, "{mode:?} {drawing:?}: channel 1 hidden differs from the others alone by {diff}/255");
            }
        }
    });
}

#[test]
fn one_channel_listed_draws_the_plain_volume_to_the_bit() {
    let volume = field_volume("ball", N, ball([0.1, 0.0, -0.1], 0.8));
    let points = vec![[0.0, 0.9, 0.5, 0.1, 0.0], [1.0, 0.9, 0.8, 0.6, 0.4]];
    let plain = Scene {
        tf: tf(&points),
        range: Some([10.0, 240.0]),
        image: [SIZE, SIZE],
        ..Scene::default()
    };
    let listed = Scene {
        channels: Some(vec![ChannelSpec {
            tf: Some(tf(&points)),
            range: Some([10.0, 240.0]),
            colour: Some([1.0; 3]),
            visible: Some(true),
        }]),
        image: [SIZE, SIZE],
        ..Scene::default()
    };
    let (plain_view, listed_view) = (plain.view(&volume), listed.view(&volume));
    assert!(
        listed_view.channels.is_empty(),
        "one channel is the plain path"
    );
    with_gpu(ROOM, |gpu| {
        for mode in [Mode::ImageAligned, Mode::ObjectAligned] {
            let config = config(mode, Drawing::Slices, Blend::Composite);
            let mut r = SliceRenderer::new(gpu, &volume, &plain_view, config).unwrap();
            r.render(&plain_view).unwrap();
            let a = r.read_back(plain_view.background).unwrap();
            drop(r);
            let mut r = SliceRenderer::new(gpu, &volume, &listed_view, config).unwrap();
            r.render(&listed_view).unwrap();
            let b = r.read_back(listed_view.background).unwrap();
            drop(r);
            assert!(
                max_difference(&a, &image::RgbImage::new(SIZE, SIZE)) > 40,
                "it draws something"
            );
            assert_eq!(
                a.as_raw(),
                b.as_raw(),
                "{mode:?}: one channel listed differs from the plain volume"
            );
        }
    });
    // Its colour tints the TF: a red channel is the plain volume's red alone.
    let red = Scene {
        channels: Some(vec![ChannelSpec {
            colour: Some([1.0, 0.0, 0.0]),
            ..ChannelSpec::default()
        }]),
        ..listed.clone()
    };
    let red_view = red.view(&volume);
    assert!(red_view
        .tf
        .points()
        .iter()
        .all(|p| p[2] == 0.0 && p[3] == 0.0));
}

#[test]
fn the_planner_charges_every_channel_and_a_budget_holds_with_coarser_blocks() {
    let list = channels(3, Blend::Composite);
    let single = list[0].clone();
    let three = ChannelVolumes::of_volumes("three", list).unwrap();
    let view = channel_view(&three, channel_views(3, Blend::Composite), Blend::Composite);
    let whole = RenderConfig {
        units: Units::Whole,
        ..RenderConfig::default()
    };
    with_gpu(ROOM, |gpu| {
        let one = {
            let v = view_from(
                &single,
                "ramp",
                [0.6, -0.9, 0.5],
                [0.0, 0.0, 1.0],
                SIZE,
                0.5,
            );
            let r = SliceRenderer::new(gpu, &single, &v, whole).unwrap();
            r.block_summary().resident_bytes
        };
        let r = SliceRenderer::new(gpu, &three, &view, whole).unwrap();
        let all = r.block_summary();
        drop(r);
        // Three channels of u8 are RGBA8: four bytes a voxel (an image's size is rounded up to
        // the device's alignment, so one channel's may hold more than a byte a voxel).
        let voxels = (N * N * N) as u64;
        assert!(
            all.resident_bytes >= 4 * voxels && all.resident_bytes > one && one >= voxels,
            "three channels in one RGBA8 image: {} bytes, one channel {one}",
            all.resident_bytes
        );

        // Under a budget that holds half the blocks' bytes, blocks go coarser and the ledger
        // never passes it.
        let config = config(Mode::ImageAligned, Drawing::Slices, Blend::Composite);
        let mut r = SliceRenderer::new(gpu, &three, &view, config).unwrap();
        let full = r.block_summary();
        let budget = full.fixed_bytes + full.resident_bytes / 2;
        r.set_budget(&three, &view, budget).unwrap();
        r.render(&view).unwrap();
        let image = r.read_back(view.background).unwrap();
        let lowered = r.block_summary();
        let stats = gpu.memory_stats();
        drop(r);
        assert!(
            lowered.resident_bytes <= full.resident_bytes / 2,
            "{} of {}",
            lowered.resident_bytes,
            full.resident_bytes
        );
        assert!(
            lowered.per_level[..lowered.per_level.len() - 1]
                .iter()
                .sum::<usize>()
                > 0,
            "some blocks are coarser"
        );
        assert!(
            stats.peak <= ROOM && stats.held <= budget,
            "held {} over {budget}",
            stats.held
        );
        let truth = reference::render_channels(&three.volumes().unwrap(), &view, 0.25);
        let db = assert_psnr_floor("3 channels at half the bytes", &image, &truth, [0; 3], 25.0);
        println!(
            "3 channels at half the blocks' bytes: {db:.2} dB, {} bytes of blocks",
            lowered.resident_bytes
        );
        assert!(gpu.set_budget(ROOM));
    });
}

fn volslice(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(args)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .expect("the binary runs")
}

fn fixture(name: &str) -> String {
    format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// A MetaImage of `channels` interleaved u8 channels, 4×3×2, in a folder of its own.
fn meta_of_channels(dir: &std::path::Path, channels: usize) -> String {
    let path = dir.join(format!("c{channels}.mha"));
    let mut bytes = format!(
        "ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementNumberOfChannels = {channels}\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n"
    )
    .into_bytes();
    bytes.extend((0..24 * channels).map(|i| (i * 7 % 251) as u8));
    std::fs::write(&path, bytes).unwrap();
    path.display().to_string()
}

#[test]
fn the_command_line_draws_every_channel_and_refuses_what_cannot_be_drawn_by_name() {
    let out = common::output_dir().join("channels_cli");
    std::fs::create_dir_all(&out).unwrap();
    let three = fixture("meta_channels.mha");
    let png = out.join("all.png").display().to_string();
    let o = volslice(&[
        "render",
        &three,
        "--channel",
        "all",
        "-o",
        &png,
        "--size",
        "64x64",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let image = image::open(&png).unwrap().to_rgb8();
    assert!(
        max_difference(&image, &image::RgbImage::new(64, 64)) > 20,
        "it draws something"
    );

    // One image a channel (`--channel-layout separate`) draws the same.
    let separate = out.join("separate.png").display().to_string();
    let o = volslice(&[
        "render",
        &three,
        "--channel",
        "all",
        "--channel-layout",
        "separate",
        "-o",
        &separate,
        "--size",
        "64x64",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        image::open(&separate).unwrap().to_rgb8().as_raw(),
        image.as_raw()
    );

    // A scene's "channels" draws the same, and hiding one changes the image.
    let scene = out.join("all.json");
    std::fs::write(
        &scene,
        format!("{{\"volume\": \"{three}\", \"image\": [64, 64], \"channels\": []}}"),
    )
    .unwrap();
    let again = out.join("again.png").display().to_string();
    let o = volslice(&[
        "render",
        "--scene",
        &scene.display().to_string(),
        "-o",
        &again,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        image::open(&again).unwrap().to_rgb8().as_raw(),
        image.as_raw()
    );
    std::fs::write(&scene, format!("{{\"volume\": \"{three}\", \"image\": [64, 64], \"channels\": [{{}}, {{\"visible\": false}}, {{}}]}}")).unwrap();
    let o = volslice(&[
        "render",
        "--scene",
        &scene.display().to_string(),
        "-o",
        &again,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_ne!(
        image::open(&again).unwrap().to_rgb8().as_raw(),
        image.as_raw()
    );

    let refused = |args: &[&str], words: &[&str]| {
        let o = volslice(args);
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!o.status.success(), "{args:?} was drawn");
        assert!(!e.contains("panicked"), "{e}");
        for w in words {
            assert!(e.contains(w), "{args:?}: '{w}' not in: {e}");
        }
    };
    let five = meta_of_channels(&out, 5);
    refused(
        &["render", &five, "--channel", "all", "-o", &png],
        &["c5.mha", "channel", "5", "at most 4"],
    );
    refused(
        &[
            "render",
            &three,
            "--channel",
            "all",
            "--shading",
            "-o",
            &png,
        ],
        &["meta_channels.mha", "shading", "--channel C"],
    );
    refused(
        &[
            "render",
            &three,
            "--channel",
            "all",
            "--blocking",
            "2n",
            "-o",
            &png,
        ],
        &["2^{2N} tiles"],
    );
    // A scene listing two channels for a file of three.
    let two = out.join("two.json");
    std::fs::write(
        &two,
        format!("{{\"volume\": \"{three}\", \"channels\": [{{}}, {{\"visible\": false}}]}}"),
    )
    .unwrap();
    refused(
        &["render", "--scene", &two.display().to_string(), "-o", &png],
        &["2 channels", "meta_channels.mha", "holds 3"],
    );
    refused(
        &["render", &three, "--channel", "7", "-o", &png],
        &["meta_channels.mha", "7", "holds 3"],
    );
}

#[test]
fn a_scene_of_channels_round_trips_through_its_file() {
    let source = ChannelVolumes::of_volumes("three", channels(3, Blend::Composite)).unwrap();
    let mut shown = channel_views(3, Blend::Composite);
    shown[2].visible = false;
    let view = channel_view(&source, shown, Blend::Composite);
    let scene = Scene::from_view(
        &view,
        ("/data/three.mha".into(), None),
        Mode::ImageAligned,
        Default::default(),
    );
    let text = scene.to_json();
    let back = Scene::from_json(&text, std::path::Path::new(".")).unwrap();
    assert_eq!(back, scene, "{text}");
    let again = back.view(&source);
    assert_eq!(again.channels, view.channels);
    // A channel's TF that is not one is an error naming the channel.
    let bad = r#"{"channels": [{"tf": "no-such-preset"}, {}]}"#;
    let e = Scene::from_json(bad, std::path::Path::new(".")).unwrap_err();
    assert!(e.contains("channels[0].tf"), "{e}");
    let e = Scene::from_json(
        r#"{"channels": [{}, {}, {}, {}, {}]}"#,
        std::path::Path::new("."),
    )
    .unwrap_err();
    assert!(e.contains("at most 4"), "{e}");
}

/// The cost of channels under one budget: 1, 2 and 3 channels of 64³ (the balls and the
/// Marschner–Lobb) at the same budget, each against its own reference. Layout A holds 1, 2 and
/// 4 bytes a voxel, so more channels mean coarser blocks; the ledger stays under the budget and
/// every image keeps its structure. Prints the PSNR of each (the closing note's figures).
#[test]
fn the_cost_of_channels_under_one_budget() {
    let n = 64;
    let volumes = [
        field_volume("ball a", n, ball([-0.3, 0.15, 0.0], 0.8)),
        field_volume("ball b", n, ball([0.3, -0.15, 0.1], 0.7)),
        field_volume("ml", n, volslice::volume::synthetic::marschner_lobb),
    ];
    let views = channel_views(3, Blend::Composite);
    // Half of one channel's voxels, whatever the count.
    let budget_blocks = (n * n * n / 2) as u64;
    let mut figures = Vec::new();
    with_gpu(ROOM, |gpu| {
        for count in 1..=3 {
            let config = RenderConfig {
                units: Units::blocks(4),
                ..config(Mode::ImageAligned, Drawing::Slices, Blend::Composite)
            };
            let (image, truth, summary, stats, budget) = if count == 1 {
                let mut view = view_from(
                    &volumes[0],
                    "ramp",
                    [0.6, -0.9, 0.5],
                    [0.0, 0.0, 1.0],
                    SIZE,
                    0.5,
                );
                view.tf = views[0].tf.tinted(views[0].colour, true);
                view.range = views[0].range;
                let mut r = SliceRenderer::new(gpu, &volumes[0], &view, config).unwrap();
                let budget = r.block_summary().fixed_bytes + budget_blocks;
                r.set_budget(&volumes[0], &view, budget).unwrap();
                r.render(&view).unwrap();
                let image = r.read_back(view.background).unwrap();
                let summary = r.block_summary();
                drop(r);
                (
                    image,
                    reference::render(&volumes[0], &view, 0.25),
                    summary,
                    gpu.memory_stats(),
                    budget,
                )
            } else {
                let source = ChannelVolumes::of_volumes("c", volumes[..count].to_vec()).unwrap();
                let view = channel_view(&source, views[..count].to_vec(), Blend::Composite);
                let mut r = SliceRenderer::new(gpu, &source, &view, config).unwrap();
                let budget = r.block_summary().fixed_bytes + budget_blocks;
                r.set_budget(&source, &view, budget).unwrap();
                r.render(&view).unwrap();
                let image = r.read_back(view.background).unwrap();
                let summary = r.block_summary();
                drop(r);
                (
                    image,
                    reference::render_channels(&source.volumes().unwrap(), &view, 0.25),
                    summary,
                    gpu.memory_stats(),
                    budget,
                )
            };
            assert!(
                stats.peak <= ROOM && summary.resident_bytes <= budget_blocks,
                "{count}: {} bytes of blocks over {budget_blocks}",
                summary.resident_bytes
            );
            assert!(
                stats.held <= budget,
                "{count}: held {} over {budget}",
                stats.held
            );
            let db = assert_psnr_floor(&format!("{count} channels"), &image, &truth, [0; 3], 22.0);
            println!("{count} channel(s) at {budget_blocks} bytes of blocks: {db:.2} dB, {} bytes resident, per level {:?}", summary.resident_bytes, summary.per_level);
            figures.push(db);
            assert!(gpu.set_budget(ROOM));
        }
    });
    // Four bytes a voxel against one, under the same bytes: the three channels' blocks go
    // coarser, and it shows.
    assert!(
        figures[2] < figures[0],
        "PSNR of 1, 2, 3 channels: {figures:?}"
    );
}
