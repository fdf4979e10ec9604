//! The `volslice` binary end to end: info, render with a report, frame timing, and the errors a
//! user sees for bad input (one line, naming the file or flag and the reason, exit status 1).

use std::process::{Command, Output};

fn volslice(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(args)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn info_describes_a_volume() {
    let out = volslice(&["info", "synthetic:marschner-lobb:41"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("41 × 41 × 41"), "{text}");
    assert!(text.contains("histogram"), "{text}");
}

#[test]
fn render_writes_png_and_report_without_validation_messages() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("sphere.png");
    let json = dir.path().join("report.json");
    let out = volslice(&[
        "render",
        "synthetic:sphere:32",
        "--size",
        "96x64",
        "--tf",
        "grayscale",
        "--step",
        "0.5",
        "-o",
        png.to_str().unwrap(),
        "--report",
        json.to_str().unwrap(),
        "--budget",
        "64MiB",
        "--frames",
        "4",
    ]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("vulkan:"), "validation messages: {err}");
    assert!(
        err.contains("device 0:"),
        "the device choice is printed: {err}"
    );
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("median"),
        "--frames prints a median"
    );
    let image = image::open(&png).unwrap();
    assert_eq!((image.width(), image.height()), (96, 64));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["budget"], 64 << 20);
    assert!(report["peak"].as_u64().unwrap() <= 64 << 20);
    assert!(report["allocator_reserved_peak"].as_u64().unwrap() <= 64 << 20);
    for category in ["volume", "lut", "target", "staging", "geometry"] {
        assert!(
            report["categories"][category].is_u64(),
            "category {category} missing: {report}"
        );
    }
    assert!(report["categories"]["volume"].as_u64().unwrap() >= 32 * 32 * 32);
    assert!(report["driver_heaps_note"].is_string());
}

#[test]
fn scene_file_renders_and_flags_override_it() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.json");
    std::fs::write(
        &scene,
        r#"{"volume": "synthetic:marschner-lobb:24", "image": [40, 30], "tf": "ramp",
        "camera": {"eye": [0, -80, 10], "up": [0, 0, 1]}, "background": [1, 1, 1]}"#,
    )
    .unwrap();
    let png = dir.path().join("s.png");
    let out = volslice(&[
        "render",
        "--scene",
        scene.to_str().unwrap(),
        "--size",
        "50x20",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let image = image::open(&png).unwrap().to_rgb8();
    assert_eq!(image.dimensions(), (50, 20));
    assert_eq!(
        image.get_pixel(0, 0).0,
        [255, 255, 255],
        "the scene's white background"
    );
    // And the volume over it (168 of the 1000 pixels on lavapipe): a blank render would pass
    // the corner alone.
    let drawn = image.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    println!("{drawn} of 1000 pixels drawn over the background");
    assert!(drawn > 100, "only {drawn} of 1000 pixels show the volume");
}

#[test]
fn bad_input_is_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("typo.json");
    std::fs::write(&scene, r#"{"volume": "synthetic:sphere:8", "colour": 1}"#).unwrap();
    // A file of no known format is read as raw, which needs its layout stated; a path that
    // does not exist is refused as such.
    std::fs::write(dir.path().join("x.raw"), [0u8; 8]).unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["info".into(), "/nonexistent/head.nrrd".into()],
            "/nonexistent/head.nrrd",
        ),
        (
            vec![
                "render".into(),
                "--scene".into(),
                scene.display().to_string(),
            ],
            "unknown field `colour`",
        ),
        (
            vec![
                "render".into(),
                "synthetic:sphere:16".into(),
                "--budget".into(),
                "64KiB".into(),
            ],
            "minimum",
        ),
        (
            vec![
                "render".into(),
                "synthetic:sphere:16".into(),
                "--budget".into(),
                "12MB".into(),
            ],
            "unknown unit",
        ),
        (
            vec!["render".into(), "synthetic:nothing:16".into()],
            "unknown synthetic volume",
        ),
        (
            vec![
                "info".into(),
                dir.path().join("x.raw").display().to_string(),
            ],
            "--dims",
        ),
        (
            vec![
                "info".into(),
                dir.path().join("absent").display().to_string(),
            ],
            "no such file or folder",
        ),
    ];
    // Issue 14: degenerate numbers are refused by name instead of aborting or drawing black.
    let out = dir.path().join("o.png").display().to_string();
    let render = |flags: &[&str]| -> Vec<String> {
        let mut args = vec![
            "render",
            "synthetic:sphere:16",
            "--size",
            "32x32",
            "-o",
            &out,
        ];
        args.extend_from_slice(flags);
        args.iter().map(|a| a.to_string()).collect()
    };
    let mut cases = cases;
    cases.extend([
        (render(&["--spacing", "1e-11,1,1"]), "slices a frame"),
        (
            render(&["--spacing", "1e-300,1,1"]),
            "between 1e-12 and 1e12",
        ),
        (render(&["--spacing", "nan,1,1"]), "spacing NaN on axis 0"),
        (
            render(&["--eye", "0,-50,0", "--up", "0,0,0"]),
            "camera up [0.0, 0.0, 0.0] has length",
        ),
        (
            render(&["--eye", "0,-50,0", "--up", "0,0,1e-200"]),
            "camera up",
        ),
        (
            render(&["--eye", "nan,0,0"]),
            "camera eye [NaN, 0.0, 0.0] must be finite",
        ),
        (render(&["--light", "0,0,0"]), "shading light_dir"),
        (render(&["--light", "nan,0,0"]), "shading light_dir"),
        (render(&["--range", "-1e308,1e308"]), "range"),
        (render(&["--dims", "4,4,4"]), "describe raw files"),
        (render(&["--target", "0,0,1"]), "need --eye"),
        (vec!["render".into(), "-o".into(), out.clone()], "no volume"),
        (
            [
                "render",
                "synthetic:sphere:8",
                "--size",
                "16384x16384",
                "-o",
                &out,
            ]
            .map(String::from)
            .to_vec(),
            "is below the minimum",
        ),
    ]);
    // Outputs: refused before rendering, never left half-written.
    let full = dir.path().join("full.png");
    std::os::unix::fs::symlink("/dev/full", &full).unwrap();
    let folder = dir.path().join("folder.png");
    std::fs::create_dir(&folder).unwrap();
    for (target, reason) in [
        (full.display().to_string(), "not a regular file"),
        (folder.display().to_string(), "is a directory"),
        (dir.path().join("out.jpg").display().to_string(), "*.png"),
        (
            dir.path().join("gone/out.png").display().to_string(),
            "does not exist",
        ),
    ] {
        cases.push((
            vec![
                "render".into(),
                "synthetic:sphere:8".into(),
                "-o".into(),
                target,
            ],
            reason,
        ));
    }
    for (args, expected) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = volslice(&args);
        let err = stderr(&out);
        // Usage errors exit 2: values clap parses (sizes, numbers) and flags that do not fit
        // the command line (a raw file's layout for another file, a camera flag without an
        // eye, no volume); the rest 1.
        let usage = ["describe raw files", "need --eye", "no volume"];
        let code = match args.contains(&"12MB") || usage.contains(&expected) {
            true => 2,
            false => 1,
        };
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
        assert!(
            err.contains("error: ") && err.contains(expected),
            "{args:?}: expected '{expected}' in: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

/// The README's CT range, negative as CT values are, parses without `=`.
#[test]
fn negative_numbers_follow_their_flags() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("ct.png");
    let out = volslice(&[
        "render",
        "synthetic:sphere:16",
        "--size",
        "16x16",
        "--range",
        "-1024,3000",
        "--eye",
        "-40,-40,10",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn object_mode_reports_the_three_stacks() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("o.png");
    let json = dir.path().join("o.json");
    let out = volslice(&[
        "render",
        "synthetic:marschner-lobb:20",
        "--mode",
        "object",
        "--inter",
        "2",
        "--size",
        "64x64",
        "-o",
        png.to_str().unwrap(),
        "--report",
        json.to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("3 per stored slice"),
        "--inter 2 draws 3 slices per stored slice: {err}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(
        report["categories"]["stacks"].as_u64().unwrap() >= 3 * 20 * 20 * 20,
        "{report}"
    );
    assert_eq!(report["categories"]["volume"], 0);
    let bad = volslice(&[
        "render",
        "synthetic:sphere:8",
        "--mode",
        "object",
        "--inter",
        "99",
    ]);
    // A flag's value clap refuses is a usage error: exit code 2, as every clap program.
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("--inter"), "{}", stderr(&bad));
}

#[test]
fn block_prints_table_1_and_draws_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map.png");
    let out = volslice(&[
        "block",
        "synthetic:marschner-lobb:40",
        "--block-size",
        "8",
        "--budget",
        "30%",
        "--report",
        "-",
        "--map",
        map.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let table: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let original = table["original_bytes"].as_u64().unwrap();
    assert_eq!(original, 40 * 40 * 40);
    assert!(
        table["at_budget_3n_bytes"].as_u64().unwrap() <= table["budget_bytes"].as_u64().unwrap()
    );
    assert_eq!(table["budget_bytes"].as_u64().unwrap(), original * 30 / 100);
    let per_level: u64 = table["per_level"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(per_level, table["blocks"].as_u64().unwrap());
    assert!(table["rms_error"].as_f64().unwrap() > 0.0);
    assert!(image::open(&map).unwrap().width() >= 512);
    let small = volslice(&["block", "synthetic:marschner-lobb:40", "--budget", "20B"]);
    assert_eq!(small.status.code(), Some(1));
    assert!(stderr(&small).contains("minimum"), "{}", stderr(&small));
}

#[test]
fn bench_sweeps_steps_and_classifications() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "bench",
            "synthetic:marschner-lobb:41",
            "--frames",
            "2",
            "--size",
            "96x96",
        ])
        .args([
            "--modes",
            "image",
            "--budgets",
            "400",
            "--block-sizes",
            "16",
        ])
        .args([
            "--culling",
            "none",
            "--drawing",
            "slices,marched",
            "--steps",
            "1,4",
        ])
        .args(["--classifications", "post,pre-integrated", "--report"])
        .arg(&json)
        .arg("--plot")
        .arg(dir.path().join("frontier.png"))
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    // 2 drawings × 2 classifications × 2 steps (budget 400 % of the raw size: every block at
    // full resolution despite the blocks' shared faces).
    assert_eq!(rows.len(), 8, "{rows:?}");
    let sliced_pre = rows
        .iter()
        .filter(|r| r["drawing"] == "slices" && r["classification"] == "pre-integrated")
        .count();
    assert_eq!(sliced_pre, 2, "{rows:?}");
    let psnr = |classification: &str, step: f64| {
        let row = rows
            .iter()
            .find(|r| {
                r["drawing"] == "marched"
                    && r["classification"] == classification
                    && r["step"].as_f64() == Some(step)
            })
            .unwrap_or_else(|| panic!("no marched {classification} row at step {step}"));
        row["psnr_db"].as_f64().unwrap()
    };
    // On the bench's view along z the image is limited by more than the step (measured at
    // 96²: post 36.93 → 35.70 dB from step 1 to 4, pre-integrated 37.09 → 36.52); the larger
    // gains are on the oblique view of tests/preintegration.rs. Here: every row is measured,
    // and pre-integration loses less to the coarse step.
    for step in [1.0, 4.0] {
        let (post, pre) = (psnr("post", step), psnr("pre-integrated", step));
        println!("step {step}: post {post:.2} dB, pre-integrated {pre:.2} dB");
        assert!(
            pre > post,
            "step {step}: pre {pre:.2} dB, post {post:.2} dB"
        );
    }
    let loss = |c: &str| psnr(c, 1.0) - psnr(c, 4.0);
    assert!(loss("post") > 0.5 && loss("pre-integrated") < loss("post") - 0.3);
    // The frontier panel (bottom left, PSNR against frame time through the steps) is drawn,
    // with a line for each of the four configurations; the sixth cell stays blank.
    let figure = image::open(dir.path().join("frontier.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(figure.dimensions(), (1600, 1800));
    let inked = |x0: u32, y0: u32| {
        (y0..y0 + 600)
            .flat_map(|y| (x0..x0 + 800).map(move |x| (x, y)))
            .filter(|&(x, y)| figure.get_pixel(x, y).0 != [255, 255, 255])
            .count()
    };
    let (frontier, blank) = (inked(0, 1200), inked(800, 1200));
    assert!(
        frontier > 20_000 && blank == 0,
        "frontier {frontier}, blank cell {blank}"
    );
}

#[test]
fn bench_sweeps_and_writes_json_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let csv = dir.path().join("bench.csv");
    let plot = dir.path().join("bench.png");
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "bench",
            "synthetic:marschner-lobb:32",
            "--frames",
            "3",
            "--size",
            "64x64",
            "--modes",
            "image,object",
            "--budgets",
            "100,14",
            "--block-sizes",
            "16",
            "--inters",
            "auto,0",
            "--culling",
            "none,blocks",
            "--drawing",
            "slices,marched",
            "--report",
            json.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
            "--plot",
            plot.to_str().unwrap(),
        ])
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!stderr(&out).contains("vulkan:"), "{}", stderr(&out));
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    // Image-aligned: 2 drawings × 2 cullings × 2 budgets; object-aligned: also × 2
    // intermediate settings.
    assert_eq!(
        rows.len(),
        24,
        "(1 + 2) × 2 drawings × 2 cullings × 2 budgets × 1 block size"
    );
    let marched = rows.iter().filter(|r| r["drawing"] == "marched").count();
    assert_eq!(marched, 12, "rows are marched or sliced");
    for r in rows {
        // The ceiling is full-screen slices: sliced rows are a share of it, marched rows are not
        // comparable (a fragment takes many samples).
        match (r["drawing"].as_str(), r["ceiling_fraction"].as_f64()) {
            (Some("marched"), fraction) => assert_eq!(fraction, None, "{r}"),
            (_, Some(f)) => assert!(f > 0.01 && f < 20.0, "{r}"),
            (_, None) => assert!(!r["note"].is_null(), "{r}"),
        }
        let culled = r["culling"] == "blocks";
        if !culled {
            assert_eq!(r["culling"], "none", "{r}");
            assert_eq!(r["blocks_occluded_median"].as_f64().unwrap(), 0.0);
        } else if r["note"].is_null() {
            // Culling runs front to back with early termination: against the same row without
            // it, fewer fragments reach the shader (measured at 64², image-aligned, 100 %:
            // sliced 31677 of 58728, marched 3709 of 5340) and the image stays within 1 dB.
            let twin = rows
                .iter()
                .find(|o| {
                    o["culling"] == "none"
                        && ["mode", "inter", "drawing", "budget_share", "block_size"]
                            .iter()
                            .all(|k| o[k] == r[k])
                })
                .expect("every culled row has an unculled twin");
            let shaded = |row: &serde_json::Value| row["fragments_shaded_median"].as_f64().unwrap();
            assert!(
                shaded(r) < 0.9 * shaded(twin),
                "culled {r}\nunculled {twin}"
            );
            let db = |row: &serde_json::Value| row["psnr_db"].as_f64().unwrap();
            assert!(
                (db(r) - db(twin)).abs() < 1.0,
                "culled {r}\nunculled {twin}"
            );
        }
        if r["note"].is_null() {
            assert!(r["blocks_drawn_median"].as_f64().unwrap() > 0.0);
            assert!(r["wall_ms_median"].as_f64().unwrap() > 0.0);
            assert!(r["peak"].as_u64().unwrap() <= r["budget_bytes"].as_u64().unwrap());
            assert!(r["psnr_db"].as_f64().unwrap() > 20.0, "{r}");
            // And at the view turned 30° about +y, against its own reference.
            assert!(r["psnr_oblique_db"].as_f64().unwrap() > 20.0, "{r}");
        } else {
            assert!(r["note"].as_str().unwrap().contains("does not fit"));
        }
    }
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with(
        "volume,mode,inter,culling,drawing,step,classification,sampling,budget_share"
    ));
    assert_eq!(text.lines().count(), 25);
    let figure = image::open(&plot).unwrap();
    assert_eq!((figure.width(), figure.height()), (1600, 1800));
    // Something was drawn besides the white background: axes, lines and labels.
    let rgb = figure.to_rgb8();
    let inked = rgb.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(inked > 20_000, "only {inked} pixels drawn");
}

/// Issue 34's conventions: `-o -` writes the PNG to stdout (the same bytes as a file), `-q`
/// leaves stderr empty on success, completions and the man page name every command, and the
/// paper's experiments live under `paper`, their old spellings warning.
#[test]
fn the_command_line_follows_the_conventions() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a.png");
    let scene = ["synthetic:sphere:24", "--size", "32x32"];
    let to_file = volslice(&[&["render"][..], &scene, &["-o", file.to_str().unwrap()]].concat());
    assert!(to_file.status.success(), "{}", stderr(&to_file));
    let to_stdout = volslice(&[&["-q", "render"][..], &scene, &["-o", "-"]].concat());
    assert!(to_stdout.status.success(), "{}", stderr(&to_stdout));
    assert_eq!(
        to_stdout.stdout,
        std::fs::read(&file).unwrap(),
        "-o - wrote other bytes"
    );
    assert!(
        to_stdout.stderr.is_empty(),
        "-q printed: {}",
        stderr(&to_stdout)
    );
    assert!(
        !stderr(&to_file).is_empty(),
        "without -q the run says what it did"
    );

    let bash = volslice(&["completions", "bash"]);
    let man = volslice(&["man"]);
    let (bash, man) = (
        String::from_utf8_lossy(&bash.stdout),
        String::from_utf8_lossy(&man.stdout),
    );
    assert!(man.contains(".TH volslice"), "{man}");
    for command in ["render", "view", "convert", "bench", "paper"] {
        assert!(bash.contains(command), "completions lack {command}");
        assert!(man.contains(command), "the man page lacks {command}");
    }

    // Old spellings still work for one release, each with a warning naming the new one.
    let old = volslice(&[&["render"][..], &scene, &["-o", file.to_str().unwrap()]].concat());
    assert!(old.status.success());
    let shaded = volslice(&[&["render", "--shading", "on"][..], &scene, &["-o", "-"]].concat());
    assert!(shaded.status.success(), "{}", stderr(&shaded));
    assert!(
        stderr(&shaded).contains("`--shading on` is now `--shading`"),
        "{}",
        stderr(&shaded)
    );
    let new = volslice(&[&["render", "--shading"][..], &scene, &["-o", "-"]].concat());
    assert_eq!(
        new.stdout, shaded.stdout,
        "--shading on and --shading differ"
    );
    assert_ne!(new.stdout, to_stdout.stdout, "--shading changed nothing");

    let figure = dir.path().join("f.png");
    let args = ["-o", figure.to_str().unwrap(), "--size", "64"];
    let paper = volslice(&[&["paper", "figure4"][..], &args].concat());
    assert!(paper.status.success(), "{}", stderr(&paper));
    assert!(!stderr(&paper).contains("is now"), "{}", stderr(&paper));
    let old = volslice(&[&["figure4"][..], &args].concat());
    assert!(old.status.success(), "{}", stderr(&old));
    assert!(
        stderr(&old).contains("`volslice figure4` is now `volslice paper figure4`"),
        "{}",
        stderr(&old)
    );
}

/// `tf list` prints every preset with its line, and `--help` names them all.
#[test]
fn the_presets_are_listed_and_named_in_help() {
    let list = volslice(&["tf", "list"]);
    let list = String::from_utf8_lossy(&list.stdout).into_owned();
    let help = volslice(&["render", "--help"]);
    let help = String::from_utf8_lossy(&help.stdout).into_owned();
    let names: Vec<&str> = list
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert_eq!(names.len(), 15, "{list}");
    for name in [
        "viridis",
        "magma",
        "inferno",
        "plasma",
        "cividis",
        "turbo",
        "cool-to-warm",
        "black-body",
        "x-ray",
        "ct-bone",
    ] {
        assert!(names.contains(&name), "{name} not in {list}");
    }
    for name in &names {
        assert!(help.contains(name), "--help lacks {name}");
    }
}

/// `--budget auto` says what it chose, and the ledger runs under exactly that.
#[test]
fn budget_auto_says_what_it_chose_and_holds_to_it() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("r.json");
    let out = volslice(&[
        "render",
        "synthetic:sphere:24",
        "--size",
        "32x32",
        "--budget",
        "auto",
        "-o",
        "-",
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    let line = err
        .lines()
        .find(|l| l.starts_with("budget auto: "))
        .expect(&err);
    let chosen: u64 = line
        .split(['(', ' '])
        .skip_while(|w| !w.ends_with("GiB") && !w.ends_with("MiB"))
        .nth(2)
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no bytes in {line}"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(json["budget"].as_u64(), Some(chosen), "{line}");
    assert!(chosen > 64 << 20, "{line}");
}
