//! The scene contract's unit tests: parsing, defaults, validation, round trips.

use super::*;

#[test]
fn a_scene_reads_back_from_its_json() {
    let text = r#"{"volume": "/data/head.nrrd", "spacing": [1, 1, 2], "range": [0, 255],
        "tf": "ct-bone", "camera": {"eye": [0, -3, 0.5], "fov_y_deg": 25},
        "image": [320, 240], "background": [1, 1, 1], "step_voxels": 0.5,
        "mode": "object-aligned", "inter": 2, "budget": "96MiB",
        "classification": "pre-integrated", "blend": "min",
        "shading": {"ambient": 0.3, "light_dir": [1, 0, 0]}}"#;
    let scene = Scene::from_json(text, Path::new("/")).unwrap();
    assert_eq!(scene.classification, TfClassification::PreIntegrated);
    assert_eq!(scene.blend, Blend::Min);
    assert!(Scene::from_json(r#"{"blend": "mip"}"#, Path::new("/")).is_err());
    assert!(Scene::from_json(r#"{"classification": "pre"}"#, Path::new("/")).is_err());
    let again = Scene::from_json(&scene.to_json(), Path::new("/elsewhere")).unwrap();
    assert_eq!(again, scene);
    let plain = Scene::default();
    assert_eq!(
        Scene::from_json(&plain.to_json(), Path::new("/")).unwrap(),
        plain
    );
    assert_eq!(exact_bytes(1536), "1536B");
    assert_eq!(exact_bytes(3 << 20), "3MiB");
}

#[test]
fn parses_the_documented_example() {
    let text = r#"{"volume": "head.nrrd", "spacing": [1, 1, 2], "range": [0, 255],
        "tf": {"points": [[0,0,0,0,0],[1,1,1,1,0.5]]},
        "camera": {"eye": [0, -3, 0], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 30},
        "image": [320, 240], "background": [1, 1, 1], "step_voxels": 0.5,
        "mode": "object-aligned", "inter": 2, "budget": "64MiB",
        "shading": {"enabled": true, "ambient": 0.3, "diffuse": 0.7, "specular": 0.2, "shininess": 32, "light_dir": [1, 0, 0]}}"#;
    let s = Scene::from_json(text, Path::new("/data")).unwrap();
    assert_eq!(s.volume.as_deref(), Some("/data/head.nrrd"));
    assert_eq!(s.image, [320, 240]);
    assert_eq!(s.mode, Mode::ObjectAligned);
    assert_eq!(s.inter, Intermediate::Fixed(2));
    assert_eq!(s.shading.unwrap().light_dir, Some([1.0, 0.0, 0.0]));
    assert_eq!(s.budget, Some(64 << 20));
    assert_eq!(s.tf.points().len(), 2);
}

#[test]
fn unknown_fields_and_bad_values_are_errors() {
    let base = Path::new(".");
    assert!(Scene::from_json(r#"{"colour": 1}"#, base).is_err());
    assert!(Scene::from_json(r#"{"camera": {"eye": [0,0,1], "zoom": 2}}"#, base).is_err());
    assert!(Scene::from_json(r#"{"tf": "nope"}"#, base).is_err());
    assert!(Scene::from_json(r#"{"image": [0, 4]}"#, base).is_err());
    assert!(Scene::from_json(r#"{"range": [3, 1]}"#, base).is_err());
    // A span f32 holds, however large its ends.
    assert!(Scene::from_json(r#"{"range": [0.5, 3e38]}"#, base).is_ok());
    for (bad, says) in [
        (
            r#"{"tf": {"points": [[0, 0, 0, 0]]}}"#,
            "tf points[0] has 4 numbers",
        ),
        (
            r#"{"tf": {"points": [[0, 0, 0, 0, "a"]]}}"#,
            "tf points[0] must be 5 numbers",
        ),
        (r#"{"tf": 3}"#, "tf must be a preset"),
        (r#"{"inter": -1}"#, "inter -1: \"auto\" or a count"),
        (r#"{"inter": 2.5}"#, "inter 2.5"),
    ] {
        let e = Scene::from_json(bad, base).unwrap_err();
        assert!(e.contains(says), "{bad}: {e}");
    }
    for bad in [
        r#"{"range": [-1e308, 1e308]}"#,
        r#"{"range": [-2e38, 2e38]}"#,
        r#"{"camera": {"eye": [0, -3, 0], "up": [0, 0, 0]}}"#,
        r#"{"camera": {"eye": [0, -3, 0], "up": [0, 0, 1e-200]}}"#,
        r#"{"camera": {"eye": [0, -3, 0], "up": [0, 1, 0]}}"#,
        r#"{"shading": {"light_dir": [0, 0, 0]}}"#,
    ] {
        let e = Scene::from_json(bad, base).unwrap_err();
        assert!(
            ["range", "camera up", "light_dir"]
                .iter()
                .any(|f| e.contains(f)),
            "{bad}: {e}"
        );
    }
    assert!(Scene::from_json(r#"{"budget": "12MB"}"#, base).is_err());
    assert!(Scene::from_json(r#"{"inter": "lots"}"#, base).is_err());
    assert!(Scene::from_json(r#"{"inter": "auto"}"#, base).is_ok());
    assert!(Scene::from_json(r#"{"tf": "ramp", "mode": "image-aligned"}"#, base).is_ok());
}

#[test]
fn the_time_point_and_channel_round_trip_and_frame_still_reads() {
    let scene = Scene::from_json(r#"{"frame": 2, "channel": 1}"#, Path::new("/")).unwrap();
    assert_eq!(
        (scene.selection.frame, scene.selection.channel),
        (Some(2), Some(1))
    );
    let json = scene.to_json();
    assert!(
        json.contains("\"time\": 2") && !json.contains("frame"),
        "{json}"
    );
    let again = Scene::from_json(&json, Path::new("/")).unwrap();
    assert_eq!(again.selection, scene.selection);
    assert!(Scene::from_json(r#"{"time": 1, "frame": 2}"#, Path::new("/")).is_err());
}
