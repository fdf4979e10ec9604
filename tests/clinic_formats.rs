//! The data the clinic and the lab keep (issue 39), against fixtures written by pydicom and
//! nibabel (tests/fixtures/make_clinic_fixtures.py), each beside the NRRD of the writer's own
//! reading: RT Dose placed by GridFrameOffsetVector and scaled by DoseGridScaling, relative and
//! absolute, native and RLE with its geometry stored as UN; an RT Dose beside its CT; a legacy
//! file without the Part 10 header; ANALYZE 7.5 and NIfTI-2 pairs.

#[path = "common/readers.rs"]
mod readers;

use readers::{assert_same, fixture, load, load_with};
use std::process::Command;
use volslice::volume::LoadOptions;

const BIN: &str = env!("CARGO_BIN_EXE_volslice");

fn info(path: &std::path::Path, extra: &[&str]) -> String {
    let out = Command::new(BIN)
        .arg("info")
        .arg(path)
        .args(extra)
        .output()
        .expect("volslice runs");
    assert!(
        out.status.success(),
        "info {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn rt_dose_reads_as_pydicom_reads_it_times_dose_grid_scaling() {
    // Relative offsets, native; absolute and falling, RLE Lossless, its geometry and scaling
    // stored as UN (what made pydicom's rtdose_rle.dcm read ImageOrientationPatient as 50
    // values, one a byte).
    for (file, nrrd) in [
        ("clinic/rtdose.dcm", "clinic/rtdose_ras.nrrd"),
        ("clinic/rtdose_rle.dcm", "clinic/rtdose_rle_ras.nrrd"),
    ] {
        let dose = load(file);
        assert_same(&dose, &load(nrrd));
        assert_eq!(
            dose.provenance().value_unit.as_deref(),
            Some("Gy"),
            "{file}"
        );
        let text = info(&fixture(file), &[]);
        assert!(text.contains("DoseGridScaling"), "{text}");
        assert!(text.contains(" Gy\n"), "the range's unit: {text}");
    }
    let text = info(&fixture("clinic/rtdose_rle.dcm"), &[]);
    assert!(text.contains("GridFrameOffsetVector (absolute)"), "{text}");
    // Where the planes lie: both files put their first pixel at LPS (−10, −20) and their
    // frames 2.5 mm apart from z = 30, the relative one upwards, the absolute one downwards
    // (offsets 30, 27.5, … are z itself). Voxel (0, 0, 0) in RAS is the last column and row
    // (x and y reverse) of the lowest plane.
    for (file, lowest) in [("clinic/rtdose.dcm", 30.0), ("clinic/rtdose_rle.dcm", 17.5)] {
        let at = load(file).ras_mm([0.0; 3]).expect("a placed volume");
        let expected = [-(-10.0 + 4.0 * 2.0), -(-20.0 + 3.0 * 3.0), lowest];
        for a in 0..3 {
            assert!(
                (at[a] - expected[a]).abs() < 1e-9,
                "{file}: {at:?}, not {expected:?}"
            );
        }
    }
}

#[test]
fn an_rt_dose_beside_its_ct_is_a_second_series_to_pick() {
    let folder = fixture("clinic/ct_and_dose");
    let uids: Vec<String> = std::fs::read_to_string(folder.join("series.txt"))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    let e = load_with(&folder, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2 series") && e.contains("RTDOSE") && e.contains("CT"),
        "{e}"
    );
    let pick = |uid: &str| LoadOptions {
        series: Some(uid.to_string()),
        ..LoadOptions::default()
    };
    let ct = load_with(&folder, &pick(&uids[0])).unwrap();
    assert_eq!(ct.dims(), [5, 4, 3]);
    let dose = load_with(&folder, &pick(&uids[1])).unwrap();
    assert_same(&dose, &load("clinic/rtdose_ras.nrrd"));
}

#[test]
fn the_report_states_the_dose_units() {
    let dir = std::env::temp_dir().join(format!("volslice-clinic-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let report = dir.join("report.json");
    let out = Command::new(BIN)
        .arg("render")
        .arg(fixture("clinic/rtdose_rle.dcm"))
        .args(["--size", "32x32", "--block-size", "8", "-o"])
        .arg(dir.join("dose.png"))
        .arg("--report")
        .arg(&report)
        .output()
        .expect("volslice runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("values in Gy"), "{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(json["volume"]["value_unit"], "Gy", "{json}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn analyze_and_nifti2_pairs_read_as_nibabel_reads_them() {
    // ANALYZE 7.5 states no orientation: read in data order, whatever --orientation says.
    let analyze = load("clinic/analyze.hdr");
    assert_same(&analyze, &load("clinic/analyze.nrrd"));
    assert_eq!(analyze.provenance().format, "ANALYZE 7.5");
    assert!(analyze.ras_mm([0.0; 3]).is_none(), "ANALYZE places nothing");
    let data_order = LoadOptions {
        orientation: volslice::volume::OrientationMode::Data,
        ..LoadOptions::default()
    };
    assert_same(
        &load_with(&fixture("clinic/analyze.hdr"), &data_order).unwrap(),
        &analyze,
    );
    let text = info(&fixture("clinic/analyze.hdr"), &[]);
    assert!(
        text.contains("ANALYZE 7.5 states none: read in data order"),
        "{text}"
    );
    // The NIfTI-2 pair ("ni2" magic) by its sform, brought to RAS as nibabel's canonical.
    let pair = load("clinic/nifti2_pair.hdr");
    assert_same(&pair, &load("clinic/nifti2_pair_ras.nrrd"));
    assert_eq!(pair.provenance().format, "NIfTI-2");
}

#[test]
fn a_pair_whose_img_is_missing_says_so_by_name() {
    let dir = std::env::temp_dir().join(format!("volslice-pairs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["analyze.hdr", "nifti2_pair.hdr"] {
        let alone = dir.join(name);
        std::fs::copy(fixture(&format!("clinic/{name}")), &alone).unwrap();
        let e = load_with(&alone, &LoadOptions::default())
            .unwrap_err()
            .to_string();
        let img = name.replace(".hdr", ".img");
        assert!(e.contains(&img) && e.contains("is missing"), "{name}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_legacy_file_without_the_part_10_header_reads_where_it_holds_an_image() {
    let image = load("clinic/legacy_image.dcm");
    assert_same(&image, &load("clinic/legacy_image_ras.nrrd"));
    let text = info(&fixture("clinic/legacy_image.dcm"), &[]);
    assert!(text.contains("read as implicit VR little endian"), "{text}");
    // One holding no image says what it is and what it lacks.
    let e = load_with(
        &fixture("clinic/legacy_report.dcm"),
        &LoadOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("without the Part 10 header") && e.contains("no PixelData"),
        "{e}"
    );
    // Neither a Part 10 file nor a data set: both missing things are named.
    let dir = std::env::temp_dir().join(format!("volslice-legacy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text_file = dir.join("notes.dcm");
    std::fs::write(&text_file, b"not an image, only some notes\n").unwrap();
    let e = load_with(&text_file, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no DICM code at byte 128") && e.contains("no data element at byte 0"),
        "{e}"
    );
    // A legacy file's lengths are checked as a Part 10 file's are, before anything is reserved.
    let mut bytes = std::fs::read(fixture("clinic/legacy_image.dcm")).unwrap();
    let at = bytes
        .windows(4)
        .position(|w| w == [0xE0, 0x7F, 0x10, 0x00])
        .expect("PixelData's tag");
    bytes[at + 4..at + 8].copy_from_slice(&0x7FFF_FFF0u32.to_le_bytes());
    let hostile = dir.join("hostile.dcm");
    std::fs::write(&hostile, &bytes).unwrap();
    let e = load_with(&hostile, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("declares 2147483632 bytes"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
