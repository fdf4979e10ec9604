//! Raw volume files: headerless voxels whose layout the user states (`--dims`, `--type`). Pure CPU.

use super::input::open_regular;
use super::{decode_voxels, voxel_count, LoadOptions, Volume, VolumeError};
use std::io::Read;
use std::path::Path;

/// Reads a raw file. Its length must be exactly dims × type size: a shorter file is truncated, a
/// longer one means the stated layout is wrong, and either is an error before anything is decoded.
pub fn read(path: &Path, layout: &LoadOptions) -> Result<Volume, VolumeError> {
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
    layout
        .host
        .check(count, ty)
        .map_err(|e| VolumeError::new(&name, e))?;
    let (mut file, length) = open_regular(path).map_err(|e| VolumeError::new(&name, e))?;
    if length != expected as u64 {
        let what = if length < expected as u64 {
            "truncated"
        } else {
            "larger than stated"
        };
        return Err(VolumeError::new(
            name,
            format!(
                "{what}: {length} bytes, but {}×{}×{} {ty} needs {expected}",
                dims[0], dims[1], dims[2]
            ),
        ));
    }
    let mut bytes = vec![0u8; expected];
    file.read_exact(&mut bytes)
        .map_err(|e| VolumeError::new(&name, format!("the file changed while it was read: {e}")))?;
    let data = decode_voxels(&bytes, ty, layout.big_endian);
    Volume::new(name, dims, layout.spacing.unwrap_or([1.0; 3]), data, ty)
}
