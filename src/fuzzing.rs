//! The parsers' entry points for the fuzz targets (fuzz/) and for the stable test that replays
//! their corpus (tests/fuzz_corpus.rs): each takes arbitrary bytes and must return, whatever
//! they hold. Results are dropped; only panics, hangs and allocations matter. It calls the
//! readers, the scene and TF parsers, and the viewer's script parser (which lives with the
//! viewer), and nothing of the GPU path.

use crate::volume::{self, HostLimits, LoadOptions, ScalarType};
use std::path::Path;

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
        _ => return None,
    })
}
