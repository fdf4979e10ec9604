//! Every CLI command and flag family takes effect (issue 13): drawing, blocking, early
//! termination, shading, the camera flags, and the `demo`, `figure4` and `figure11` commands.
//! Each run has VOLSLICE_VALIDATION=1, which makes any validation message a non-zero exit.

use image::RgbImage;
use std::path::Path;
use std::process::{Command, Output};
use volslice::metrics::{coverage, max_abs_diff, psnr};

fn volslice(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(args)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .expect("the binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "volslice {args:?}:\n{err}");
    assert!(!err.contains("vulkan:"), "validation messages: {err}");
    out
}

/// Renders ML 32³ at 64² with `flags`; returns the image and the median counts of fragments
/// rasterised and shaded over two timed frames.
fn render(dir: &Path, name: &str, flags: &[&str]) -> (RgbImage, (u64, u64)) {
    let png = dir.join(format!("{name}.png"));
    let mut args = vec![
        "render",
        "synthetic:marschner-lobb:32",
        "--size",
        "64x64",
        "--step",
        "0.5",
        "--frames",
        "2",
        "-o",
        png.to_str().unwrap(),
    ];
    args.extend_from_slice(flags);
    let out = volslice(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    // "…, median F fragments (S shaded), …": S ran the fragment shader (passed early depth).
    let counts = stdout
        .split("median ")
        .find_map(|part| {
            let (fragments, rest) = part.split_once(" fragments (")?;
            let shaded = rest.split_once(" shaded)")?.0;
            Some((fragments.parse().ok()?, shaded.parse().ok()?))
        })
        .unwrap_or_else(|| panic!("no fragment counts in:\n{stdout}"));
    (image::open(&png).unwrap().to_rgb8(), counts)
}

fn report(dir: &Path, name: &str, flags: &[&str]) -> serde_json::Value {
    let json = dir.join(format!("{name}.json"));
    let mut all = flags.to_vec();
    all.extend_from_slice(&["--report", json.to_str().unwrap()]);
    render(dir, name, &all);
    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

fn not_blank(image: &RgbImage, what: &str) {
    let share = coverage(image, [0, 0, 0]);
    assert!(
        share > 0.1,
        "{what}: only {:.1} % of the image drawn",
        share * 100.0
    );
}

#[test]
fn drawing_blocking_early_termination_and_shading_take_effect() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (marched, marched_fragments) = render(d, "marched", &["--back-to-front"]);
    not_blank(&marched, "marched");

    // Slices: the same planes, one fragment per slice and pixel instead of one per block.
    let (sliced, sliced_fragments) =
        render(d, "sliced", &["--drawing", "slices", "--back-to-front"]);
    let db = psnr(&sliced, &marched);
    println!(
        "slices vs marched {db:.2} dB; fragments {sliced_fragments:?} vs {marched_fragments:?}"
    );
    assert!(db >= 40.0, "slices vs marched {db:.2} dB");
    assert!(sliced_fragments.0 > 5 * marched_fragments.0);

    // Early termination: the depth mask stops fragments before they are shaded (measured: 36444
    // of 67563), the image stays close (37.65 dB).
    let (early, early_fragments) = render(
        d,
        "early",
        &["--drawing", "slices", "--early-termination", "0.9"],
    );
    let db = psnr(&early, &sliced);
    let (early_shaded, sliced_shaded) = (early_fragments.1, sliced_fragments.1);
    println!("early vs sliced {db:.2} dB; shaded {early_shaded} vs {sliced_shaded}");
    assert!(db >= 36.0, "early termination vs sliced {db:.2} dB");
    assert!(
        (early_shaded as f64) < 0.6 * sliced_shaded as f64,
        "early termination saved too little: {early_shaded} of {sliced_shaded} shaded"
    );

    // The default is the fast path: front to back with early termination at 0.99, so fewer
    // fragments are shaded than back to front, and the image stays within 0.99's bound.
    let (fast, fast_fragments) = render(d, "fast", &["--drawing", "slices"]);
    let db = psnr(&fast, &sliced);
    println!(
        "default vs back to front {db:.2} dB; shaded {} vs {sliced_shaded}",
        fast_fragments.1
    );
    assert!(db >= 45.0, "default vs back to front {db:.2} dB");
    assert!(
        fast_fragments.1 < sliced_shaded,
        "the default shaded {} fragments, back to front {sliced_shaded}",
        fast_fragments.1
    );

    // 2^{2N} tiles of 16²: 2 × 2 a slice, 32 slices a stack, three stacks.
    let object = ["--mode", "object", "--drawing", "slices"];
    let (stacks, _) = render(d, "object", &object);
    let tiles_flags = [&object[..], &["--blocking", "2n", "--block-size", "16"]].concat();
    let tiles = report(d, "tiles", &tiles_flags);
    assert_eq!(tiles["blocks"]["blocks"], 3 * 32 * 4, "{}", tiles["blocks"]);
    assert!(tiles["categories"]["stacks"].as_u64().unwrap() > 0);
    let tiled = image::open(d.join("tiles.png")).unwrap().to_rgb8();
    let db = psnr(&tiled, &stacks);
    println!("tiles vs stacks {db:.2} dB");
    assert!(db >= 40.0, "tiles vs stacks {db:.2} dB");

    // Pre-integrated classification: its 256² table in the ledger instead of the 1D LUT, a
    // different image close to post-classification's at this fine step; slices take it too
    // (their own image, near the marched one), 2^{2N} tiles refuse it.
    let pre = report(d, "pre", &["--classification", "pre-integrated"]);
    assert!(
        pre["categories"]["lut"].as_u64().unwrap() >= 256 * 256 * 8,
        "{}",
        pre["categories"]
    );
    let pre_image = image::open(d.join("pre.png")).unwrap().to_rgb8();
    not_blank(&pre_image, "pre-integrated");
    let db = psnr(&pre_image, &marched);
    println!("pre-integrated vs post at step 0.5: {db:.2} dB");
    assert!(
        (30.0..60.0).contains(&db),
        "pre-integrated vs post {db:.2} dB"
    );
    let (sliced_pre, _) = render(
        d,
        "sliced_pre",
        &["--classification", "pre-integrated", "--drawing", "slices"],
    );
    let db = psnr(&sliced_pre, &pre_image);
    println!("sliced against marched pre-integration at step 0.5: {db:.2} dB");
    assert!(
        (30.0..f64::INFINITY).contains(&db),
        "sliced pre-integration {db:.2} dB"
    );
    let refused = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(["render", "synthetic:marschner-lobb:32", "--size", "64x64"])
        .args(["--classification", "pre-integrated", "--mode", "object"])
        .args(["--blocking", "2n", "--drawing", "slices"])
        .args(["-o", d.join("refused.png").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && err.contains("--blocking 3n"),
        "{err}"
    );

    // Sampling: at a budget that lowers blocks, per-block (the default) differs from uniform;
    // slices refuse it by name. Leaping changes no pixel.
    let small = ["--block-size", "8", "--budget", "400KiB"];
    let (per_block, _) = render(d, "per_block", &small);
    let (uniform, _) = render(
        d,
        "uniform",
        &[&small[..], &["--sampling", "uniform"]].concat(),
    );
    let (leapt, _) = render(d, "leapt", &[&small[..], &["--leaping"]].concat());
    not_blank(&per_block, "per-block sampling");
    let db = psnr(&per_block, &uniform);
    println!("per-block vs uniform sampling at 400 KiB: {db:.2} dB");
    assert!(
        (25.0..80.0).contains(&db),
        "per-block vs uniform {db:.2} dB"
    );
    assert!(
        max_abs_diff(&leapt, &per_block) <= 1,
        "leaping changed the image"
    );
    let refused = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(["render", "synthetic:marschner-lobb:32", "--size", "64x64"])
        .args(["--sampling", "per-block", "--drawing", "slices"])
        .args(["-o", d.join("refused.png").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && err.contains("per-block sampling"),
        "{err}"
    );

    // Shading: gradient images resident, a different image.
    let shaded = report(d, "shaded", &["--shading"]);
    assert!(shaded["categories"]["gradients"].as_u64().unwrap() > 0);
    let lit = image::open(d.join("shaded.png")).unwrap().to_rgb8();
    not_blank(&lit, "shaded");
    let db = psnr(&lit, &marched);
    assert!(db < 30.0, "shading changed little: {db:.2} dB");
}

#[test]
fn camera_flags_move_the_camera() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let eye = ["--eye", "0,-100,20", "--target", "0,0,0"];
    let (up, _) = render(d, "up", &[&eye[..], &["--up", "0,0,1"]].concat());
    not_blank(&up, "up +z");
    // Up turned over: the same picture rotated by 180°.
    let (down, _) = render(d, "down", &[&eye[..], &["--up", "0,0,-1"]].concat());
    let turned = image::imageops::rotate180(&down);
    let db = psnr(&turned, &up);
    println!("up -z rotated vs up +z: {db:.2} dB");
    assert!(db >= 35.0, "{db:.2} dB");
    assert!(psnr(&down, &up) < db - 5.0, "up changed nothing");

    // A narrower field of view magnifies.
    let narrow = render(d, "narrow", &[&eye[..], &["--fov", "15"]].concat()).0;
    let wide = render(d, "wide", &[&eye[..], &["--fov", "30"]].concat()).0;
    let (n, w) = (coverage(&narrow, [0; 3]), coverage(&wide, [0; 3]));
    println!("coverage at 15° {n:.3}, at 30° {w:.3}");
    assert!(n > 1.5 * w, "fov 15 covers {n:.3}, fov 30 {w:.3}");

    // Looking at a point to the volume's right (+x is the image's right from -y with up +z)
    // moves the volume left.
    let shifted = render(d, "shifted", &["--eye", "10,-100,20", "--target", "10,0,0"]).0;
    let (cx, shifted_cx) = (centroid_x(&up), centroid_x(&shifted));
    println!("centroid x {cx:.1} → {shifted_cx:.1}");
    assert!(shifted_cx < cx - 3.0, "{cx:.1} → {shifted_cx:.1}");
}

/// The mean column of the drawn pixels, weighted by brightness.
fn centroid_x(image: &RgbImage) -> f64 {
    let (mut sum, mut weight) = (0.0, 0.0);
    for (x, _, p) in image.enumerate_pixels() {
        let w: f64 = p.0.iter().map(|&c| c as f64).sum();
        sum += w * x as f64;
        weight += w;
    }
    sum / weight.max(1.0)
}

#[test]
fn demo_figure4_and_figure11_write_their_images() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let demo = d.join("demo.png");
    let out = volslice(&["demo", "-o", demo.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(
        said.contains("residency") && said.contains("budget"),
        "{said}"
    );
    let image = image::open(&demo).unwrap().to_rgb8();
    not_blank(&image, "demo");
    // Framed to fill most of the frame, and in colour: the phantom's tissues are told apart
    // by hue (a grey image has r = g = b everywhere).
    let covered = volslice::metrics::coverage(&image, [0, 0, 0]);
    assert!(covered > 0.38, "the demo covers {covered:.2} of its image");
    let chroma = image
        .pixels()
        .map(|p| p.0.iter().max().unwrap() - p.0.iter().min().unwrap())
        .filter(|&c| c > 40)
        .count() as f64
        / (image.width() * image.height()) as f64;
    assert!(chroma > 0.2, "{chroma:.2} of the demo is coloured");

    let figure4 = d.join("figure4.png");
    let out = volslice(&["figure4", "-o", figure4.to_str().unwrap(), "--size", "96"]);
    let text = String::from_utf8_lossy(&out.stdout);
    let db = |label: &str| -> f64 {
        text.lines()
            .find(|l| l.starts_with(label))
            .and_then(|l| l.split("PSNR ").nth(1)?.split(' ').next()?.parse().ok())
            .unwrap_or_else(|| panic!("no '{label}' PSNR in:\n{text}"))
    };
    let (off, auto) = (db("inter 0:"), db("inter auto:"));
    println!("figure4 at 96²: inter 0 {off:.2} dB, auto {auto:.2} dB");
    assert!(
        auto > off + 5.0,
        "intermediate slices gain {:.2} dB",
        auto - off
    );
    let panels = image::open(&figure4).unwrap().to_rgb8();
    let (w, h) = panels.dimensions();
    assert!(
        h == 96 && (192..224).contains(&w),
        "two panels side by side: {w}×{h}"
    );

    let figure11 = d.join("figure11.png");
    volslice(&["figure11", "-o", figure11.to_str().unwrap(), "--size", "64"]);
    let panels = image::open(&figure11).unwrap().to_rgb8();
    let (w, h) = panels.dimensions();
    assert!(
        h == 64 && (128..160).contains(&w),
        "unshaded and shaded side by side: {w}×{h}"
    );
    let left = image::imageops::crop_imm(&panels, 0, 0, 64, 64).to_image();
    let right = image::imageops::crop_imm(&panels, w - 64, 0, 64, 64).to_image();
    not_blank(&left, "figure11 unshaded");
    not_blank(&right, "figure11 shaded");
    assert!(psnr(&left, &right) < 30.0, "shading changed little");
}
