//! NRRD reader (attached `.nrrd` and detached `.nhdr`; raw and gzip; either endianness). Pure CPU.
//!
//! No crate on crates.io reads NRRD, so this is the small part of the format a scalar volume
//! needs: `type`, `dimension: 3`, `sizes`, `spacings` or `space directions`, `endian`,
//! `encoding`, `data file`, `line skip`, `byte skip`. Everything else is read and ignored
//! (`kinds`, `space`, `space origin`, comments, `key:=value`). Sizes are checked against the
//! data before the voxels are decoded, and a gzip stream is never read past the size its header
//! promises, so a corrupt header cannot trigger a giant allocation.

use super::input::{open_regular, quote, read_growing, Grown, HostLimits};
use super::{
    chosen_channel, decode_voxels, interleaved_channel, voxel_count, Directions, ScalarType,
    Volume, VolumeError, MAX_CHANNELS,
};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

#[derive(Debug)]
struct Header {
    scalar_type: ScalarType,
    dims: [usize; 3],
    spacing: [f64; 3],
    /// The axes' RAS directions, where `space` names an anatomical space.
    directions: Option<Directions>,
    /// Voxel (0, 0, 0)'s centre in RAS millimetres (`space origin`, in an anatomical space).
    origin: Option<[f64; 3]>,
    /// The components of each voxel, interleaved (a 4D file whose first axis is a component
    /// axis: `kinds: vector domain domain domain`, RGB-color, …); 1 otherwise.
    channels: usize,
    big_endian: Option<bool>,
    gzip: bool,
    data_file: Option<PathBuf>,
    line_skip: usize,
    byte_skip: i64,
}

/// The `kinds` of an axis that holds each voxel's components rather than space (NRRD's own
/// list, lower-cased).
const COMPONENT_KINDS: [&str; 17] = [
    "vector",
    "covariant-vector",
    "normal",
    "list",
    "point",
    "2-vector",
    "3-vector",
    "4-vector",
    "3-color",
    "rgb-color",
    "hsv-color",
    "xyz-color",
    "4-color",
    "rgba-color",
    "complex",
    "quaternion",
    "3-gradient",
];

/// The most bytes a header may take before the blank line that ends it.
const MAX_HEADER: u64 = 1 << 20;

/// Reads an NRRD file; a `.nhdr` (or any header with `data file:`) reads its detached data.
/// Only regular files are read, the declared size must fit `host`, and no more bytes are read
/// or decoded than the header declares.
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

/// Reads an attached NRRD held in memory (the fuzz targets' entry): a detached data file is
/// refused, since there is no folder to find it in.
pub fn read_bytes(name: &str, bytes: &[u8], host: &HostLimits) -> Result<Volume, VolumeError> {
    read_from(name, bytes, bytes.len() as u64, None, (host, None))
}

/// Reads an NRRD of `length` bytes from `reader`; `path` is the header's file, which detached
/// data files are found beside (`None`: none may be named).
fn read_from(
    name: &str,
    mut reader: impl BufRead,
    length: u64,
    path: Option<&Path>,
    (host, channel): (&HostLimits, Option<usize>),
) -> Result<Volume, VolumeError> {
    let err = |reason: String| VolumeError::new(name, reason);
    let (header_text, header_bytes) = read_header(&mut reader).map_err(err)?;
    let base = path.and_then(Path::parent).unwrap_or(Path::new("."));
    let header = parse_header(&header_text, base).map_err(|e| err(quote(&e)))?;

    let count = voxel_count(name, header.dims)?;
    if header.scalar_type.size() > 1 && header.big_endian.is_none() {
        return Err(err(format!(
            "'endian:' is required for type {}",
            header.scalar_type
        )));
    }
    let channels = header.channels;
    let picked =
        chosen_channel(name, channel, channels, "the first axis (components)").map_err(err)?;
    // The components are interleaved: all are read, then the one asked for kept.
    let all = count
        .checked_mul(channels)
        .ok_or_else(|| err(format!("{count} voxels × {channels} components overflow")))?;
    host.check(all, header.scalar_type).map_err(err)?;
    let expected = all * header.scalar_type.size();

    let voxels = match (&header.data_file, path) {
        (None, _) => read_payload(reader, length, header_bytes, &header, expected).map_err(err)?,
        (Some(_), None) => {
            return Err(err(
                "a detached 'data file' cannot be read from memory".into()
            ))
        }
        (Some(file), Some(_)) => {
            // Errors about the data name both files.
            let data_name = format!("{name} (data file {})", file.display());
            let data_err = |reason: String| VolumeError::new(&data_name, reason);
            let (data, length) = open_regular(file).map_err(data_err)?;
            read_payload(BufReader::new(data), length, 0, &header, expected).map_err(data_err)?
        }
    };
    let voxels = interleaved_channel(voxels, header.scalar_type.size(), channels, picked);
    let data = decode_voxels(
        &voxels,
        header.scalar_type,
        header.big_endian.unwrap_or(false),
    );
    Ok(
        Volume::new(name, header.dims, header.spacing, data, header.scalar_type)?.with_provenance(
            super::Provenance {
                format: "NRRD".into(),
                directions: header.directions,
                origin: header.origin,
                channels: (channels > 1).then_some((picked, channels)),
                ..Default::default()
            },
        ),
    )
}

/// Reads the header up to its blank line (or the end of a detached header), as Latin-1 so that
/// any byte is a character; returns it and how many bytes it took.
fn read_header(reader: &mut impl BufRead) -> Result<(String, u64), String> {
    let mut text = String::new();
    let mut consumed = 0u64;
    let mut line = Vec::new();
    loop {
        line.clear();
        let n = reader
            .by_ref()
            .take(MAX_HEADER - consumed)
            .read_until(b'\n', &mut line)
            .map_err(|e| e.to_string())? as u64;
        consumed += n;
        if consumed == n && !line.starts_with(b"NRRD000") {
            return Err("not an NRRD file: it does not start with the magic NRRD000N".into());
        }
        let ended = line.last() == Some(&b'\n');
        if !ended && consumed >= MAX_HEADER {
            return Err(format!(
                "no blank line ends the header within its first {}",
                crate::units::format_bytes(MAX_HEADER)
            ));
        }
        let content = line.strip_suffix(b"\n").unwrap_or(&line);
        let content = content.strip_suffix(b"\r").unwrap_or(content);
        if content.is_empty() && consumed > n {
            return Ok((text, consumed));
        }
        text.extend(content.iter().map(|&b| b as char));
        text.push('\n');
        if !ended {
            return Ok((text, consumed));
        }
    }
}

/// The voxel bytes of `source` (a file of `length` bytes, `consumed` of them read already):
/// `line skip` lines, then `byte skip` bytes (of the decompressed stream with gzip), then
/// exactly `expected` bytes.
fn read_payload(
    mut source: impl BufRead,
    length: u64,
    mut consumed: u64,
    header: &Header,
    expected: usize,
) -> Result<Vec<u8>, String> {
    for _ in 0..header.line_skip {
        consumed += skip_line(&mut source)?
            .ok_or_else(|| format!("fewer lines than 'line skip: {}'", header.line_skip))?;
    }
    let available = length.saturating_sub(consumed);
    if header.gzip {
        // As teem reads it: with gzip, 'byte skip' counts bytes of the decompressed stream.
        let skip = u64::try_from(header.byte_skip).map_err(|_| {
            format!(
                "'byte skip: {}' with gzip: only raw data may count from its end",
                header.byte_skip
            )
        })?;
        let mut stream = flate2::bufread::MultiGzDecoder::new(source);
        let skipped = std::io::copy(&mut stream.by_ref().take(skip), &mut std::io::sink())
            .map_err(|e| format!("corrupt gzip data: {e}"))?;
        if skipped < skip {
            return Err(format!(
                "the gzip stream decodes to {skipped} bytes, fewer than 'byte skip: {skip}'"
            ));
        }
        let decoded = read_growing(stream, expected).map_err(|e| match e {
            Grown::Stream(e) => format!("corrupt gzip data: {e}"),
            memory => memory.to_string(),
        })?;
        check_length(decoded.len() as u64, expected, "the gzip stream decodes to")?;
        return Ok(decoded);
    }
    let skip = match header.byte_skip {
        -1 => available.saturating_sub(expected as u64),
        s if s < 0 => {
            return Err(format!(
                "'byte skip: {s}': the only negative value is -1 (the data ends the file)"
            ))
        }
        s => s as u64,
    };
    check_length(available.saturating_sub(skip), expected, "raw data holds")?;
    std::io::copy(&mut source.by_ref().take(skip), &mut std::io::sink())
        .map_err(|e| e.to_string())?;
    let mut data = vec![0u8; expected];
    source
        .read_exact(&mut data)
        .map_err(|e| format!("the file changed while it was read: {e}"))?;
    Ok(data)
}

/// Skips one line without holding it; the bytes skipped, or `None` at the end of the input.
fn skip_line(source: &mut impl BufRead) -> Result<Option<u64>, String> {
    let mut skipped = 0u64;
    loop {
        let buffer = source.fill_buf().map_err(|e| e.to_string())?;
        if buffer.is_empty() {
            return Ok(None);
        }
        if let Some(i) = buffer.iter().position(|&b| b == b'\n') {
            source.consume(i + 1);
            return Ok(Some(skipped + i as u64 + 1));
        }
        let n = buffer.len();
        source.consume(n);
        skipped += n as u64;
    }
}

fn check_length(got: u64, expected: usize, what: &str) -> Result<(), String> {
    use std::cmp::Ordering;
    match got.cmp(&(expected as u64)) {
        Ordering::Equal => Ok(()),
        Ordering::Less => Err(format!(
            "truncated: {what} {got} bytes, the header's sizes and type need {expected}"
        )),
        Ordering::Greater => Err(format!(
            "{what} more than the {expected} bytes the header's sizes and type need"
        )),
    }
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

/// `(a,b,c) (d,e,f) (g,h,i)` → the three vectors, whose lengths are the axes' spacings. Each
/// vector needs three finite components and a length, and the three must span space.
fn parse_space_directions(value: &str) -> Result<[glam::DVec3; 3], String> {
    let mut vectors = Vec::new();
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
        let [x, y, z] = <[f64; 3]>::try_from(comps.as_slice()).map_err(|_| {
            format!(
                "'space directions' vector ({inner}) has {} components, 3 expected",
                comps.len()
            )
        })?;
        let v = glam::DVec3::new(x, y, z);
        if !v.is_finite() || v.length() == 0.0 || !v.length().is_finite() {
            return Err(format!(
                "'space directions' vector ({inner}) needs a finite, non-zero length"
            ));
        }
        vectors.push(v);
    }
    let [a, b, c] = <[glam::DVec3; 3]>::try_from(vectors.as_slice()).map_err(|_| {
        format!(
            "'space directions' has {} vectors, 3 expected",
            vectors.len()
        )
    })?;
    let volume = a.cross(b).dot(c).abs() / (a.length() * b.length() * c.length());
    if volume < 1e-6 {
        return Err(format!(
            "'space directions: {value}': the three vectors are coplanar or collinear, so they span no volume"
        ));
    }
    Ok([a, b, c])
}

/// The directions of `space`'s axes in RAS, for the anatomical spaces (`None` for others, such
/// as scanner-xyz or 3D-right-handed, which say nothing about the patient).
fn to_ras(space: &str, [a, b, c]: [glam::DVec3; 3]) -> Option<Directions> {
    let flip = ras_signs(space)?;
    Some(Directions([a, b, c].map(|v| (v * flip).to_array())))
}

/// What turns a vector or point of the anatomical `space` into RAS, component by component.
fn ras_signs(space: &str) -> Option<glam::DVec3> {
    Some(match space.to_ascii_lowercase().as_str() {
        "right-anterior-superior" | "ras" => glam::DVec3::new(1.0, 1.0, 1.0),
        "left-anterior-superior" | "las" => glam::DVec3::new(-1.0, 1.0, 1.0),
        "left-posterior-superior" | "lps" => glam::DVec3::new(-1.0, -1.0, 1.0),
        _ => return None,
    })
}

/// `(x,y,z)`: a point with three finite coordinates.
fn parse_space_origin(value: &str) -> Result<glam::DVec3, String> {
    let inner = value.trim().trim_start_matches('(').trim_end_matches(')');
    let comps: Vec<f64> = inner
        .split(',')
        .map(|c| c.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'space origin: {value}' is malformed"))?;
    match comps.as_slice() {
        &[x, y, z] if [x, y, z].iter().all(|c| c.is_finite()) => Ok(glam::DVec3::new(x, y, z)),
        _ => Err(format!(
            "'space origin: {value}' needs three finite coordinates"
        )),
    }
}

fn parse_header(text: &str, base: &Path) -> Result<Header, String> {
    let mut fields = Fields::default();
    for line in text.lines().skip(1) {
        let line = line.trim_end_matches('\r');
        if line.starts_with('#') || line.is_empty() || line.contains(":=") {
            continue;
        }
        let Some((field, value)) = line.split_once(':') else {
            return Err(format!("header line '{line}' has no 'field: value'"));
        };
        fields.set(field.trim(), value.trim(), base)?;
    }
    fields.finish()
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
    space: Option<String>,
    directions: Option<[glam::DVec3; 3]>,
    origin: Option<glam::DVec3>,
    kinds: Option<Vec<String>>,
    /// `space directions` began with `none`: the first axis is not spatial.
    none_first: bool,
}

impl Fields {
    fn set(&mut self, field: &str, value: &str, base: &Path) -> Result<(), String> {
        let number = |what: &str| format!("'{what}: {value}' is not a number");
        match field {
            "type" => self.scalar_type = Some(parse_type(value)?),
            "dimension" => {
                self.dimension = Some(value.parse::<usize>().map_err(|_| number("dimension"))?)
            }
            "sizes" => self.sizes = Some(parse_numbers::<usize>("sizes", value)?),
            "spacings" => self.spacing = Some(parse_numbers::<f64>("spacings", value)?),
            "kinds" => {
                self.kinds = Some(
                    value
                        .split_whitespace()
                        .map(str::to_ascii_lowercase)
                        .collect(),
                )
            }
            "space directions" => {
                // A component axis first (a vector or colour per voxel) has no direction.
                let value = match value.trim_start().strip_prefix("none") {
                    Some(rest) => {
                        self.none_first = true;
                        rest
                    }
                    None => value,
                };
                let vectors = parse_space_directions(value)?;
                self.spacing = Some(vectors.iter().map(|v| v.length()).collect());
                self.directions = Some(vectors);
            }
            "space" => self.space = Some(value.to_string()),
            "space origin" => self.origin = Some(parse_space_origin(value)?),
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
    fn finish(self) -> Result<Header, String> {
        let scalar_type = self.scalar_type.ok_or("the header has no 'type:'")?;
        let dimension = self.dimension.ok_or("the header has no 'dimension:'")?;
        let components_first = dimension == 4
            && self
                .kinds
                .as_ref()
                .and_then(|k| k.first())
                .is_some_and(|k| COMPONENT_KINDS.contains(&k.as_str()));
        if dimension != 3 && !components_first {
            return Err(format!(
                "dimension {dimension}: 3D volumes are read, and 4D ones whose first axis holds each voxel's components (kinds: vector, list, RGB-color, …)"
            ));
        }
        if self.none_first && !components_first {
            return Err(
                "'space directions' with a 'none' axis: only 3 spatial axes are read".into(),
            );
        }
        let mut sizes = self.sizes.ok_or("the header has no 'sizes:'")?;
        let mut spacing_list = self.spacing;
        let channels = match components_first {
            false => 1,
            true if sizes.len() == 4 => {
                if let Some(s) = spacing_list.as_mut().filter(|s| s.len() == 4) {
                    s.remove(0);
                }
                match sizes.remove(0) {
                    n @ 1..=MAX_CHANNELS => n,
                    n => {
                        return Err(format!(
                            "{n} components a voxel: 1..={MAX_CHANNELS} are read"
                        ))
                    }
                }
            }
            true => {
                return Err(format!(
                    "'sizes' has {} numbers, dimension says 4",
                    sizes.len()
                ))
            }
        };
        let dims: [usize; 3] = sizes.try_into().map_err(|s: Vec<usize>| {
            format!("'sizes' has {} numbers, dimension says 3", s.len())
        })?;
        let spacing = match spacing_list {
            None => [1.0; 3],
            Some(s) => {
                let s: [f64; 3] = s
                    .try_into()
                    .map_err(|s: Vec<f64>| format!("{} spacings for 3 axes", s.len()))?;
                if let Some((axis, v)) = s.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(format!("spacing {v} on axis {axis} is not finite"));
                }
                if let Some((axis, v)) = s.iter().enumerate().find(|(_, v)| **v <= 0.0) {
                    return Err(format!(
                        "spacing {v} on axis {axis}: spacings must be positive (a flipped axis is written with 'space directions')"
                    ));
                }
                s
            }
        };
        let directions = match (&self.space, self.directions) {
            (Some(space), Some(vectors)) => to_ras(space, vectors),
            _ => None,
        };
        if directions.is_none() {
            if let Some(vectors) = self.directions {
                let oblique = vectors.iter().any(|v| {
                    v.to_array()
                        .iter()
                        .filter(|c| c.abs() > 1e-6 * v.length())
                        .count()
                        > 1
                });
                if oblique {
                    log::warn!("oblique space directions in no anatomical space: only their lengths are used as spacing");
                }
            }
        }
        let origin = match (&self.space, self.origin) {
            (Some(space), Some(origin)) => ras_signs(space).map(|s| (origin * s).to_array()),
            _ => None,
        };
        Ok(Header {
            scalar_type,
            dims,
            spacing,
            directions,
            origin,
            channels,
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
        assert_eq!(s.map(|v| v.length()), [0.5, 0.5, 2.0]);
        assert!(parse_space_directions("none (1,0,0) (0,1,0)").is_err());
    }

    #[test]
    fn anatomical_spaces_give_ras_directions() {
        let v = parse_space_directions("(0,-0.8,0) (0,0,-1.2) (-2,0,0)").unwrap();
        let lps = to_ras("left-posterior-superior", v).unwrap();
        assert_eq!(lps.0, [[0.0, 0.8, 0.0], [0.0, 0.0, -1.2], [2.0, 0.0, 0.0]]);
        assert_eq!(to_ras("RAS", v).unwrap().0[2], [-2.0, 0.0, 0.0]);
        assert_eq!(to_ras("scanner-xyz", v), None);
    }

    #[test]
    fn space_directions_must_span_space_at_any_scale() {
        // Long vectors, nearly coplanar: the test is on the normalised volume they span.
        let flat = parse_space_directions("(100,0,0) (0,100,0) (100,100,0.00001)");
        assert!(flat.unwrap_err().contains("span no volume"));
        let s = parse_space_directions("(100,0,0) (0,200,0) (0,0,0.5)").unwrap();
        assert_eq!(s.map(|v| v.length()), [100.0, 200.0, 0.5]);
    }

    #[test]
    fn only_minus_one_counts_from_the_end() {
        let host = HostLimits { max_bytes: 1 << 20 };
        let file = |skip: &str| {
            format!("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1 1 2\nencoding: raw\nbyte skip: {skip}\n\nxy\x05\x06").into_bytes()
        };
        let tail = read_bytes("t.nrrd", &file("-1"), &host).unwrap();
        assert_eq!(
            tail.data(),
            &crate::volume::VoxelData::U8(vec![5, 6].into())
        );
        let e = read_bytes("t.nrrd", &file("-2"), &host)
            .unwrap_err()
            .to_string();
        assert!(e.contains("the only negative value is -1"), "{e}");
    }

    #[test]
    fn header_ends_at_its_blank_line_and_reads_any_byte() {
        let file = b"NRRD0004\n# caf\xe9\ntype: uint8\n\n\x01\x02";
        let mut reader = &file[..];
        let (text, consumed) = read_header(&mut reader).unwrap();
        assert_eq!(text, "NRRD0004\n# caf\u{e9}\ntype: uint8\n");
        assert_eq!(&file[consumed as usize..], b"\x01\x02");
        assert!(read_header(&mut &b"P6\n"[..])
            .unwrap_err()
            .contains("magic"));
        let endless = [b"NRRD0004\n".to_vec(), vec![b'a'; 2 << 20]].concat();
        assert!(read_header(&mut &endless[..])
            .unwrap_err()
            .contains("no blank line"));
    }
}
