//! ANALYZE 7.5 headers (the Mayo Clinic's `.hdr` of an `.hdr`/`.img` pair: NIfTI-1's 348
//! bytes and field offsets, without its magic and without any orientation), which the `nifti`
//! crate refuses: parsed at their fixed offsets into the crate's `NiftiHeader` with no
//! transform (qform and sform codes 0), so that the NIfTI reader's layout reads them, in data
//! order, as ITK does. Pure CPU.

use super::nii2::Field;
use ::nifti::{Endianness, NiftiHeader};
use std::io::Read;
use std::path::Path;

const SIZE: usize = 348;

/// The header, if `path` holds an ANALYZE 7.5 one: 348 bytes in either byte order, and no
/// NIfTI-1 magic ("n+1\0" or "ni1\0") at byte 344 (`None`: it is something else).
pub fn header(path: &Path) -> Result<Option<NiftiHeader>, String> {
    let mut bytes = vec![0u8; SIZE];
    if super::nii2::open(path)?.read_exact(&mut bytes).is_err() {
        return Ok(None);
    }
    if matches!(&bytes[344..348], b"n+1\0" | b"ni1\0") {
        return Ok(None);
    }
    let size = |b: [u8; 4]| (i32::from_le_bytes(b), i32::from_be_bytes(b));
    let endianness = match size(bytes[0..4].try_into().expect("4 bytes")) {
        (348, _) => Endianness::Little,
        (_, 348) => Endianness::Big,
        _ => return Ok(None),
    };
    let field = Field {
        bytes: &bytes,
        big: endianness == Endianness::Big,
    };
    let mut h = NiftiHeader {
        sizeof_hdr: SIZE as i32,
        endianness,
        datatype: field.i16(70),
        bitpix: field.i16(72),
        vox_offset: field.f32(108),
        // ANALYZE has no scaling of its own (SPM's use of funused1 is not the format's).
        scl_slope: 0.0,
        scl_inter: 0.0,
        qform_code: 0,
        sform_code: 0,
        ..NiftiHeader::default()
    };
    let rank = field.i16(40);
    if !(1..=7).contains(&rank) {
        return Err(format!(
            "ANALYZE 7.5 header: dim[0] = {rank}: a rank in 1..=7"
        ));
    }
    for a in 0..8 {
        let d = field.i16(40 + 2 * a);
        h.dim[a] = match a as i16 <= rank {
            true if d < 1 => {
                return Err(format!(
                    "ANALYZE 7.5 header: dim[{a}] = {d}: a size below 1"
                ))
            }
            true => d as u16,
            // Sizes past the rank are ignored, whatever they hold.
            false => d.clamp(0, 1) as u16,
        };
        h.pixdim[a] = field.f32(76 + 4 * a);
    }
    if !(0.0..=(1 << 24) as f32).contains(&h.vox_offset) {
        return Err(format!(
            "ANALYZE 7.5 header: vox_offset {}: not an offset into the .img",
            h.vox_offset
        ));
    }
    Ok(Some(h))
}
