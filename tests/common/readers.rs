//! What the reader tests share: a fixture's path, and a file's volume checked against the NRRD
//! of what it must read as (dims, spacing, range, held type and the voxels' hash).

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use volslice::volume::{self, LoadOptions, Volume, VolumeError};

pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

pub fn load_with(path: &Path, options: &LoadOptions) -> Result<Volume, VolumeError> {
    volume::load(path.to_str().unwrap(), options)
}

pub fn load(name: &str) -> Volume {
    load_with(&fixture(name), &LoadOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

pub fn hash(volume: &Volume) -> String {
    Sha256::digest(volume.le_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The file reads as exactly the NRRD's voxels.
pub fn assert_same(file: &Volume, nrrd: &Volume) {
    let what = file.label();
    assert_eq!(file.dims(), nrrd.dims(), "{what}: dims");
    for (a, b) in file.spacing().iter().zip(nrrd.spacing()) {
        assert!(
            (a - b).abs() < 1e-9,
            "{what}: spacing {:?} vs {:?}",
            file.spacing(),
            nrrd.spacing()
        );
    }
    assert_eq!(file.value_range(), nrrd.value_range(), "{what}: range");
    assert_eq!(
        file.data().bytes_per_voxel(),
        nrrd.data().bytes_per_voxel(),
        "{what}: held type"
    );
    assert_eq!(hash(file), hash(nrrd), "{what}: voxels");
}
