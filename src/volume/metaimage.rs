//! MetaImage (ITK's `.mhd` header with a data file, or `.mha` with `ElementDataFile = LOCAL`).
//! No well-kept crate reads it, and the format is a few `Key = Value` lines, so this is written
//! here: `NDims`, `DimSize`, `ElementType`, `ElementSpacing` (or `ElementSize`), byte order,
//! `CompressedData` (zlib), `HeaderSize` (−1: the data ends the file), and `TransformMatrix` as
//! the voxel axes' directions in LPS. Sizes are checked against the host-memory limit and the
//! data's length before any voxel is allocated. Pure CPU.

use super::input::{open_regular, quote, read_growing, Grown, HostLimits};
use super::orientation::from_lps;
use super::{
    chosen_channel, decode_voxels, interleaved_channel, voxel_count, Provenance, ScalarType,
    Volume, VolumeError, MAX_CHANNELS,
};
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The most bytes a header may take before `ElementDataFile`, which ends it.
const MAX_HEADER: u64 = 64 << 10;

#[derive(Debug, Default)]
struct Header {
    /// NDims was given (and is 3).
    ndims: bool,
    dims: Option<[usize; 3]>,
    spacing: Option<[f64; 3]>,
    ty: Option<ScalarType>,
    big_endian: bool,
    compressed: bool,
    compressed_size: Option<u64>,
    header_size: i64,
    transform: Option<[[f64; 3]; 3]>,
    /// The first voxel's centre, in LPS (`Offset`, `Origin` or `Position`).
    offset: Option<[f64; 3]>,
    /// `None`: LOCAL, the data follows the header in the same file.
    data_file: Option<PathBuf>,
    /// ElementNumberOfChannels: the components of each voxel, interleaved.
    channels: usize,
}

/// Reads a `.mhd` or `.mha` file; of several channels, `channel` (0 by default).
pub fn read(path: &Path, host: &HostLimits, channel: Option<usize>) -> Result<Volume, VolumeError> {
    let name = path.display().to_string();
    let (file, length) = open_regular(path).map_err(|e| VolumeError::new(&name, e))?;
    read_from(
        &name,
        BufReader::new(file),
        length,
        Some(path),
        (host, channel),
    )
}

/// Reads an `.mha` held in memory (the fuzz targets' entry): a separate data file is refused,
/// since there is no folder to find it in.
pub fn read_bytes(name: &str, bytes: &[u8], host: &HostLimits) -> Result<Volume, VolumeError> {
    read_from(
        name,
        std::io::Cursor::new(bytes),
        bytes.len() as u64,
        None,
        (host, None),
    )
}

/// Reads a MetaImage of `length` bytes from `reader`; `path` is the header's file, which a
/// data file is found beside (`None`: only LOCAL data).
fn read_from(
    name: &str,
    mut reader: impl BufRead + Seek,
    length: u64,
    path: Option<&Path>,
    (host, channel): (&HostLimits, Option<usize>),
) -> Result<Volume, VolumeError> {
    let fail = |reason: String| VolumeError::new(name, reason);
    let (header, header_bytes) =
        read_header(&mut reader, path.unwrap_or(Path::new(""))).map_err(&fail)?;
    if path.is_none() && header.data_file.is_some() {
        return Err(fail(
            "a separate data file, and no folder to find it in".into(),
        ));
    }
    let dims = header.dims.ok_or_else(|| fail("no DimSize".into()))?;
    let ty = header.ty.ok_or_else(|| fail("no ElementType".into()))?;
    let count = voxel_count(name, dims)?;
    let channels = header.channels;
    let picked =
        chosen_channel(name, channel, channels, "ElementNumberOfChannels").map_err(&fail)?;
    // Every channel is read (they are interleaved), then the one asked for kept.
    let all = count
        .checked_mul(channels)
        .ok_or_else(|| fail(format!("{count} voxels × {channels} channels overflow")))?;
    host.check(all, ty).map_err(&fail)?;
    let expected = all * ty.size();
    let bytes = match &header.data_file {
        None => payload(&mut reader, length - header_bytes, &header, expected),
        Some(data) => {
            let label = data.display().to_string();
            let (file, length) = open_regular(data).map_err(|e| fail(format!("{label}: {e}")))?;
            payload(&mut BufReader::new(file), length, &header, expected)
                .map_err(|e| format!("{label}: {e}"))
        }
    }
    .map_err(&fail)?;
    let bytes = interleaved_channel(bytes, ty.size(), channels, picked);
    let data = decode_voxels(&bytes, ty, header.big_endian);
    let provenance = Provenance {
        format: "MetaImage".into(),
        channels: (channels > 1).then_some((picked, channels)),
        directions: header.transform.map(from_lps),
        origin: header.offset.map(|[x, y, z]| [-x, -y, z]),
        ..Provenance::default()
    };
    let spacing = header.spacing.unwrap_or([1.0; 3]);
    Ok(Volume::new(name, dims, spacing, data, ty)?.with_provenance(provenance))
}

/// Reads `Key = Value` lines up to and including `ElementDataFile`; the header and the bytes
/// it took.
fn read_header(reader: &mut impl BufRead, path: &Path) -> Result<(Header, u64), String> {
    let mut header = Header {
        channels: 1,
        ..Header::default()
    };
    let mut consumed = 0u64;
    loop {
        let mut line = Vec::new();
        let n = reader
            .by_ref()
            .take(MAX_HEADER - consumed.min(MAX_HEADER) + 1)
            .read_until(b'\n', &mut line)
            .map_err(|e| e.to_string())?;
        consumed += n as u64;
        if consumed > MAX_HEADER {
            return Err(format!(
                "no ElementDataFile in the first {MAX_HEADER} bytes: not a MetaImage header"
            ));
        }
        if n == 0 {
            return Err("the header ends without ElementDataFile".into());
        }
        let text = String::from_utf8_lossy(&line);
        let text = text.trim();
        if text.is_empty() {
            continue;
        }
        let (key, value) = text
            .split_once('=')
            .ok_or_else(|| format!("'{}' is not a 'Key = Value' line", quote(text)))?;
        let (key, value) = (key.trim(), value.trim());
        if header.set(key, value, path)? == After::Done {
            break;
        }
    }
    match header.ndims {
        true => Ok((header, consumed)),
        false => Err("no NDims".into()),
    }
}

/// Whether the header goes on after a field.
#[derive(PartialEq)]
enum After {
    More,
    Done,
}

impl Header {
    /// Takes one `Key = Value` field; unknown keys are ignored, as ITK does.
    fn set(&mut self, key: &str, value: &str, path: &Path) -> Result<After, String> {
        let field = |e: String| format!("{key} = {}: {e}", quote(value));
        let int = |e: std::num::ParseIntError| field(e.to_string());
        match key {
            "ObjectType" if !value.eq_ignore_ascii_case("image") => {
                return Err(field("only images are read".into()))
            }
            "NDims" => match value.parse::<usize>().map_err(int)? {
                3 => self.ndims = true,
                n => return Err(format!("NDims = {n}: only 3D images are read")),
            },
            "DimSize" => self.dims = Some(numbers::<usize>(value).map_err(field)?),
            "ElementSpacing" | "ElementSize" => {
                self.spacing = Some(numbers::<f64>(value).map_err(field)?)
            }
            "ElementType" => self.ty = Some(element_type(value).map_err(field)?),
            "ElementByteOrderMSB" | "BinaryDataByteOrderMSB" => {
                self.big_endian = boolean(value).map_err(field)?
            }
            "CompressedData" => self.compressed = boolean(value).map_err(field)?,
            "CompressedDataSize" => self.compressed_size = Some(value.parse().map_err(int)?),
            "HeaderSize" => self.header_size = value.parse().map_err(int)?,
            "TransformMatrix" | "Rotation" | "Orientation" => {
                let m: Vec<f64> = parse_list(value).map_err(field)?;
                let [a, b, c, d, e, f, g, h, i] = m[..] else {
                    return Err(field(format!("{} numbers, 9 expected", m.len())));
                };
                self.transform = Some([[a, b, c], [d, e, f], [g, h, i]]);
            }
            "Offset" | "Origin" | "Position" => {
                let m: Vec<f64> = parse_list(value).map_err(field)?;
                match m[..] {
                    [x, y, z] if m.iter().all(|c| c.is_finite()) => self.offset = Some([x, y, z]),
                    _ => return Err(field(format!("{} numbers, 3 finite expected", m.len()))),
                }
            }
            "ElementNumberOfChannels" => match value.parse::<usize>().map_err(int)? {
                n @ 1..=MAX_CHANNELS => self.channels = n,
                n => return Err(field(format!("{n} channels: 1..={MAX_CHANNELS} are read"))),
            },
            "ElementDataFile" => {
                self.data_file = data_file(value, path).map_err(field)?;
                return Ok(After::Done);
            }
            _ => {}
        }
        Ok(After::More)
    }
}

fn parse_list<T: std::str::FromStr>(value: &str) -> Result<Vec<T>, String> {
    value
        .split_whitespace()
        .map(|v| {
            v.parse::<T>()
                .map_err(|_| format!("'{}' is not a number", quote(v)))
        })
        .collect()
}

/// Three numbers, one per axis of a 3D image.
fn numbers<T: std::str::FromStr + Copy>(value: &str) -> Result<[T; 3], String> {
    let list: Vec<T> = parse_list(value)?;
    if list.len() != 3 {
        return Err(format!("{} values: a 3D image has 3", list.len()));
    }
    Ok([list[0], list[1], list[2]])
}

fn boolean(value: &str) -> Result<bool, String> {
    match value.to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err("True or False".into()),
    }
}

fn element_type(value: &str) -> Result<ScalarType, String> {
    Ok(match value {
        "MET_UCHAR" => ScalarType::U8,
        "MET_CHAR" => ScalarType::I8,
        "MET_USHORT" => ScalarType::U16,
        "MET_SHORT" => ScalarType::I16,
        "MET_UINT" | "MET_ULONG" => ScalarType::U32,
        "MET_INT" | "MET_LONG" => ScalarType::I32,
        "MET_FLOAT" => ScalarType::F32,
        "MET_DOUBLE" => ScalarType::F64,
        _ => return Err("not a scalar type volslice reads (MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE)".into()),
    })
}

/// LOCAL, or one file beside the header (LIST and printf-style patterns are not read).
fn data_file(value: &str, header: &Path) -> Result<Option<PathBuf>, String> {
    if value.eq_ignore_ascii_case("LOCAL") {
        return Ok(None);
    }
    if value.starts_with("LIST") || value.contains('%') {
        return Err("a list or pattern of slice files: only one data file is read".into());
    }
    let base = header.parent().unwrap_or(Path::new("."));
    Ok(Some(base.join(value)))
}

/// The voxels' bytes from `reader`, which has `available` bytes left.
fn payload(
    reader: &mut (impl BufRead + Seek),
    available: u64,
    header: &Header,
    expected: usize,
) -> Result<Vec<u8>, String> {
    if header.compressed {
        if header.header_size != 0 {
            return Err(
                "HeaderSize with CompressedData: the offset of compressed data is not defined"
                    .into(),
            );
        }
        let limit = header.compressed_size.unwrap_or(available).min(available);
        let decoded = read_growing(
            flate2::bufread::ZlibDecoder::new(reader.by_ref().take(limit)),
            expected,
        )
        .map_err(|e| match e {
            Grown::Stream(e) => format!("corrupt zlib data: {e}"),
            memory => memory.to_string(),
        })?;
        if decoded.len() != expected {
            let got = match decoded.len() > expected {
                true => "more than".to_string(),
                false => decoded.len().to_string(),
            };
            return Err(format!(
                "the zlib data decodes to {got} bytes, DimSize × ElementType needs {expected}"
            ));
        }
        return Ok(decoded);
    }
    let skip = match header.header_size {
        -1 => available.saturating_sub(expected as u64),
        s if s < 0 => return Err(format!("HeaderSize = {s}: the only negative value is -1")),
        s => s as u64,
    };
    if available < skip + expected as u64 {
        return Err(format!(
            "truncated: {} bytes of data after a {skip}-byte header, DimSize × ElementType needs {expected}",
            available.saturating_sub(skip)
        ));
    }
    reader
        .seek(SeekFrom::Current(skip as i64))
        .map_err(|e| e.to_string())?;
    let mut bytes = vec![0u8; expected];
    reader
        .read_exact(&mut bytes)
        .map_err(|e| format!("the file changed while it was read: {e}"))?;
    Ok(bytes)
}
