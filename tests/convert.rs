//! `volslice convert` (issue 18, part 1): a volume written as an OME-Zarr multiscale reads
//! back voxel for voxel through the OME-Zarr reader (which shares no code with the writer but
//! `zarrs`), its coarser levels are the 2× means, the planner's per-block statistics are beside
//! them, a render from the store is the render from the source, and bad requests are refused
//! by name with nothing written.

mod common;

use common::{shared_data, view_from, with_gpu};
use volslice::config::RenderConfig;
use volslice::render::SliceRenderer;
use volslice::volume::ome_zarr_write::{write, Compression};
use volslice::volume::{self, synthetic, LoadOptions, Volume};

fn load(path: &std::path::Path, level: Option<usize>) -> Volume {
    let options = LoadOptions {
        level,
        ..LoadOptions::default()
    };
    volume::load(path.to_str().unwrap(), &options).unwrap()
}

fn assert_same_voxels(a: &Volume, b: &Volume) {
    assert_eq!(a.dims(), b.dims());
    assert_eq!(a.spacing(), b.spacing());
    assert_eq!(a.data(), b.data());
}

#[test]
fn a_store_reads_back_voxel_for_voxel_with_its_levels_and_statistics() {
    let source = synthetic::from_spec("marschner-lobb:100").unwrap();
    let dir = tempfile::tempdir().unwrap();
    for compression in [Compression::Zstd, Compression::Blosc, Compression::None] {
        let path = dir.path().join(format!("{compression:?}.ome.zarr"));
        let written = write(&source, &path, 32, compression, &mut |_, _| {}).unwrap();
        assert_eq!(written.levels, vec![[100; 3], [50; 3], [25; 3]]);
        assert_same_voxels(&load(&path, None), &source);
        // Level 1: each voxel the rounded mean of its 2×2×2 group, at twice the spacing.
        let coarse = load(&path, Some(1));
        assert_eq!(coarse.spacing(), [2.0; 3]);
        let at = |v: &Volume, [i, j, k]: [usize; 3]| v.data().get(v.index(i, j, k)) as f64;
        for [i, j, k] in [[0, 0, 0], [7, 30, 49], [49, 49, 49], [12, 3, 40]] {
            let mut sum = 0.0;
            for c in 0..8 {
                sum += at(
                    &source,
                    [2 * i + (c & 1), 2 * j + (c >> 1 & 1), 2 * k + (c >> 2 & 1)],
                );
            }
            assert_eq!(
                at(&coarse, [i, j, k]),
                (sum / 8.0).round(),
                "({i}, {j}, {k})"
            );
        }
    }
    // Beside the levels: per 32³ block its value range and eq. 10's errors.
    let metadata = std::fs::read_to_string(dir.path().join("Zstd.ome.zarr/zarr.json")).unwrap();
    let metadata: serde_json::Value = serde_json::from_str(&metadata).unwrap();
    let stats = &metadata["attributes"]["volslice"];
    assert_eq!(stats["blocks"], serde_json::json!([4, 4, 4]), "{stats}");
    assert_eq!(stats["ranges"].as_array().unwrap().len(), 64);
    let errors = stats["errors"][0].as_array().unwrap();
    assert!(
        errors.len() >= 2 && errors.iter().any(|e| e.as_f64().unwrap() > 0.0),
        "{errors:?}"
    );
}

#[test]
fn a_render_from_the_store_is_the_render_from_the_source() {
    let source = synthetic::from_spec("marschner-lobb:64").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ml.ome.zarr");
    write(&source, &path, 16, Compression::Zstd, &mut |_, _| {}).unwrap();
    let stored = load(&path, None);
    let view = view_from(&source, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 96, 1.0);
    let images = with_gpu(256 << 20, |gpu| {
        [&source, &stored].map(|v| {
            let mut r = SliceRenderer::new(gpu, v, &view, RenderConfig::default()).unwrap();
            r.render(&view).unwrap();
            r.read_back(view.background).unwrap()
        })
    });
    assert!(
        volslice::metrics::coverage(&images[0], [0, 0, 0]) > 0.05,
        "a blank render"
    );
    assert!(images[0] == images[1], "the store's render differs");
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
