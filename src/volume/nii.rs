//! NIfTI files (`.nii`, `.nii.gz`, `.hdr`/`.img` pairs; NIfTI-1 through the `nifti` crate,
//! NIfTI-2 through `nii2`'s header into the same fields, and ANALYZE 7.5 pairs through
//! `analyze`'s): the header
//! checked against the host-memory limit and the file's length before any voxel is read, one
//! frame of a 4D file streamed out, `scl_slope`/`scl_inter` applied, `pixdim` as spacing, and
//! the sform (else the qform) as the voxel axes' directions. Pure CPU.

use super::input::open_regular;
use super::{decode_voxels, voxel_count, Directions, LoadOptions, Provenance, ScalarType, Volume};
use super::{VolumeError, VoxelData};
use ::nifti::{NiftiHeader, NiftiType};
use std::io::Read;
use std::path::Path;

/// Reads frame `options.frame` (default 0) of a NIfTI-1 or NIfTI-2 file.
pub fn read(path: &Path, options: &LoadOptions) -> Result<Volume, VolumeError> {
    let name = path.display().to_string();
    let fail = |reason: String| VolumeError::new(&name, reason);
    let (_, length) = open_regular(path).map_err(&fail)?;
    let nifti2 = super::nii2::header(path).map_err(&fail)?;
    // ANALYZE is always a pair: a .nii without NIfTI's magic is a broken NIfTI, not ANALYZE.
    let pair = [".hdr", ".hdr.gz"]
        .iter()
        .any(|ext| name.to_ascii_lowercase().ends_with(ext));
    let analyze = match (&nifti2, pair) {
        (None, true) => super::analyze::header(path).map_err(&fail)?,
        _ => None,
    };
    let version = match (&nifti2, &analyze) {
        (Some(_), _) => "NIfTI-2",
        (_, Some(_)) => "ANALYZE 7.5",
        _ => "NIfTI-1",
    };
    let header = match nifti2.or(analyze) {
        Some(header) => header,
        None => {
            nifti1_fields(path).map_err(&fail)?;
            NiftiHeader::from_file(path).map_err(|e| {
                fail(format!(
                    "not a NIfTI-1 or NIfTI-2 header: {}",
                    crate_error(e)
                ))
            })?
        }
    };
    let layout = Layout::of(&header).map_err(&fail)?;
    let frame = options.frame.unwrap_or(0);
    if frame >= layout.frames {
        return Err(fail(format!(
            "--time {frame}: the file holds {} frame{} (0..={})",
            layout.frames,
            if layout.frames == 1 { "" } else { "s" },
            layout.frames - 1
        )));
    }
    let channel = super::chosen_channel(
        &name,
        options.channel,
        layout.channels,
        "dim[5] (components)",
    )
    .map_err(&fail)?;
    let count = voxel_count(&name, layout.dims)?;
    options.host.check(count, layout.ty).map_err(&fail)?;
    let frame_bytes = count * layout.ty.size();
    // An uncompressed single file must hold every frame it declares after vox_offset.
    let lower = name.to_ascii_lowercase();
    if lower.ends_with(".nii") {
        // Saturating: a header may declare any number of frames of any size.
        let volumes = (layout.frames as u64).saturating_mul(layout.channels as u64);
        let needed =
            (header.vox_offset as u64).saturating_add((frame_bytes as u64).saturating_mul(volumes));
        if length < needed {
            return Err(fail(format!(
                "truncated: the header declares {needed} bytes up to the last voxel, the file has {length}"
            )));
        }
    }
    // The voxels (after the header, or in a pair's .img) are streamed to the frame, the buffer
    // growing as bytes arrive: a file declaring more than it holds costs no more than it holds.
    let data = voxel_file(path).map_err(&fail)?;
    // Component u of frame t is 3D volume u·T + t (x fastest, then y, z, t, u).
    let volume_index = channel * layout.frames + frame;
    let raw = super::nii2::frame(&data, &header, volume_index, frame_bytes).map_err(&fail)?;
    let big_endian = header.endianness == ::nifti::Endianness::Big;
    let data = rescale(decode_voxels(&raw, layout.ty, big_endian), &header);
    let mut provenance = Provenance {
        format: version.into(),
        frames: (layout.frames > 1).then_some((frame, layout.frames)),
        channels: (layout.channels > 1).then_some((channel, layout.channels)),
        directions: directions(&header),
        origin: origin(&header),
        ..Provenance::default()
    };
    if let Some((slope, inter)) = scaling(&header) {
        provenance
            .details
            .push(("rescale".into(), format!("value × {slope} + {inter}")));
    }
    if version == "ANALYZE 7.5" {
        provenance.details.push((
            "orientation".into(),
            "ANALYZE 7.5 states none: read in data order, as ITK reads it (--orientation has nothing to apply)".into(),
        ));
    }
    let ty = if scaling(&header).is_some() {
        ScalarType::F32
    } else {
        layout.ty
    };
    Ok(Volume::new(&name, layout.dims, layout.spacing, data, ty)?.with_provenance(provenance))
}

/// Where a file's voxels are: after its header, or for a `.hdr` (`.hdr.gz`) in the `.img`
/// (`.img.gz`) beside it, which must exist.
fn voxel_file(path: &Path) -> Result<std::path::PathBuf, String> {
    let name = path.to_string_lossy();
    let lower = name.to_ascii_lowercase();
    let stem = match () {
        _ if lower.ends_with(".hdr") => &name[..name.len() - 4],
        _ if lower.ends_with(".hdr.gz") => &name[..name.len() - 7],
        _ => return Ok(path.to_path_buf()),
    };
    let upper = name.ends_with(".HDR") || name.ends_with(".HDR.GZ");
    let candidates = match upper {
        true => [".IMG", ".IMG.GZ"],
        false => [".img", ".img.gz"],
    };
    candidates
        .iter()
        .map(|ext| std::path::PathBuf::from(format!("{stem}{ext}")))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            format!(
                "a header without its voxels: {} is missing",
                super::input::quote(&format!("{stem}{}", candidates[0]))
            )
        })
}

/// The `nifti` crate's error as a user reads it: its I/O errors (a truncated or corrupt gzip
/// stream) by what went wrong, not as a debug dump.
fn crate_error(e: ::nifti::NiftiError) -> String {
    match e {
        ::nifti::NiftiError::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            "the data ends before the header says it does (truncated)".into()
        }
        ::nifti::NiftiError::Io(io) => format!("the data could not be read ({io})"),
        ::nifti::NiftiError::MissingVolumeFile(io) => {
            format!("its voxel file (.img) could not be opened: {io}")
        }
        other => other.to_string(),
    }
}

/// A NIfTI-1 header's `sizeof_hdr` and `dim` as the file stores them, checked before the crate
/// parses it (the crate guesses the byte order from `dim[0]`, so a bad rank would be reported
/// byte-swapped): the byte order is the one in which `sizeof_hdr` is 348.
fn nifti1_fields(path: &Path) -> Result<(), String> {
    let mut bytes = [0u8; 348];
    super::nii2::open(path)?
        .read_exact(&mut bytes)
        .map_err(|_| "shorter than a NIfTI-1 header (348 bytes)".to_string())?;
    let i32_at = |big: bool| {
        let b: [u8; 4] = bytes[0..4].try_into().expect("4 bytes");
        if big {
            i32::from_be_bytes(b)
        } else {
            i32::from_le_bytes(b)
        }
    };
    let big = match (i32_at(false), i32_at(true)) {
        (348, _) => false,
        (_, 348) => true,
        (stored, _) => {
            return Err(format!(
                "sizeof_hdr = {stored}: not a NIfTI-1 or NIfTI-2 header (NIfTI-1 says 348)"
            ))
        }
    };
    let dim = |a: usize| {
        let b = [bytes[40 + 2 * a], bytes[41 + 2 * a]];
        if big {
            i16::from_be_bytes(b)
        } else {
            i16::from_le_bytes(b)
        }
    };
    let rank = dim(0);
    if !(1..=7).contains(&rank) {
        return Err(format!("dim[0] = {rank}: a rank in 1..=7"));
    }
    for a in 1..=rank as usize {
        if dim(a) < 1 {
            return Err(format!("dim[{a}] = {}: a size below 1", dim(a)));
        }
    }
    Ok(())
}

/// What the header declares about the voxels.
struct Layout {
    dims: [usize; 3],
    frames: usize,
    /// dim[5]: the components of a vector (or other) per-voxel value, read one at a time as
    /// channels; each is a whole series of frames.
    channels: usize,
    spacing: [f64; 3],
    ty: ScalarType,
}

impl Layout {
    fn of(header: &NiftiHeader) -> Result<Layout, String> {
        let rank = header.dim[0] as usize;
        if !(1..=7).contains(&rank) {
            return Err(format!("dim[0] = {rank}: a rank in 1..=7"));
        }
        let size = |a: usize| {
            if a <= rank {
                header.dim[a].max(1) as usize
            } else {
                1
            }
        };
        if let Some(a) = (6..=rank).find(|&a| size(a) > 1) {
            return Err(format!(
                "dim[{a}] = {}: 3D volumes, 4D series and 5D components (channels) are read",
                size(a)
            ));
        }
        // pixdim is f32: read as the decimal it prints as (0.8, not 0.800000011920929).
        let spacing = [1, 2, 3].map(|a| {
            let s: f64 = header.pixdim[a].abs().to_string().parse().unwrap_or(0.0);
            if a <= rank && s > 0.0 {
                s
            } else {
                1.0
            }
        });
        let datatype = header
            .data_type()
            .map_err(|_| format!("datatype {} is not a NIfTI datatype", header.datatype))?;
        let ty = match datatype {
            NiftiType::Uint8 => ScalarType::U8,
            NiftiType::Int8 => ScalarType::I8,
            NiftiType::Uint16 => ScalarType::U16,
            NiftiType::Int16 => ScalarType::I16,
            NiftiType::Uint32 => ScalarType::U32,
            NiftiType::Int32 => ScalarType::I32,
            NiftiType::Float32 => ScalarType::F32,
            NiftiType::Float64 => ScalarType::F64,
            other => {
                return Err(format!(
                    "datatype {other:?} ({}) holds no scalar volume volslice reads (u8, i8, u16, i16, u32, i32, f32, f64)",
                    header.datatype
                ))
            }
        };
        Ok(Layout {
            dims: [size(1), size(2), size(3)],
            frames: size(4),
            channels: size(5),
            spacing,
            ty,
        })
    }
}

/// (slope, intercept) where the header asks for a rescale: slope 0 means none (the standard's
/// rule), and 1 × v + 0 changes nothing.
fn scaling(header: &NiftiHeader) -> Option<(f32, f32)> {
    let (slope, inter) = (header.scl_slope, header.scl_inter);
    let none = slope == 0.0 || !slope.is_finite() || (slope == 1.0 && inter == 0.0);
    (!none).then_some((slope, if inter.is_finite() { inter } else { 0.0 }))
}

fn rescale(data: VoxelData, header: &NiftiHeader) -> VoxelData {
    match scaling(header) {
        None => data,
        Some((slope, inter)) => VoxelData::F32(
            (0..data.len())
                .map(|i| data.get(i) * slope + inter)
                .collect(),
        ),
    }
}

/// Voxel (0, 0, 0)'s centre in RAS millimetres, from the same transform `directions` takes.
fn origin(header: &NiftiHeader) -> Option<[f64; 3]> {
    let origin = if header.sform_code > 0 {
        [header.srow_x[3], header.srow_y[3], header.srow_z[3]]
    } else if header.qform_code > 0 {
        [header.quatern_x, header.quatern_y, header.quatern_z]
    } else {
        return None;
    };
    let origin = origin.map(|c| c as f64);
    origin.iter().all(|c| c.is_finite()).then_some(origin)
}

/// The voxel axes' RAS directions: the sform where its code is set, else the qform, else none
/// (an ANALYZE-style file says nothing about the patient).
fn directions(header: &NiftiHeader) -> Option<Directions> {
    if header.sform_code > 0 {
        let rows = [header.srow_x, header.srow_y, header.srow_z];
        return Some(Directions([0, 1, 2].map(|a| rows.map(|row| row[a] as f64))));
    }
    if header.qform_code > 0 {
        let (b, c, d) = (
            header.quatern_b as f64,
            header.quatern_c as f64,
            header.quatern_d as f64,
        );
        let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
        let qfac = if header.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let r = [
            [
                a * a + b * b - c * c - d * d,
                2.0 * (b * c - a * d),
                2.0 * (b * d + a * c),
            ],
            [
                2.0 * (b * c + a * d),
                a * a + c * c - b * b - d * d,
                2.0 * (c * d - a * b),
            ],
            [
                2.0 * (b * d - a * c),
                2.0 * (c * d + a * b),
                a * a + d * d - c * c - b * b,
            ],
        ];
        // Column a of R is voxel axis a's direction; qfac reverses k.
        let column = |axis: usize, sign: f64| [0, 1, 2].map(|row| r[row][axis] * sign);
        return Some(Directions([
            column(0, 1.0),
            column(1, 1.0),
            column(2, qfac),
        ]));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rodrigues' rotation of `theta` about the unit axis `u`: R = cos θ I + sin θ [u]× +
    /// (1 − cos θ) u uᵀ, a formula of its own beside the quaternion's.
    fn rotation(theta: f64, u: [f64; 3]) -> [[f64; 3]; 3] {
        let (s, c) = theta.sin_cos();
        let cross = [[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]];
        std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let identity = if i == j { c } else { 0.0 };
                identity + s * cross[i][j] + (1.0 - c) * u[i] * u[j]
            })
        })
    }

    #[test]
    fn a_qform_is_its_quaternions_rotation_with_qfac_on_the_third_axis() {
        // 50° about (1, 2, 2)/3: (a, b, c, d) = (cos 25°, u sin 25°), every component non-zero.
        let (theta, u) = (50f64.to_radians(), [1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0]);
        let half = (theta / 2.0).sin();
        let r = rotation(theta, u);
        // pixdim[0] is qfac: −1 reverses k; 0 and 1 keep it (0 is read as 1).
        for (qfac, k_sign) in [(-1.0, -1.0), (0.0, 1.0), (1.0, 1.0)] {
            let mut header = NiftiHeader {
                qform_code: 1,
                sform_code: 0,
                quatern_b: (u[0] * half) as f32,
                quatern_c: (u[1] * half) as f32,
                quatern_d: (u[2] * half) as f32,
                ..NiftiHeader::default()
            };
            header.pixdim[0] = qfac;
            let Directions(d) = directions(&header).expect("a qform");
            for axis in 0..3 {
                let sign = if axis == 2 { k_sign } else { 1.0 };
                for row in 0..3 {
                    let expected = sign * r[row][axis];
                    assert!(
                        (d[axis][row] - expected).abs() < 1e-5,
                        "qfac {qfac}: axis {axis} row {row}: {} against {expected}",
                        d[axis][row]
                    );
                }
            }
        }
    }

    #[test]
    fn the_sform_wins_over_the_qform_and_neither_gives_none() {
        let mut header = NiftiHeader {
            qform_code: 1,
            sform_code: 2,
            srow_x: [0.0, 2.0, 0.0, 5.0],
            srow_y: [-3.0, 0.0, 0.0, 6.0],
            srow_z: [0.0, 0.0, 4.0, 7.0],
            ..NiftiHeader::default()
        };
        let Directions(d) = directions(&header).expect("an sform");
        // Column a of the affine is voxel axis a's step.
        assert_eq!(d, [[0.0, -3.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 4.0]]);
        header.sform_code = 0;
        header.qform_code = 0;
        assert_eq!(directions(&header), None);
    }
}
