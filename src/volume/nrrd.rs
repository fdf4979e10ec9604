//! NRRD reader (attached `.nrrd` and detached `.nhdr`; raw and gzip; either endianness). Pure CPU.
//!
//! No crate on crates.io reads NRRD, so this is the small part of the format a scalar volume
//! needs: `type`, `dimension: 3`, `sizes`, `spacings` or `space directions`, `endian`,
//! `encoding`, `data file`, `line skip`, `byte skip`. Everything else is read and ignored
//! (`kinds`, `space`, `space origin`, comments, `key:=value`). Sizes are checked against the
//! data before the voxels are decoded, and a gzip stream is never read past the size its header
//! promises, so a corrupt header cannot trigger a giant allocation.

use super::{decode_voxels, voxel_count, ScalarType, Volume, VolumeError};
use std::io::Read;
use std::path::{Path, PathBuf};

#[derive(Debug)]
struct Header {
    scalar_type: ScalarType,
    dims: [usize; 3],
    spacing: [f64; 3],
    big_endian: Option<bool>,
    gzip: bool,
    data_file: Option<PathBuf>,
    line_skip: usize,
    byte_skip: i64,
}

/// Reads an NRRD file; a `.nhdr` (or any header with `data file:`) reads its detached data.
pub fn read(path: &Path) -> Result<Volume, VolumeError> {
    let name = path.display().to_string();
    let err = |reason: String| VolumeError::new(&name, reason);
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    let (header_text, data_offset) = split_header(&bytes)
        .ok_or_else(|| err("not an NRRD file: it does not start with the magic NRRD000N".into()))?;
    let header = parse_header(header_text, path).map_err(err)?;

    let count = voxel_count(&name, header.dims)?;
    let expected = count
        .checked_mul(header.scalar_type.size())
        .ok_or_else(|| err("size overflows".into()))?;
    if header.scalar_type.size() > 1 && header.big_endian.is_none() {
        return Err(err(format!(
            "'endian:' is required for type {}",
            header.scalar_type
        )));
    }

    let (payload, payload_name): (std::borrow::Cow<[u8]>, String) = match &header.data_file {
        None => (bytes[data_offset..].into(), name.clone()),
        Some(file) => {
            let detached = file.display().to_string();
            let data = std::fs::read(file)
                .map_err(|e| err(format!("detached data file {detached} cannot be read: {e}")))?;
            (data.into(), detached)
        }
    };
    let payload = skip_lines(&payload, header.line_skip)
        .ok_or_else(|| VolumeError::new(&payload_name, "fewer lines than 'line skip'"))?;

    let voxels = if header.gzip {
        // As teem reads it: with gzip, 'byte skip' counts bytes of the decompressed stream.
        let skipped = usize::try_from(header.byte_skip).map_err(|_| {
            VolumeError::new(
                &payload_name,
                format!(
                    "'byte skip: {}' with gzip: only raw data may count from its end",
                    header.byte_skip
                ),
            )
        })?;
        let wanted = expected
            .checked_add(skipped)
            .ok_or_else(|| VolumeError::new(&payload_name, "'byte skip' overflows"))?;
        let mut decoded = Vec::new();
        flate2::read::MultiGzDecoder::new(&payload[..])
            .take(wanted as u64 + 1)
            .read_to_end(&mut decoded)
            .map_err(|e| VolumeError::new(&payload_name, format!("corrupt gzip data: {e}")))?;
        if decoded.len() < skipped {
            return Err(VolumeError::new(
                &payload_name,
                format!(
                    "the gzip stream decodes to {} bytes, fewer than 'byte skip: {skipped}'",
                    decoded.len()
                ),
            ));
        }
        decoded.drain(..skipped);
        check_length(
            &payload_name,
            decoded.len(),
            expected,
            "gzip stream decodes to",
        )?;
        decoded
    } else {
        let start = if header.byte_skip < 0 {
            payload.len().saturating_sub(expected)
        } else {
            usize::try_from(header.byte_skip).unwrap_or(usize::MAX)
        };
        let data = payload.get(start..).unwrap_or(&[]);
        check_length(&payload_name, data.len(), expected, "raw data holds")?;
        data.to_vec()
    };
    let data = decode_voxels(
        &voxels,
        header.scalar_type,
        header.big_endian.unwrap_or(false),
    );
    Volume::new(name, header.dims, header.spacing, data, header.scalar_type)
}

fn check_length(source: &str, got: usize, expected: usize, what: &str) -> Result<(), VolumeError> {
    use std::cmp::Ordering;
    match got.cmp(&expected) {
        Ordering::Equal => Ok(()),
        Ordering::Less => Err(VolumeError::new(
            source,
            format!("truncated: {what} {got} bytes, the header's sizes and type need {expected}"),
        )),
        Ordering::Greater => Err(VolumeError::new(
            source,
            format!("{what} more than the {expected} bytes the header's sizes and type need"),
        )),
    }
}

/// Splits at the first blank line; the header is the text before it. A detached header may end
/// at the end of the file.
fn split_header(bytes: &[u8]) -> Option<(&str, usize)> {
    if !bytes.starts_with(b"NRRD000") {
        return None;
    }
    let mut line_start = 0;
    let mut end = None;
    for (i, &b) in bytes.iter().enumerate() {
        if b == b'\n' {
            let line = &bytes[line_start..i];
            if line.is_empty() || line == b"\r" {
                end = Some((line_start, i + 1));
                break;
            }
            line_start = i + 1;
        }
    }
    let (header_end, data_start) = end.unwrap_or((bytes.len(), bytes.len()));
    let text = std::str::from_utf8(&bytes[..header_end]).ok()?;
    Some((text, data_start))
}

fn skip_lines(data: &[u8], lines: usize) -> Option<&[u8]> {
    let mut rest = data;
    for _ in 0..lines {
        let newline = rest.iter().position(|&b| b == b'\n')?;
        rest = &rest[newline + 1..];
    }
    Some(rest)
}

fn parse_type(value: &str) -> Result<ScalarType, String> {
    Ok(match value {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => ScalarType::U8,
        "signed char" | "int8" | "int8_t" => ScalarType::I8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            ScalarType::I16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => {
            ScalarType::U16
        }
        "int" | "signed int" | "int32" | "int32_t" => ScalarType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => ScalarType::U32,
        "float" => ScalarType::F32,
        "double" => ScalarType::F64,
        other => {
            return Err(format!(
                "unsupported type '{other}' (u8, i8, u16, i16, u32, i32, float and double are read)"
            ))
        }
    })
}

fn parse_numbers<T: std::str::FromStr>(field: &str, value: &str) -> Result<Vec<T>, String> {
    value
        .split_whitespace()
        .map(|t| {
            t.parse()
                .map_err(|_| format!("'{field}: {value}': '{t}' is not a number"))
        })
        .collect()
}

/// `(a,b,c) (d,e,f) (g,h,i)` → the length of each vector; `none` marks a non-spatial axis.
fn parse_space_directions(value: &str) -> Result<[f64; 3], String> {
    let mut lengths = Vec::new();
    for vector in value.split(')') {
        let vector = vector.trim();
        if vector.is_empty() {
            continue;
        }
        if vector == "none" {
            return Err(
                "'space directions' with a 'none' axis: only 3 spatial axes are read".into(),
            );
        }
        let inner = vector.trim_start_matches('(');
        let comps: Vec<f64> = inner
            .split(',')
            .map(|c| c.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("'space directions: {value}' is malformed"))?;
        let length = comps.iter().map(|c| c * c).sum::<f64>().sqrt();
        let off_axis = comps.iter().filter(|c| c.abs() > 1e-6 * length).count() > 1;
        if off_axis {
            log::warn!(
                "space directions {vector}) are oblique: only their lengths are used as spacing"
            );
        }
        lengths.push(length);
    }
    <[f64; 3]>::try_from(lengths)
        .map_err(|l| format!("'space directions' has {} vectors, 3 expected", l.len()))
}

fn parse_header(text: &str, path: &Path) -> Result<Header, String> {
    let mut fields = Fields::default();
    for line in text.lines().skip(1) {
        let line = line.trim_end_matches('\r');
        if line.starts_with('#') || line.is_empty() || line.contains(":=") {
            continue;
        }
        let Some((field, value)) = line.split_once(':') else {
            return Err(format!("header line '{line}' has no 'field: value'"));
        };
        fields.set(field.trim(), value.trim(), path)?;
    }
    fields.finish(path)
}

/// The header's fields as they are read; unknown fields are ignored.
#[derive(Default)]
struct Fields {
    scalar_type: Option<ScalarType>,
    dimension: Option<usize>,
    sizes: Option<Vec<usize>>,
    spacing: Option<Vec<f64>>,
    big_endian: Option<bool>,
    gzip: Option<bool>,
    data_file: Option<std::path::PathBuf>,
    line_skip: usize,
    byte_skip: i64,
}

impl Fields {
    fn set(&mut self, field: &str, value: &str, path: &Path) -> Result<(), String> {
        let number = |what: &str| format!("'{what}: {value}' is not a number");
        match field {
            "type" => self.scalar_type = Some(parse_type(value)?),
            "dimension" => {
                self.dimension = Some(value.parse::<usize>().map_err(|_| number("dimension"))?)
            }
            "sizes" => self.sizes = Some(parse_numbers::<usize>("sizes", value)?),
            "spacings" => self.spacing = Some(parse_numbers::<f64>("spacings", value)?),
            "space directions" => self.spacing = Some(parse_space_directions(value)?.to_vec()),
            "endian" => {
                self.big_endian = Some(match value {
                    "little" => false,
                    "big" => true,
                    other => return Err(format!("unknown endian '{other}'")),
                })
            }
            "encoding" => {
                self.gzip = Some(match value {
                    "raw" => false,
                    "gzip" | "gz" => true,
                    other => {
                        return Err(format!(
                            "unsupported encoding '{other}' (raw and gzip are read)"
                        ))
                    }
                })
            }
            "data file" | "datafile" => {
                if value.starts_with("LIST") || value.split_whitespace().count() > 1 {
                    return Err("multi-file 'data file' lists are not supported".into());
                }
                let base = path.parent().unwrap_or(Path::new("."));
                self.data_file = Some(base.join(value));
            }
            "line skip" | "lineskip" => {
                self.line_skip = value.parse().map_err(|_| number("line skip"))?
            }
            "byte skip" | "byteskip" => {
                self.byte_skip = value.parse().map_err(|_| number("byte skip"))?
            }
            _ => {}
        }
        Ok(())
    }

    /// The header, once every field it needs is there.
    fn finish(self, path: &Path) -> Result<Header, String> {
        let scalar_type = self.scalar_type.ok_or("the header has no 'type:'")?;
        let dimension = self.dimension.ok_or("the header has no 'dimension:'")?;
        if dimension != 3 {
            return Err(format!(
                "dimension {dimension}: only 3D scalar volumes are read"
            ));
        }
        let sizes = self.sizes.ok_or("the header has no 'sizes:'")?;
        let dims: [usize; 3] = sizes.try_into().map_err(|s: Vec<usize>| {
            format!("'sizes' has {} numbers, dimension says 3", s.len())
        })?;
        let spacing = match self.spacing {
            None => [1.0; 3],
            Some(s) => {
                let s: [f64; 3] = s
                    .try_into()
                    .map_err(|s: Vec<f64>| format!("{} spacings for 3 axes", s.len()))?;
                if s.iter().any(|v| !v.is_finite()) {
                    log::warn!("NaN spacing in {}: using 1", path.display());
                }
                s.map(|v| if v.is_finite() { v.abs() } else { 1.0 })
            }
        };
        Ok(Header {
            scalar_type,
            dims,
            spacing,
            big_endian: self.big_endian,
            gzip: self.gzip.ok_or("the header has no 'encoding:'")?,
            data_file: self.data_file,
            line_skip: self.line_skip,
            byte_skip: self.byte_skip,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn space_directions_give_spacing() {
        let s = parse_space_directions("(0.5,0,0) (0,0.5,0) (0,0,2)").unwrap();
        assert_eq!(s, [0.5, 0.5, 2.0]);
        assert!(parse_space_directions("none (1,0,0) (0,1,0)").is_err());
    }

    #[test]
    fn header_splits_at_blank_line() {
        let file = b"NRRD0004\ntype: uint8\n\n\x01\x02";
        let (text, offset) = split_header(file).unwrap();
        assert_eq!(text, "NRRD0004\ntype: uint8\n");
        assert_eq!(&file[offset..], b"\x01\x02");
        assert!(split_header(b"P6\n").is_none());
    }
}
