//! The docs cannot rot (issue 34): every shell command of the README's quick start and of the
//! `sh` blocks of docs/guide.md runs and succeeds (the quick start on a synthetic scan written
//! as NRRD in place of `head.nrrd`; `view` under Xvfb with a script that quits; a line marked
//! `needs ../shared/data` skipped by name where the scans are absent), and every `--flag` the
//! docs name is one some volslice command accepts.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The lines of the ```sh blocks of `text` (after `from`, up to the next `## ` heading, when
/// given), comments and blank lines dropped.
fn sh_lines(text: &str, from: Option<&str>) -> Vec<String> {
    let text = match from {
        Some(heading) => {
            let start = text
                .find(heading)
                .unwrap_or_else(|| panic!("no {heading:?}"));
            let rest = &text[start + heading.len()..];
            &rest[..rest.find("\n## ").unwrap_or(rest.len())]
        }
        None => text,
    };
    let (mut lines, mut inside) = (Vec::new(), false);
    for line in text.lines() {
        if line.starts_with("```") {
            inside = line == "```sh" && !inside;
            continue;
        }
        if inside && !line.trim().is_empty() && !line.trim_start().starts_with('#') {
            lines.push(line.to_string());
        }
    }
    lines
}

/// A 64³ sphere with a soft shell, as an attached raw NRRD: the quick start's `head.nrrd`.
fn write_scan(path: &Path) {
    let n = 64usize;
    let mut bytes = format!(
        "NRRD0004\ntype: int16\ndimension: 3\nsizes: {n} {n} {n}\nspacings: 1 1 1.5\n\
         endian: little\nencoding: raw\n\n"
    )
    .into_bytes();
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let d = [x, y, z].map(|c| c as f64 - 31.5);
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let v = (1000.0 * (1.0 - r / 28.0)).clamp(-1000.0, 1000.0) as i16;
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    std::fs::write(path, bytes).unwrap();
}

/// Runs each line through bash in `dir` with volslice on the PATH; panics naming the line that
/// failed. Returns the lines skipped for want of ../shared/data.
fn run_lines(lines: &[String], dir: &Path, display: Option<&str>) -> Vec<String> {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_volslice"));
    let path = format!(
        "{}:{}",
        bin.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let shared = root().join("../shared/data");
    let quit = dir.join("quit.txt");
    std::fs::write(&quit, "wait 2\nquit\n").unwrap();
    let mut skipped = Vec::new();
    for line in lines {
        let mut command = line.split(" #").next().unwrap().trim().to_string();
        if line.contains("needs ../shared/data") {
            if !shared.exists() {
                skipped.push(command);
                continue;
            }
            command = command.replace("../shared/data", &shared.to_string_lossy());
        }
        // The repository's fixtures, named from its root as a reader there would.
        let fixtures = format!(" {}/tests/fixtures/", root().display());
        command = command.replace(" tests/fixtures/", &fixtures);
        let viewer = command.starts_with("volslice view");
        if viewer {
            command += &format!(" --script {}", quit.display());
        }
        let mut run = Command::new("bash");
        run.args(["-c", &command])
            .current_dir(dir)
            .env("PATH", &path)
            .env("VOLSLICE_VALIDATION", "1");
        if let (true, Some(display)) = (viewer, display) {
            run.env("DISPLAY", display);
        }
        let out = run.output().unwrap();
        assert!(
            out.status.success(),
            "`{line}` failed ({}):\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    skipped
}

/// The PNGs the lines wrote: each must exist and show something.
fn assert_drawn(dir: &Path, names: &[&str]) {
    for name in names {
        let image = image::open(dir.join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .to_rgb8();
        let shown = volslice::metrics::coverage(&image, [0, 0, 0]);
        assert!(shown > 0.02, "{name} is blank ({shown})");
    }
}

#[test]
fn the_readmes_quick_start_runs() {
    let lines = sh_lines(&read("README.md"), Some("## Quick start"));
    assert_eq!(lines.len(), 5, "{lines:?}");
    for command in ["info", "render", "view", "convert", "bench"] {
        let named = format!("volslice {command} ");
        assert!(
            lines.iter().any(|l| l.starts_with(&named)),
            "no {command}: {lines:?}"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    write_scan(&dir.path().join("head.nrrd"));
    let xvfb = common::xvfb::start_xvfb();
    run_lines(&lines, dir.path(), Some(&xvfb.display));
    assert_drawn(dir.path(), &["head.png"]);
    assert!(dir.path().join("head.ome.zarr/zarr.json").exists());
}

#[test]
fn the_guides_recipes_run() {
    let lines = sh_lines(&read("docs/guide.md"), None);
    assert!(lines.len() >= 10, "{lines:?}");
    let dir = tempfile::tempdir().unwrap();
    let xvfb = common::xvfb::start_xvfb();
    let skipped = run_lines(&lines, dir.path(), Some(&xvfb.display));
    for line in &skipped {
        println!("skipped (no ../shared/data): {line}");
    }
    assert_drawn(
        dir.path(),
        &[
            "ml.png",
            "sphere-mip.png",
            "cut.png",
            "small.png",
            "bone.png",
            "streamed.png",
            "viridis.png",
            "sphere-stdout.png",
        ],
    );
}

/// Every long flag of every volslice command and subcommand, from their own `--help`.
fn accepted_flags() -> BTreeSet<String> {
    let mut flags = BTreeSet::new();
    let mut commands = 0;
    collect_flags(&mut Vec::new(), &mut flags, &mut commands);
    assert!(commands >= 12, "{commands} commands");
    flags
}

/// The flags of the command at `path` (and of its subcommands), from `volslice PATH… --help`.
fn collect_flags(path: &mut Vec<String>, flags: &mut BTreeSet<String>, commands: &mut usize) {
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(path.iter())
        .arg("--help")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    *commands += 1;
    for line in text.lines().map(str::trim_start) {
        if line.starts_with('-') {
            flags.extend(long_flags(line.split("  ").next().unwrap_or(line)));
        }
        // A visible alias, as clap lists it under its flag.
        if let Some(aliases) = line
            .strip_prefix("[alias: ")
            .or(line.strip_prefix("[aliases: "))
        {
            flags.extend(long_flags(aliases));
        }
    }
    let subcommands: Vec<String> = text
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect();
    for command in subcommands {
        path.push(command);
        collect_flags(path, flags, commands);
        path.pop();
    }
}

/// The `--flag` words of `text`.
fn long_flags(text: &str) -> Vec<String> {
    let mut flags = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("--") {
        let before = rest[..i].chars().last();
        rest = &rest[i + 2..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        let starts_word = before.is_none_or(|c| !c.is_ascii_alphanumeric() && c != '-');
        if starts_word && name.starts_with(|c: char| c.is_ascii_lowercase()) {
            flags.push(format!("--{}", name.trim_end_matches('-')));
        }
    }
    flags
}

#[test]
fn every_flag_the_docs_name_is_accepted() {
    let accepted = accepted_flags();
    assert!(accepted.contains("--budget") && accepted.contains("--http-timeout"));
    // Flags of other programs the docs quote: cargo's, the test harness's, apt's, the scripts'.
    let foreign = [
        "--release",
        "--locked",
        "--path",
        "--no-fail-fast",
        "--test",
        "--nocapture",
        "--all-targets",
        "--example",
        "--bin",
        "--features",
        "--lib",
        "--no-run",
        "--help",
        "--version",
        "--list",
        "--exact",
        "--ignored",
        "--profile",
        "--target-dir",
        "--bench",
        // scripts/peer_vtk.py's.
        "--mapper",
        "--out",
        "--json",
        // scripts/python_bench.py's, scripts/scale_model.py's, and mpirun's.
        "--sides",
        "--over-ns",
        "--big",
        "--oversubscribe",
        "--allow-run-as-root",
        "--ntasks-per-node",
        "--gpus-per-task",
    ];
    let mut unknown = Vec::new();
    let docs = [
        "README.md",
        "docs/guide.md",
        "docs/formats.md",
        "docs/rendering.md",
    ];
    let more = [
        "docs/python.md",
        "docs/distributed.md",
        "docs/scale.md",
        "docs/residency.md",
        "docs/scene-format.md",
        "docs/benchmarks.md",
    ];
    for doc in docs.iter().chain(&more) {
        for flag in long_flags(&read(doc)) {
            if !accepted.contains(&flag) && !foreign.contains(&flag.as_str()) {
                unknown.push(format!("{doc}: {flag}"));
            }
        }
    }
    unknown.dedup();
    assert!(
        unknown.is_empty(),
        "flags no command accepts:\n{}",
        unknown.join("\n")
    );
}
