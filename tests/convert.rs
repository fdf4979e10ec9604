//! `volslice convert` and streaming from a store (issue 18): a volume written as an OME-Zarr
//! multiscale reads back voxel for voxel through the whole-volume OME-Zarr reader (which shares
//! no code with the writer but `zarrs`), its coarser levels are the planner's lattice, the
//! statistics beside them equal the planner's own analysis of the file, a render streamed from
//! the store through the host cache is the render from the source at every plan, and bad
//! requests are refused by name with nothing written.

mod common;

use common::{shared_data, view_from, with_gpu};
use volslice::blocking::Analysis;
use volslice::blocking::BlockGrid;
use volslice::config::RenderConfig;
use volslice::render::SliceRenderer;
use volslice::source::store::{StoreOptions, StoreVolume};
use volslice::source::write::{write, Compression};
use volslice::source::VolumeSource;
use volslice::volume::{self, synthetic, LoadOptions, Volume};

fn load(path: &std::path::Path, level: Option<usize>) -> Volume {
    let options = LoadOptions {
        level,
        ..LoadOptions::default()
    };
    volume::load(path.to_str().unwrap(), &options).unwrap()
}

fn open(path: &std::path::Path, host_budget: u64) -> StoreVolume {
    let mut options = StoreOptions::default();
    options.host.cache = host_budget;
    StoreVolume::open(path.to_str().unwrap(), &options)
        .unwrap()
        .expect("a 3D store streams")
}

fn assert_same_voxels(a: &Volume, b: &Volume) {
    assert_eq!(a.dims(), b.dims());
    assert_eq!(a.spacing(), b.spacing());
    assert_eq!(a.data(), b.data());
}

fn assert_same_analysis(a: &Analysis, b: &Analysis) {
    assert_eq!(a.ranges, b.ranges);
    assert_eq!(a.errors, b.errors);
    assert_eq!(a.sub_ranges.len(), b.sub_ranges.len());
    assert!(a.sub_ranges == b.sub_ranges);
}

#[test]
fn a_store_reads_back_voxel_for_voxel_with_its_levels_and_statistics() {
    let source = synthetic::from_spec("marschner-lobb:100").unwrap();
    let dir = tempfile::tempdir().unwrap();
    for compression in [Compression::Zstd, Compression::Blosc, Compression::None] {
        let path = dir.path().join(format!("{compression:?}.ome.zarr"));
        let written = write(&source, &path, 32, compression, &mut |_, _| {}).unwrap();
        // Levels down to a step of the chunk side: ceil(99 / 2^k) + 1 voxels a side.
        assert_eq!(
            written.levels,
            vec![[100; 3], [51; 3], [26; 3], [14; 3], [8; 3], [5; 3]]
        );
        assert_eq!(written.value_range, (0.0, 255.0));
        assert_same_voxels(&load(&path, None), &source);
        // Level 1 is the lattice of step 2, its last plane the volume's last voxel.
        let coarse = load(&path, Some(1));
        assert_eq!(coarse.spacing(), [2.0; 3]);
        let at = |v: &Volume, [i, j, k]: [usize; 3]| v.data().get(v.index(i, j, k));
        for [i, j, k] in [
            [0, 0, 0],
            [7, 30, 49],
            [50, 50, 50],
            [12, 3, 40],
            [50, 0, 17],
        ] {
            let full = [i, j, k].map(|c| (2 * c).min(99));
            assert_eq!(at(&coarse, [i, j, k]), at(&source, full), "({i}, {j}, {k})");
        }
    }
    // Beside the levels: what the planner computes of the file, for 32³ blocks.
    let store = open(&dir.path().join("Zstd.ome.zarr"), 1 << 30);
    assert!(store.is_lattice());
    let grid = BlockGrid::new(source.dims(), 5);
    assert_same_analysis(
        &store.analysis(&grid, true).unwrap(),
        &Analysis::new(&source, &grid, true),
    );
    let report = store.cache_report().unwrap();
    assert_eq!(report.misses, 0, "planning read voxels: {report:?}");
    // The sub-box ranges of u8 voxels are stored as u8: a quarter of f32 to read and decode.
    let meta = dir
        .path()
        .join("Zstd.ome.zarr/volslice/b32/sub_ranges/zarr.json");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(meta).unwrap()).unwrap();
    assert_eq!(meta["data_type"], "uint8");
}

/// Renders `view` of each source under `budget`, with `config`.
fn renders(
    sources: &[&dyn VolumeSource],
    view: &volslice::scene::View,
    config: RenderConfig,
    budget: u64,
) -> Vec<image::RgbImage> {
    with_gpu(budget, |gpu| {
        sources
            .iter()
            .map(|v| {
                let mut r = SliceRenderer::new(gpu, *v, view, config).unwrap();
                r.render(view).unwrap();
                eprintln!(
                    "{} at {budget} B: blocks per level {:?}",
                    v.label(),
                    r.block_summary().per_level
                );
                r.read_back(view.background).unwrap()
            })
            .collect()
    })
}

#[test]
fn a_render_streamed_from_the_store_is_the_render_from_the_source_at_every_plan() {
    let source = synthetic::from_spec("marschner-lobb:128").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ml.ome.zarr");
    write(&source, &path, 32, Compression::Zstd, &mut |_, _| {}).unwrap();
    let view = view_from(&source, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 96, 1.0);
    let mut shaded = view.clone();
    shaded.shading.enabled = true;
    let object = RenderConfig {
        mode: volslice::scene::Mode::ObjectAligned,
        ..RenderConfig::default()
    };
    // Full resolution, then budgets whose plans lower blocks to every level.
    for (budget, view, config) in [
        (256 << 20, &view, RenderConfig::default()),
        (2 << 20, &view, RenderConfig::default()),
        (3 << 19, &view, RenderConfig::default()),
        (3 << 19, &shaded, RenderConfig::default()),
        (6 << 20, &view, object),
    ] {
        let store = open(&path, 1 << 30);
        let images = renders(&[&source, &store], view, config, budget);
        assert!(
            volslice::metrics::coverage(&images[0], [0, 0, 0]) > 0.05,
            "a blank render"
        );
        assert!(
            images[0] == images[1],
            "the store's render differs at {budget} B ({:?}): {:.1} dB",
            config.mode,
            volslice::metrics::psnr(&images[0], &images[1])
        );
        let report = store.cache_report().unwrap();
        assert!(report.misses > 0 && report.bytes_read > 0, "{report:?}");
    }
}

#[test]
fn a_host_budget_under_the_working_set_evicts_and_reads_again_and_still_draws_the_same() {
    let source = synthetic::from_spec("marschner-lobb:128").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ml.ome.zarr");
    write(&source, &path, 32, Compression::Zstd, &mut |_, _| {}).unwrap();
    let view = view_from(&source, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 96, 1.0);
    // Eight 32³ u8 chunks: a block's closed range (its neighbours' first planes) spans eight.
    let small = open(&path, 8 * 32 * 32 * 32);
    let ample = open(&path, 1 << 30);
    let images = renders(
        &[&source, &small, &ample],
        &view,
        RenderConfig::default(),
        256 << 20,
    );
    assert!(images[0] == images[1] && images[0] == images[2]);
    let (s, a) = (small.cache_report().unwrap(), ample.cache_report().unwrap());
    assert!(s.peak <= s.budget, "{s:?}");
    assert!(s.evictions > 0 && a.evictions == 0, "{s:?} {a:?}");
    assert!(
        s.misses > a.misses && s.chunks_read > a.chunks_read,
        "{s:?} {a:?}"
    );
}

#[test]
fn a_store_without_statistics_gets_them_computed_once_and_kept_beside_it() {
    let source = synthetic::from_spec("sphere:70").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("foreign.ome.zarr");
    write(&source, &path, 32, Compression::Zstd, &mut |_, _| {}).unwrap();
    // As another tool writes it: no statistics, no volslice attribute.
    std::fs::remove_dir_all(path.join("volslice")).unwrap();
    let meta = path.join("zarr.json");
    let mut root: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&meta).unwrap()).unwrap();
    root["attributes"]
        .as_object_mut()
        .unwrap()
        .remove("volslice");
    std::fs::write(&meta, root.to_string()).unwrap();
    let store = open(&path, 1 << 30);
    assert!(!store.is_lattice(), "a foreign store is read from level 0");
    assert_eq!(store.value_range(), source.value_range());
    let sidecar = dir.path().join("foreign.ome.zarr.volslice");
    assert!(
        sidecar.join("volslice/b32/ranges").is_dir(),
        "no statistics beside the store"
    );
    let grid = BlockGrid::new(source.dims(), 5);
    assert_same_analysis(
        &store.analysis(&grid, true).unwrap(),
        &Analysis::new(&source, &grid, true),
    );
    // Opened again, it plans from what it kept: no chunk is read.
    let again = open(&path, 1 << 30);
    again.analysis(&grid, true).unwrap();
    assert_eq!(again.cache_report().unwrap().misses, 0);
    let view = view_from(&source, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 64, 1.0);
    let images = renders(&[&source, &again], &view, RenderConfig::default(), 6 << 20);
    assert!(volslice::metrics::coverage(&images[0], [0, 0, 0]) > 0.05);
    assert!(images[0] == images[1]);
}

#[test]
fn a_store_of_many_blocks_holds_statistics_for_fewer_larger_blocks_too() {
    use volslice::source::write::{stats_sizes, FEW_BLOCKS};
    // 17³ = 4913 blocks of 8³ are more than a device with 4096 allocations draws; 9³ of 16³ are not.
    let source = synthetic::from_spec("sphere:136").unwrap();
    assert!(BlockGrid::new(source.dims(), 3).len() > FEW_BLOCKS);
    assert_eq!(stats_sizes(source.dims(), 8), vec![8, 16]);
    assert_eq!(
        stats_sizes([128; 3], 8),
        vec![8],
        "4096 blocks are few enough"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("many.ome.zarr");
    write(&source, &path, 8, Compression::Zstd, &mut |_, _| {}).unwrap();
    let store = open(&path, 1 << 30);
    assert_eq!(
        store.preferred_block_size(),
        Some(16),
        "the smallest with ≤ 4096 blocks"
    );
    for log2 in [3, 4] {
        let grid = BlockGrid::new(source.dims(), log2);
        assert_same_analysis(
            &store.analysis(&grid, true).unwrap(),
            &Analysis::new(&source, &grid, true),
        );
    }
    assert_eq!(
        store.cache_report().unwrap().misses,
        0,
        "planning read voxels"
    );
    let view = view_from(&source, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 64, 1.0);
    let config = RenderConfig {
        units: volslice::config::Units::blocks(4),
        ..RenderConfig::default()
    };
    let images = renders(&[&source, &store], &view, config, 6 << 20);
    assert!(volslice::metrics::coverage(&images[0], [0, 0, 0]) > 0.05);
    assert!(images[0] == images[1]);
}

#[test]
fn statistics_for_larger_blocks_sum_their_finer_levels_over_their_children_to_the_bit() {
    use volslice::source::write::{write_with_sizes, Output};
    // The writer takes a 64³ or 128³ block's levels of step ≤ 32 from the 32³ rows it has just
    // computed; the planner's own analysis of the file computes them afresh.
    let source = synthetic::from_spec("shepp-logan:100").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sizes.ome.zarr");
    let sizes = [32, 64, 128];
    write_with_sizes(
        &source,
        Output::new(&path),
        (32, &sizes),
        Compression::Zstd,
        &mut |_, _| {},
    )
    .unwrap();
    let store = open(&path, 1 << 30);
    for log2 in [5, 6, 7] {
        let grid = BlockGrid::new(source.dims(), log2);
        let stored = store.analysis(&grid, true).unwrap();
        let planned = Analysis::new(&source, &grid, true);
        assert!(planned.errors.iter().flatten().any(|&e| e > 0.0));
        assert_same_analysis(&stored, &planned);
    }
    assert_eq!(
        store.cache_report().unwrap().misses,
        0,
        "planning read voxels"
    );
    for wrong in [&[64, 128][..], &[32, 48], &[32, 256], &[32, 128, 64]] {
        let bad = dir.path().join(format!("bad{}.ome.zarr", wrong[1]));
        let e = write_with_sizes(
            &source,
            Output::new(&bad),
            (32, wrong),
            Compression::Zstd,
            &mut |_, _| {},
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("the chunk side 32 first"), "{e}");
        assert!(!bad.exists(), "a refused store was written: {e}");
    }
}

#[test]
fn a_shared_scan_converts_and_reads_back() {
    let Some(dir) = shared_data() else {
        eprintln!("skipped: ../shared/data is not present");
        return;
    };
    let source = load(&dir.join("ct_head_invesalius.nrrd"), None);
    let out = tempfile::tempdir().unwrap();
    let path = out.path().join("ct.ome.zarr");
    write(&source, &path, 32, Compression::Blosc, &mut |_, _| {}).unwrap();
    assert_same_voxels(&load(&path, None), &source);
    let store = open(&path, 1 << 30);
    let view = view_from(
        &source,
        "ct-bone",
        [0.3, -1.0, 0.2],
        [0.0, 0.0, 1.0],
        96,
        1.0,
    );
    for budget in [512 << 20, 12 << 20] {
        let images = renders(&[&source, &store], &view, RenderConfig::default(), budget);
        assert!(volslice::metrics::coverage(&images[0], [0, 0, 0]) > 0.05);
        assert!(
            images[0] == images[1],
            "the CT's store draws another image at {budget} B"
        );
    }
}

#[test]
fn bad_requests_are_refused_by_name_and_write_nothing() {
    let source = synthetic::from_spec("sphere:16").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.ome.zarr");
    let e = write(&source, &path, 48, Compression::Zstd, &mut |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("chunk 48"), "{e}");
    assert!(
        !path.exists(),
        "a refused chunk size wrote {}",
        path.display()
    );
    std::fs::create_dir(&path).unwrap();
    let e = write(&source, &path, 16, Compression::Zstd, &mut |_, _| {}).unwrap_err();
    assert!(
        e.to_string().contains("s.ome.zarr") && e.to_string().contains("exists"),
        "{e}"
    );
    // The command line: a store out, and `info` reads it.
    let out = dir.path().join("cli.ome.zarr");
    let bin = env!("CARGO_BIN_EXE_volslice");
    let run = std::process::Command::new(bin)
        .args([
            "convert",
            "synthetic:sphere:40",
            out.to_str().unwrap(),
            "--compression",
            "none",
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let info = std::process::Command::new(bin)
        .args(["info", out.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(
        text.contains("OME-Zarr 0.5") && text.contains("40 × 40 × 40"),
        "{text}"
    );
}

/// A store of `sphere:40` in 16³ chunks, uncompressed where `plain`.
fn small_store(dir: &std::path::Path, name: &str, compression: Compression) -> std::path::PathBuf {
    let source = synthetic::from_spec("sphere:40").unwrap();
    let path = dir.join(name);
    write(&source, &path, 16, compression, &mut |_, _| {}).unwrap();
    path
}

/// Renders the store at `path` through the command line; its stderr and success.
fn render_cli(path: &str, out: &std::path::Path) -> (bool, String) {
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "render",
            path,
            "-o",
            out.to_str().unwrap(),
            "--size",
            "64x64",
        ])
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    (
        run.status.success(),
        String::from_utf8_lossy(&run.stderr).into_owned(),
    )
}

#[test]
fn bad_stores_are_refused_by_name_with_nothing_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    // A corrupt compressed chunk.
    let path = small_store(dir.path(), "corrupt.ome.zarr", Compression::Zstd);
    std::fs::write(path.join("0/c/1/1/1"), b"not zstd at all").unwrap();
    let (ok, err) = render_cli(path.to_str().unwrap(), &out);
    assert!(
        !ok && err.contains("corrupt.ome.zarr") && err.contains("level 0 chunk 1/1/1"),
        "{err}"
    );
    assert!(!out.exists(), "an image was written");
    // A lost chunk: absent, where the statistics say it holds more than the fill value.
    // (8³ chunks: the sphere's central block holds no zero, so the fill value cannot be all.)
    let path = dir.path().join("lost.ome.zarr");
    let sphere = synthetic::from_spec("sphere:40").unwrap();
    write(&sphere, &path, 8, Compression::Zstd, &mut |_, _| {}).unwrap();
    std::fs::remove_file(path.join("0/c/2/2/2")).unwrap();
    let (ok, err) = render_cli(path.to_str().unwrap(), &out);
    assert!(
        !ok && err.contains("lost chunk") && err.contains("2/2/2"),
        "{err}"
    );
    // Wrong metadata: axes, data type, codec.
    let edit = |name: &str, file: &str, from: &str, to: &str| {
        let path = small_store(dir.path(), name, Compression::Zstd);
        let meta = path.join(file);
        let text = std::fs::read_to_string(&meta).unwrap();
        assert!(text.contains(from), "{text}");
        std::fs::write(&meta, text.replacen(from, to, 1)).unwrap();
        path
    };
    let cases = [
        (
            edit(
                "axes.ome.zarr",
                "zarr.json",
                "\"name\": \"x\"",
                "\"name\": \"q\"",
            ),
            "no 'x' axis",
        ),
        (
            edit(
                "dtype.ome.zarr",
                "0/zarr.json",
                "\"data_type\": \"uint8\"",
                "\"data_type\": \"complex64\"",
            ),
            "complex64",
        ),
        (
            edit(
                "codec.ome.zarr",
                "0/zarr.json",
                "\"name\": \"zstd\"",
                "\"name\": \"lzma9000\"",
            ),
            "lzma9000",
        ),
    ];
    for (path, says) in cases {
        let (ok, err) = render_cli(path.to_str().unwrap(), &out);
        let name = path.file_name().unwrap().to_str().unwrap();
        assert!(
            !ok && err.contains(name) && err.contains(says),
            "{name}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!out.exists(), "an image was written");
}

#[test]
fn a_store_served_over_http_draws_the_same_image() {
    let dir = tempfile::tempdir().unwrap();
    let path = small_store(dir.path(), "served.ome.zarr", Compression::Blosc);
    let Ok(mut server) = std::process::Command::new("python3")
        .args(["-m", "http.server", "--bind", "127.0.0.1", "0"])
        .current_dir(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
    else {
        eprintln!("skipped: no python3 to serve the store");
        return;
    };
    // "Serving HTTP on 127.0.0.1 port N (...)": the port the OS chose.
    let mut line = String::new();
    let stdout = server.stdout.take().unwrap();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut line).unwrap();
    let port: u16 = line
        .split_whitespace()
        .skip_while(|w| *w != "port")
        .nth(1)
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line:?}"));
    let url = format!("http://127.0.0.1:{port}/served.ome.zarr");
    let (local, remote) = (dir.path().join("local.png"), dir.path().join("remote.png"));
    let (ok_local, err_local) = render_cli(path.to_str().unwrap(), &local);
    let (ok_remote, err_remote) = render_cli(&url, &remote);
    let missing = render_cli(
        &format!("http://127.0.0.1:{port}/nothing.ome.zarr"),
        &remote,
    );
    server.kill().unwrap();
    server.wait().unwrap();
    assert!(ok_local, "{err_local}");
    assert!(ok_remote, "{err_remote}");
    assert!(err_remote.contains("chunks read"), "{err_remote}");
    let (a, b) = (image::open(&local).unwrap(), image::open(&remote).unwrap());
    assert!(volslice::metrics::coverage(&a.to_rgb8(), [0, 0, 0]) > 0.05);
    assert!(a == b, "the served store draws another image");
    assert!(
        !missing.0 && missing.1.contains("nothing.ome.zarr"),
        "{}",
        missing.1
    );
}

#[test]
fn a_progressive_store_draws_coarse_first_and_refines_to_the_plan_most_visible_first() {
    let source = synthetic::from_spec("marschner-lobb:128").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ml.ome.zarr");
    write(&source, &path, 16, Compression::Zstd, &mut |_, _| {}).unwrap();
    let store = open(&path, 1 << 30);
    // Close up, so that part of the volume is outside the frustum.
    let mut view = view_from(&source, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 96, 1.0);
    view.camera.eye *= 0.4;
    let config = RenderConfig {
        units: volslice::config::Units::blocks(4),
        ..RenderConfig::default()
    };
    let progressive = RenderConfig {
        progressive: true,
        ..config
    };
    let (reference, first, steps, last) = with_gpu(64 << 20, |gpu| {
        let mut whole = SliceRenderer::new(gpu, &source, &view, config).unwrap();
        whole.render(&view).unwrap();
        let reference = whole.read_back(view.background).unwrap();
        drop(whole);
        let mut r = SliceRenderer::new(gpu, &store, &view, progressive).unwrap();
        assert!(r.refining());
        assert!(
            r.block_summary().per_level[1..].iter().all(|&n| n == 0),
            "the first plan is every block at its coarsest level"
        );
        r.render(&view).unwrap();
        let first = r.read_back(view.background).unwrap();
        let mut steps = Vec::new();
        while r.refining() {
            let step = r.refine(&store, &view, 256 << 10).unwrap();
            r.render(&view).unwrap();
            steps.push((step, r.read_back(view.background).unwrap()));
        }
        (
            reference,
            first,
            steps,
            r.read_back(view.background).unwrap(),
        )
    });
    assert!(volslice::metrics::coverage(&reference, [0, 0, 0]) > 0.05);
    // Never a hole: the coarse first image covers what the plan's does.
    let (cover_first, cover_last) = (
        volslice::metrics::coverage(&first, [0, 0, 0]),
        volslice::metrics::coverage(&reference, [0, 0, 0]),
    );
    assert!(
        cover_first > 0.9 * cover_last,
        "{cover_first} vs {cover_last}"
    );
    let coarse_db = volslice::metrics::psnr(&reference, &first);
    println!(
        "first image {coarse_db:.1} dB against the plan's; {} steps",
        steps.len()
    );
    assert!(first != reference && coarse_db > 15.0, "{coarse_db:.1} dB");
    assert!(steps.len() > 2, "{steps:?}");
    assert!(last == reference, "the refined image is not the plan's");
    let remaining: Vec<usize> = steps.iter().map(|s| s.0.remaining).collect();
    assert!(remaining.windows(2).all(|w| w[1] < w[0]), "{remaining:?}");
    // Most visible first: the blocks in view are raised before those outside it, so the image
    // reaches the plan's well before the last block is raised.
    let db: Vec<f64> = steps
        .iter()
        .map(|(_, image)| volslice::metrics::psnr(&reference, image))
        .collect();
    println!("PSNR per step: {db:.1?}");
    let exact = steps
        .iter()
        .position(|(_, image)| *image == reference)
        .unwrap();
    assert!(
        exact + 4 < steps.len(),
        "the image is the plan's only at step {exact} of {}",
        steps.len()
    );
}

#[test]
fn blocks_that_opaque_blocks_hide_are_raised_after_every_block_that_can_show() {
    let source = synthetic::from_spec("marschner-lobb:128").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ml.ome.zarr");
    write(&source, &path, 16, Compression::None, &mut |_, _| {}).unwrap();
    let store = open(&path, 1 << 30);
    // The whole volume in view, and opaque everywhere: what shows is the shell facing the eye.
    let mut view = view_from(&source, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 64, 1.0);
    view.tf = volslice::transfer::TransferFunction::new(vec![
        [0.0, 0.2, 0.4, 1.0, 0.4],
        [1.0, 1.0, 0.8, 0.2, 0.4],
    ])
    .unwrap();
    let config = RenderConfig {
        units: volslice::config::Units::blocks(4),
        progressive: true,
        ..RenderConfig::default()
    };
    let (grid, raised_at) = with_gpu(64 << 20, |gpu| {
        let mut r = SliceRenderer::new(gpu, &store, &view, config).unwrap();
        let grid = r.plan().grid.clone();
        let mut raised_at = vec![usize::MAX; grid.len()];
        let mut step = 0;
        while r.refining() {
            r.refine(&store, &view, 32 << 10).unwrap();
            for (id, level) in r.plan().levels.iter().enumerate() {
                if *level > Some(0) && raised_at[id] == usize::MAX {
                    raised_at[id] = step;
                }
            }
            step += 1;
        }
        (grid, raised_at)
    });
    let voxels = volslice::voxel_frame::VoxelFrame::new(source.dims(), source.spacing());
    let analysis = Analysis::new(&source, &grid, true);
    let density = volslice::occlusion::densities(&grid, &analysis.ranges, &view, &voxels);
    let ids: Vec<usize> = (0..grid.len()).collect();
    let hidden = volslice::occlusion::hidden(&grid, &voxels, &density, view.camera.eye, &ids);
    let hidden_count = hidden.iter().filter(|&&h| h).count();
    assert!(
        hidden_count > grid.len() / 4,
        "{hidden_count} of {} hidden",
        grid.len()
    );
    // Nearness alone would interleave them: some hidden block is nearer than some shown one.
    let distance = |id: usize| {
        let (lo, hi) = voxels.block_box(&grid, grid.index(id));
        ((lo + hi) * 0.5 - view.camera.eye).length()
    };
    let nearest_hidden = ids.iter().filter(|&&id| hidden[id]).map(|&id| distance(id));
    let farthest_shown = ids
        .iter()
        .filter(|&&id| !hidden[id])
        .map(|&id| distance(id));
    assert!(
        nearest_hidden.fold(f64::INFINITY, f64::min) < farthest_shown.fold(0.0, f64::max),
        "the view does not tell occlusion from nearness"
    );
    let last_shown = ids
        .iter()
        .filter(|&&id| !hidden[id])
        .map(|&id| raised_at[id])
        .max();
    let first_hidden = ids
        .iter()
        .filter(|&&id| hidden[id])
        .map(|&id| raised_at[id])
        .min();
    assert!(
        raised_at.iter().all(|&s| s != usize::MAX),
        "a block was never raised"
    );
    println!("shown blocks raised by step {last_shown:?}, hidden ones from step {first_hidden:?}");
    assert!(
        last_shown <= first_hidden,
        "{last_shown:?} > {first_hidden:?}"
    );
}

#[test]
fn the_prefetcher_reads_a_step_ahead_so_that_the_step_reads_nothing_itself() {
    let source = synthetic::from_spec("marschner-lobb:128").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ml.ome.zarr");
    write(&source, &path, 16, Compression::Zstd, &mut |_, _| {}).unwrap();
    let store = open(&path, 1 << 30);
    let view = view_from(&source, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 64, 1.0);
    let config = RenderConfig {
        units: volslice::config::Units::blocks(4),
        progressive: true,
        ..RenderConfig::default()
    };
    let (before, after) = with_gpu(64 << 20, |gpu| {
        let mut r = SliceRenderer::new(gpu, &store, &view, config).unwrap();
        r.refine(&store, &view, 64 << 10).unwrap();
        store.settle();
        let before = store.cache_report().unwrap();
        let step = r.refine(&store, &view, 64 << 10).unwrap();
        assert!(step.raised > 1 && step.remaining > 0, "{step:?}");
        (before, store.cache_report().unwrap())
    });
    println!("after step 1: {before}\nafter step 2: {after}");
    assert!(before.prefetched > 0, "nothing was read ahead");
    assert!(after.hits > before.hits);
    assert_eq!(after.misses, before.misses, "step 2 read chunks itself");
}

#[test]
fn the_report_of_a_streamed_render_carries_the_cache_the_times_and_the_peak_rss() {
    let dir = tempfile::tempdir().unwrap();
    let path = small_store(dir.path(), "r.ome.zarr", Compression::Zstd);
    let (out, report) = (dir.path().join("r.png"), dir.path().join("r.json"));
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "render",
            path.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .args(["--size", "64x64", "--host-budget", "64KiB", "--report"])
        .arg(&report)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(stderr.contains("streamed: first image"), "{stderr}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let cache = &r["host_cache"];
    assert_eq!(cache["budget"], 64 << 10, "{r}");
    assert!(cache["peak"].as_u64().unwrap() <= 64 << 10, "{r}");
    for key in ["misses", "evictions", "chunks_read", "bytes_read"] {
        assert!(cache[key].as_u64().unwrap() > 0, "{key}: {r}");
    }
    let (first, refined) = (
        r["streamed"]["first_image_s"].as_f64().unwrap(),
        r["streamed"]["refined_s"].as_f64().unwrap(),
    );
    assert!(0.0 < first && first <= refined, "{r}");
    assert!(r["peak_rss"].as_u64().unwrap() > 1 << 20, "{r}");
}
