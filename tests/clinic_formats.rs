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
