//! The windowed viewer in a real X window under Xvfb (scripts/test.sh installs it), on lavapipe
//! with the validation layer: a scripted session orbits, switches mode, changes the budget,
//! resizes the window, saves a screenshot and quits. The screenshot must not be blank and must
//! match the headless render of the same view; the residency never passes the budget.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Command, Stdio};

mod common;

use common::xvfb::{scripted_view, start_xvfb};

/// Reads an XWD dump (xwd's output: a big-endian header, the colour map, then Z-pixmap rows)
/// of a TrueColor window with 32 bits a pixel, as RGB.
fn read_xwd(bytes: &[u8]) -> image::RgbImage {
    let field = |i: usize| u32::from_be_bytes(bytes[4 * i..4 * i + 4].try_into().unwrap());
    let (header_size, version, format) = (field(0) as usize, field(1), field(2));
    assert!(
        version == 7 && format == 2,
        "XWD version {version}, format {format}"
    );
    let (width, height) = (field(4), field(5));
    let (byte_order, bits_per_pixel, bytes_per_line) = (field(7), field(11), field(12) as usize);
    let masks = [field(13 + 1), field(13 + 2), field(13 + 3)];
    let colours = field(19) as usize;
    assert_eq!(bits_per_pixel, 32, "only 32-bit pixels are read");
    let pixels = &bytes[header_size + 12 * colours..];
    assert!(
        pixels.len() >= bytes_per_line * height as usize,
        "XWD cut short"
    );
    image::RgbImage::from_fn(width, height, |x, y| {
        let at = y as usize * bytes_per_line + 4 * x as usize;
        let raw: [u8; 4] = pixels[at..at + 4].try_into().unwrap();
        let value = if byte_order == 0 {
            u32::from_le_bytes(raw)
        } else {
            u32::from_be_bytes(raw)
        };
        image::Rgb(masks.map(|m| ((value & m) >> m.trailing_zeros()) as u8))
    })
}

/// Runs the viewer on `display` with `script`; when it announces the screenshot `signal_shot`,
/// captures its X window with xwd into `capture` and then creates `captured`, which the script
/// awaits. Returns (success, stdout, stderr).
fn run_viewer(
    display: &str,
    extra_args: &[&str],
    script: &Path,
    signal_shot: &Path,
    capture: &Path,
    captured: &Path,
) -> (bool, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "view",
            "synthetic:marschner-lobb:32",
            "--size",
            "256x200",
            "--script",
            script.to_str().unwrap(),
        ])
        .args(extra_args)
        .env("DISPLAY", display)
        .env("VOLSLICE_VALIDATION", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the viewer runs");
    let stderr = child.stderr.take().unwrap();
    let errors = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = BufReader::new(stderr).read_to_string(&mut text);
        text
    });
    let mut stdout = String::new();
    let mut window = None;
    let announce = format!("screenshot {} ", signal_shot.display());
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        let line = line.unwrap();
        if let Some(id) = line.strip_prefix("viewer: window ") {
            window = Some(id.to_string());
        }
        if line.starts_with(&announce) {
            let id = window
                .as_deref()
                .expect("the viewer named its window first");
            let xwd = Command::new("xwd")
                .args(["-id", id, "-silent", "-out", capture.to_str().unwrap()])
                .env("DISPLAY", display)
                .status()
                .expect("xwd is installed (x11-apps; the README's test command installs it)");
            assert!(xwd.success(), "xwd failed");
            std::fs::write(captured, b"").unwrap();
        }
        stdout.push_str(&line);
        stdout.push('\n');
    }
    let status = child.wait().unwrap();
    (status.success(), stdout, errors.join().unwrap())
}

/// The session's summary line, with the peak and budget it ends on ("… peak P of budget B …"),
/// after checking that it had no budget violation.
fn summary(stdout: &str) -> (&str, u64, u64) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("viewer:") && l.contains(" frames, median frame"))
        .expect("a summary line");
    assert!(line.contains(" 0 budget violations"), "{line}");
    let numbers: Vec<u64> = line
        .split_whitespace()
        .filter_map(|w| w.trim_end_matches(',').parse().ok())
        .collect();
    (line, numbers[numbers.len() - 3], numbers[numbers.len() - 2])
}

/// The view saved beside the screenshot `shot`, rendered headless (with `flags`) under
/// validation into `dir`.
fn render_saved_view(shot: &Path, flags: &[&str], dir: &Path) -> image::RgbImage {
    let headless = dir.join("headless.png");
    let render = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .arg("render")
        .arg("--scene")
        .arg(shot.with_extension("json"))
        .args(flags)
        .arg("-o")
        .arg(&headless)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    assert!(
        render.status.success(),
        "{}",
        String::from_utf8_lossy(&render.stderr)
    );
    image::open(&headless).unwrap().to_rgb8()
}

#[test]
fn scripted_session_in_a_real_window() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("shot.png");
    let outlined = dir.path().join("outlined.png");
    let script = dir.path().join("session.txt");
    let capture = dir.path().join("window.xwd");
    let captured = dir.path().join("captured");
    // Keys go through the same path as the keyboard's (1: object mode, [: halve the budget,
    // b: outlines, q: quit); the script moves on after events (a frame of the new size, a
    // presented screenshot, the capture's signal file), not after a count of frames.
    std::fs::write(
        &script,
        format!(
            "orbit 30 10\ndrag 4 40 0\nkey 1\nbudget 128MiB\nkey [\nbudget 16KiB\nresize 320 240\nscreenshot {}\nawait {}\nkey b\nscreenshot {}\nshading on\nwait 1\nshading off\nkey q\n",
            shot.display(),
            captured.display(),
            outlined.display()
        ),
    )
    .unwrap();
    let (success, stdout, stderr) =
        run_viewer(&xvfb.display, &[], &script, &shot, &capture, &captured);
    assert!(success, "viewer failed:\n{stdout}\n{stderr}");
    // VOLSLICE_VALIDATION=1 makes any validation message a non-zero exit; the text is checked
    // too so that a failure shows it.
    assert!(
        !stderr.contains("vulkan:"),
        "validation messages:\n{stderr}"
    );
    // A budget below the scene's minimum is refused and the session goes on at 64 MiB.
    assert!(
        stderr.contains("viewer: budget refused: budget 16.00 KiB is below the minimum"),
        "{stderr}"
    );
    let (summary, peak, budget) = summary(&stdout);
    println!("{summary}");
    // Only what changed goes to the device: a new mode re-uploads every block (3D images become
    // stacks) and shading uploads the gradient images, but the budget (with room to spare), the
    // resize and shading off upload nothing.
    let uploads: Vec<(&str, u64)> = stdout
        .lines()
        .filter_map(|l| l.strip_prefix("viewer: "))
        .filter_map(|l| l.split_once(" uploaded "))
        .map(|(why, rest)| (why, rest.split(' ').next().unwrap().parse().unwrap()))
        .collect();
    println!("uploads: {uploads:?}");
    let bytes = |why: &str| {
        uploads
            .iter()
            .filter(|u| u.0 == why)
            .map(|u| u.1)
            .collect::<Vec<_>>()
    };
    assert!(bytes("mode")[0] > 0, "{uploads:?}");
    assert_eq!(bytes("budget"), vec![0, 0], "{uploads:?}");
    assert!(
        bytes("resize").iter().all(|&b| b == 0) && !bytes("resize").is_empty(),
        "{uploads:?}"
    );
    let shading = bytes("shading");
    assert!(
        shading.len() == 2 && shading[0] > 0 && shading[1] == 0,
        "{uploads:?}"
    );
    // The residency stayed under the (last) budget.
    assert!(peak <= budget && budget == 64 << 20, "{summary}");

    let image = image::open(&shot).unwrap().to_rgb8();
    assert_eq!(
        image.dimensions(),
        (320, 240),
        "the screenshot follows the resized window"
    );
    let lit = image
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c > 8))
        .count();
    assert!(lit > 320 * 240 / 20, "the screenshot is blank");
    // What the X server shows in the window is what the viewer saved.
    let screen = read_xwd(&std::fs::read(&capture).unwrap());
    assert_eq!(
        screen.dimensions(),
        (320, 240),
        "the captured window's size"
    );
    let shown_db = volslice::metrics::psnr(&screen, &image);
    println!("X window (xwd) vs the viewer's screenshot: {shown_db:.2} dB");
    assert!(
        shown_db >= 50.0,
        "the window shows something else: {shown_db:.2} dB"
    );
    // The same view, headless.
    let expected = render_saved_view(&shot, &[], dir.path());
    let db = volslice::metrics::psnr(&image, &expected);
    println!("viewer screenshot vs headless render of the same view: {db:.2} dB");
    assert!(db >= 40.0, "{db:.2} dB");
    let screen_db = volslice::metrics::psnr(&screen, &expected);
    println!("X window vs headless render: {screen_db:.2} dB");
    assert!(screen_db >= 40.0, "{screen_db:.2} dB");
    // B (here `outlines on`) draws the block boxes over the same view.
    let with_outlines = image::open(&outlined).unwrap().to_rgb8();
    let changed = with_outlines
        .pixels()
        .zip(image.pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        changed > 200,
        "block outlines changed only {changed} pixels"
    );
}

/// The exact minimum named by each "budget refused: … (N bytes) …" line on `stderr`, in order.
fn refused_minima(stderr: &str) -> Vec<u64> {
    stderr
        .lines()
        .filter(|l| l.starts_with("viewer: budget refused:"))
        .filter_map(|l| {
            l.split_once(" bytes) this scene needs")?
                .0
                .rsplit_once('(')?
                .1
                .parse()
                .ok()
        })
        .collect()
}

/// A mode switch and a resize that the budget cannot hold are refused in the window: the
/// viewer says so, goes on drawing the state before (the old mode at the old size, scaled into
/// the resized window), stays within the budget and leaves no validation message.
#[test]
fn refused_mode_switch_and_resize_in_a_real_window() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let (shot, capture, captured) = (
        dir.path().join("shot.png"),
        dir.path().join("window.xwd"),
        dir.path().join("captured"),
    );
    // First ask the viewer for the two modes' exact minima at this size.
    let probe = dir.path().join("probe.txt");
    std::fs::write(&probe, "budget 1\nmode object\nbudget 1\nkey q\n").unwrap();
    let (success, stdout, stderr) =
        run_viewer(&xvfb.display, &[], &probe, &shot, &capture, &captured);
    assert!(success, "probe failed:\n{stdout}\n{stderr}");
    let minima = refused_minima(&stderr);
    assert_eq!(minima.len(), 2, "{stderr}");
    let (image_min, object_min) = (minima[0], minima[1]);
    // Object-aligned mode keeps three stacks of the coarsest blocks, so it needs more.
    assert!(object_min > image_min, "{minima:?}");
    let budget = image_min + (object_min - image_min) / 2;

    let script = dir.path().join("refused.txt");
    std::fs::write(
        &script,
        format!(
            "key 1\nresize 640 360\nscreenshot {}\nawait {}\nkey q\n",
            shot.display(),
            captured.display()
        ),
    )
    .unwrap();
    let budget_flag = budget.to_string();
    let args = ["--mode", "image", "--budget", &budget_flag];
    let (success, stdout, stderr) =
        run_viewer(&xvfb.display, &args, &script, &shot, &capture, &captured);
    assert!(success, "viewer failed:\n{stdout}\n{stderr}");
    assert!(
        !stderr.contains("vulkan:"),
        "validation messages:\n{stderr}"
    );
    for refused in [
        "viewer: mode refused: budget",
        "viewer: resize refused: budget",
    ] {
        assert!(stderr.contains(refused), "no '{refused}' in:\n{stderr}");
    }
    let (summary, peak, held_budget) = summary(&stdout);
    assert!(
        peak <= budget && held_budget == budget,
        "{summary} (budget {budget})"
    );

    // The renderer kept the old size and mode; the window shows it scaled to its new size.
    let image = image::open(&shot).unwrap().to_rgb8();
    assert_eq!(image.dimensions(), (256, 200), "the old size stays");
    let lit = image
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c > 8))
        .count();
    assert!(lit > 256 * 200 / 20, "the screenshot is blank");
    let screen = read_xwd(&std::fs::read(&capture).unwrap());
    assert_eq!(screen.dimensions(), (640, 360), "the window was resized");
    let screen_lit = screen
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c > 8))
        .count();
    assert!(screen_lit > 640 * 360 / 20, "the window is blank");
    let scene = std::fs::read_to_string(shot.with_extension("json")).unwrap();
    assert!(
        scene.contains("\"image\""),
        "the saved view is in image mode: {scene}"
    );

    // The same view, headless, under the same budget less what the controls hold (the saved
    // scene's): the recovered renderer is the old one.
    let controls: u64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("viewer: the controls hold "))
        .and_then(|rest| rest.split_whitespace().next()?.parse().ok())
        .expect("the controls' ledger line");
    let volume_budget = (budget - controls).to_string();
    let expected = render_saved_view(&shot, &["--budget", &volume_budget], dir.path());
    let db = volslice::metrics::psnr(&image, &expected);
    println!("recovered viewer vs headless render under budget {budget}: {db:.2} dB");
    assert!(db >= 40.0, "{db:.2} dB");
}

/// `view FILE` opens every reader's formats as `render` does (issue 16): a NIfTI file with
/// permuted axes, a DICOM folder and an OME-Zarr store, each screenshot in a real window and
/// matching a headless render of the view it saved (orientation and all).
#[test]
fn view_opens_the_new_formats_in_a_real_window() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let uid = std::fs::read_to_string(fixtures.join("dicom/two_series/series.txt")).unwrap();
    let ct_uid = uid.lines().next().unwrap().to_string();
    let cases: [(&str, Vec<&str>); 3] = [
        ("nifti_pil.nii", vec![]),
        ("dicom/two_series", vec!["--series", &ct_uid]),
        ("v04.ome.zarr", vec![]),
    ];
    for (i, (file, extra)) in cases.iter().enumerate() {
        let shot = dir.path().join(format!("shot{i}.png"));
        let script = dir.path().join(format!("script{i}.txt"));
        std::fs::write(
            &script,
            format!(
                "wait-streamed\nwait 2\nscreenshot {}\nquit\n",
                shot.display()
            ),
        )
        .unwrap();
        let path = fixtures.join(file);
        let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
            .args([
                "view",
                path.to_str().unwrap(),
                "--size",
                "128x96",
                "--tf",
                "grayscale",
            ])
            .args(extra)
            .args(["--script", script.to_str().unwrap()])
            .env("DISPLAY", &xvfb.display)
            .env("VOLSLICE_VALIDATION", "1")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success() && !err.contains("vulkan:"),
            "{file}: {err}"
        );
        let window = image::open(&shot).unwrap().to_rgb8();
        let drawn = volslice::metrics::coverage(&window, [0, 0, 0]);
        assert!(drawn > 0.05, "{file}: the window drew nothing");
        // The saved scene names what was picked, so that it reads the same volume again.
        let saved = std::fs::read_to_string(shot.with_extension("json")).unwrap();
        assert!(
            extra.is_empty() || saved.contains(&ct_uid),
            "{file}: {saved}"
        );
        let headless = render_saved_view(&shot, &[], dir.path());
        let db = volslice::metrics::psnr(&window, &headless);
        println!("{file}: window vs headless render of its saved view {db:.2} dB");
        assert!(db >= 50.0, "{file}: {db:.2} dB");
    }
}

#[test]
fn script_edits_the_tf_clipping_and_classification_in_a_real_window() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let shot = |name: &str| dir.path().join(format!("{name}.png"));
    let script = dir.path().join("script.txt");
    std::fs::write(
        &script,
        format!(
            "wait 2\nscreenshot {}\n\
             tf {{\"points\": [[0, 1, 0.5, 0.2, 0], [0.5, 1, 0.8, 0.4, 0.05], [1, 1, 1, 1, 0.3]]}}\n\
             clip-box -10 -20 -20 20 20 20\nclip-plane 1 0.2 0 -8\nclassification pre-integrated\n\
             wait 2\nscreenshot {}\nsave-scene {}\nclip off\ntf-file {}\nwait 2\nscreenshot {}\nquit\n",
            shot("before").display(),
            shot("edited").display(),
            dir.path().join("saved.json").display(),
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/fixtures/paraview_preset.json")
                .display(),
            shot("unclipped").display(),
        ),
    )
    .unwrap();
    let small = ["synthetic:marschner-lobb:48", "--size", "128x96"];
    let (_, err) = scripted_view(&xvfb.display, &small, &script);
    assert!(!err.contains("refused"), "{err}");
    let image = |name: &str| image::open(shot(name)).unwrap().to_rgb8();
    let (before, edited, unclipped) = (image("before"), image("edited"), image("unclipped"));
    for (name, img) in [
        ("before", &before),
        ("edited", &edited),
        ("unclipped", &unclipped),
    ] {
        assert!(
            volslice::metrics::coverage(img, [0, 0, 0]) > 0.05,
            "{name}: the window drew nothing"
        );
    }
    let changed = volslice::metrics::psnr(&before, &edited);
    assert!(changed < 30.0, "the edits changed little: {changed:.2} dB");
    // The edited view's scene holds the clip and classification, and redraws it headless.
    let edited_scene = std::fs::read_to_string(shot("edited").with_extension("json")).unwrap();
    for field in [
        "\"clip\"",
        "\"box\"",
        "\"plane\"",
        "pre-integrated",
        "\"budget\"",
    ] {
        assert!(edited_scene.contains(field), "no {field} in {edited_scene}");
    }
    let saved = std::fs::read_to_string(dir.path().join("saved.json")).unwrap();
    assert_eq!(saved, edited_scene, "save-scene wrote another view");
    for (name, img) in [("edited", &edited), ("unclipped", &unclipped)] {
        let headless = render_saved_view(&shot(name), &[], dir.path());
        let db = volslice::metrics::psnr(img, &headless);
        println!("{name}: window vs headless render of its saved view {db:.2} dB");
        assert!(db >= 50.0, "{name}: {db:.2} dB");
    }
    let unclipped_scene =
        std::fs::read_to_string(shot("unclipped").with_extension("json")).unwrap();
    assert!(!unclipped_scene.contains("\"clip\""), "{unclipped_scene}");
}

#[test]
fn script_switches_to_max_and_min_and_back_in_a_real_window() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let shot = |name: &str| dir.path().join(format!("{name}.png"));
    let script = dir.path().join("script.txt");
    // Shading is refused under min (it has no colour to light) and the session goes on.
    std::fs::write(
        &script,
        format!(
            "tf ramp\nwait 2\nscreenshot {}\ntf {{\"points\": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 1]]}}\nclip-box -20 -20 -20 14 20 20\nblend max\n\
             wait 2\nscreenshot {}\nblend min\nwait 2\nscreenshot {}\nshading on\n\
             blend composite\nclip off\ntf ramp\nwait 2\nscreenshot {}\nquit\n",
            shot("composite").display(),
            shot("max").display(),
            shot("min").display(),
            shot("back").display(),
        ),
    )
    .unwrap();
    let small = ["synthetic:marschner-lobb:48", "--size", "128x96"];
    let (_, err) = scripted_view(&xvfb.display, &small, &script);
    assert!(err.contains("refused") && err.contains("shading"), "{err}");
    let image = |name: &str| image::open(shot(name)).unwrap().to_rgb8();
    let names = ["composite", "max", "min", "back"];
    let images: Vec<_> = names.iter().map(|n| image(n)).collect();
    for (name, img) in names.iter().zip(&images) {
        let covered = volslice::metrics::coverage(img, [0, 0, 0]);
        assert!(covered > 0.05, "{name}: the window drew nothing");
    }
    let psnr = volslice::metrics::psnr;
    for (a, b) in [(0, 1), (1, 2), (0, 2)] {
        let db = psnr(&images[a], &images[b]);
        assert!(db < 30.0, "{} and {} alike: {db:.2} dB", names[a], names[b]);
    }
    let back = psnr(&images[0], &images[3]);
    assert!(back >= 50.0, "composite again differs: {back:.2} dB");
    // The projections' scenes hold their blend, and redraw headless as the window showed.
    for (name, img) in [("max", &images[1]), ("min", &images[2])] {
        let scene = std::fs::read_to_string(shot(name).with_extension("json")).unwrap();
        assert!(scene.contains(&format!("\"blend\": \"{name}\"")), "{scene}");
        let headless = render_saved_view(&shot(name), &[], dir.path());
        let db = psnr(img, &headless);
        println!("{name}: window vs headless render of its saved view {db:.2} dB");
        assert!(db >= 40.0, "{name}: {db:.2} dB");
    }
}

#[test]
fn the_controls_draw_and_a_dragged_tf_point_changes_the_image() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let shot = |name: &str| dir.path().join(format!("{name}.png"));
    let script = dir.path().join("script.txt");
    // The ramp's last point (v 1, a 0.6) dragged down to a 0.05 in the TF editor with a
    // synthetic pointer, a frame between events as a hand would take; H hides the controls.
    std::fs::write(
        &script,
        format!(
            "ui on\nwait 3\nwindow-shot {}\nscreenshot {}\npointer tf 0.99 0.6\nwait 1\npress\nwait 1\n\
             pointer tf 0.95 0.4\nwait 1\npointer tf 0.9 0.05\nwait 1\nrelease\nwait 3\n\
             screenshot {}\nsave-tf {}\nkey h\nwait 2\nwindow-shot {}\nquit\n",
            shot("with-controls").display(),
            shot("before").display(),
            shot("after").display(),
            dir.path().join("dragged.json").display(),
            shot("hidden").display(),
        ),
    )
    .unwrap();
    let (stdout, _) = scripted_view(&xvfb.display, &WIDE, &script);
    // The controls' memory is in the ledger, and the budget held it with the volume's.
    let held: u64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("viewer: the controls hold "))
        .and_then(|rest| rest.split_whitespace().next()?.parse().ok())
        .expect("the controls' ledger line");
    assert!(held > 0, "{stdout}");
    summary(&stdout);
    let image = |name: &str| image::open(shot(name)).unwrap().to_rgb8();
    let psnr = volslice::metrics::psnr;
    let (before, after) = (image("before"), image("after"));
    assert!(
        volslice::metrics::coverage(&before, [0, 0, 0]) > 0.05,
        "a blank frame"
    );
    let dragged = psnr(&before, &after);
    assert!(dragged < 30.0, "the drag changed little: {dragged:.2} dB");
    let scene = std::fs::read_to_string(shot("after").with_extension("json")).unwrap();
    assert!(
        scene.contains("0.05"),
        "the dragged point is not in {scene}"
    );
    // The dragged TF saved as a ParaView preset reads back with the dragged opacity.
    let saved = volslice::tf_file::read(&dir.path().join("dragged.json")).unwrap();
    let [lo, hi] = volslice::scene::Scene::from_json(&scene, dir.path())
        .unwrap()
        .range
        .expect("the saved view's range");
    let tf = saved.normalised((lo, hi)).unwrap();
    let last = tf.points().last().unwrap();
    assert!((last[4] - 0.05).abs() < 1e-3, "{:?}", tf.points());
    // The volume is centred in the area the panel leaves, which is what a screenshot keeps:
    // the window shows the screenshot there and the panel beside it. Hidden, the panel leaves
    // the volume centred in the window.
    let (with, hidden) = (image("with-controls"), image("hidden"));
    let (width, height) = with.dimensions();
    let free = before.width();
    assert!(
        before.height() == height && free + 200 < width,
        "a {free}-pixel screenshot of a {width}×{height} window"
    );
    let crop = |img: &image::RgbImage, x: u32, w: u32| {
        image::imageops::crop_imm(img, x, 0, w, height).to_image()
    };
    let right = width - free - 10;
    assert!(
        psnr(
            &crop(&with, free + 10, right),
            &crop(&hidden, free + 10, right)
        ) < 20.0,
        "no controls on the window"
    );
    let headless = render_saved_view(&shot("before"), &[], dir.path());
    let redrawn = psnr(&before, &headless);
    println!("the screenshot beside the panel vs a headless render of its view: {redrawn:.2} dB");
    assert!(redrawn >= 40.0, "{redrawn:.2} dB");
    let shown = psnr(&crop(&with, 0, free), &before);
    assert!(
        shown >= 50.0,
        "the area the panel leaves is not the screenshot ({shown:.2} dB): the volume is not \
         centred in it, or the controls spill over it"
    );
    let centred = psnr(&crop(&hidden, (width - free) / 2, free), &after);
    assert!(
        centred >= 50.0,
        "hidden, H left something on the window: {centred:.2} dB"
    );
    assert!(
        psnr(&crop(&hidden, 0, free), &after) < 30.0,
        "the volume stays under where the panel was"
    );
}

#[test]
fn dragging_a_crop_handle_in_the_view_moves_that_face() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let shot = |name: &str| dir.path().join(format!("{name}.png"));
    let script = dir.path().join("script.txt");
    // The handle at the centre of the box's y0 face, dragged 30 pixels left with a synthetic
    // pointer: the face moves along y (which way the view shows it), applied on release.
    std::fs::write(
        &script,
        format!(
            "clip-box -20 -20 -20 20 20 20\nui on\nwait 3\nscreenshot {}\npointer crop y0\nwait 1\n\
             press\nwait 1\npointer by -15 0\nwait 1\npointer by -15 0\nwait 1\nrelease\nwait 3\n\
             screenshot {}\nwait 1\nquit\n",
            shot("before").display(),
            shot("after").display(),
        ),
    )
    .unwrap();
    scripted_view(&xvfb.display, &WIDE, &script);
    let boxes: Vec<[[f64; 3]; 2]> = ["before", "after"]
        .map(|name| {
            let text = std::fs::read_to_string(shot(name).with_extension("json")).unwrap();
            let scene = volslice::scene::Scene::from_json(&text, dir.path()).unwrap();
            scene.clip.and_then(|c| c.crop).expect("a crop box")
        })
        .into();
    assert_eq!(boxes[0], [[-20.0; 3], [20.0; 3]]);
    let (b, a) = (boxes[0], boxes[1]);
    assert!((a[0][1] - b[0][1]).abs() > 1.0, "y0 did not move: {a:?}");
    assert_eq!(
        (a[0][0], a[0][2], a[1]),
        (b[0][0], b[0][2], b[1]),
        "another face moved"
    );
    let image = |name: &str| image::open(shot(name)).unwrap().to_rgb8();
    let db = volslice::metrics::psnr(&image("before"), &image("after"));
    assert!(db < 40.0, "the image did not follow the face: {db:.2} dB");
}

/// The volume and window of the controls' tests: wide enough for the panel beside the volume.
const WIDE: [&str; 5] = [
    "synthetic:marschner-lobb:48",
    "--tf",
    "ramp",
    "--size",
    "640x400",
];

#[test]
fn the_viewer_streams_a_store_and_draws_what_it_draws_from_the_file() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("ml.ome.zarr");
    let convert = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "convert",
            "synthetic:marschner-lobb:48",
            store.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        convert.status.success(),
        "{}",
        String::from_utf8_lossy(&convert.stderr)
    );
    let mut shots = Vec::new();
    for (name, volume) in [
        ("file", "synthetic:marschner-lobb:48"),
        ("store", store.to_str().unwrap()),
    ] {
        let shot = dir.path().join(format!("{name}.png"));
        let script = dir.path().join(format!("{name}.txt"));
        std::fs::write(
            &script,
            format!("wait 2\nscreenshot {}\nquit\n", shot.display()),
        )
        .unwrap();
        // A budget that lowers blocks, so that the store's coarser levels are read.
        let args = [volume, "--size", "128x96", "--budget", "14MiB"];
        let (out, err) = scripted_view(&xvfb.display, &args, &script);
        assert!(!err.contains("refused"), "{err}");
        // The frames drawn while the store streamed are timed apart (step and frame).
        assert_eq!(
            out.contains("frames while streaming: median"),
            name == "store",
            "{out}"
        );
        shots.push(image::open(&shot).unwrap().to_rgb8());
    }
    assert!(
        volslice::metrics::coverage(&shots[0], [0, 0, 0]) > 0.05,
        "a blank view"
    );
    assert!(
        shots[0] == shots[1],
        "{:.1} dB",
        volslice::metrics::psnr(&shots[0], &shots[1])
    );
}

/// F1 or ? shows the keys in a window over the view's top left, and takes them away again; the
/// script's `help on` and the key `?` both reach it.
#[test]
fn f1_or_question_mark_shows_the_keys_over_the_view() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let shot = |name: &str| dir.path().join(format!("{name}.png"));
    let script = dir.path().join("script.txt");
    std::fs::write(
        &script,
        format!(
            // A window shot is taken from the next frame drawn: each waits for it.
            "ui on\nwait 3\nwindow-shot {}\nwait 2\nhelp on\nwait 3\nwindow-shot {}\nwait 2\n\
             key ?\nwait 3\nwindow-shot {}\nwait 2\nquit\n",
            shot("without").display(),
            shot("keys").display(),
            shot("closed").display(),
        ),
    )
    .unwrap();
    let (stdout, _) = scripted_view(&xvfb.display, &WIDE, &script);
    summary(&stdout);
    let image = |name: &str| image::open(shot(name)).unwrap().to_rgb8();
    let corner = |img: &image::RgbImage| image::imageops::crop_imm(img, 0, 0, 220, 300).to_image();
    let (without, keys, closed) = (image("without"), image("keys"), image("closed"));
    assert!(
        volslice::metrics::coverage(&without, [0, 0, 0]) > 0.05,
        "a blank window"
    );
    let shown = volslice::metrics::psnr(&corner(&without), &corner(&keys));
    assert!(shown < 25.0, "no keys over the view: {shown:.1} dB");
    let gone = volslice::metrics::psnr(&corner(&without), &corner(&closed));
    assert!(gone >= 50.0, "? left the keys on the view: {gone:.1} dB");
}

/// `pick X Y` prints what the status line shows under the cursor there: the voxel, where it
/// is and its value, picked where the ray's opacity passes one half. The reference ray caster
/// picks the same pixel of the saved view with its own code; off the volume there is nothing.
#[test]
fn the_status_line_picks_what_the_reference_picks() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("shot.png");
    let script = dir.path().join("script.txt");
    std::fs::write(
        &script,
        format!(
            "wait 2\nscreenshot {}\npick 64.5 48.5\npick 72.5 56.5\npick 1.5 1.5\nquit\n",
            shot.display()
        ),
    )
    .unwrap();
    let args = [
        "synthetic:marschner-lobb:32",
        "--tf",
        "ramp",
        "--size",
        "128x96",
    ];
    let (stdout, _) = scripted_view(&xvfb.display, &args, &script);
    let scene = std::fs::read_to_string(shot.with_extension("json")).unwrap();
    let scene = volslice::scene::Scene::from_json(&scene, dir.path()).unwrap();
    let volume = volslice::volume::synthetic::from_spec("marschner-lobb:32").unwrap();
    let view = scene.view(&volume);
    let line = |at: &str| {
        stdout
            .lines()
            .find_map(|l| l.strip_prefix(&format!("pick {at}: ")))
            .unwrap_or_else(|| panic!("no pick {at} in {stdout}"))
            .to_string()
    };
    assert_eq!(line("1.5 1.5"), "nothing");
    for (at, pixel) in [("64.5 48.5", (64, 48)), ("72.5 56.5", (72, 56))] {
        let text = line(at);
        let (_, voxel) = volslice::reference::pick(&volume, &view, pixel, 0.25)
            .unwrap_or_else(|| panic!("the reference picks nothing at {at}; the viewer: {text}"));
        let numbers = |after: &str| -> Vec<f64> {
            let rest = &text[text.find(after).expect(&text) + after.len()..];
            let inner = &rest[rest.find('(').unwrap() + 1..rest.find(')').unwrap()];
            inner
                .split(',')
                .map(|n| n.trim().parse().unwrap())
                .collect()
        };
        let ours = numbers("voxel");
        for a in 0..3 {
            assert!(
                (ours[a] - voxel[a] as f64).abs() <= 1.0,
                "{at}: the viewer's {text} vs the reference's voxel {voxel:?}"
            );
        }
        let value: f64 = text.rsplit("value ").next().unwrap().parse().unwrap();
        let index = [0, 1, 2].map(|a| ours[a] as usize);
        use volslice::volume::Voxels;
        assert_eq!(value, volume.at(index) as f64, "{text}");
        println!("pick {at}: {text}; the reference's voxel {voxel:?}");
    }
}

/// `--channel all` in the viewer: a channel hidden from the script re-plans and draws the others
/// alone (the same image `render` draws of the screenshot's scene, which lists the channel as
/// hidden); a channel the view does not have is refused and the session goes on.
#[test]
fn the_viewer_hides_a_channel_and_saves_it_in_the_scene() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let (all, hidden) = (dir.path().join("all.png"), dir.path().join("hidden.png"));
    let script = dir.path().join("channels.txt");
    std::fs::write(
        &script,
        format!(
            "screenshot {}\nchannel 1 hide\nchannel 9 hide\nscreenshot {}\nquit\n",
            all.display(),
            hidden.display()
        ),
    )
    .unwrap();
    let fixture = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/meta_channels.mha"
    );
    let (_, stderr) = scripted_view(
        &xvfb.display,
        &[fixture, "--channel", "all", "--size", "160x120"],
        &script,
    );
    assert!(
        stderr.contains("channel 9: the view draws 3 channels"),
        "{stderr}"
    );
    let (a, b) = (
        image::open(&all).unwrap().to_rgb8(),
        image::open(&hidden).unwrap().to_rgb8(),
    );
    assert_ne!(a.as_raw(), b.as_raw(), "hiding channel 1 changes the image");
    let scene = std::fs::read_to_string(hidden.with_extension("json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&scene).unwrap();
    assert_eq!(
        json["channels"][1]["visible"],
        serde_json::json!(false),
        "{scene}"
    );
    let again = render_saved_view(&hidden, &[], dir.path());
    assert_eq!(
        again.as_raw(),
        b.as_raw(),
        "render draws the screenshot's scene"
    );
    // One image a channel (layout B): hiding makes the pipeline anew while frames are in
    // flight, and both screenshots are layout A's, to the bit.
    let (all_b, hidden_b) = (
        dir.path().join("all_b.png"),
        dir.path().join("hidden_b.png"),
    );
    std::fs::write(
        &script,
        format!(
            "screenshot {}\nchannel 1 hide\nwait 2\nscreenshot {}\nquit\n",
            all_b.display(),
            hidden_b.display()
        ),
    )
    .unwrap();
    scripted_view(
        &xvfb.display,
        &[
            fixture,
            "--channel",
            "all",
            "--channel-layout",
            "separate",
            "--size",
            "160x120",
        ],
        &script,
    );
    for (packed, separate) in [(&a, &all_b), (&b, &hidden_b)] {
        let separate_image = image::open(separate).unwrap().to_rgb8();
        assert!(
            packed.as_raw() == separate_image.as_raw(),
            "{}: layout B's screenshot differs from layout A's",
            separate.display()
        );
    }
    // The panel's Channels rows (one per channel: shown, colour, TF) draw without a validation
    // message, and the scene the panel's session saves lists the channels, not one of them.
    let window = dir.path().join("window.png");
    let saved = dir.path().join("panel.json");
    std::fs::write(
        &script,
        format!(
            "ui on\nwait 2\nwindow-shot {}\nsave-scene {}\nquit\n",
            window.display(),
            saved.display()
        ),
    )
    .unwrap();
    scripted_view(
        &xvfb.display,
        &[fixture, "--channel", "all", "--size", "480x400"],
        &script,
    );
    let shot = image::open(&window).unwrap().to_rgb8();
    assert_ne!(shot.as_raw(), common::flat_like(&shot).as_raw());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&saved).unwrap()).unwrap();
    assert_eq!(json["channels"].as_array().map(Vec::len), Some(3), "{json}");
    assert!(json.get("channel").is_none(), "{json}");
    // With several channels the TF editor edits the channel it names (channel 0 first): its
    // ramp's last point dragged from opacity 0.6 to 0.05 changes channel 0's TF alone.
    std::fs::write(
        &script,
        format!(
            "ui on\nwait 3\npointer tf 0.99 0.6\nwait 1\npress\nwait 1\npointer tf 0.95 0.4\nwait 1\n\
             pointer tf 0.9 0.05\nwait 1\nrelease\nwait 3\nsave-scene {}\nquit\n",
            saved.display()
        ),
    )
    .unwrap();
    scripted_view(
        &xvfb.display,
        &[
            fixture,
            "--channel",
            "all",
            "--tf",
            "ramp",
            "--size",
            "480x400",
        ],
        &script,
    );
    let scene = std::fs::read_to_string(&saved).unwrap();
    let scene = volslice::scene::Scene::from_json(&scene, dir.path()).unwrap();
    let channels = scene.channels.expect("the channels");
    let last_opacity = |c: usize| {
        channels[c]
            .tf
            .as_ref()
            .map(|tf| tf.points().last().unwrap()[4])
    };
    let ramp = volslice::transfer::TransferFunction::preset("ramp").unwrap();
    assert!(
        (last_opacity(0).unwrap() - 0.05).abs() < 1e-3,
        "{channels:?}"
    );
    assert!(
        [1, 2]
            .iter()
            .all(|&c| channels[c].tf.as_ref().is_none_or(|tf| *tf == ramp)),
        "{channels:?}"
    );
    assert_eq!(scene.tf, ramp, "the scene's own TF stays");
}

/// The single pass in the window: a streamed store (its first plan drawn at the coarsest levels
/// and raised a step a frame, the atlas re-packed as levels fill) ends on what the file draws;
/// a TF edit and a halved budget re-plan the atlas in place or anew, and the window then shows
/// what a headless render of its saved view shows.
#[test]
fn the_single_pass_streams_re_plans_and_draws_what_render_draws() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("ml.ome.zarr");
    let convert = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "convert",
            "synthetic:marschner-lobb:48",
            store.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        convert.status.success(),
        "{}",
        String::from_utf8_lossy(&convert.stderr)
    );
    let shot = |name: &str| dir.path().join(format!("{name}.png"));
    let flags = [
        "--size",
        "128x96",
        "--budget",
        "14MiB",
        "--drawing",
        "single-pass",
    ];
    let mut shots = Vec::new();
    for (name, volume) in [
        ("file", "synthetic:marschner-lobb:48"),
        ("store", store.to_str().unwrap()),
    ] {
        let script = dir.path().join(format!("{name}.txt"));
        let edits = match name {
            "file" => format!(
                "tf {{\"points\": [[0, 1, 0.5, 0.2, 0], [0.5, 1, 0.8, 0.4, 0.05], [1, 1, 1, 1, 0.3]]}}\n\
                 budget 7MiB\nwait 2\nscreenshot {}\ndrawing marched\nwait 2\nscreenshot {}\n\
                 drawing single-pass\nwait 2\nscreenshot {}\n",
                shot("edited").display(),
                shot("marched").display(),
                shot("again").display()
            ),
            _ => String::new(),
        };
        std::fs::write(
            &script,
            format!("wait 2\nscreenshot {}\n{edits}quit\n", shot(name).display()),
        )
        .unwrap();
        let args: Vec<&str> = [volume].into_iter().chain(flags).collect();
        let (out, err) = scripted_view(&xvfb.display, &args, &script);
        assert!(!err.contains("refused"), "{err}");
        let line = out
            .lines()
            .find(|l| l.contains(" frames, median frame"))
            .expect("a summary");
        assert!(line.contains(" 0 budget violations"), "{line}");
        // The store streamed: its frames while it did are timed apart.
        let streamed = out.contains("frames while streaming: median");
        assert_eq!(streamed, name == "store", "{out}");
        shots.push(image::open(shot(name)).unwrap().to_rgb8());
    }
    assert!(
        volslice::metrics::coverage(&shots[0], [0, 0, 0]) > 0.05,
        "a blank view"
    );
    let streamed = volslice::metrics::max_abs_diff(&shots[0], &shots[1]);
    assert!(
        streamed <= 1,
        "the streamed store ends {streamed}/255 from the file"
    );
    let edited = image::open(shot("edited")).unwrap().to_rgb8();
    assert!(
        volslice::metrics::psnr(&shots[0], &edited) < 30.0,
        "the TF edit changed little"
    );
    // Switched to marched blocks in the window: the same samples; and back.
    let marched = image::open(shot("marched")).unwrap().to_rgb8();
    let again = image::open(shot("again")).unwrap().to_rgb8();
    let switched = volslice::metrics::max_abs_diff(&marched, &edited);
    assert!(
        switched <= 1,
        "marched in the window differs by {switched}/255"
    );
    assert_eq!(
        volslice::metrics::max_abs_diff(&again, &edited),
        0,
        "back to the single pass"
    );
    let headless = render_saved_view(&shot("edited"), &["--drawing", "single-pass"], dir.path());
    let db = volslice::metrics::psnr(&edited, &headless);
    println!("single pass: window vs headless render of its saved view {db:.2} dB");
    assert!(db >= 50.0, "{db:.2} dB");
}
