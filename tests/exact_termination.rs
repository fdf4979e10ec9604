//! Early termination exact to 8 bits, the default: against back to front, no pixel of the
//! golden scenes (`scripts/golden.sh`'s, through `volslice render` as a user runs it) differs by
//! more than 1/255. The scene the issue measured a loss on (Marschner–Lobb 41³ close up,
//! object-aligned, intermediate slices) shows that the test can fail: a stop at 0.99 changes
//! it by more.

use std::path::Path;
use std::process::Command;
use volslice::metrics::{max_abs_diff, psnr};

mod common;

/// Renders `args` to `out` through the binary, validation layers on.
fn render(args: &[&str], out: &Path) -> image::RgbImage {
    let output = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .arg("render")
        .args(args)
        .arg("-o")
        .arg(out)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .expect("the binary runs");
    assert!(
        output.status.success(),
        "render {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    image::open(out).unwrap().into_rgb8()
}

/// The default's and a stop at 0.99's largest difference from `baseline` (back to front), in
/// units of 8 bits.
fn differences(dir: &Path, name: &str, args: &[&str], baseline: &[&str]) -> (u8, u8) {
    let with = |extra: &[&str], tag: &str| {
        let all: Vec<&str> = args.iter().chain(extra).copied().collect();
        render(&all, &dir.join(format!("{name}-{tag}.png")))
    };
    let back_to_front = with(baseline, "btf");
    let exact = with(&[], "default");
    let at_099 = with(&["--early-termination", "0.99"], "099");
    // Guard against a blank image: a scene that draws nothing proves nothing.
    let blank = common::flat_like(&back_to_front);
    assert!(
        max_abs_diff(&back_to_front, &blank) > 40,
        "{name}: the back-to-front image is blank"
    );
    let (d_exact, d_099) = (
        max_abs_diff(&exact, &back_to_front),
        max_abs_diff(&at_099, &back_to_front),
    );
    println!(
        "{name}: default {d_exact}/255 ({:.2} dB), 0.99 {d_099}/255 ({:.2} dB)",
        psnr(&exact, &back_to_front),
        psnr(&at_099, &back_to_front)
    );
    (d_exact, d_099)
}

#[test]
fn the_default_early_termination_is_exact_to_8_bits() {
    let dir = tempfile::tempdir().unwrap();
    let common_args = [
        "synthetic:marschner-lobb:64",
        "--size",
        "192x192",
        "--eye",
        "150,-210,120",
        "--tf",
        "band",
    ];
    let scenes: &[(&str, &[&str])] = &[
        (
            "image-marched",
            &["--mode", "image", "--drawing", "marched"],
        ),
        ("image-slices", &["--mode", "image", "--drawing", "slices"]),
        (
            "object-marched",
            &["--mode", "object", "--drawing", "marched"],
        ),
        (
            "object-slices",
            &["--mode", "object", "--drawing", "slices"],
        ),
        (
            "object-inter0-slices",
            &["--mode", "object", "--drawing", "slices", "--inter", "0"],
        ),
        (
            "image-shaded-marched",
            &["--mode", "image", "--drawing", "marched", "--shading"],
        ),
        (
            "image-single-pass",
            &["--mode", "image", "--drawing", "single-pass"],
        ),
        (
            "image-shaded-single-pass",
            &["--mode", "image", "--drawing", "single-pass", "--shading"],
        ),
        (
            "image-budget-single-pass",
            &[
                "--mode",
                "image",
                "--drawing",
                "single-pass",
                "--block-size",
                "16",
                // Mixed levels in the atlas: [0, 0, 0, 28, 4].
                "--budget",
                "1300KiB",
            ],
        ),
        (
            "object-shaded-slices",
            &["--mode", "object", "--drawing", "slices", "--shading"],
        ),
        (
            "image-budget-marched",
            &[
                "--mode",
                "image",
                "--drawing",
                "marched",
                "--block-size",
                "16",
                "--budget",
                "1600KiB",
                "--sampling",
                "uniform",
            ],
        ),
        (
            "object-2n",
            &[
                "--mode",
                "object",
                "--drawing",
                "slices",
                "--blocking",
                "2n",
                "--block-size",
                "16",
                "--budget",
                "7MiB",
            ],
        ),
        (
            "image-whole-slices",
            &[
                "--mode",
                "image",
                "--drawing",
                "slices",
                "--block-size",
                "0",
            ],
        ),
    ];
    let mut worst = Vec::new();
    for (name, extra) in scenes {
        let args: Vec<&str> = common_args.iter().chain(extra.iter()).copied().collect();
        // Under a budget, front to back holds a depth mask that back to front does not, so the
        // two plan different blocks; there the baseline is front to back that never stops
        // early (a stop at opacity 1), which holds the same images and plans the same.
        let baseline: &[&str] = match extra.contains(&"--budget") {
            true => &["--early-termination", "1"],
            false => &["--back-to-front"],
        };
        let (exact, _) = differences(dir.path(), name, &args, baseline);
        worst.push((exact, name));
    }
    // The case: close up, object-aligned, intermediate slices.
    let close_up = [
        "synthetic:marschner-lobb:41",
        "--size",
        "256x256",
        "--eye",
        "36,-50,30",
        "--tf",
        "band",
        "--mode",
        "object",
        "--drawing",
        "slices",
    ];
    let (exact, at_099) = differences(dir.path(), "close-up", &close_up, &["--back-to-front"]);
    worst.push((exact, &"close-up"));
    assert!(
        at_099 > 1,
        "a stop at 0.99 must change the close-up by more than 1/255 for this test to prove anything (it changed it by {at_099}/255)"
    );
    for (d, name) in worst {
        assert!(d <= 1, "{name}: the default early termination changed a pixel by {d}/255 against back to front");
    }
}
