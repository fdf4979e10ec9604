//! Raw volume files: headerless voxels whose layout the user states (`--dims`, `--type`). Pure CPU.

use super::input::open_regular;
use super::{decode_voxels, voxel_count, LoadOptions, ScalarType, Volume, VolumeError};
use std::io::Read;
use std::path::Path;

/// Reads a raw file. Its length must be exactly dims × type size: a shorter file is truncated, a
/// longer one means the stated layout is wrong, and either is an error before anything is decoded.
pub fn read(path: &Path, layout: &LoadOptions) -> Result<Volume, VolumeError> {
    let name = path.display().to_string();
    let (dims, ty, expected) = declared(&name, layout)?;
    let (mut file, length) = open_regular(path).map_err(|e| VolumeError::new(&name, e))?;
    check_length(&name, length, dims, ty, expected)?;
    let mut bytes = vec![0u8; expected];
    file.read_exact(&mut bytes)
        .map_err(|e| VolumeError::new(&name, format!("the file changed while it was read: {e}")))?;
    decode(name, &bytes, dims, ty, layout)
}

/// Reads raw voxels held in memory (the fuzz targets' entry) as `layout` states them.
pub fn read_bytes(name: &str, bytes: &[u8], layout: &LoadOptions) -> Result<Volume, VolumeError> {
    let (dims, ty, expected) = declared(name, layout)?;
    check_length(name, bytes.len() as u64, dims, ty, expected)?;
    decode(name.to_string(), bytes, dims, ty, layout)
}

/// The stated dims and type, and the bytes they need, within the host-memory limit.
fn declared(
    name: &str,
    layout: &LoadOptions,
) -> Result<([usize; 3], ScalarType, usize), VolumeError> {
    let (Some(dims), Some(ty)) = (layout.dims, layout.scalar_type) else {
        return Err(VolumeError::new(
            name,
            "not a known format by its name (.nrrd, .nhdr, .nii, .nii.gz, .hdr, .mhd, .mha, .tif, .dcm, .zarr, or a folder of DICOM or TIFF files) and not synthetic:, so it is read as raw, which needs --dims X,Y,Z and --type u8|u16|i16|f32",
        ));
    };
    let count = voxel_count(name, dims)?;
    let expected = count
        .checked_mul(ty.size())
        .ok_or_else(|| VolumeError::new(name, "size overflows"))?;
    layout
        .host
        .check(count, ty)
        .map_err(|e| VolumeError::new(name, e))?;
    Ok((dims, ty, expected))
}

fn check_length(
    name: &str,
    length: u64,
    dims: [usize; 3],
    ty: ScalarType,
    expected: usize,
) -> Result<(), VolumeError> {
    if length == expected as u64 {
        return Ok(());
    }
    let what = if length < expected as u64 {
        "truncated"
    } else {
        "larger than stated"
    };
    Err(VolumeError::new(
        name,
        format!(
            "{what}: {length} bytes, but {}×{}×{} {ty} needs {expected}",
            dims[0], dims[1], dims[2]
        ),
    ))
}

fn decode(
    name: String,
    bytes: &[u8],
    dims: [usize; 3],
    ty: ScalarType,
    layout: &LoadOptions,
) -> Result<Volume, VolumeError> {
    let data = decode_voxels(bytes, ty, layout.big_endian);
    Volume::new(name, dims, layout.spacing.unwrap_or([1.0; 3]), data, ty)
}
