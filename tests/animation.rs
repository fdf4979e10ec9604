//! `render --orbit N` (issue 35, animations out): the frames go to numbered PNGs, one GIF or
//! one APNG; each decodes to N frames, and frame k is `render` of frame k's camera (written as
//! a scene by the test from the library's own view, turned k·360/N° about the up axis). Bad
//! animation outputs are usage errors named before any work.

use image::AnimationDecoder;
use std::path::Path;
use std::process::{Command, Output};
use volslice::metrics::psnr;
use volslice::scene::{Mode, Scene, TfClassification};

const VOLUME: &str = "synthetic:marschner-lobb:32";
const N: u32 = 3;

fn volslice(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(args)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .expect("the binary runs")
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `render` of frame k's camera, computed here: the default view turned about its up axis.
fn frame_rendered_alone(dir: &Path, k: u32) -> image::RgbImage {
    let volume = volslice::volume::synthetic::from_spec("marschner-lobb:32").unwrap();
    let scene = Scene {
        volume: Some(VOLUME.into()),
        image: [64, 48],
        tf: volslice::transfer::TransferFunction::preset("viridis").unwrap(),
        ..Scene::default()
    };
    let mut view = scene.view(&volume);
    let up = view.camera.basis().up;
    view.camera = view.camera.orbited(up, k as f64 * 360.0 / N as f64);
    let alone = Scene::from_view(
        &view,
        (VOLUME.into(), None),
        Mode::ImageAligned,
        TfClassification::Post,
    );
    let scene_path = dir.join(format!("frame{k}.json"));
    std::fs::write(&scene_path, alone.to_json()).unwrap();
    let png = dir.join(format!("alone{k}.png"));
    ok(volslice(&[
        "render",
        "--scene",
        scene_path.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]));
    image::open(&png).unwrap().into_rgb8()
}

fn decoded(frames: Vec<image::Frame>) -> Vec<image::RgbImage> {
    frames
        .into_iter()
        .map(|f| image::DynamicImage::ImageRgba8(f.into_buffer()).into_rgb8())
        .collect()
}

#[test]
fn an_orbit_goes_to_frames_a_gif_and_an_apng_each_frame_its_cameras_render() {
    let dir = tempfile::tempdir().unwrap();
    let at = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let orbit = |output: &str, extra: &[&str]| {
        let n = N.to_string();
        let mut args = vec!["render", VOLUME, "--size", "64x48", "--tf", "viridis"];
        args.extend(["--orbit", &n, "-o", output]);
        args.extend_from_slice(extra);
        ok(volslice(&args))
    };
    orbit(&at("frames"), &[]);
    orbit(&at("orbit.gif"), &["--fps", "10"]);
    orbit(&at("orbit.png"), &["--animate"]);
    let folder: Vec<image::RgbImage> = (0..N)
        .map(|k| {
            image::open(dir.path().join(format!("frames/frame-{k:04}.png")))
                .unwrap()
                .into_rgb8()
        })
        .collect();
    let open =
        |name: &str| std::io::BufReader::new(std::fs::File::open(dir.path().join(name)).unwrap());
    let gif = decoded(
        image::codecs::gif::GifDecoder::new(open("orbit.gif"))
            .unwrap()
            .into_frames()
            .collect_frames()
            .unwrap(),
    );
    let apng = decoded(
        image::codecs::png::PngDecoder::new(open("orbit.png"))
            .unwrap()
            .apng()
            .unwrap()
            .into_frames()
            .collect_frames()
            .unwrap(),
    );
    assert_eq!((gif.len(), apng.len()), (N as usize, N as usize));
    for k in 0..N as usize {
        let alone = frame_rendered_alone(dir.path(), k as u32);
        let lit = alone
            .pixels()
            .filter(|p| p.0.iter().any(|&c| c > 8))
            .count();
        assert!(lit > 64 * 48 / 20, "frame {k} alone is blank");
        assert_eq!(
            folder[k], alone,
            "frame {k}: the folder's PNG is its camera's render"
        );
        assert_eq!(apng[k], alone, "frame {k}: the APNG is lossless");
        let db = psnr(&gif[k], &alone);
        println!("frame {k}: GIF (256 colours) vs its camera's render {db:.2} dB");
        assert!(db >= 30.0, "frame {k}: GIF {db:.2} dB");
    }
    // The orbit turns: its frames differ.
    assert!(psnr(&folder[0], &folder[1]) < 30.0 && psnr(&folder[1], &folder[2]) < 30.0);
}

#[test]
fn bad_animation_outputs_are_usage_errors_named_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("one.png");
    let missing = dir.path().join("no/such/frames");
    for (args, says) in [
        (
            vec!["--orbit", "3", "-o", png.to_str().unwrap()],
            "--animate",
        ),
        (
            vec!["--orbit", "3", "-o", missing.to_str().unwrap()],
            "does not exist",
        ),
        (vec!["--orbit", "0"], "0"),
        (vec!["--animate", "-o", png.to_str().unwrap()], "--orbit"),
        (vec!["--orbit", "2", "--frames", "4"], "--frames"),
        (vec!["--orbit", "2", "--fps", "0"], "frames a second"),
    ] {
        let mut all = vec!["render", VOLUME];
        all.extend(args.iter().copied());
        let out = volslice(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: '{says}' not in {err}");
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing written"
    );
}

/// `render --time all|A..B` renders the series: frame k is `render --time (A + k)` with the same
/// range, to the bit; a span past the series, or `--time all` given to another command, is a
/// usage error naming the file and the time axis.
#[test]
fn a_time_series_renders_frame_by_frame_as_each_time_point_alone() {
    let dir = tempfile::tempdir().unwrap();
    let series = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/nifti_4d.nii.gz"
    );
    let at = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let common = ["--range", "0,1000", "--size", "40x32", "--tf", "viridis"];
    let run = |extra: &[&str]| {
        let mut args = vec!["render", series];
        args.extend_from_slice(&common);
        args.extend_from_slice(extra);
        volslice(&args)
    };
    ok(run(&["--time", "all", "-o", &at("all")]));
    ok(run(&["--time", "1..2", "--animate", "-o", &at("span.png")]));
    let open =
        |name: &str| std::io::BufReader::new(std::fs::File::open(dir.path().join(name)).unwrap());
    let span = decoded(
        image::codecs::png::PngDecoder::new(open("span.png"))
            .unwrap()
            .apng()
            .unwrap()
            .into_frames()
            .collect_frames()
            .unwrap(),
    );
    assert_eq!(span.len(), 2);
    let mut alone = Vec::new();
    for t in 0..3 {
        let png = at(&format!("t{t}.png"));
        // `--frame` is the same flag.
        ok(run(&["--frame", &t.to_string(), "-o", &png]));
        let image = image::open(&png).unwrap().into_rgb8();
        let lit = image
            .pixels()
            .filter(|p| p.0.iter().any(|&c| c > 8))
            .count();
        assert!(lit > 40 * 32 / 20, "time point {t} alone is blank");
        let frame = image::open(dir.path().join(format!("all/frame-{t:04}.png"))).unwrap();
        assert_eq!(frame.into_rgb8(), image, "--time all's frame {t}");
        alone.push(image);
    }
    assert_eq!(
        (span[0].clone(), span[1].clone()),
        (alone[1].clone(), alone[2].clone())
    );
    assert!(
        psnr(&alone[0], &alone[2]) < 40.0,
        "the time points look alike"
    );
    // Without --range every frame takes the first time point's (0 .. 639, as info says).
    let info = ok(volslice(&["info", series, "--time", "0"]));
    let info = String::from_utf8_lossy(&info.stdout).into_owned();
    assert!(
        info.contains("range:    0 .. 639") && info.contains("time:     3 time points"),
        "{info}"
    );
    let bare = |extra: &[&str]| {
        let mut args = vec!["render", series, "--size", "40x32", "--tf", "viridis"];
        args.extend_from_slice(extra);
        ok(volslice(&args))
    };
    bare(&["--time", "all", "-o", &at("ranged")]);
    bare(&[
        "--time",
        "2",
        "--range",
        "0,639",
        "-o",
        &at("t2-ranged.png"),
    ]);
    assert_eq!(
        image::open(dir.path().join("ranged/frame-0002.png"))
            .unwrap()
            .into_rgb8(),
        image::open(dir.path().join("t2-ranged.png"))
            .unwrap()
            .into_rgb8(),
        "the series keeps the first time point's range"
    );
    let past = run(&["--time", "1..5", "-o", &at("past.gif")]);
    let err = String::from_utf8_lossy(&past.stderr);
    assert_eq!(past.status.code(), Some(2), "{err}");
    assert!(
        err.contains("nifti_4d.nii.gz") && err.contains("holds 3 time points"),
        "{err}"
    );
    let one = run(&["--time", "7", "-o", &at("seven.png")]);
    let err = String::from_utf8_lossy(&one.stderr);
    assert!(
        !one.status.success() && err.contains("--time 7") && err.contains("holds 3"),
        "{err}"
    );
    let info = volslice(&["info", series, "--time", "all"]);
    assert_eq!(info.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&info.stderr).contains("only `render`"));
}

/// A scene of the default view of `VOLUME` turned `degrees` about its up axis, drawn with `tf`.
fn keyframe(dir: &Path, name: &str, degrees: f64, tf: &[[f64; 5]]) -> std::path::PathBuf {
    let volume = volslice::volume::synthetic::from_spec("marschner-lobb:32").unwrap();
    let tf = volslice::transfer::TransferFunction::new(tf.to_vec()).unwrap();
    let scene = Scene {
        volume: Some(VOLUME.into()),
        image: [64, 48],
        tf: tf.clone(),
        ..Scene::default()
    };
    let mut view = scene.view(&volume);
    let up = view.camera.basis().up;
    view.camera = view.camera.orbited(up, degrees);
    view.tf = tf;
    let scene = Scene::from_view(
        &view,
        (VOLUME.into(), None),
        Mode::ImageAligned,
        TfClassification::Post,
    );
    let path = dir.join(format!("{name}.json"));
    std::fs::write(&path, scene.to_json()).unwrap();
    path
}

fn rendered(dir: &Path, scene: &Path) -> image::RgbImage {
    let png = dir.join("rendered.png");
    ok(volslice(&[
        "render",
        "--scene",
        scene.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]));
    image::open(&png).unwrap().into_rgb8()
}

/// `render --keyframes a.json b.json --between 4`: five frames; the first and last are each
/// keyframe's own render to the bit, and the middle one is the view halfway, computed here on
/// its own (the camera turned half as far about the up axis, each TF point's numbers
/// averaged), to 40 dB. A keyframe drawn another way is refused by name.
#[test]
fn keyframes_interpolate_the_camera_and_the_tf_between_saved_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tf_a = [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.3, 0.2, 0.4, 1.0, 0.0],
        [1.0, 1.0, 1.0, 1.0, 0.5],
    ];
    let tf_b = [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.5, 1.0, 0.3, 0.0, 0.1],
        [1.0, 1.0, 0.9, 0.2, 0.9],
    ];
    let tf_mid: Vec<[f64; 5]> = tf_a
        .iter()
        .zip(&tf_b)
        .map(|(p, q)| std::array::from_fn(|c| (p[c] + q[c]) / 2.0))
        .collect();
    let (a, b) = (keyframe(d, "a", 0.0, &tf_a), keyframe(d, "b", 80.0, &tf_b));
    let mid = keyframe(d, "mid", 40.0, &tf_mid);
    let frames = d.join("frames");
    ok(volslice(&[
        "render",
        "--keyframes",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--between",
        "4",
        "-o",
        frames.to_str().unwrap(),
    ]));
    let frame = |k: u32| {
        image::open(volslice::animation::AnimationTarget::frame_path(&frames, k))
            .unwrap()
            .into_rgb8()
    };
    assert!(!volslice::animation::AnimationTarget::frame_path(&frames, 5).exists());
    let (first, middle, last) = (frame(0), frame(2), frame(4));
    assert_eq!(
        first.as_raw(),
        rendered(d, &a).as_raw(),
        "frame 0 is a.json"
    );
    assert_eq!(last.as_raw(), rendered(d, &b).as_raw(), "frame 4 is b.json");
    let flat = image::RgbImage::from_pixel(64, 48, *middle.get_pixel(0, 0));
    assert_ne!(middle.as_raw(), flat.as_raw(), "the middle frame is drawn");
    assert_ne!(middle.as_raw(), first.as_raw());
    assert_ne!(middle.as_raw(), last.as_raw());
    let halfway = rendered(d, &mid);
    let db = psnr(&middle, &halfway);
    assert!(
        db >= 40.0,
        "the middle frame is the view halfway: {db:.2} dB"
    );
    // Drawn another way: refused, naming the keyframe and the field.
    let mut other: Scene = Scene::from_file(&b).unwrap();
    other.mode = Mode::ObjectAligned;
    let other_path = d.join("object.json");
    std::fs::write(&other_path, other.to_json()).unwrap();
    let out = volslice(&[
        "render",
        "--keyframes",
        a.to_str().unwrap(),
        other_path.to_str().unwrap(),
        "-o",
        d.join("x.gif").to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("object.json: its \"mode\" differs"),
        "{stderr}"
    );
}

/// `--time all --channel all` animates every channel of every time point (an OME-Zarr with t
/// and c axes), each channel keeping its first time point's range throughout (as `info` gives
/// it): frame t is `render --time t` of a scene listing those ranges, frame 0 is `render --time
/// 0 --channel all` itself, and the channels show (frame 0 is not channel 0's alone).
#[test]
fn a_series_of_several_channels_animates_every_channel() {
    let dir = tempfile::tempdir().unwrap();
    let store = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/tcz.ome.zarr");
    let at = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let run = |extra: &[&str]| {
        let mut args = vec!["render", store, "--size", "40x32"];
        args.extend_from_slice(extra);
        ok(volslice(&args))
    };
    run(&["--time", "all", "--channel", "all", "-o", &at("all")]);
    let frame = |t: usize| {
        image::open(dir.path().join(format!("all/frame-{t:04}.png")))
            .unwrap()
            .into_rgb8()
    };
    let info = ok(volslice(&[
        "info",
        store,
        "--channel",
        "all",
        "--time",
        "0",
    ]));
    let ranges: Vec<[f64; 2]> = String::from_utf8_lossy(&info.stdout)
        .lines()
        .filter_map(|l| {
            l.strip_prefix("channel ")?
                .split_once(": values ")
                .map(|x| x.1)
        })
        .map(|r| {
            let (lo, hi) = r.split_once(" .. ").unwrap();
            [lo.trim().parse().unwrap(), hi.trim().parse().unwrap()]
        })
        .collect();
    assert_eq!(ranges.len(), 2, "{}", String::from_utf8_lossy(&info.stdout));
    let scene = dir.path().join("ranges.json");
    let channels: Vec<serde_json::Value> = ranges
        .iter()
        .map(|r| serde_json::json!({ "range": r }))
        .collect();
    std::fs::write(
        &scene,
        serde_json::json!({ "volume": store, "channels": channels }).to_string(),
    )
    .unwrap();
    let png = at("plain0.png");
    run(&["--time", "0", "--channel", "all", "-o", &png]);
    let plain = image::open(&png).unwrap().into_rgb8();
    assert_eq!(
        frame(0).as_raw(),
        plain.as_raw(),
        "frame 0 is time point 0's render"
    );
    for t in 0..3 {
        let png = at(&format!("t{t}.png"));
        let scene = scene.to_str().unwrap();
        run(&["--scene", scene, "--time", &t.to_string(), "-o", &png]);
        let alone = image::open(&png).unwrap().into_rgb8();
        let flat = image::RgbImage::from_pixel(40, 32, *alone.get_pixel(0, 0));
        assert_ne!(alone.as_raw(), flat.as_raw(), "time point {t} is drawn");
        assert_eq!(frame(t).as_raw(), alone.as_raw(), "--time all's frame {t}");
    }
    run(&["--time", "0", "--channel", "0", "-o", &at("c0.png")]);
    let channel0 = image::open(at("c0.png")).unwrap().into_rgb8();
    assert_ne!(
        frame(0).as_raw(),
        channel0.as_raw(),
        "every channel is drawn"
    );
}
