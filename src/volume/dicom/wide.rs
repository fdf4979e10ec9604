//! Pixel data of 32 bits a sample, which dicom-pixeldata does not decode (it takes 1, 8 and 16):
//! the RT Dose that treatment-planning systems write. Native little-endian data, and
//! RLE Lossless (PS3.5 Annex G: a frame's fragment holds one PackBits segment a byte of the
//! sample, most significant first), a frame at a time. Native big endian, retired since 2004,
//! is refused. Pure CPU.

use super::header::Plane;
use dicom_core::value::Value;
use dicom_object::InMemDicomObject;

const BIG_ENDIAN: &str = "1.2.840.10008.1.2.2";
const RLE_LOSSLESS: &str = "1.2.840.10008.1.2.5";

/// Frame `frame`'s samples, read as stored (unsigned or signed by PixelRepresentation),
/// before any rescale.
pub fn frame_values(
    object: &InMemDicomObject,
    plane: &Plane,
    frame: u32,
    frames: u32,
) -> Result<Vec<f64>, String> {
    let pixels = (plane.rows as usize) * (plane.columns as usize);
    let element = object
        .get(dicom_dictionary_std::tags::PIXEL_DATA)
        .ok_or("no PixelData")?;
    let bytes = match (element.value(), plane.transfer_syntax.as_str()) {
        (Value::PixelSequence(sequence), RLE_LOSSLESS) => {
            let fragments = sequence.fragments();
            if fragments.len() != frames as usize {
                return Err(format!(
                    "RLE Lossless pixel data of {frames} frames in {} fragments: one a frame is read",
                    fragments.len()
                ));
            }
            rle_frame(&fragments[frame as usize], pixels)?
        }
        (Value::Primitive(_), ts) if ts != BIG_ENDIAN && super::header::is_native(ts) => {
            let all = element.to_bytes().map_err(|e| e.to_string())?;
            let start = frame as usize * pixels * 4;
            let mut bytes = all
                .get(start..start + pixels * 4)
                .ok_or_else(|| {
                    format!(
                        "PixelData holds {} bytes, short of frame {frame}'s {} × 4",
                        all.len(),
                        pixels
                    )
                })?
                .to_vec();
            // Stored least significant byte first; assembled below most significant first.
            bytes.chunks_exact_mut(4).for_each(|b| b.reverse());
            bytes
        }
        (_, ts) => {
            return Err(format!(
                "32 bits a sample in transfer syntax {ts}: only native little endian and RLE Lossless are read"
            ))
        }
    };
    // `bytes` holds each sample most significant byte first.
    Ok(bytes
        .chunks_exact(4)
        .map(|b| {
            let word = [b[0], b[1], b[2], b[3]];
            match plane.signed {
                true => i32::from_be_bytes(word) as f64,
                false => u32::from_be_bytes(word) as f64,
            }
        })
        .collect())
}

/// One RLE Lossless frame of `pixels` 32-bit samples, decoded to 4 bytes a sample, most
/// significant first: a 64-byte header (the segment count, then up to 15 offsets), then one
/// PackBits segment a byte plane.
fn rle_frame(fragment: &[u8], pixels: usize) -> Result<Vec<u8>, String> {
    let word = |i: usize| -> Option<usize> {
        let b = fragment.get(i * 4..i * 4 + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let segments = word(0).ok_or("an RLE fragment shorter than its header")?;
    if segments != 4 {
        return Err(format!(
            "an RLE frame of {segments} segments, 4 expected for one 32-bit sample a pixel"
        ));
    }
    let mut out = vec![0u8; pixels * 4];
    for s in 0..4 {
        let start = word(1 + s).expect("inside the 64-byte header");
        let end = match s {
            3 => fragment.len(),
            _ => word(2 + s).expect("inside the 64-byte header"),
        };
        let segment = fragment
            .get(start..end.max(start))
            .ok_or_else(|| format!("RLE segment {s} at {start}..{end} lies past the fragment"))?;
        let plane = packbits(segment, pixels).map_err(|e| format!("RLE segment {s}: {e}"))?;
        for (p, byte) in plane.into_iter().enumerate() {
            out[p * 4 + s] = byte;
        }
    }
    Ok(out)
}

/// A PackBits segment decoded to `len` bytes: a control byte n in 0..=127 copies n + 1
/// literal bytes, −1..=−127 repeats the next byte 1 − n times, −128 is skipped. A segment may
/// end with a padding byte past `len`.
fn packbits(segment: &[u8], len: usize) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(len);
    let mut i = 0;
    while out.len() < len && i < segment.len() {
        let n = segment[i] as i8;
        i += 1;
        match n {
            0..=127 => {
                let run = segment
                    .get(i..i + n as usize + 1)
                    .ok_or("a literal run past the segment's end")?;
                out.extend_from_slice(run);
                i += run.len();
            }
            -127..=-1 => {
                let byte = *segment.get(i).ok_or("a repeat past the segment's end")?;
                out.extend(std::iter::repeat_n(byte, 1 + (-n) as usize));
                i += 1;
            }
            -128 => {}
        }
    }
    if out.len() < len {
        return Err(format!("{} bytes decoded, {len} expected", out.len()));
    }
    out.truncate(len);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::packbits;

    #[test]
    fn packbits_copies_literals_and_repeats_runs() {
        // PS3.5 G.3.1's example: literal [1, 2], then 0x55 three times, then -128 skipped.
        let segment = [1u8, 1, 2, (-2i8) as u8, 0x55, 0x80, 0, 7];
        assert_eq!(
            packbits(&segment, 6).unwrap(),
            vec![1, 2, 0x55, 0x55, 0x55, 7]
        );
        assert!(packbits(&segment, 7).is_err(), "short of the length asked");
        assert!(
            packbits(&[5, 1, 2], 6).is_err(),
            "a literal run past the end"
        );
    }
}
