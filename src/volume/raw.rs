//! Raw volume files: headerless voxels whose layout the user states (`--dims`, `--type`). Pure CPU.

use super::{decode_voxels, voxel_count, RawLayout, Volume, VolumeError};
use std::path::Path;

/// Reads a raw file. Its length must be exactly dims × type size: a shorter file is truncated, a
/// longer one means the stated layout is wrong, and either is an error before anything is decoded.
pub fn read(path: &Path, layout: &RawLayout) -> Result<Volume, VolumeError> {
    let name = path.display().to_string();
    let (Some(dims), Some(ty)) = (layout.dims, layout.scalar_type) else {
        return Err(VolumeError::new(
            name,
            "not NRRD (.nrrd/.nhdr) and not synthetic:, so it is read as raw, which needs --dims X,Y,Z and --type u8|u16|i16|f32",
        ));
    };
    let count = voxel_count(&name, dims)?;
    let expected = count
        .checked_mul(ty.size())
        .ok_or_else(|| VolumeError::new(&name, "size overflows"))?;
    let meta = std::fs::metadata(path).map_err(|e| VolumeError::new(&name, e.to_string()))?;
    if meta.len() != expected as u64 {
        let what = if meta.len() < expected as u64 {
            "truncated"
        } else {
            "larger than stated"
        };
        return Err(VolumeError::new(
            name,
            format!(
                "{what}: {} bytes, but {}×{}×{} {ty} needs {expected}",
                meta.len(),
                dims[0],
                dims[1],
                dims[2]
            ),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| VolumeError::new(&name, e.to_string()))?;
    if bytes.len() != expected {
        return Err(VolumeError::new(name, "file changed while it was read"));
    }
    let data = decode_voxels(&bytes, ty, layout.big_endian);
    Volume::new(name, dims, layout.spacing.unwrap_or([1.0; 3]), data, ty)
}
