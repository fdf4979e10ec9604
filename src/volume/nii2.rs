//! NIfTI-2 headers (540 bytes: 64-bit dims and offsets, f64 pixdim and transforms), which the
//! `nifti` crate does not read: parsed here at their fixed offsets into the crate's
//! `NiftiHeader` (every value volslice uses fits its narrower fields, and one too large is
//! refused), so that layout, rescale and orientation are the NIfTI-1 reader's; and one frame's
//! voxels read at `vox_offset`, gzip or not. Pure CPU.

use super::input::{read_growing, Grown};
use ::nifti::{Endianness, NiftiHeader};
use flate2::read::MultiGzDecoder;
use std::io::{BufReader, Read};
use std::path::Path;

/// NIfTI-2's header size, and its magic: "n+2\0" for a single file, "ni2\0" for a
/// `.hdr`/`.img` pair, then "\r\n\x1a\n".
const SIZE: usize = 540;
const MAGIC: [u8; 8] = *b"n+2\0\r\n\x1a\n";
const PAIR_MAGIC: [u8; 8] = *b"ni2\0\r\n\x1a\n";

/// The decompressed stream of `path` (gzip by its magic bytes).
pub(super) fn open(path: &Path) -> Result<Box<dyn Read>, String> {
    let mut file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut magic = [0u8; 2];
    let gz = file.read_exact(&mut magic).is_ok() && magic == [0x1f, 0x8b];
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    Ok(match gz {
        true => Box::new(MultiGzDecoder::new(BufReader::new(file))),
        false => Box::new(BufReader::new(file)),
    })
}

/// The header, if `path` holds a NIfTI-2 one (`None`: it is something else, e.g. NIfTI-1).
pub fn header(path: &Path) -> Result<Option<NiftiHeader>, String> {
    let mut bytes = vec![0u8; SIZE];
    if open(path)?.read_exact(&mut bytes).is_err() {
        return Ok(None);
    }
    let magic = &bytes[4..12];
    if magic != MAGIC && magic != PAIR_MAGIC {
        return Ok(None);
    }
    let endianness = match (
        i32::from_le_bytes(bytes[0..4].try_into().expect("4 bytes")),
        i32::from_be_bytes(bytes[0..4].try_into().expect("4 bytes")),
    ) {
        (540, _) => Endianness::Little,
        (_, 540) => Endianness::Big,
        _ => return Ok(None),
    };
    let field = Field {
        bytes: &bytes,
        big: endianness == Endianness::Big,
    };
    let mut h = NiftiHeader {
        sizeof_hdr: 540,
        endianness,
        datatype: field.i16(12),
        bitpix: field.i16(14),
        ..NiftiHeader::default()
    };
    let rank = field.i64(16);
    if !(1..=7).contains(&rank) {
        return Err(format!("dim[0] = {rank}: a rank in 1..=7"));
    }
    for a in 0..8 {
        let d = field.i64(16 + 8 * a);
        // Sizes past the rank are ignored, whatever they hold.
        h.dim[a] = match a as i64 <= rank {
            true if d < 1 => return Err(format!("dim[{a}] = {d}: a size below 1")),
            true => u16::try_from(d)
                .map_err(|_| format!("dim[{a}] = {d}: past what volslice reads (65535)"))?,
            false => d.clamp(0, 1) as u16,
        };
        h.pixdim[a] = field.f64(104 + 8 * a) as f32;
    }
    h.vox_offset = field.i64(168) as f32;
    if !(0..=1 << 24).contains(&field.i64(168)) {
        return Err(format!(
            "vox_offset {}: not a header's length",
            field.i64(168)
        ));
    }
    h.scl_slope = field.f64(176) as f32;
    h.scl_inter = field.f64(184) as f32;
    h.qform_code = field.i32(344) as i16;
    h.sform_code = field.i32(348) as i16;
    h.quatern_b = field.f64(352) as f32;
    h.quatern_c = field.f64(360) as f32;
    h.quatern_d = field.f64(368) as f32;
    for (k, row) in [&mut h.srow_x, &mut h.srow_y, &mut h.srow_z]
        .into_iter()
        .enumerate()
    {
        for (c, value) in row.iter_mut().enumerate() {
            *value = field.f64(400 + 32 * k + 8 * c) as f32;
        }
    }
    Ok(Some(h))
}

/// Frame `frame` of `frame_bytes` bytes of a single-file NIfTI-1 or NIfTI-2 (gzip or not), read
/// after the header's `vox_offset`: the buffer grows as the bytes arrive, so a file declaring
/// more than it holds is refused as truncated before it costs what it declared.
pub fn frame(
    path: &Path,
    header: &NiftiHeader,
    frame: usize,
    frame_bytes: usize,
) -> Result<Vec<u8>, String> {
    let mut stream = open(path)?;
    let skip = header.vox_offset as u64 + (frame * frame_bytes) as u64;
    let skipped = std::io::copy(&mut stream.by_ref().take(skip), &mut std::io::sink())
        .map_err(|e| e.to_string())?;
    let mut bytes = read_growing(stream, frame_bytes).map_err(|e| match e {
        Grown::Stream(e) => format!("the compressed data is corrupt or cut short: {e}"),
        memory => memory.to_string(),
    })?;
    bytes.truncate(frame_bytes);
    if skipped < skip || bytes.len() < frame_bytes {
        return Err(format!(
            "truncated: frame {frame} needs bytes {skip}..{}, the data ends first",
            skip + frame_bytes as u64
        ));
    }
    Ok(bytes)
}

/// Fixed-offset fields of a header in its byte order.
pub(super) struct Field<'a> {
    pub bytes: &'a [u8],
    pub big: bool,
}

impl Field<'_> {
    fn take<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut b: [u8; N] = self.bytes[at..at + N]
            .try_into()
            .expect("inside the header");
        if self.big {
            b.reverse();
        }
        b
    }
    pub fn i16(&self, at: usize) -> i16 {
        i16::from_le_bytes(self.take(at))
    }
    pub fn f32(&self, at: usize) -> f32 {
        f32::from_le_bytes(self.take(at))
    }
    fn i32(&self, at: usize) -> i32 {
        i32::from_le_bytes(self.take(at))
    }
    fn i64(&self, at: usize) -> i64 {
        i64::from_le_bytes(self.take(at))
    }
    fn f64(&self, at: usize) -> f64 {
        f64::from_le_bytes(self.take(at))
    }
}
