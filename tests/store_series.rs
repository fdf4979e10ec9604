//! A series in a store (issue 35): `convert` writes every time point and channel of a 5D NIfTI
//! on NGFF's t and c axes, voxel for voxel, with each image's statistics of its own, so that
//! any time point and channel opens, plans without reading a voxel and streams; `--channel all`
//! streams the channels side by side and draws what the file draws, to the bit; the viewer
//! plays the store's series with the next time point staged; and an index past an axis is
//! refused by the axis and the store.

mod common;

use common::xvfb::{scripted_view, start_xvfb};
use std::path::{Path, PathBuf};
use std::process::Command;
use volslice::blocking::{Analysis, BlockGrid};
use volslice::source::store::{StoreAt, StoreOptions, StoreVolume};
use volslice::source::VolumeSource;
use volslice::volume::{self, LoadOptions, Volume};

const N: usize = 40;
const TIMES: usize = 3;
const CHANNELS: usize = 2;

/// Channel c of time point t: a ball of radius 0.45 of the half-side, 250 at its centre falling
/// linearly to its edge, placed by (t, c) so that every image differs; u8.
fn image(t: usize, c: usize) -> Vec<u8> {
    let centre = [0.3 + 0.1 * t as f64, 0.5, 0.35 + 0.3 * c as f64];
    let mut out = Vec::with_capacity(N * N * N);
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                let p = [x, y, z].map(|v| (v as f64 + 0.5) / N as f64);
                let d = (0..3)
                    .map(|a| (p[a] - centre[a]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                out.push((250.0 * (1.0 - d / 0.45).clamp(0.0, 1.0)).round() as u8);
            }
        }
    }
    out
}

/// A 5D NIfTI-1 (u8, unit spacing): dim[4] the time points, dim[5] the channels, as nibabel
/// writes a vector series (x fastest, then y, z, t, and the channels slowest).
fn write_nifti_5d(path: &Path) {
    let mut bytes = common::nifti_u8_header([5, N, N, N, TIMES, CHANNELS, 1, 1]);
    for c in 0..CHANNELS {
        for t in 0..TIMES {
            bytes.extend(image(t, c));
        }
    }
    std::fs::write(path, bytes).unwrap();
}

fn volslice(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(args)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap()
}

fn succeeds(args: &[&str]) -> String {
    let out = volslice(args);
    assert!(
        out.status.success(),
        "volslice {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The 5D NIfTI and the store `convert` writes of it, in `dir`.
fn fixture(dir: &Path) -> (PathBuf, PathBuf) {
    let nii = dir.join("series.nii");
    write_nifti_5d(&nii);
    let store = dir.join("series.ome.zarr");
    succeeds(&[
        "convert",
        nii.to_str().unwrap(),
        store.to_str().unwrap(),
        "-q",
    ]);
    (nii, store)
}

fn load(path: &Path, t: usize, c: usize, level: Option<usize>) -> Volume {
    let options = LoadOptions {
        frame: Some(t),
        channel: Some(c),
        level,
        ..LoadOptions::default()
    };
    volume::load(path.to_str().unwrap(), &options).unwrap()
}

fn open_at(store: &Path, t: usize, c: usize) -> StoreVolume {
    let at = StoreAt {
        time: Some(t),
        channel: Some(c),
    };
    StoreVolume::open_at(store.to_str().unwrap(), &StoreOptions::default(), at)
        .unwrap()
        .expect("a store of images one chunk deep streams")
}

#[test]
fn convert_writes_every_time_point_and_channel_with_statistics_of_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let (nii, store) = fixture(dir.path());
    let root: serde_json::Value =
        serde_json::from_slice(&std::fs::read(store.join("zarr.json")).unwrap()).unwrap();
    let axes: Vec<&str> = root["attributes"]["ome"]["multiscales"][0]["axes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap())
        .collect();
    assert_eq!(axes, ["t", "c", "z", "y", "x"]);
    // The chunk side convert stores statistics for (32, its default).
    let grid = BlockGrid::new([N; 3], 5);
    let mut images = Vec::new();
    for t in 0..TIMES {
        for c in 0..CHANNELS {
            let truth = load(&nii, t, c, None);
            // Read whole: the voxels as the file holds them.
            let whole = load(&store, t, c, Some(0));
            assert_eq!(whole.dims(), truth.dims());
            assert_eq!(whole.data(), truth.data(), "t {t} c {c}: the voxels");
            // Streamed: the image's own axes, range and statistics, planned from what is
            // stored: no chunk of voxels is read to plan.
            let streamed = open_at(&store, t, c);
            assert_eq!(streamed.time_points(), Some((t, TIMES)));
            assert_eq!(streamed.channel(), Some((c, CHANNELS)));
            let analysis = streamed.analysis(&grid, true).unwrap();
            let own = Analysis::new(&truth, &grid, true);
            assert_eq!(analysis.ranges, own.ranges, "t {t} c {c}: block ranges");
            assert_eq!(analysis.errors, own.errors, "t {t} c {c}: eq. 10's errors");
            assert!(
                analysis.sub_ranges == own.sub_ranges,
                "t {t} c {c}: sub-box ranges"
            );
            assert_eq!(
                VolumeSource::value_range(&streamed),
                truth.value_range(),
                "t {t} c {c}: its own value range"
            );
            let cache = streamed.cache_report().unwrap();
            assert_eq!(
                (cache.misses, cache.prefetched, cache.bytes),
                (0, 0, 0),
                "t {t} c {c}: planned without reading a voxel"
            );
            images.push(truth.data().clone());
        }
    }
    for (i, a) in images.iter().enumerate() {
        assert!(images[..i].iter().all(|b| b != a), "image {i} is its own");
    }
}

#[test]
fn a_store_series_streams_each_time_point_with_its_channels_as_the_file_draws_it() {
    let dir = tempfile::tempdir().unwrap();
    let (nii, store) = fixture(dir.path());
    let mut seen = Vec::new();
    for t in [0, TIMES - 1] {
        let mut images = Vec::new();
        for (name, source) in [("file", &nii), ("store", &store)] {
            let png = dir.path().join(format!("{name}{t}.png"));
            let report = dir.path().join(format!("{name}{t}.json"));
            succeeds(&[
                "render",
                source.to_str().unwrap(),
                "--time",
                &t.to_string(),
                "--channel",
                "all",
                "--size",
                "96x96",
                "--budget",
                "64MiB",
                "-o",
                png.to_str().unwrap(),
                "--report",
                report.to_str().unwrap(),
                "-q",
            ]);
            let json: serde_json::Value =
                serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
            assert_eq!(json["volume"]["time_point"], serde_json::json!(t));
            assert_eq!(json["volume"]["channels"], serde_json::json!(CHANNELS));
            // The store's channels stream, each through its share of the host cache.
            assert_eq!(
                json.get("host_cache").is_some_and(|c| !c.is_null()),
                name == "store",
                "{json}"
            );
            images.push(image::open(&png).unwrap().to_rgb8());
        }
        assert!(
            images[0].as_raw() != common::flat_like(&images[0]).as_raw(),
            "time point {t} is drawn"
        );
        assert!(
            images[0].as_raw() == images[1].as_raw(),
            "time point {t}: the streamed store draws what the file draws"
        );
        seen.push(images.remove(0));
    }
    assert!(
        seen[0].as_raw() != seen[1].as_raw(),
        "the time points differ"
    );
}

#[test]
fn the_viewer_plays_a_store_series_with_the_next_time_point_staged() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let (_, store) = fixture(dir.path());
    let shot = dir.path().join("t2.png");
    let script = dir.path().join("play.txt");
    std::fs::write(
        &script,
        format!(
            "fps 60\nplay on\nwait 30\nplay off\nwait 2\ntime 2\nscreenshot {}\nquit\n",
            shot.display()
        ),
    )
    .unwrap();
    let store_arg = store.to_str().unwrap();
    let args = [
        store_arg,
        "--channel",
        "all",
        "--size",
        "96x96",
        "--budget",
        "64MiB",
    ];
    let (stdout, _) = scripted_view(&xvfb.display, &args, &script);
    assert!(
        stdout.contains("viewer: time steps staged ahead"),
        "the next time point was read and staged ahead: {stdout}"
    );
    assert!(stdout.contains(" 0 budget violations"), "{stdout}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("viewer: series: ledger peak"))
        .unwrap_or_else(|| panic!("a series line in:\n{stdout}"));
    let numbers: Vec<u64> = line
        .split_whitespace()
        .filter_map(|w| w.trim_end_matches(',').parse().ok())
        .collect();
    assert!(numbers[0] <= numbers[1], "under the budget: {line}");
    // What the viewer shows of time point 2 is what `render` draws of the scene it saved.
    let headless = dir.path().join("render2.png");
    succeeds(&[
        "render",
        "--scene",
        shot.with_extension("json").to_str().unwrap(),
        "-o",
        headless.to_str().unwrap(),
        "-q",
    ]);
    let (a, b) = (
        image::open(&shot).unwrap().to_rgb8(),
        image::open(&headless).unwrap().to_rgb8(),
    );
    assert!(a.as_raw() != common::flat_like(&a).as_raw(), "drawn");
    assert!(
        a.as_raw() == b.as_raw(),
        "the viewer's time point 2 is render's"
    );
}

#[test]
fn an_index_past_an_axis_of_a_store_is_refused_by_the_axis_and_the_store() {
    let dir = tempfile::tempdir().unwrap();
    let (_, store) = fixture(dir.path());
    let s = store.to_str().unwrap();
    for (flag, value, axis) in [("--time", "3", "'t'"), ("--channel", "2", "'c'")] {
        let out = volslice(&["info", s, flag, value]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{flag} {value} is refused");
        assert!(
            stderr.contains(s) && stderr.contains(axis) && stderr.contains(flag),
            "{flag} {value}: {stderr}"
        );
    }
}
