//! Sort-last rendering over MPI (issue 38), run with `mpirun --oversubscribe -np N` on lavapipe:
//! N = 1..4 ranks give the single-process image within 1/255 in both modes, shaded,
//! pre-integrated, clipped, under max and min, from a file and from a store; the compositing
//! order matters; more ranks under the same per-rank budget give a better image, each within
//! its own budget; a rank that fails ends the job with its message. Built only with `--features mpi`.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};
use volslice::scene::Scene;
use volslice::volume::{self, LoadOptions};

const BIN: &str = env!("CARGO_BIN_EXE_volslice");
const SCENE: &[&str] = &[
    "--tf",
    "ramp",
    "--size",
    "96x80",
    "--budget",
    "64MiB",
    "--block-size",
    "16",
];

fn out_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("distributed")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    dir
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.stdout.starts_with(b"0\n"))
}

/// `mpirun -np n volslice render ARGS --distributed`, with the validation layer on.
fn mpirun(n: usize, args: &[&str], env: &[(&str, &str)]) -> Output {
    mpirun_command(n, "render", args, env)
}

/// `mpirun -np n volslice COMMAND ARGS --distributed`, with the validation layer on.
fn mpirun_command(n: usize, command: &str, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new("mpirun");
    cmd.arg("--oversubscribe");
    if is_root() {
        cmd.arg("--allow-run-as-root");
    }
    cmd.args(["-np", &n.to_string(), BIN, command])
        .args(args)
        .arg("--distributed");
    cmd.env("VOLSLICE_VALIDATION", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("mpirun runs (Debian: openmpi-bin)")
}

fn as_str(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn single(args: &[&str]) -> Output {
    Command::new(BIN)
        .arg("render")
        .args(args)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .expect("volslice runs")
}

fn ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn png(path: &Path) -> image::RgbImage {
    image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8()
}

/// The largest difference of any channel between the two images.
fn max_abs(a: &image::RgbImage, b: &image::RgbImage) -> u8 {
    volslice::metrics::max_abs_diff(a, b)
}

/// Renders `args` in one process and under each of `ranks`, and checks each within 1/255.
fn check_matches(name: &str, volume: &str, extra: &[&str], ranks: &[usize]) {
    let dir = out_dir(name);
    let mut args: Vec<&str> = vec![volume];
    args.extend(SCENE);
    args.extend(extra);
    let one = dir.join("single.png");
    let one_s = one.to_str().unwrap();
    ok(
        &single(&[&args[..], &["-o", one_s]].concat()),
        "the single-process render",
    );
    let expected = png(&one);
    let drawn = volslice::metrics::coverage(&expected, [0, 0, 0]);
    assert!(drawn > 0.1, "{name}: only {drawn:.2} of the image is drawn");
    for &n in ranks {
        let path = dir.join(format!("ranks{n}.png"));
        let out = mpirun(
            n,
            &[&args[..], &["-o", path.to_str().unwrap()]].concat(),
            &[],
        );
        ok(&out, &format!("{name} over {n} ranks"));
        let diff = max_abs(&png(&path), &expected);
        assert!(
            diff <= 1,
            "{name} over {n} ranks: {diff}/255 from one process"
        );
    }
}

const ML: &str = "synthetic:marschner-lobb:64";
/// Big enough that 3 MiB a rank holds it at coarse levels on one rank and near full on four.
const ML128: &str = "synthetic:marschner-lobb:128";

#[test]
fn one_to_four_ranks_give_the_single_process_image() {
    check_matches("image", ML, &[], &[1, 2, 3, 4]);
}

#[test]
fn object_mode_shaded_pre_integrated_and_clipped_match_too() {
    check_matches("object", ML, &["--mode", "object"], &[3]);
    check_matches("shaded", ML, &["--shading", "--eye", "150,-90,60"], &[2, 3]);
    check_matches(
        "pre",
        ML,
        &["--classification", "pre-integrated", "--step", "0.5"],
        &[3],
    );
    check_matches(
        "clipped",
        ML,
        &["--clip-plane", "1,0.3,0,2", "--mode", "object"],
        &[4],
    );
}

#[test]
fn maximum_and_minimum_intensity_projections_match_too() {
    check_matches("max", ML, &["--blend", "max"], &[2, 3]);
    check_matches("min", ML, &["--blend", "min", "--mode", "object"], &[4]);
}

#[test]
fn a_file_and_a_store_match_too() {
    let dir = out_dir("sources");
    let nrrd = dir.join("ml.nrrd");
    let zarr = dir.join("ml.ome.zarr");
    for target in [&nrrd, &zarr] {
        let out = Command::new(BIN)
            .args(["convert", ML, target.to_str().unwrap()])
            .output()
            .expect("convert runs");
        ok(&out, "convert");
    }
    check_matches("file", nrrd.to_str().unwrap(), &["--shading"], &[2]);
    check_matches("store", zarr.to_str().unwrap(), &[], &[3]);
}

#[test]
fn swapping_two_ranks_in_the_compositing_order_breaks_the_image() {
    let dir = out_dir("swap");
    let right = dir.join("right.png");
    let swapped = dir.join("swapped.png");
    let args = |p: &Path| -> Vec<String> {
        let mut a: Vec<String> = [ML].iter().chain(SCENE).map(|s| s.to_string()).collect();
        a.extend(["-o".into(), p.to_str().unwrap().into()]);
        a
    };
    ok(&mpirun(2, &as_str(&args(&right)), &[]), "two ranks");
    ok(
        &mpirun(
            2,
            &as_str(&args(&swapped)),
            &[("VOLSLICE_TEST_SWAP_ORDER", "1")],
        ),
        "swapped",
    );
    let diff = max_abs(&png(&right), &png(&swapped));
    assert!(diff > 16, "the order made a difference of {diff}/255 only");
}

#[test]
fn more_ranks_under_one_per_rank_budget_give_a_better_image_each_within_its_budget() {
    let dir = out_dir("budget");
    let budget = 3 << 20;
    let budget_s = budget.to_string();
    let scene_args = |png: &str, report: &str| -> Vec<String> {
        [
            ML128,
            "--tf",
            "ramp",
            "--size",
            "96x80",
            "--block-size",
            "16",
            "--budget",
            &budget_s,
            "-o",
            png,
            "--report",
            report,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let volume = volume::load(ML128, &LoadOptions::default()).expect("the synthetic volume");
    let scene = Scene {
        tf: volslice::transfer::TransferFunction::preset("ramp").unwrap(),
        image: [96, 80],
        ..Scene::default()
    };
    let truth = volslice::reference::render(&volume, &scene.view(&volume), 0.25);
    let mut psnrs = Vec::new();
    for n in [1, 2, 4] {
        let png_path = dir.join(format!("n{n}.png"));
        let report = dir.join(format!("n{n}.json"));
        let args = scene_args(png_path.to_str().unwrap(), report.to_str().unwrap());
        let out = mpirun(n, &as_str(&args), &[]);
        ok(&out, &format!("{n} ranks at {budget} B each"));
        psnrs.push(volslice::metrics::psnr(&png(&png_path), &truth));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        let ranks = json["distributed"]["ranks"]
            .as_array()
            .expect("every rank's figures");
        assert_eq!(ranks.len(), n);
        for r in ranks {
            assert_eq!(r["budget"].as_u64(), Some(budget));
            assert!(
                r["peak"].as_u64().unwrap() <= budget,
                "rank over its budget: {r}"
            );
        }
    }
    assert!(
        psnrs[0] < psnrs[1] && psnrs[1] < psnrs[2] && psnrs[0] + 3.0 < psnrs[2],
        "PSNR at 1, 2, 4 ranks: {psnrs:?}"
    );
}

#[test]
fn a_failing_rank_ends_the_job_with_its_message_and_no_image() {
    let dir = out_dir("fail");
    let path = dir.join("never.png");
    let started = Instant::now();
    let mut args: Vec<&str> = vec![ML];
    args.extend(SCENE);
    args.extend(["-o", path.to_str().unwrap()]);
    let out = mpirun(3, &args, &[("VOLSLICE_TEST_FAIL_RANK", "1")]);
    let took = started.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the job succeeded: {stderr}");
    assert!(
        stderr.contains("rank 1 of 3: failed on purpose"),
        "{stderr}"
    );
    assert!(
        took < Duration::from_secs(20),
        "the job took {took:?} to end"
    );
    assert!(!path.exists(), "a failed job left {}", path.display());
    // A bad path fails every rank, each saying why.
    let out = mpirun(2, &["no-such-file.nrrd", "-o", path.to_str().unwrap()], &[]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such-file.nrrd"));
}

/// The rows `bench --report` wrote.
fn bench_rows(path: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).expect("the bench's report");
    serde_json::from_str(&text).expect("the report is JSON rows")
}

#[test]
fn the_distributed_bench_scores_the_composited_image_and_reports_every_rank() {
    let dir = out_dir("bench");
    let (size, side) = (96u64, 16u64);
    let args = [
        "synthetic:marschner-lobb:48",
        "--frames",
        "3",
        "--size",
        "96x96",
        "--block-sizes",
        "16",
        "--budgets",
        "1000,1",
        "--reference-step",
        "0.5",
    ];
    let alone = dir.join("single.json");
    let out = Command::new(BIN)
        .arg("bench")
        .args(args)
        .arg("--report")
        .arg(&alone)
        .output()
        .expect("volslice runs");
    ok(&out, "the single-process bench");
    let alone = bench_rows(&alone);
    let psnr = |row: &serde_json::Value| row["psnr_db"].as_f64().expect("a PSNR");
    assert!(
        psnr(&alone[0]) > 25.0,
        "a blank image scores low: {}",
        alone[0]
    );
    for n in [1usize, 2, 3] {
        let report = dir.join(format!("ranks-{n}.json"));
        let out = mpirun_command(
            n,
            "bench",
            &[&args[..], &["--report", report.to_str().unwrap()]].concat(),
            &[],
        );
        ok(&out, &format!("bench --distributed over {n} ranks"));
        let rows = bench_rows(&report);
        // 1000 % holds every block at level 0, in one process and in each rank alike: the
        // composited image is the single process's.
        let (one, many) = (psnr(&alone[0]), psnr(&rows[0]));
        assert!(
            (one - many).abs() < 0.05,
            "{n} ranks: {many} dB, one process {one} dB"
        );
        let ranks = rows[0]["ranks"].as_array().expect("every rank's figures");
        assert_eq!(ranks.len(), n);
        let mut blocks = 0;
        for (r, rank) in ranks.iter().enumerate() {
            assert_eq!(rank["rank"], r);
            let (lo, hi) = (&rank["region_lo"], &rank["region_hi"]);
            blocks += (0..3)
                .map(|a| hi[a].as_u64().unwrap() - lo[a].as_u64().unwrap())
                .product::<u64>();
            let budget = rank["budget_bytes"].as_u64().unwrap();
            assert!(
                rank["resident_bytes"].as_u64().unwrap() > 0,
                "rank {r} holds nothing"
            );
            assert!(
                rank["peak"].as_u64().unwrap() <= budget,
                "rank {r} passed its budget: {rank}"
            );
            assert!(rank["render_ms_median"].as_f64().unwrap() > 0.0, "{rank}");
            assert_eq!(
                rank["sent_bytes_per_frame"],
                size * size * 4 * 4,
                "RGBA f32 a pixel"
            );
        }
        assert_eq!(
            blocks,
            (48 / side).pow(3),
            "the regions cover the grid once"
        );
        // 1 % fits no rank: every rank says so, and none waits for the others.
        let note = rows[1]["note"].as_str().expect("a row that does not fit");
        assert!(note.contains("does not fit on every rank"), "{note}");
    }
    // The same sweep composited in the wrong order scores far lower.
    let report = dir.join("swapped.json");
    let out = mpirun_command(
        2,
        "bench",
        &[&args[..], &["--report", report.to_str().unwrap()]].concat(),
        &[("VOLSLICE_TEST_SWAP_ORDER", "1")],
    );
    ok(&out, "the swapped bench");
    let swapped = psnr(&bench_rows(&report)[0]);
    assert!(swapped < psnr(&alone[0]) - 3.0, "swapped: {swapped} dB");
    // A volume that cannot be read ends the job on every rank, naming the file, and no report.
    let report = dir.join("never.json");
    let started = Instant::now();
    let out = mpirun_command(
        2,
        "bench",
        &["no-such-file.nrrd", "--report", report.to_str().unwrap()],
        &[],
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such-file.nrrd"));
    assert!(started.elapsed() < Duration::from_secs(20));
    assert!(!report.exists());
}

#[test]
fn the_split_by_cost_cuts_elsewhere_and_gives_the_single_process_image_too() {
    // A crop box keeps the volume's low-x quarter: the blocks beyond it draw nothing, so the
    // cost moves the cuts towards it.
    let dir = out_dir("split_cost");
    let mut args: Vec<&str> = vec![ML];
    args.extend(SCENE);
    args.extend(["--clip-box", "-32,-32,-32,-12,32,32"]);
    let one = dir.join("single.png");
    ok(
        &single(&[&args[..], &["-o", one.to_str().unwrap()]].concat()),
        "the single-process render",
    );
    let expected = png(&one);
    assert!(
        volslice::metrics::coverage(&expected, [0, 0, 0]) > 0.1,
        "a blank image"
    );
    let regions = |by: &str, n: usize| {
        let (path, report) = (
            dir.join(format!("{by}{n}.png")),
            dir.join(format!("{by}{n}.json")),
        );
        let extra = [
            "--split",
            by,
            "-o",
            path.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ];
        ok(
            &mpirun(n, &[&args[..], &extra].concat(), &[]),
            &format!("--split {by} over {n}"),
        );
        let diff = max_abs(&png(&path), &expected);
        assert!(
            diff <= 1,
            "--split {by} over {n} ranks: {diff}/255 from one process"
        );
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        json["distributed"]["ranks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["region_blocks"].clone())
            .collect::<Vec<_>>()
    };
    // Two ranks cut after the first block column by cost, after the second by voxels.
    assert_ne!(
        regions("cost", 2),
        regions("voxels", 2),
        "the cost moved no cut"
    );
    regions("cost", 3);
}
