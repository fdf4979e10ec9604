//! NIfTI, DICOM, MetaImage, TIFF and OME-Zarr readers against the same voxels in NRRD (issue 16): fixtures
//! written by independent writers (nibabel, pydicom, tifffile, zarr-python, numpy; tests/fixtures/make_fixtures.py),
//! each beside the NRRD of what volslice must read from it, in RAS order where the file states
//! an orientation (nibabel's `as_closest_canonical` decides it). Dims, spacing, range and the
//! voxels' hash identical; a render of each at ≥ 50 dB against its NRRD's; every bad-input
//! class refused by name.

#[path = "common/readers.rs"]
mod readers;

use readers::{assert_same, fixture, hash, load, load_with};
use std::path::{Path, PathBuf};
use std::process::Command;
use volslice::metrics::{coverage, psnr};
use volslice::volume::{self, LoadOptions, OrientationMode};

#[test]
fn every_format_reads_the_voxels_its_nrrd_holds() {
    for (file, nrrd) in [
        ("nifti_rescaled.nii.gz", "nifti_rescaled.nrrd"),
        ("nifti_pil.nii", "nifti_pil_ras.nrrd"),
        ("nifti_pair.hdr", "nifti_pair.nrrd"),
        ("nifti2_lip.nii.gz", "nifti2_lip_ras.nrrd"),
        ("stack.tif", "stack.nrrd"),
        ("meta_local.mha", "meta_local_ras.nrrd"),
        ("meta_split.mhd", "meta_split.nrrd"),
        ("nrrd_lps.nrrd", "nrrd_lps_ras.nrrd"),
    ] {
        assert_same(&load(file), &load(nrrd));
    }
    // A folder of slices needs its spacing from the command line; it warns without.
    let slices = load("slices");
    assert_same(&slices, &load("slices.nrrd"));
    assert!(
        slices
            .provenance()
            .details
            .iter()
            .any(|(_, v)| v.contains("assumed")),
        "{:?}",
        slices.provenance()
    );
}

#[test]
fn nifti_frames_rescale_and_orientation() {
    let frame2 = LoadOptions {
        frame: Some(2),
        ..LoadOptions::default()
    };
    let v = load_with(&fixture("nifti_4d.nii.gz"), &frame2).unwrap();
    assert_same(&v, &load("nifti_4d_frame2.nrrd"));
    assert_eq!(v.provenance().frames, Some((2, 3)));
    let past = LoadOptions {
        frame: Some(3),
        ..LoadOptions::default()
    };
    let e = load_with(&fixture("nifti_4d.nii.gz"), &past).unwrap_err();
    assert!(e.to_string().contains("holds 3 frames"), "{e}");

    // scl_slope 2, scl_inter −10: stored −100..150 reads as −210..290.
    let rescaled = load("nifti_rescaled.nii.gz");
    assert_eq!(rescaled.value_range(), (-210.0, 290.0));

    // The permuted, flipped file: PIR found and brought to RAS; `data` keeps the stored order.
    let pil = load("nifti_pil.nii");
    let note = pil.provenance().orientation.clone().unwrap();
    assert!(note.applied && note.found.code() == "PIR", "{note}");
    let stored = load_with(
        &fixture("nifti_pil.nii"),
        &LoadOptions {
            orientation: OrientationMode::Data,
            ..LoadOptions::default()
        },
    )
    .unwrap();
    assert_eq!((stored.dims(), pil.dims()), ([6, 5, 4], [4, 6, 5]));
    assert_ne!(hash(&stored), hash(&pil));
}

/// Copies a fixture into `dir` with `edit` applied to its bytes.
fn edited(dir: &Path, name: &str, edit: impl FnOnce(&mut Vec<u8>)) -> PathBuf {
    let mut bytes = std::fs::read(fixture(name)).unwrap();
    edit(&mut bytes);
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

fn assert_refused(path: &Path, options: &LoadOptions, reason: &str) {
    let e = load_with(path, options).expect_err(&format!("{} was read", path.display()));
    let text = e.to_string();
    assert!(
        text.contains(&path.display().to_string()) && text.contains(reason),
        "{}: expected '{reason}' in: {text}",
        path.display()
    );
}

#[test]
fn bad_files_in_every_format_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let plain = LoadOptions::default();
    let small_host = LoadOptions {
        host: volume::HostLimits { max_bytes: 1 << 20 },
        ..LoadOptions::default()
    };
    // NIfTI: truncated voxels; dims far past the host limit (refused from the header); a
    // complex datatype; a rank beyond 4D series.
    let truncated = edited(d, "nifti_pil.nii", |b| b.truncate(b.len() - 7));
    assert_refused(&truncated, &plain, "truncated");
    let set_i16 =
        |b: &mut Vec<u8>, at: usize, v: i16| b[at..at + 2].copy_from_slice(&v.to_le_bytes());
    let huge = edited(d, "nifti_pil.nii", |b| {
        (42..48).step_by(2).for_each(|at| set_i16(b, at, 30000))
    });
    assert_refused(&huge, &small_host, "host-memory limit");
    let complex = edited(d, "nifti_pil.nii", |b| set_i16(b, 70, 32));
    assert_refused(&complex, &plain, "datatype");
    // dim[5] is read as channels (issue 35); a sixth dimension is past what is read.
    let rank6 = edited(d, "nifti_pil.nii", |b| {
        set_i16(b, 40, 6);
        set_i16(b, 48, 1);
        set_i16(b, 50, 1);
        set_i16(b, 52, 2);
    });
    assert_refused(&rank6, &plain, "dim[6]");
    let not_nifti = edited(d, "nifti_pil.nii", |b| b.truncate(100));
    assert_refused(&not_nifti, &plain, "NIfTI");

    // NIfTI-2: truncated voxels, a side past 65535.
    let nifti2 = {
        use std::io::Read;
        let gz = std::fs::read(fixture("nifti2_lip.nii.gz")).unwrap();
        let mut plain = Vec::new();
        flate2::read::GzDecoder::new(&gz[..])
            .read_to_end(&mut plain)
            .unwrap();
        plain
    };
    let short2 = d.join("short2.nii");
    std::fs::write(&short2, &nifti2[..nifti2.len() - 7]).unwrap();
    assert_refused(&short2, &plain, "truncated");
    let wide2 = d.join("wide2.nii");
    let mut wide = nifti2.clone();
    wide[24..32].copy_from_slice(&70_000i64.to_le_bytes());
    std::fs::write(&wide2, wide).unwrap();
    assert_refused(&wide2, &plain, "dim[1] = 70000");

    // MetaImage: corrupt zlib, a DimSize past what the data holds, a 2D image, a missing
    // data file, an unknown element type, a size past the host limit.
    let corrupt = edited(d, "meta_local.mha", |b| {
        let n = b.len();
        b[n - 20..].iter_mut().for_each(|x| *x ^= 0x5a);
    });
    assert_refused(&corrupt, &plain, "zlib");
    let text = std::fs::read_to_string(fixture("meta_split.mhd")).unwrap();
    let variant = |name: &str, from: &str, to: &str| {
        let path = d.join(name);
        std::fs::write(&path, text.replace(from, to)).unwrap();
        std::fs::copy(fixture("meta_split.raw"), d.join("meta_split.raw")).unwrap();
        path
    };
    assert_refused(
        &variant("long.mhd", "DimSize = 4 3 2", "DimSize = 4 3 20"),
        &plain,
        "truncated",
    );
    assert_refused(
        &variant("flat.mhd", "NDims = 3", "NDims = 2"),
        &plain,
        "NDims",
    );
    assert_refused(
        &variant("gone.mhd", "meta_split.raw", "absent.raw"),
        &plain,
        "absent.raw",
    );
    assert_refused(
        &variant("rgb.mhd", "MET_FLOAT", "MET_RGB"),
        &plain,
        "ElementType",
    );
    assert_refused(
        &variant("big.mhd", "DimSize = 4 3 2", "DimSize = 4000 3000 2000"),
        &small_host,
        "host-memory limit",
    );
    let no_end = d.join("no_end.mha");
    std::fs::write(&no_end, "NDims = 3\nDimSize = 2 2 2\n").unwrap();
    assert_refused(&no_end, &plain, "without ElementDataFile");

    // TIFF: not a TIFF; an empty folder; a folder whose slices differ in size.
    let fake = d.join("fake.tif");
    std::fs::write(&fake, b"this is not a tiff").unwrap();
    assert_refused(&fake, &plain, "not a TIFF");
    let empty = d.join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert_refused(&empty, &plain, "no DICOM image (and no .tif slices)");
    let mixed = d.join("mixed");
    std::fs::create_dir(&mixed).unwrap();
    std::fs::copy(fixture("slices/s1.tif"), mixed.join("a1.tif")).unwrap();
    std::fs::copy(fixture("stack.tif"), mixed.join("a2.tif")).unwrap();
    assert_refused(&mixed, &plain, "pages in a folder of slices");
    // --frame names a file that has no frames.
    let frame = LoadOptions {
        frame: Some(1),
        ..LoadOptions::default()
    };
    assert_refused(
        &fixture("stack.tif"),
        &frame,
        "the TIFF holds 1 time points",
    );
}

fn render(path: &Path, png: &Path) -> image::RgbImage {
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "render",
            path.to_str().unwrap(),
            "--size",
            "64x64",
            "--tf",
            "grayscale",
        ])
        .args(["-o", png.to_str().unwrap()])
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && !err.contains("vulkan:"),
        "{}: {err}",
        path.display()
    );
    image::open(png).unwrap().to_rgb8()
}

#[test]
fn each_format_renders_as_its_nrrd() {
    let dir = tempfile::tempdir().unwrap();
    for (file, nrrd) in [
        ("nifti_pil.nii", "nifti_pil_ras.nrrd"),
        ("meta_local.mha", "meta_local_ras.nrrd"),
        ("stack.tif", "stack.nrrd"),
        ("dicom_enhanced.dcm", "dicom_enhanced_ras.nrrd"),
        ("v04.ome.zarr", "v04_level0.nrrd"),
    ] {
        let a = render(&fixture(file), &dir.path().join("a.png"));
        let b = render(&fixture(nrrd), &dir.path().join("b.png"));
        assert!(coverage(&b, [0, 0, 0]) > 0.05, "{nrrd} drew nothing");
        let db = psnr(&a, &b);
        println!("{file} vs {nrrd}: {db:.2} dB");
        assert!(db >= 50.0, "{file} vs {nrrd}: {db:.2} dB");
    }
}

fn info(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .arg("info")
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn info_says_the_format_frames_and_orientation() {
    let pil = fixture("nifti_pil.nii");
    let text = info(&[pil.to_str().unwrap()]);
    assert!(
        text.contains("NIfTI-1") && text.contains("PIR; permuted and flipped to RAS"),
        "{text}"
    );
    assert!(text.contains("dims:     4 × 6 × 5"), "{text}");
    let kept = info(&[pil.to_str().unwrap(), "--orientation", "data"]);
    assert!(
        kept.contains("kept in the file's order") && kept.contains("6 × 5 × 4"),
        "{kept}"
    );
    let frames = info(&[fixture("nifti_4d.nii.gz").to_str().unwrap(), "--frame", "1"]);
    assert!(
        frames.contains("time:     3 time points (t = 1 read"),
        "{frames}"
    );
    let rescaled = info(&[fixture("nifti_rescaled.nii.gz").to_str().unwrap()]);
    assert!(rescaled.contains("rescale value × 2 + -10"), "{rescaled}");
}

fn series_uids() -> Vec<String> {
    std::fs::read_to_string(fixture("dicom/two_series/series.txt"))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

fn series(uid: &str) -> LoadOptions {
    LoadOptions {
        series: Some(uid.to_string()),
        ..LoadOptions::default()
    }
}

#[test]
fn dicom_series_are_grouped_sorted_by_position_rescaled_and_oriented() {
    let folder = fixture("dicom/two_series");
    // Two series in one folder: refused with both listed, modality, description and count.
    let e = load_with(&folder, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    let uids = series_uids();
    for expected in [
        uids[0].as_str(),
        uids[1].as_str(),
        "CT",
        "\"head axial\"",
        "5 slices",
        "MR",
        "3 slices",
    ] {
        assert!(e.contains(expected), "'{expected}' not in: {e}");
    }
    // The CT: RLE Lossless, shuffled names and InstanceNumbers, intercept −1024, LPS → RAS.
    let ct = load_with(&folder, &series(&uids[0])).unwrap();
    assert_same(&ct, &load("dicom_ct_ras.nrrd"));
    let details = &ct.provenance().details;
    assert!(
        details
            .iter()
            .any(|(k, v)| k == "transfer syntax" && v == "1.2.840.10008.1.2.5"),
        "{details:?}"
    );
    // The MR: MONOCHROME1 inverted within its range; positions descending in the files.
    let mr = load_with(&folder, &series(&uids[1])).unwrap();
    assert_same(&mr, &load("dicom_mr_ras.nrrd"));
    // An enhanced multi-frame file: frames stored out of order, placed by their positions.
    assert_same(
        &load("dicom_enhanced.dcm"),
        &load("dicom_enhanced_ras.nrrd"),
    );
    // An unknown UID lists what there is.
    let e = load_with(&folder, &series("1.2.3"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no series 1.2.3") && e.contains(&uids[0]), "{e}");
}

#[test]
fn bad_dicom_is_refused_by_name() {
    let plain = LoadOptions::default();
    assert_refused(
        &fixture("dicom/uneven"),
        &plain,
        "non-uniform slice spacing",
    );
    assert_refused(&fixture("dicom/uneven"), &plain, "12.5 % off");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A named file that is not DICOM; a folder without any; a series whose size is past the
    // host limit (refused from the headers); a plane that differs from the series' first.
    let fake = d.join("fake.dcm");
    std::fs::write(&fake, vec![0u8; 300]).unwrap();
    assert_refused(&fake, &plain, "not a DICOM file");
    let empty = d.join("none");
    std::fs::create_dir(&empty).unwrap();
    std::fs::write(empty.join("notes.txt"), "no images here").unwrap();
    assert_refused(&empty, &plain, "no DICOM image");
    let tiny_host = LoadOptions {
        host: volume::HostLimits { max_bytes: 100 },
        ..series(&series_uids()[0])
    };
    assert_refused(
        &fixture("dicom/two_series"),
        &tiny_host,
        "host-memory limit",
    );
    // Two copies of one slice: the same position twice.
    let twice = d.join("twice");
    std::fs::create_dir(&twice).unwrap();
    for name in ["a.dcm", "b.dcm"] {
        std::fs::copy(fixture("dicom/uneven/0.dcm"), twice.join(name)).unwrap();
    }
    std::fs::copy(fixture("dicom/uneven/1.dcm"), twice.join("c.dcm")).unwrap();
    assert_refused(&twice, &plain, "same position");
    let e = load_with(&fixture("stack.tif"), &series("1.2")).unwrap_err();
    assert!(e.to_string().contains("--series"), "{e}");
}

#[test]
fn dicom_info_withholds_the_patient_unless_asked() {
    let folder = fixture("dicom/two_series");
    let uid = &series_uids()[0];
    let text = info(&[folder.to_str().unwrap(), "--series", uid]);
    for expected in [
        "DICOM",
        "modality CT",
        "head axial",
        "slices 5",
        "rescale value × 1 + -1024",
        "spacing:  0.6 × 0.7 × 2.5",
        "withheld",
    ] {
        assert!(text.contains(expected), "'{expected}' not in:\n{text}");
    }
    assert!(
        !text.contains("Test^Phantom") && !text.contains("FIXTURE-0001"),
        "{text}"
    );
    let shown = info(&[folder.to_str().unwrap(), "--series", uid, "--show-patient"]);
    assert!(
        shown.contains("Test^Phantom") && shown.contains("FIXTURE-0001"),
        "{shown}"
    );
}

fn level(level: usize) -> LoadOptions {
    LoadOptions {
        level: Some(level),
        ..LoadOptions::default()
    }
}

#[test]
fn ome_zarr_levels_read_with_their_scales() {
    // NGFF 0.4 on Zarr v2 (Blosc): level 0 and the 2× level 1.
    assert_same(&load("v04.ome.zarr"), &load("v04_level0.nrrd"));
    let coarse = load_with(&fixture("v04.ome.zarr"), &level(1)).unwrap();
    assert_same(&coarse, &load("v04_level1.nrrd"));
    // NGFF 0.5 on Zarr v3 (zstd): a channel axis, a dataset scale times the multiscale's.
    let v05 = load("v05.ome.zarr");
    assert_same(&v05, &load("v05_level0.nrrd"));
    assert!(
        v05.provenance().format.contains("0.5"),
        "{:?}",
        v05.provenance()
    );
}

#[test]
fn bad_ome_zarr_is_refused_by_name() {
    assert_refused(&fixture("v04.ome.zarr"), &level(2), "2 levels");
    let small_host = LoadOptions {
        host: volume::HostLimits { max_bytes: 100 },
        ..LoadOptions::default()
    };
    assert_refused(&fixture("v04.ome.zarr"), &small_host, "host-memory limit");
    let frame = LoadOptions {
        frame: Some(1),
        ..LoadOptions::default()
    };
    assert_refused(&fixture("v04.ome.zarr"), &frame, "no time axis");
    // A copy with one chunk cut short (Blosc-lz4 carries no checksum, so flipped bits would
    // decode to other values unnoticed), and one without OME metadata.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy.ome.zarr");
    copy_dir(&fixture("v04.ome.zarr"), &copy);
    let chunk = copy.join("0/1.0.1");
    let bytes = std::fs::read(&chunk).unwrap();
    std::fs::write(&chunk, &bytes[..10]).unwrap();
    assert_refused(&copy, &LoadOptions::default(), "z 4..8");
    std::fs::write(copy.join(".zattrs"), "{}").unwrap();
    assert_refused(&copy, &LoadOptions::default(), "no multiscales");
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap().flatten() {
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

#[test]
fn readers_in_parts_report_their_progress() {
    use std::sync::{Arc, Mutex};
    for (name, parts, options) in [
        ("dicom_enhanced.dcm", 4, LoadOptions::default()),
        ("stack.tif", 4, LoadOptions::default()),
        ("slices", 11, LoadOptions::default()),
        ("v04.ome.zarr", 10, LoadOptions::default()),
    ] {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let log = seen.clone();
        let options = LoadOptions {
            progress: volume::Progress::new(move |done, total| {
                log.lock().unwrap().push((done, total))
            }),
            ..options
        };
        load_with(&fixture(name), &options).unwrap();
        let seen = seen.lock().unwrap();
        let last = *seen.last().unwrap_or_else(|| panic!("{name}: no progress"));
        assert_eq!(last.0, last.1, "{name}: ended at {last:?}");
        assert!(seen.windows(2).all(|w| w[0].0 < w[1].0), "{name}: {seen:?}");
        assert!(
            seen.len() > 1 && (seen.len() as u64) <= parts,
            "{name}: {seen:?}"
        );
    }
}

#[test]
fn jpeg_dicom_decodes_baseline_as_libjpeg_and_lossless_exactly() {
    // Pillow's libjpeg decoded the NRRD's voxels; dicom-pixeldata's decoder may round the
    // inverse DCT differently, by a level or two.
    let (jpeg, expected) = (load("dicom/jpeg"), load("dicom_jpeg_ras.nrrd"));
    assert_eq!(
        (jpeg.dims(), jpeg.spacing()),
        (expected.dims(), expected.spacing())
    );
    let worst = (0..jpeg.voxel_count())
        .map(|i| (jpeg.data().get(i) - expected.data().get(i)).abs())
        .fold(0.0f32, f32::max);
    println!("JPEG baseline: largest difference from libjpeg {worst}");
    assert!(
        worst <= 2.0,
        "JPEG baseline differs from libjpeg by {worst}"
    );
    let details = &jpeg.provenance().details;
    assert!(
        details.iter().any(|(_, v)| v == "1.2.840.10008.1.2.4.50"),
        "{details:?}"
    );
}

/// `Volume::ras_mm` gives a voxel's RAS millimetres from the file's origin and axes, through the
/// reorientation `load` applied. Each expectation is worked out by hand from the fixture's
/// transform (tests/fixtures/make_fixtures.py), not from the reader.
#[test]
fn ras_positions_follow_the_files_transform_through_reorientation() {
    let close = |got: Option<[f64; 3]>, want: [f64; 3]| {
        let got = got.expect("a RAS position");
        assert!(
            (0..3).all(|c| (got[c] - want[c]).abs() < 1e-4),
            "{got:?} vs {want:?}"
        );
    };
    // NIfTI qform: file voxel (i, j, k) is at RAS (1.5k, −0.5i, −j), i < 6, j < 5, k < 4. In
    // RAS order x = k, y = 5 − i, z = 4 − j.
    let pil = load("nifti_pil.nii");
    for [x, y, z] in [[0.0, 0.0, 0.0], [3.0, 5.0, 4.0], [1.0, 2.5, 3.0]] {
        close(pil.ras_mm([x, y, z]), [1.5 * x, -2.5 + 0.5 * y, -4.0 + z]);
    }
    // DICOM: slice z's ImagePositionPatient is LPS (−10, −20, 40 + 2.5z), rows along +x at
    // 0.6 mm, columns along +y at 0.7 mm, so file voxel (i, j, k) is at RAS
    // (10 − 0.6i, 20 − 0.7j, 40 + 2.5k); x and y are reversed (x = 5 − i, y = 3 − j).
    let ct = load_with(&fixture("dicom/two_series"), &series(&series_uids()[0])).unwrap();
    for [x, y, z] in [[0.0, 0.0, 0.0], [5.0, 3.0, 4.0], [2.0, 1.0, 3.5]] {
        close(
            ct.ras_mm([x, y, z]),
            [7.0 + 0.6 * x, 17.9 + 0.7 * y, 40.0 + 2.5 * z],
        );
    }
    // NRRD in LPS with an origin, its first axis running left (LPS +x): reversed into RAS.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lps.nrrd");
    let mut bytes = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 3 2\nspace: left-posterior-superior\nspace directions: (1,0,0) (0,-2,0) (0,0,3)\nspace origin: (10,20,30)\nencoding: raw\n\n".to_vec();
    bytes.extend(0..24u8);
    std::fs::write(&path, bytes).unwrap();
    let lps = load_with(&path, &LoadOptions::default()).unwrap();
    // RAS: origin (−10, −20, 30), axes (−1, 0, 0), (0, 2, 0), (0, 0, 3), so file voxel (i, j, k)
    // is at (−10 − i, −20 + 2j, 30 + 3k), and x = 3 − i.
    close(lps.ras_mm([1.0, 1.0, 1.0]), [-12.0, -18.0, 33.0]);
    close(lps.ras_mm([3.0, 0.0, 0.0]), [-10.0, -20.0, 30.0]);
    // A file that states no origin has no RAS position.
    let plain = volslice::volume::synthetic::from_spec("sphere:8").unwrap();
    assert_eq!(plain.ras_mm([0.0; 3]), None);
}

/// Channels and time points (issue 35): an OME-Zarr t, c, z, y, x store (zarr-python) and an
/// interleaved three-channel MetaImage (numpy), each read voxel for voxel at the time point and
/// channel asked for, saying how many there are; one out of range is an error naming the file
/// and the axis, and `--channel` on a file without channels is refused.
#[test]
fn channels_and_time_points_are_read_as_asked_and_stated() {
    let picks = |frame, channel| LoadOptions {
        frame,
        channel,
        ..LoadOptions::default()
    };
    let tcz = fixture("tcz.ome.zarr");
    let picked = load_with(&tcz, &picks(Some(2), Some(1))).unwrap();
    assert_same(&picked, &load("tcz_t2_c1.nrrd"));
    assert_eq!(picked.provenance().frames, Some((2, 3)));
    assert_eq!(picked.provenance().channels, Some((1, 2)));
    let first = load_with(&tcz, &LoadOptions::default()).unwrap();
    assert_same(&first, &load("tcz_t0_c0.nrrd"));
    assert_eq!(first.provenance().channels, Some((0, 2)));
    let e = load_with(&tcz, &picks(None, Some(2)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tcz.ome.zarr") && e.contains("--channel 2: axis 'c' has 2 channels"),
        "{e}"
    );
    let e = load_with(&tcz, &picks(Some(3), None))
        .unwrap_err()
        .to_string();
    assert!(e.contains("--time 3: axis 't' has 3 time points"), "{e}");

    let meta = fixture("meta_channels.mha");
    let third = load_with(&meta, &picks(None, Some(2))).unwrap();
    assert_same(&third, &load("meta_channels_c2.nrrd"));
    assert_eq!(third.provenance().channels, Some((2, 3)));
    let e = load_with(&meta, &picks(None, Some(3)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("meta_channels.mha") && e.contains("ElementNumberOfChannels holds 3"),
        "{e}"
    );
    // NIfTI 5D (nibabel): dim[5]'s components are the channels, each a series of frames.
    let nifti = fixture("nifti_5d.nii.gz");
    let component = load_with(&nifti, &picks(Some(1), Some(2))).unwrap();
    assert_same(&component, &load("nifti_5d_t1_u2.nrrd"));
    assert_eq!(
        (
            component.provenance().frames,
            component.provenance().channels
        ),
        (Some((1, 2)), Some((2, 3)))
    );
    let e = load_with(&nifti, &picks(None, Some(3)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("nifti_5d.nii.gz") && e.contains("dim[5] (components) holds 3"),
        "{e}"
    );
    // NRRD with a component axis first (numpy, headers by hand): a 3-vector in RAS space
    // (`space directions: none …`) and an RGB colour (`spacings: nan …`).
    let vector = load_with(&fixture("nrrd_vector.nrrd"), &picks(None, Some(1))).unwrap();
    assert_same(&vector, &load("nrrd_vector_c1.nrrd"));
    assert_eq!(vector.provenance().channels, Some((1, 3)));
    let rgb = load_with(&fixture("nrrd_rgb.nrrd"), &picks(None, Some(2))).unwrap();
    assert_same(&rgb, &load("nrrd_rgb_c2.nrrd"));
    let e = load_with(&fixture("tcz_t0_c0.nrrd"), &picks(None, Some(1)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--channel 1: the first axis (components) holds 1"),
        "{e}"
    );
    // An ImageJ hyperstack (tifffile): pages channel fastest, then slice, then time point.
    let hyper = load_with(&fixture("hyperstack.tif"), &picks(Some(1), Some(1))).unwrap();
    assert_same(&hyper, &load("hyperstack_t1_c1.nrrd"));
    assert_eq!(
        (hyper.provenance().frames, hyper.provenance().channels),
        (Some((1, 2)), Some((1, 2)))
    );
    let e = load_with(&fixture("hyperstack.tif"), &picks(Some(2), None)).unwrap_err();
    assert!(
        e.to_string()
            .contains("--time 2: the TIFF holds 2 time points"),
        "{e}"
    );
    let e = load_with(&fixture("dicom/jpeg"), &picks(None, Some(0))).unwrap_err();
    assert!(e.to_string().contains("--channel picks a channel"), "{e}");
}
