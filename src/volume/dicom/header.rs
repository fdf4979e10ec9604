//! What volslice takes from one DICOM file's header (read up to the pixel data, never past it):
//! the series it belongs to, each frame's position, the plane's orientation and spacing, the
//! pixel format and the rescale. Classic single-frame files and enhanced multi-frame files
//! (functional groups) both give one `Frame` per image plane. Pure CPU.

use dicom_core::dictionary::{DataDictionary, DataDictionaryEntry};
use dicom_core::VR;
use dicom_dictionary_std::{tags, StandardDataDictionary};
use dicom_object::{InMemDicomObject, OpenFileOptions};
use std::path::{Path, PathBuf};

/// One image plane of a file: a slice of a classic series, or a frame of an enhanced file.
#[derive(Clone, Debug)]
pub struct Frame {
    pub path: PathBuf,
    /// Which frame of the file (0 for a single-frame file).
    pub frame: u32,
    pub position: [f64; 3],
    pub rescale: (f64, f64),
}

/// What every plane of a series must share.
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    pub rows: u32,
    pub columns: u32,
    /// Row then column direction cosines, in LPS.
    pub orientation: [f64; 6],
    /// (row spacing = between rows, y; column spacing = between columns, x).
    pub pixel_spacing: [f64; 2],
    pub bits_allocated: u16,
    pub bits_stored: u16,
    pub signed: bool,
    pub monochrome1: bool,
    pub transfer_syntax: String,
}

/// One file's header.
#[derive(Clone, Debug)]
pub struct FileHeader {
    pub series_uid: String,
    pub modality: String,
    pub description: String,
    pub slice_thickness: Option<f64>,
    pub plane: Plane,
    pub frames: Vec<Frame>,
    /// Patient-identifying fields, printed only when asked (`info --show-patient`).
    pub patient: Vec<(String, String)>,
    /// An RT Dose: its DoseUnits (GY or RELATIVE), the DoseGridScaling applied, and whether its
    /// GridFrameOffsetVector was relative (first offset 0) or absolute.
    pub dose: Option<Dose>,
    /// Written without the Part 10 header, and read as implicit VR little endian.
    pub legacy: bool,
}

/// What an RT Dose file says of its values and planes.
#[derive(Clone, Debug, PartialEq)]
pub struct Dose {
    pub units: String,
    pub scaling: f64,
    pub relative_offsets: bool,
}

/// Reads `path`'s header, or says why it is not a DICOM image.
pub fn read(path: &Path) -> Result<FileHeader, String> {
    // Before dicom-rs reserves any value its header declares.
    super::lengths::check(path)?;
    let mut legacy = false;
    let object = match OpenFileOptions::new()
        .read_until(tags::PIXEL_DATA)
        .open_file(path)
    {
        Ok(object) => object,
        Err(_) if super::legacy::looks_legacy(path) => {
            let object = super::legacy::open(path)?;
            if object.get(tags::PIXEL_DATA).is_none() {
                return Err(format!(
                    "{}: no PixelData (7FE0,0010), so not an image",
                    super::legacy::WITHOUT_HEADER
                ));
            }
            legacy = true;
            object
        }
        Err(e) => {
            return Err(format!(
                "not a DICOM file: {} ({e})",
                super::legacy::NOT_DICOM
            ))
        }
    };
    let fields = Fields {
        object: &object,
        shared: first_item(&object, tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE),
    };
    let dose_scaling = numbers(&object, tags::DOSE_GRID_SCALING).map(|v| v[0]);
    let rescale = (
        // An RT Dose's stored values times DoseGridScaling are its dose (it has no rescale).
        dose_scaling.unwrap_or_else(|| {
            fields.first_or(
                tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
                tags::RESCALE_SLOPE,
                1.0,
            )
        }),
        fields.first_or(
            tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
            tags::RESCALE_INTERCEPT,
            0.0,
        ),
    );
    let plane = fields.plane(object.meta().transfer_syntax())?;
    let frames = frames(&object, path, &plane, rescale)?;
    let offsets = numbers(&object, tags::GRID_FRAME_OFFSET_VECTOR);
    let dose = (string(&object, tags::MODALITY) == "RTDOSE").then(|| Dose {
        units: string(&object, tags::DOSE_UNITS),
        scaling: dose_scaling.unwrap_or(1.0),
        relative_offsets: offsets.is_none_or(|o| o[0] == 0.0),
    });
    check_pixel_bytes(path, &plane, frames.len())?;
    let text = |tag| string(&object, tag);
    Ok(FileHeader {
        series_uid: text(tags::SERIES_INSTANCE_UID),
        modality: text(tags::MODALITY),
        description: text(tags::SERIES_DESCRIPTION),
        slice_thickness: fields
            .grouped(tags::PIXEL_MEASURES_SEQUENCE, tags::SLICE_THICKNESS)
            .map(|v| v[0]),
        plane,
        frames,
        patient: [
            ("patient name", tags::PATIENT_NAME),
            ("patient id", tags::PATIENT_ID),
            ("birth date", tags::PATIENT_BIRTH_DATE),
        ]
        .into_iter()
        .map(|(name, tag)| (name.to_string(), text(tag)))
        .filter(|(_, value)| !value.is_empty())
        .collect(),
        dose,
        legacy,
    })
}

/// Transfer syntaxes whose pixel data is stored as it is (no compression, no fragments).
const NATIVE: [&str; 3] = [
    "1.2.840.10008.1.2",
    "1.2.840.10008.1.2.1",
    "1.2.840.10008.1.2.2",
];

/// Whether `transfer_syntax` stores pixel data as it is.
pub fn is_native(transfer_syntax: &str) -> bool {
    NATIVE.contains(&transfer_syntax)
}

/// How many bytes a compressed (or deflated) byte of pixel data decodes to at most, for the
/// check below: far above what image codecs reach on real data, far below what a hostile header
/// declares.
const MAX_EXPANSION: u64 = 1024;

/// The pixel data the header declares (Rows × Columns × frames × BitsAllocated / 8) against
/// what the file can hold: all of it stored as it is, or compressed at most `MAX_EXPANSION`
/// to one. Checked before anything is decoded, so a small file declaring gigabytes is refused
/// by its fields rather than allocated.
fn check_pixel_bytes(path: &Path, plane: &Plane, frames: usize) -> Result<(), String> {
    let length = std::fs::metadata(path).map_err(|e| e.to_string())?.len();
    let bytes_per_pixel = (plane.bits_allocated as u64).div_ceil(8);
    let declared = (plane.rows as u64)
        .saturating_mul(plane.columns as u64)
        .saturating_mul(frames as u64)
        .saturating_mul(bytes_per_pixel);
    let native = NATIVE.contains(&plane.transfer_syntax.as_str());
    let room = match native {
        true => length,
        false => length.saturating_mul(MAX_EXPANSION),
    };
    if declared > room {
        let how = match native {
            true => format!("the file holds {length} bytes"),
            false => format!(
                "the file's {length} bytes of compressed data (transfer syntax {}) decode to at most {room}",
                plane.transfer_syntax
            ),
        };
        return Err(format!(
            "Rows × Columns × frames × BitsAllocated / 8 = {} × {} × {frames} × {bytes_per_pixel} = {declared} bytes of pixel data, but {how}",
            plane.rows, plane.columns
        ));
    }
    Ok(())
}

/// A header's fields, found at the top level or (enhanced files) in the shared functional
/// groups.
struct Fields<'a> {
    object: &'a InMemDicomObject,
    shared: Option<&'a InMemDicomObject>,
}

impl Fields<'_> {
    fn number(&self, tag: dicom_core::Tag) -> Option<Vec<f64>> {
        numbers(self.object, tag)
    }

    fn grouped(&self, sequence: dicom_core::Tag, tag: dicom_core::Tag) -> Option<Vec<f64>> {
        self.number(tag).or_else(|| {
            let item = first_item(self.shared?, sequence)?;
            numbers(item, tag)
        })
    }

    fn first_or(&self, sequence: dicom_core::Tag, tag: dicom_core::Tag, default: f64) -> f64 {
        self.grouped(sequence, tag).map_or(default, |v| v[0])
    }

    fn required(&self, tag: dicom_core::Tag, name: &str) -> Result<f64, String> {
        self.number(tag)
            .map(|v| v[0])
            .ok_or_else(|| format!("no {name}: not an image"))
    }

    fn plane(&self, transfer_syntax: &str) -> Result<Plane, String> {
        let orientation = self
            .grouped(
                tags::PLANE_ORIENTATION_SEQUENCE,
                tags::IMAGE_ORIENTATION_PATIENT,
            )
            .ok_or("no ImageOrientationPatient: its planes cannot be placed")?;
        let orientation: [f64; 6] = orientation.try_into().map_err(|v: Vec<f64>| {
            format!("ImageOrientationPatient has {} values, 6 expected", v.len())
        })?;
        let spacing = self
            .grouped(tags::PIXEL_MEASURES_SEQUENCE, tags::PIXEL_SPACING)
            .unwrap_or_else(|| vec![1.0, 1.0]);
        let [row_spacing, column_spacing] = spacing[..] else {
            return Err(format!(
                "PixelSpacing has {} values, 2 expected",
                spacing.len()
            ));
        };
        let samples = self.number(tags::SAMPLES_PER_PIXEL).map_or(1.0, |v| v[0]);
        if samples != 1.0 {
            return Err(format!(
                "{samples} samples a pixel: only grey images form a volume"
            ));
        }
        let bits_allocated = self.required(tags::BITS_ALLOCATED, "BitsAllocated")? as u16;
        let photometric = string(self.object, tags::PHOTOMETRIC_INTERPRETATION);
        Ok(Plane {
            rows: self.required(tags::ROWS, "Rows")? as u32,
            columns: self.required(tags::COLUMNS, "Columns")? as u32,
            orientation,
            pixel_spacing: [row_spacing, column_spacing],
            bits_allocated,
            bits_stored: self
                .number(tags::BITS_STORED)
                .map_or(bits_allocated, |v| v[0] as u16),
            signed: self
                .number(tags::PIXEL_REPRESENTATION)
                .is_some_and(|v| v[0] == 1.0),
            monochrome1: photometric == "MONOCHROME1",
            transfer_syntax: transfer_syntax.trim_end_matches('\0').to_string(),
        })
    }
}

/// A classic file's one plane, each frame of an RT Dose placed by its GridFrameOffsetVector, or
/// each frame of an enhanced file with its own position.
fn frames(
    object: &InMemDicomObject,
    path: &Path,
    plane: &Plane,
    rescale: (f64, f64),
) -> Result<Vec<Frame>, String> {
    let count = numbers(object, tags::NUMBER_OF_FRAMES).map_or(1, |v| v[0].max(1.0) as u32);
    let frame = |frame, position: Vec<f64>| -> Result<Frame, String> {
        let position: [f64; 3] = position.try_into().map_err(|v: Vec<f64>| {
            format!("ImagePositionPatient has {} values, 3 expected", v.len())
        })?;
        Ok(Frame {
            path: path.to_path_buf(),
            frame,
            position,
            rescale,
        })
    };
    if let Some(position) = numbers(object, tags::IMAGE_POSITION_PATIENT) {
        if count == 1 {
            return Ok(vec![frame(0, position)?]);
        }
    }
    let groups = object
        .get(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE)
        .and_then(|e| e.items())
        .unwrap_or_default();
    let offsets = numbers(object, tags::GRID_FRAME_OFFSET_VECTOR);
    if let (true, Some(offsets)) = (groups.is_empty(), offsets) {
        let position = numbers(object, tags::IMAGE_POSITION_PATIENT)
            .ok_or("an RT Dose without ImagePositionPatient: its planes cannot be placed")?;
        let first = frame(0, position)?.position;
        return grid_frames(&offsets, first, plane, count)?
            .into_iter()
            .enumerate()
            .map(|(f, position)| frame(f as u32, position.to_vec()))
            .collect();
    }
    if groups.len() != count as usize {
        return Err(format!(
            "{count} frames but {} per-frame functional groups: the planes cannot be placed",
            groups.len()
        ));
    }
    groups
        .iter()
        .enumerate()
        .map(|(f, group)| {
            let position = first_item(group, tags::PLANE_POSITION_SEQUENCE)
                .and_then(|p| numbers(p, tags::IMAGE_POSITION_PATIENT))
                .ok_or_else(|| format!("frame {f} has no PlanePositionSequence"))?;
            let mut placed = frame(f as u32, position)?;
            if let Some(t) = first_item(group, tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE) {
                let value = |tag, default| numbers(t, tag).map_or(default, |v| v[0]);
                placed.rescale = (
                    value(tags::RESCALE_SLOPE, 1.0),
                    value(tags::RESCALE_INTERCEPT, 0.0),
                );
            }
            Ok(placed)
        })
        .collect()
}

/// The positions of an RT Dose's `count` frames: GridFrameOffsetVector (3004,000C) gives each
/// along the plane's normal (row × column direction). Its first offset is 0 (the relative
/// form) or the first plane's own coordinate (the absolute form, PS3.3 C.8.8.3.2); in both,
/// frame k lies o_k − o_0 from ImagePositionPatient.
fn grid_frames(
    offsets: &[f64],
    first: [f64; 3],
    plane: &Plane,
    count: u32,
) -> Result<Vec<[f64; 3]>, String> {
    if offsets.len() != count as usize {
        return Err(format!(
            "{count} frames but GridFrameOffsetVector has {} offsets: the planes cannot be placed",
            offsets.len()
        ));
    }
    let [r, c] = [&plane.orientation[..3], &plane.orientation[3..]];
    let normal = [
        r[1] * c[2] - r[2] * c[1],
        r[2] * c[0] - r[0] * c[2],
        r[0] * c[1] - r[1] * c[0],
    ];
    Ok(offsets
        .iter()
        .map(|o| std::array::from_fn(|a| first[a] + (o - offsets[0]) * normal[a]))
        .collect())
}

fn string(object: &InMemDicomObject, tag: dicom_core::Tag) -> String {
    let Some(element) = object.get(tag) else {
        return String::new();
    };
    let text = match element.vr() {
        // Stored as UN: the value's bytes are its text (for a text VR; other VRs read as none).
        VR::UN => element
            .to_bytes()
            .ok()
            .filter(|_| dictionary_vr(tag).is_some_and(is_text))
            .map(|b| String::from_utf8_lossy(&b).into_owned()),
        _ => element.to_str().ok().map(|s| s.into_owned()),
    };
    text.map(|s| s.trim().trim_end_matches('\0').trim().to_string())
        .unwrap_or_default()
}

/// `tag`'s numbers (finite, at least one), read by the dictionary's VR where stored as UN.
pub(super) fn numbers(object: &InMemDicomObject, tag: dicom_core::Tag) -> Option<Vec<f64>> {
    let element = object.get(tag)?;
    let values = match element.vr() {
        VR::UN => un_numbers(tag, &element.to_bytes().ok()?)?,
        _ => element.to_multi_float64().ok()?,
    };
    Some(values).filter(|v| !v.is_empty() && v.iter().all(|x| x.is_finite()))
}

/// `tag`'s VR as the standard's dictionary gives it.
fn dictionary_vr(tag: dicom_core::Tag) -> Option<VR> {
    StandardDataDictionary
        .by_tag(tag)
        .map(|entry| entry.vr().relaxed())
}

fn is_text(vr: VR) -> bool {
    use VR::*;
    matches!(
        vr,
        AE | AS | CS | DA | DS | DT | IS | LO | LT | PN | SH | ST | TM | UC | UI | UR | UT
    )
}

/// The numbers in the value of an attribute stored as UN, read as its dictionary VR says.
/// Some writers store known attributes as UN in explicit-VR files (pydicom's RLE RT Dose has
/// nearly every one so); read as they are, the bytes of "1.0\\0.0\\…" would be one number
/// a byte, and a US of 300 would read as 44. UN values are little endian (PS3.5 §6.2.2).
fn un_numbers(tag: dicom_core::Tag, bytes: &[u8]) -> Option<Vec<f64>> {
    fn fixed<const N: usize>(bytes: &[u8], read: fn([u8; N]) -> f64) -> Option<Vec<f64>> {
        bytes.len().is_multiple_of(N).then(|| {
            bytes
                .chunks_exact(N)
                .map(|b| read(b.try_into().expect("N bytes")))
                .collect()
        })
    }
    match dictionary_vr(tag)? {
        VR::DS | VR::IS => std::str::from_utf8(bytes)
            .ok()?
            .split('\\')
            .map(|s| s.trim_matches([' ', '\0']).parse::<f64>().ok())
            .collect(),
        VR::US => fixed(bytes, |b| u16::from_le_bytes(b) as f64),
        VR::SS => fixed(bytes, |b| i16::from_le_bytes(b) as f64),
        VR::UL => fixed(bytes, |b| u32::from_le_bytes(b) as f64),
        VR::SL => fixed(bytes, |b| i32::from_le_bytes(b) as f64),
        VR::FL => fixed(bytes, |b| f32::from_le_bytes(b) as f64),
        VR::FD => fixed(bytes, f64::from_le_bytes),
        _ => None,
    }
}

fn first_item(object: &InMemDicomObject, tag: dicom_core::Tag) -> Option<&InMemDicomObject> {
    object.get(tag)?.items()?.first()
}
