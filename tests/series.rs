//! Time series (issue 35): stepping through a series' time points in one renderer gives each
//! time point's own render to the bit, whether it was staged ahead or uploaded in place; the
//! double buffer keeps the ledger (and gpu-allocator) under the budget; a budget too small to
//! stage two time points still steps; a (TF, time point) seen again is classified from the
//! cache. And the viewer plays a 4D NIfTI: its `time` steps draw what `render --time` draws,
//! and playing, with and without read-ahead, stays under the budget; `--record` writes what it
//! presents.

mod common;

use common::xvfb::{scripted_view, start_xvfb};
use common::{view_from, with_gpu};
use std::path::Path;
use std::process::Command;
use volslice::config::{RenderConfig, Units};
use volslice::error::Error;
use volslice::render::{SliceRenderer, TimeShare};
use volslice::scene::View;
use volslice::source::VolumeSource;
use volslice::volume::{ScalarType, Volume, VoxelData};

const ROOM: u64 = 512 << 20;
const TIMES: usize = 4;
const N: usize = 48;

/// The ball of time point `t`: radius 0.55 of the half-side, 255 at its centre falling
/// linearly to its edge, in a haze of 40 (visible under the ramp TF) that fills the volume;
/// u8, unit spacing. `Moving`: it moves along x. `Fading`: it stays and its peak falls by 40 a
/// time point, so that every plan is the same and only the texels change (what a step that
/// kept the last time point's blocks would get wrong).
fn ball_at(t: usize, n: usize, motion: Motion) -> Vec<u8> {
    let (centre, peak) = match motion {
        Motion::Moving => (-0.35 + 0.25 * t as f64, 255.0),
        Motion::Fading => (0.0, 255.0 - 40.0 * t as f64),
    };
    let coord = |i: usize| -1.0 + 2.0 * (i as f64 + 0.5) / n as f64;
    let mut data = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let (x, y, z) = (coord(i) - centre, coord(j) + 0.1, coord(k));
                let rho = 1.0 - (x * x + y * y + z * z).sqrt() / 0.55;
                data.push((peak * rho.clamp(0.0, 1.0)).round().max(40.0) as u8);
            }
        }
    }
    data
}

#[derive(Clone, Copy)]
enum Motion {
    Moving,
    Fading,
}

fn series(motion: Motion) -> Vec<Volume> {
    (0..TIMES)
        .map(|t| {
            let data = VoxelData::U8(ball_at(t, N, motion).into());
            Volume::new(
                format!("ball t={t}"),
                [N; 3],
                [1.0; 3],
                data,
                ScalarType::U8,
            )
            .unwrap()
        })
        .collect()
}

fn config() -> RenderConfig {
    RenderConfig {
        units: Units::blocks(4),
        ..RenderConfig::default()
    }
}

fn view(volume: &Volume) -> View {
    let mut view = view_from(volume, "ramp", [0.5, -1.0, 0.4], [0.0, 0.0, 1.0], 96, 1.0);
    view.range = (0.0, 255.0);
    view
}

/// Time point `t` drawn by a renderer of its own.
fn own_render(gpu: &std::sync::Arc<volslice::vk::Gpu>, volume: &Volume) -> image::RgbImage {
    let v = view(volume);
    let mut r = SliceRenderer::new(gpu, volume, &v, config()).unwrap();
    r.render(&v).unwrap();
    r.read_back(v.background).unwrap()
}

fn analysis(r: &SliceRenderer, volume: &Volume) -> volslice::blocking::Analysis {
    let (grid, decimate) = r.analysis_grid().expect("3D blocks");
    volume.analysis(&grid, decimate).unwrap()
}

#[test]
fn stepping_through_a_series_gives_each_time_points_own_render() {
    let volumes = series(Motion::Fading);
    let v = view(&volumes[0]);
    with_gpu(ROOM, |gpu| {
        let own: Vec<image::RgbImage> = volumes.iter().map(|vol| own_render(gpu, vol)).collect();
        for (t, image) in own.iter().enumerate() {
            let flat = common::flat_like(image);
            assert_ne!(image.as_raw(), flat.as_raw(), "time point {t} is not blank");
        }
        assert_ne!(own[0].as_raw(), own[1].as_raw(), "the ball fades");
        let mut r = SliceRenderer::new(gpu, &volumes[0], &v, config()).unwrap();
        // Staged ahead and uploaded in place, in turn, and back to time points seen before.
        for (step, t) in [1, 2, 3, 0, 1, 2].into_iter().enumerate() {
            let stage = step % 2 == 0;
            if stage {
                let staged = r
                    .stage_time(t, &volumes[t], analysis(&r, &volumes[t]), &v)
                    .unwrap();
                assert!(staged, "512 MiB holds two time points");
                assert_eq!(r.staged_time(), Some(t));
            }
            let a = analysis(&r, &volumes[t]);
            let shown = r.show_time(t, &volumes[t], a, &v, TimeShare::Half).unwrap();
            assert_eq!(
                (shown.time, shown.staged, r.time()),
                (t, stage, t),
                "step {step}"
            );
            assert_eq!(shown.uploaded == 0, stage, "a staged step uploads nothing");
            r.render(&v).unwrap();
            let image = r.read_back(v.background).unwrap();
            assert_eq!(
                image.as_raw(),
                own[t].as_raw(),
                "time point {t} (step {step}, staged: {stage}) draws its own render"
            );
        }
        // Block outlines follow the blocks of the time point shown (a moving ball: other blocks
        // are resident at time point 3 than at 0).
        let moving = series(Motion::Moving);
        let outlined = |r: &mut SliceRenderer| {
            r.render(&v).unwrap();
            r.read_back(v.background).unwrap()
        };
        let mut fresh = SliceRenderer::new(gpu, &moving[3], &v, config()).unwrap();
        fresh.set_outlines(true).unwrap();
        let want = outlined(&mut fresh);
        drop(fresh);
        let mut stepped = SliceRenderer::new(gpu, &moving[0], &v, config()).unwrap();
        stepped.set_outlines(true).unwrap();
        let a = analysis(&stepped, &moving[3]);
        stepped
            .show_time(3, &moving[3], a, &v, TimeShare::Whole)
            .unwrap();
        assert_eq!(
            outlined(&mut stepped).as_raw(),
            want.as_raw(),
            "the outlines are time point 3's blocks"
        );
        drop(stepped);
        assert!(
            r.classification_hits() >= 2,
            "time points 1 and 2 came again under the same TF: {} hits",
            r.classification_hits()
        );
    });
}

/// The budget one time point needs at its finest and at its coarsest, from the plan and from
/// the refusal of a budget of one byte.
fn budgets(volumes: &[Volume]) -> (u64, u64, u64) {
    let v = view(&volumes[0]);
    with_gpu(ROOM, |gpu| {
        let r = SliceRenderer::new(gpu, &volumes[0], &v, config()).unwrap();
        let (total, fixed) = (r.plan().total_bytes(), r.plan().fixed.total());
        drop(r);
        gpu.set_budget(1);
        let minimum = match SliceRenderer::new(gpu, &volumes[0], &v, config()) {
            Err(Error::BudgetTooSmall { minimum, .. }) => minimum,
            other => panic!("a budget of one byte is refused: {:?}", other.err()),
        };
        gpu.set_budget(ROOM);
        (total, fixed, minimum)
    })
}

#[test]
fn the_double_buffer_stays_under_the_budget_and_a_small_budget_still_steps() {
    let volumes = series(Motion::Moving);
    let v = view(&volumes[0]);
    let (finest, fixed, minimum) = budgets(&volumes);
    // Room for one time point at full resolution and half of another: playing coarsens both.
    let tight = fixed + (finest - fixed) * 3 / 2;
    // Half of what the fixed images leave cannot hold the coarsest plan.
    let small = minimum + (minimum - fixed) / 4;
    for (budget, stages) in [(tight, true), (small, false)] {
        with_gpu(budget, |gpu| {
            let mut r = SliceRenderer::new(gpu, &volumes[0], &v, config()).unwrap();
            let mut staged_steps = 0;
            for t in [1, 2, 3, 0] {
                let a = analysis(&r, &volumes[t]);
                let shown = r.show_time(t, &volumes[t], a, &v, TimeShare::Half).unwrap();
                staged_steps += shown.staged as usize;
                r.render(&v).unwrap();
                let image = r.read_back(v.background).unwrap();
                let flat = common::flat_like(&image);
                assert_ne!(image.as_raw(), flat.as_raw(), "time point {t} is drawn");
                let next = (t + 1) % TIMES;
                let a = analysis(&r, &volumes[next]);
                let staged = r.stage_time(next, &volumes[next], a, &v).unwrap();
                assert_eq!(
                    staged, stages,
                    "budget {budget} (finest {finest}, coarsest {minimum}, fixed {fixed})"
                );
            }
            let stats = gpu.memory_stats();
            assert!(
                stats.peak <= budget && stats.allocator_reserved_peak <= budget,
                "ledger peak {} and reserved peak {} within {budget}",
                stats.peak,
                stats.allocator_reserved_peak
            );
            assert_eq!(staged_steps, if stages { 3 } else { 0 }, "budget {budget}");
            // Paused: the shown time point is planned under the whole budget again.
            let before = r.plan().block_bytes;
            r.settle_time(&volumes[0], &v).unwrap();
            assert!(r.staged_time().is_none());
            assert!(r.plan().block_bytes >= before);
            if stages {
                assert!(
                    r.plan().block_bytes > before,
                    "the whole budget holds finer blocks than half of it"
                );
            }
        });
    }
}

/// A 4D NIfTI-1 header (u8) for `times` time points of n³; the time points follow.
fn nifti_header(n: usize, times: usize) -> Vec<u8> {
    common::nifti_u8_header([4, n, n, n, times, 1, 1, 1])
}

/// The moving ball's series as a 4D NIfTI-1.
fn write_nifti_4d(path: &Path, n: usize, times: usize) {
    let mut bytes = nifti_header(n, times);
    for t in 0..times {
        bytes.extend(ball_at(t, n, Motion::Moving));
    }
    std::fs::write(path, bytes).unwrap();
}

fn view_series(display: &str, args: &[&str], script: &str, dir: &Path) -> String {
    let path = dir.join("script.txt");
    std::fs::write(&path, script).unwrap();
    scripted_view(display, args, &path).0
}

/// The figures a session line ends on: "… ledger peak P of budget B, …".
fn ledger_peak(stdout: &str) -> (u64, u64) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("viewer: series: ledger peak"))
        .unwrap_or_else(|| panic!("a series line in:\n{stdout}"));
    let numbers: Vec<u64> = line
        .split_whitespace()
        .filter_map(|w| w.trim_end_matches(',').parse().ok())
        .collect();
    (numbers[0], numbers[1])
}

#[test]
fn the_viewer_steps_and_plays_a_4d_nifti_under_the_budget() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("series.nii");
    write_nifti_4d(&file, 64, TIMES);
    let shot = |t: usize| dir.path().join(format!("t{t}.png"));
    let common_args = [
        file.to_str().unwrap(),
        "--size",
        "128x96",
        "--range",
        "0,255",
    ];
    // Stepping: the start (time 0), `.`, `time 3`, `,` (back to 2); each screenshot is that
    // time point as `render --time` draws it from the scene saved beside it.
    let script = format!(
        "screenshot {}\nkey .\nscreenshot {}\ntime 3\nscreenshot {}\nkey ,\nscreenshot {}\ntime 9\nquit\n",
        shot(0).display(),
        shot(1).display(),
        shot(3).display(),
        shot(2).display()
    );
    view_series(&xvfb.display, &common_args, &script, dir.path());
    let mut seen = Vec::new();
    for t in 0..TIMES {
        let scene = std::fs::read_to_string(shot(t).with_extension("json")).unwrap();
        let json: serde_json::Value = serde_json::from_str(&scene).unwrap();
        assert_eq!(json["time"], serde_json::json!(t), "{scene}");
        let headless = dir.path().join(format!("render{t}.png"));
        let render = Command::new(env!("CARGO_BIN_EXE_volslice"))
            .args(["render", "--scene"])
            .arg(shot(t).with_extension("json"))
            .args(["--time", &t.to_string(), "-o"])
            .arg(&headless)
            .env("VOLSLICE_VALIDATION", "1")
            .output()
            .unwrap();
        assert!(
            render.status.success(),
            "{}",
            String::from_utf8_lossy(&render.stderr)
        );
        let (a, b) = (
            image::open(shot(t)).unwrap().to_rgb8(),
            image::open(&headless).unwrap().to_rgb8(),
        );
        assert_ne!(
            a.as_raw(),
            common::flat_like(&a).as_raw(),
            "time point {t} is drawn"
        );
        assert_eq!(
            a.as_raw(),
            b.as_raw(),
            "the viewer's time point {t} is render's"
        );
        seen.push(a);
    }
    assert_ne!(seen[0].as_raw(), seen[3].as_raw(), "the ball moves");
    // Playing with room for two time points, read ahead and not; then at a budget whose half
    // cannot hold the coarsest plan (1 KiB over the minimum `render` names), so that nothing
    // is staged.
    let refused = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .arg("render")
        .args(common_args)
        .args(["--budget", "1B", "-o"])
        .arg(dir.path().join("refused.png"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    let minimum: u64 = stderr
        .split_once(" bytes) this scene needs")
        .and_then(|(before, _)| before.rsplit_once('(')?.1.parse().ok())
        .unwrap_or_else(|| panic!("a minimum in: {stderr}"));
    let small = format!("{}B", minimum + 1024);
    let play = "fps 60\nplay on\nwait 40\nplay off\nwait 2\nquit\n";
    for (budget, flags) in [
        ("64MiB", &[][..]),
        ("64MiB", &["--no-prefetch"][..]),
        (small.as_str(), &[][..]),
    ] {
        let mut args = common_args.to_vec();
        args.extend(["--budget", budget]);
        args.extend(flags);
        let stdout = view_series(&xvfb.display, &args, play, dir.path());
        let (peak, budget_bytes) = ledger_peak(&stdout);
        assert!(peak <= budget_bytes, "{stdout}");
        assert!(stdout.contains(" 0 budget violations"), "{stdout}");
        assert!(stdout.contains("viewer: time steps"), "it played: {stdout}");
        if budget == "64MiB" && flags.is_empty() {
            assert!(
                stdout.contains("viewer: time steps staged ahead"),
                "{stdout}"
            );
        } else {
            assert!(
                !stdout.contains("viewer: time steps staged ahead"),
                "{stdout}"
            );
        }
    }
}

/// `view --record DIR` writes every presented frame as a numbered PNG: as many as it says, none
/// blank, the one a screenshot saved among them to the bit, and frames that follow an orbit
/// differ; a `.gif` is refused (the viewer records a folder).
#[test]
fn the_viewer_records_every_frame_it_presents() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    let shot = dir.path().join("shot.png");
    let script = format!(
        "wait 2\norbit 40 0\nwait 2\nscreenshot {}\nquit\n",
        shot.display()
    );
    let args = [
        "synthetic:marschner-lobb:32",
        "--size",
        "96x80",
        "--record",
        frames.to_str().unwrap(),
    ];
    let stdout = view_series(&xvfb.display, &args, &script, dir.path());
    let line = stdout
        .lines()
        .find(|l| l.starts_with("viewer: recorded "))
        .unwrap_or_else(|| panic!("a recorded line in:\n{stdout}"));
    let count: usize = line.split_whitespace().nth(2).unwrap().parse().unwrap();
    let mut files: Vec<_> = std::fs::read_dir(&frames)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files.len(), count, "{line}");
    assert!(count >= 4, "{line}");
    let images: Vec<image::RgbImage> = files
        .iter()
        .map(|f| image::open(f).unwrap().to_rgb8())
        .collect();
    for (f, image) in files.iter().zip(&images) {
        let flat = common::flat_like(image);
        assert_ne!(image.as_raw(), flat.as_raw(), "{} is drawn", f.display());
    }
    let shot = image::open(&shot).unwrap().to_rgb8();
    assert!(
        images.iter().any(|i| i.as_raw() == shot.as_raw()),
        "the screenshot's frame is recorded"
    );
    assert_ne!(
        images[0].as_raw(),
        images[count - 1].as_raw(),
        "the orbit shows"
    );
    let refused = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(["view", "synthetic:marschner-lobb:32", "--record"])
        .arg(dir.path().join("x.gif"))
        .env("DISPLAY", &xvfb.display)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && stderr.contains("names a folder for numbered PNGs"),
        "{stderr}"
    );
}

/// A time point whose coarsest plan is over the budget is refused, by a step or while playing:
/// the viewer says so, pauses, and goes on drawing the time point it showed (a screenshot after
/// the refusals is time point 0's, and its scene says so).
#[test]
fn a_time_point_over_the_budget_is_refused_and_the_viewer_goes_on() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let n = 64;
    // Time point 0: the ball alone (its haze taken out), most blocks empty; time point 1: the
    // ball in a brighter haze that fills every block.
    let ball = ball_at(0, n, Motion::Moving);
    let first: Vec<u8> = ball.iter().map(|&v| if v <= 40 { 0 } else { v }).collect();
    let second: Vec<u8> = ball.iter().map(|&v| v.max(90)).collect();
    let file = dir.path().join("growing.nii");
    let mut bytes = nifti_header(n, 2);
    bytes.extend(first);
    bytes.extend(second);
    std::fs::write(&file, bytes).unwrap();
    // Blocks of 8: time point 1 has many more non-empty blocks to hold at their coarsest.
    let common_args = [
        file.to_str().unwrap(),
        "--size",
        "96x80",
        "--range",
        "0,255",
        "--block-size",
        "8",
    ];
    let minimum = |t: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
            .args(["render"])
            .args(common_args)
            .args(["--time", t, "--budget", "1B", "-o"])
            .arg(dir.path().join("refused.png"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        stderr
            .split_once(" bytes) this scene needs")
            .and_then(|(before, _)| before.rsplit_once('(')?.1.parse::<u64>().ok())
            .unwrap_or_else(|| panic!("a minimum in: {stderr}"))
    };
    let (first, second) = (minimum("0"), minimum("1"));
    assert!(
        second > first + 4096,
        "time point 1 needs more: {first} and {second}"
    );
    let budget = format!("{}B", (first + second) / 2);
    let shot = dir.path().join("after.png");
    let script = format!(
        "key .\nplay on\nwait 5\nscreenshot {}\nquit\n",
        shot.display()
    );
    let mut args = common_args.to_vec();
    args.extend(["--budget", &budget]);
    let path = dir.path().join("script.txt");
    std::fs::write(&path, script).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .arg("view")
        .args(&args)
        .args(["--script", path.to_str().unwrap()])
        .env("DISPLAY", &xvfb.display)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && !stderr.contains("vulkan:"),
        "{stderr}"
    );
    assert!(stderr.contains("viewer: time refused: budget"), "{stderr}");
    assert!(
        stderr.contains("viewer: playing refused: budget"),
        "{stderr}"
    );
    let scene = std::fs::read_to_string(shot.with_extension("json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&scene).unwrap();
    assert_eq!(json["time"], serde_json::json!(0), "{scene}");
    let image = image::open(&shot).unwrap().to_rgb8();
    assert_ne!(image.as_raw(), common::flat_like(&image).as_raw());
}

/// The residency report states what was drawn of the non-spatial axes: the channels drawn
/// together and the time point of how many (an OME-Zarr with t and c axes).
#[test]
fn the_report_states_the_channels_and_the_time_point_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let store = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/tcz.ome.zarr");
    let report = |flags: &[&str]| {
        let path = dir.path().join("report.json");
        let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
            .args(["render", store, "--size", "32x32", "-o"])
            .arg(dir.path().join("r.png"))
            .arg("--report")
            .arg(&path)
            .args(flags)
            .env("VOLSLICE_VALIDATION", "1")
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{stderr}");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        (json["volume"].clone(), stderr)
    };
    let (all, table) = report(&["--channel", "all", "--time", "1"]);
    assert_eq!(
        all,
        serde_json::json!({"channels": 2, "channel_layout": "packed", "time_point": 1, "time_points": 3})
    );
    assert!(
        table.contains("volume: 2 channel(s) drawn (packed), time point 1 of 3"),
        "{table}"
    );
    let (separate, _) = report(&["--channel", "all", "--channel-layout", "separate"]);
    assert_eq!(separate["channel_layout"], "separate");
    let (one, _) = report(&["--channel", "1", "--time", "2"]);
    assert_eq!(
        one,
        serde_json::json!({"channels": 1, "time_point": 2, "time_points": 3})
    );
}
