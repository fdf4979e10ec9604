//! The parsers' entry points for the fuzz targets (fuzz/) and for the stable test that replays
//! their corpus (tests/fuzz_corpus.rs): each takes arbitrary bytes and must return, whatever
//! they hold. Results are dropped; only panics, hangs and allocations matter. It calls the
//! readers (those that take a path through a scratch file of their own), the scene and TF
//! parsers, and the viewer's script parser (which lives with the viewer), and nothing of the GPU
//! path.

use crate::volume::{self, HostLimits, LoadOptions, ScalarType};
use std::fs;
use std::path::{Path, PathBuf};

/// What a fuzz input may make a reader allocate: far below the machine's memory, so that an
/// input declaring more is refused as a user's would be by --max-host-memory.
const FUZZ_HOST: HostLimits = HostLimits {
    max_bytes: 64 << 20,
};

/// An attached NRRD file.
pub fn nrrd(data: &[u8]) {
    let _ = volume::nrrd::read_bytes("fuzz.nrrd", data, &FUZZ_HOST);
}

/// A raw file: the first 8 bytes choose the layout (three sides of at most 64, a type, the
/// byte order), the rest are the voxels.
pub fn raw(data: &[u8]) {
    if data.len() < 8 {
        return;
    }
    let side = |b: u8| (b as usize % 64) + 1;
    let types = [
        ScalarType::U8,
        ScalarType::I8,
        ScalarType::U16,
        ScalarType::I16,
        ScalarType::U32,
        ScalarType::I32,
        ScalarType::F32,
        ScalarType::F64,
    ];
    let spacing = f32::from_le_bytes([data[4], data[5], data[6], 0x3f]) as f64;
    let layout = LoadOptions {
        dims: Some([side(data[0]), side(data[1]), side(data[2])]),
        scalar_type: Some(types[data[3] as usize % types.len()]),
        spacing: Some([1.0, spacing, 1.0]),
        big_endian: data[7] & 1 == 1,
        host: FUZZ_HOST,
        ..LoadOptions::default()
    };
    let _ = volume::raw::read_bytes("fuzz.raw", &data[8..], &layout);
}

/// A MetaImage `.mha` with LOCAL data.
pub fn metaimage(data: &[u8]) {
    let _ = volume::metaimage::read_bytes("fuzz.mha", data, &FUZZ_HOST);
}

/// Another tool's TF file: a ParaView preset, then the same bytes as a Slicer `.vp`; what
/// either reads must map through a range into a TF whose LUT is finite.
pub fn tf_file(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let parsed = [
        crate::tf_file::parse_paraview(text),
        crate::tf_file::parse_slicer(text),
    ];
    for tf in parsed.into_iter().flatten() {
        if let Ok(tf) = tf.normalised((-1000.0, 3000.0)) {
            assert!(tf.bake_lut(256).iter().flatten().all(|c| c.is_finite()));
        }
    }
}

/// A scene file.
pub fn scene(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = crate::scene::Scene::from_json(text, Path::new("/nonexistent"));
    }
}

/// A transfer function as `--tf` takes it.
pub fn tf(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(tf) = crate::scene::parse_tf(text) {
            // The baked LUT must be finite whatever the points were.
            let lut = tf.bake_lut(256);
            assert!(lut.iter().flatten().all(|c| c.is_finite()));
        }
    }
}

/// A viewer script.
pub fn script(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = crate::viewer::parse_script(text, Path::new("fuzz.txt"));
    }
}

/// A folder of this process's own for the readers that take a path, emptied for each input.
fn scratch() -> Option<PathBuf> {
    let dir = scratch_dir();
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).ok()?;
    Some(dir)
}

fn scratch_dir() -> PathBuf {
    std::env::temp_dir().join(format!("volslice-fuzz-{}", std::process::id()))
}

/// Removes what the last input left in the scratch folder (for the corpus replay).
pub fn remove_scratch() {
    let _ = fs::remove_dir_all(scratch_dir());
}

fn load_options() -> LoadOptions {
    LoadOptions {
        host: FUZZ_HOST,
        ..LoadOptions::default()
    }
}

/// The bytes as a file named `name`, read as a user's file would be.
fn as_file(name: &str, data: &[u8]) {
    let Some(dir) = scratch() else { return };
    let path = dir.join(name);
    if fs::write(&path, data).is_ok() {
        let _ = volume::load(&path.to_string_lossy(), &load_options());
    }
}

/// A single-file NIfTI-1 or NIfTI-2 (which one is the header's `sizeof_hdr`), gzipped where
/// the bytes begin as gzip does.
pub fn nifti(data: &[u8]) {
    match data.starts_with(&[0x1f, 0x8b]) {
        true => as_file("fuzz.nii.gz", data),
        false => as_file("fuzz.nii", data),
    }
}

/// A DICOM file (Part 10).
pub fn dicom(data: &[u8]) {
    as_file("fuzz.dcm", data);
}

/// A TIFF stack.
pub fn tiff(data: &[u8]) {
    as_file("fuzz.tif", data);
}

/// An OME-Zarr v3 store's metadata: the bytes up to the first NUL are the group's `zarr.json`,
/// the rest the first level's (`0/zarr.json`); no chunk is stored, so each reads as the fill
/// value. Read whole, and opened to stream (its statistics computed within the host limit).
pub fn ome_zarr(data: &[u8]) {
    let Some(dir) = scratch() else { return };
    let store = dir.join("fuzz.ome.zarr");
    let cut = data.iter().position(|&b| b == 0).unwrap_or(data.len());
    let (group, level) = (&data[..cut], data.get(cut + 1..).unwrap_or_default());
    let written = fs::create_dir_all(store.join("0"))
        .and_then(|_| fs::write(store.join("zarr.json"), group))
        .and_then(|_| fs::write(store.join("0/zarr.json"), level));
    if written.is_err() {
        return;
    }
    let spec = store.to_string_lossy();
    let _ = volume::load(&spec, &load_options());
    let options = crate::source::store::StoreOptions {
        host: crate::source::host::HostBudget {
            limit: FUZZ_HOST.max_bytes,
            cache: 16 << 20,
        },
        progress: Default::default(),
        http: Default::default(),
    };
    let _ = crate::source::store::StoreVolume::open(&spec, &options);
}

/// The target named `name`, for the corpus replay.
pub fn target(name: &str) -> Option<fn(&[u8])> {
    Some(match name {
        "nrrd" => nrrd,
        "raw" => raw,
        "scene" => scene,
        "tf" => tf,
        "script" => script,
        "metaimage" => metaimage,
        "tf_file" => tf_file,
        "nifti" => nifti,
        "dicom" => dicom,
        "tiff" => tiff,
        "ome_zarr" => ome_zarr,
        _ => return None,
    })
}
