//! Transfer functions from other tools (issue 16): a ParaView preset's data values map through
//! the range exactly as the same TF given in normalised points; a scene names the file relative
//! to itself; `tf export` writes a preset that reads back to the TF it came from.

use std::path::{Path, PathBuf};
use std::process::Command;
use volslice::metrics::{coverage, psnr};

fn volslice(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(args)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success() && !err.contains("vulkan:"),
        "{args:?}: {err}"
    );
    err
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn render(dir: &Path, name: &str, flags: &[&str]) -> image::RgbImage {
    let png = dir.join(format!("{name}.png"));
    let mut args = vec!["render", "synthetic:marschner-lobb:32", "--size", "96x96"];
    args.extend_from_slice(flags);
    args.extend_from_slice(&["-o", png.to_str().unwrap()]);
    volslice(&args);
    image::open(&png).unwrap().to_rgb8()
}

#[test]
fn a_paraview_preset_maps_its_data_values_through_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let preset = fixture("paraview_preset.json");
    let from_file = render(
        d,
        "file",
        &["--tf", preset.to_str().unwrap(), "--range", "0,255"],
    );
    assert!(
        coverage(&from_file, [0, 0, 0]) > 0.1,
        "the preset drew nothing"
    );
    // The same TF in volslice's points: v = x / 255.
    // Colours interpolated at the opacity points' x: 102 is 0.8 of the way to 127.5, 153 is 0.2
    // of the way from it.
    let points = r#"{"points": [[0, 0.1, 0.2, 0.9, 0], [0.4, 0.82, 0.68, 0.42, 0], [0.5, 1, 0.8, 0.3, 0.6], [0.6, 0.98, 0.66, 0.26, 0], [1, 0.9, 0.1, 0.1, 0]]}"#;
    let inline = render(d, "inline", &["--tf", points, "--range", "0,255"]);
    let db = psnr(&from_file, &inline);
    println!("preset vs inline points: {db:.2} dB");
    assert!(db >= 50.0, "preset vs inline {db:.2} dB");
    // The preset's points are data values: over a wider range they stay where they are (up to
    // the LUT's resolution over that range), where normalised points move with the range.
    let wider = render(
        d,
        "wider",
        &["--tf", preset.to_str().unwrap(), "--range", "0,510"],
    );
    let db = psnr(&wider, &from_file);
    println!("preset over 0..510 vs 0..255: {db:.2} dB");
    assert!(db >= 45.0, "the preset moved with the range: {db:.2} dB");
    let moved = render(d, "moved", &["--tf", points, "--range", "0,510"]);
    assert!(
        psnr(&moved, &inline) < 30.0,
        "normalised points did not move"
    );

    // A scene naming the preset relative to itself draws the same.
    std::fs::copy(&preset, d.join("mine.json")).unwrap();
    let scene = d.join("scene.json");
    std::fs::write(&scene, r#"{"volume": "synthetic:marschner-lobb:32", "tf": "mine.json", "range": [0, 255], "image": [96, 96]}"#).unwrap();
    let png = d.join("scene.png");
    volslice(&[
        "render",
        "--scene",
        scene.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]);
    let from_scene = image::open(&png).unwrap().to_rgb8();
    assert_eq!(psnr(&from_scene, &from_file), f64::INFINITY);
}

#[test]
fn tf_export_writes_a_preset_that_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("band.json");
    volslice(&[
        "tf",
        "export",
        "--tf",
        "band",
        "--range",
        "0,255",
        "-o",
        out.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&out).unwrap();
    let preset: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(preset[0]["ColorSpace"], "RGB");
    assert!(
        preset[0]["RGBPoints"]
            .as_array()
            .unwrap()
            .len()
            .is_multiple_of(4),
        "{text}"
    );
    let exported = render(
        d,
        "exported",
        &["--tf", out.to_str().unwrap(), "--range", "0,255"],
    );
    let preset_tf = render(d, "preset", &["--tf", "band", "--range", "0,255"]);
    assert!(coverage(&preset_tf, [0, 0, 0]) > 0.1);
    assert_eq!(psnr(&exported, &preset_tf), f64::INFINITY);
    // A volume gives the range when --range is absent.
    let from_volume = d.join("v.json");
    volslice(&[
        "tf",
        "export",
        "synthetic:sphere:16",
        "--tf",
        "ramp",
        "-o",
        from_volume.to_str().unwrap(),
    ]);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&from_volume).unwrap()).unwrap();
    let xs = v[0]["RGBPoints"].as_array().unwrap();
    assert_eq!(xs[0].as_f64().unwrap(), 0.0);
    assert!(xs[xs.len() - 4].as_f64().unwrap() > 200.0, "{v}");
}

#[test]
fn a_bad_tf_file_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"[{"Name": "no colours"}]"#).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "render",
            "synthetic:sphere:16",
            "--tf",
            bad.to_str().unwrap(),
        ])
        .args(["-o", dir.path().join("x.png").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("bad.json") && err.contains("RGBPoints"),
        "{err}"
    );
}
