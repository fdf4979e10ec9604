//! DICOM through dicom-rs (`dicom-object`, `dicom-pixeldata`): a folder of files (searched a
//! few levels deep) grouped by SeriesInstanceUID, or one file (an enhanced multi-frame image).
//! Planes are sorted by ImagePositionPatient projected on the slice normal, never by file name
//! or InstanceNumber; the spacing comes from the positions and must be uniform within 1 %.
//! RescaleSlope/Intercept are applied and MONOCHROME1 inverted; the orientation is the
//! ImageOrientationPatient's, in LPS. Every header is read before any pixel, and the total is
//! checked against the host-memory limit first. Pure CPU.

pub mod header;
mod legacy;
mod lengths;
mod wide;

use super::input::try_vec_with_capacity;
use super::orientation::from_lps;
use super::{voxel_count, LoadOptions, Provenance, ScalarType, Volume, VolumeError, VoxelData};
use dicom_object::InMemDicomObject;
use dicom_pixeldata::{ConvertOptions, ModalityLutOption, PixelDecoder};
use header::{FileHeader, Frame, Plane};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How deep a folder is searched, and how many files at most are opened.
const MAX_DEPTH: usize = 4;
const MAX_FILES: usize = 100_000;
/// The largest deviation of a gap from the mean gap that still counts as uniform.
const SPACING_TOLERANCE: f64 = 0.01;

/// One series: its headers' shared facts and its planes in spatial order.
struct Series {
    first: FileHeader,
    planes: Vec<Frame>,
}

/// Reads the series in `path` (a folder or one file); `options.series` picks one of several.
pub fn read(path: &Path, options: &LoadOptions) -> Result<Volume, VolumeError> {
    let name = path.display().to_string();
    let fail = |reason: String| VolumeError::new(&name, reason);
    let series = pick_series(path, options.series.as_deref()).map_err(&fail)?;
    let plane = series.first.plane.clone();
    let (planes, gap) = sort_planes(series.planes, &plane).map_err(&fail)?;
    let dims = [plane.columns as usize, plane.rows as usize, planes.len()];
    let count = voxel_count(&name, dims)?;
    let stored = stored_type(&plane).map_err(&fail)?;
    options.host.check(count, stored).map_err(&fail)?;
    let ty = held_type(&planes, &plane).map_err(&fail)?;
    let data = decode(&planes, &plane, count, ty, &options.progress).map_err(&fail)?;
    let rescaled = planes
        .iter()
        .find(|f| f.rescale != (1.0, 0.0))
        .map(|f| f.rescale);
    let spacing = [
        plane.pixel_spacing[1],
        plane.pixel_spacing[0],
        gap.or(series.first.slice_thickness).unwrap_or(1.0),
    ];
    let [r, c] = [&plane.orientation[..3], &plane.orientation[3..]];
    let normal = cross(r, c);
    let mut provenance = Provenance {
        format: "DICOM".into(),
        directions: Some(from_lps([[r[0], r[1], r[2]], [c[0], c[1], c[2]], normal])),
        // ImagePositionPatient is the first pixel's centre, in LPS; planes[0] is the first plane.
        origin: planes.first().map(|f| {
            let [x, y, z] = f.position;
            [-x, -y, z]
        }),
        patient: series.first.patient.clone(),
        ..Provenance::default()
    };
    let first = &series.first;
    let mut detail = |key: &str, value: String| provenance.details.push((key.into(), value));
    detail("modality", first.modality.clone());
    detail(
        "series",
        format!("{} ({})", first.description, first.series_uid),
    );
    detail("slices", planes.len().to_string());
    detail("transfer syntax", plane.transfer_syntax.clone());
    if first.legacy {
        detail(
            "header",
            "none (no Part 10 preamble or File Meta Information): read as implicit VR little endian".into(),
        );
    }
    if let Some((slope, intercept)) = rescaled {
        detail("rescale", format!("value × {slope} + {intercept}"));
    }
    if plane.monochrome1 {
        detail(
            "photometric",
            "MONOCHROME1, inverted within the data's range".into(),
        );
    }
    if let Some(dose) = &first.dose {
        let placed = match dose.relative_offsets {
            true => "relative",
            false => "absolute",
        };
        detail(
            "dose",
            format!(
                "RT Dose: stored value × DoseGridScaling {}, planes placed by GridFrameOffsetVector ({placed})",
                dose.scaling
            ),
        );
        provenance.value_unit = Some(match dose.units.as_str() {
            "GY" => "Gy".into(),
            "RELATIVE" => "relative dose (DoseUnits RELATIVE)".into(),
            other => other.to_string(),
        });
    }
    Ok(Volume::new(&name, dims, spacing, data, ty)?.with_provenance(provenance))
}

/// The headers of `path`'s files, grouped by series, and the one asked for (or the only one).
fn pick_series(path: &Path, wanted: Option<&str>) -> Result<Series, String> {
    let files = if path.is_dir() {
        let mut files = Vec::new();
        walk(path, 0, &mut files)?;
        files.sort();
        files
    } else {
        vec![path.to_path_buf()]
    };
    let mut groups: BTreeMap<String, Series> = BTreeMap::new();
    let mut skipped = 0;
    for file in &files {
        let header = match header::read(file) {
            Ok(h) => h,
            // A folder may hold other files (a DICOMDIR, notes): one named file must be DICOM.
            Err(e) if path.is_dir() => {
                log::info!("{}: skipped ({e})", file.display());
                skipped += 1;
                continue;
            }
            Err(e) => return Err(e),
        };
        let series = groups
            .entry(header.series_uid.clone())
            .or_insert_with(|| Series {
                first: header.clone(),
                planes: Vec::new(),
            });
        if header.plane != series.first.plane {
            return Err(format!(
                "{}: its planes differ from the series' first ({:?} against {:?})",
                file.display(),
                header.plane,
                series.first.plane
            ));
        }
        series.planes.extend(header.frames);
    }
    if skipped > 0 {
        log::warn!(
            "{}: {skipped} file(s) that are not DICOM images skipped",
            path.display()
        );
    }
    if let Some(uid) = wanted {
        return groups
            .remove(uid)
            .ok_or_else(|| format!("no series {uid} here; the series are:\n{}", list(&groups)));
    }
    match groups.len() {
        0 => Err(format!(
            "no DICOM image (and no .tif slices) among {} files",
            files.len()
        )),
        1 => Ok(groups.into_values().next().expect("one series")),
        n => Err(format!(
            "{n} series; pick one with --series UID:\n{}",
            list(&groups)
        )),
    }
}

fn list(groups: &BTreeMap<String, Series>) -> String {
    groups
        .iter()
        .map(|(uid, s)| {
            let d = &s.first;
            format!(
                "  {uid}  {}  \"{}\"  {} slices",
                d.modality,
                d.description,
                s.planes.len()
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn walk(dir: &Path, depth: usize, files: &mut Vec<PathBuf>) -> Result<(), String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for entry in entries.flatten() {
        let path = entry.path();
        let kind = entry.file_type().map_err(|e| e.to_string())?;
        if kind.is_dir() && depth + 1 < MAX_DEPTH {
            walk(&path, depth + 1, files)?;
        } else if kind.is_file() {
            files.push(path);
            if files.len() > MAX_FILES {
                return Err(format!(
                    "more than {MAX_FILES} files: point at the series' own folder"
                ));
            }
        }
    }
    Ok(())
}

fn cross(a: &[f64], b: &[f64]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The planes by their position along the normal, and the uniform gap between them (`None`
/// for one plane).
fn sort_planes(mut planes: Vec<Frame>, plane: &Plane) -> Result<(Vec<Frame>, Option<f64>), String> {
    let o = &plane.orientation;
    let normal = cross(&o[..3], &o[3..]);
    let length = normal.iter().map(|c| c * c).sum::<f64>().sqrt();
    if length.is_nan() || length <= 0.5 {
        return Err(format!("ImageOrientationPatient {o:?}: the row and column directions are not orthogonal unit vectors"));
    }
    let along = |f: &Frame| {
        f.position
            .iter()
            .zip(normal)
            .map(|(p, n)| p * n)
            .sum::<f64>()
            / length
    };
    planes.sort_by(|a, b| along(a).total_cmp(&along(b)));
    if planes.len() < 2 {
        return Ok((planes, None));
    }
    let gaps: Vec<f64> = planes
        .windows(2)
        .map(|w| along(&w[1]) - along(&w[0]))
        .collect();
    let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
    if let Some(i) = gaps.iter().position(|g| *g <= 1e-6 * mean.abs().max(1e-9)) {
        return Err(format!(
            "two planes at the same position ({:.4} mm along the normal, {} and {}): several acquisitions in one series?",
            along(&planes[i]),
            planes[i].path.display(),
            planes[i + 1].path.display()
        ));
    }
    let (worst, deviation) = gaps
        .iter()
        .map(|g| (g - mean).abs() / mean)
        .enumerate()
        .fold(
            (0, 0.0),
            |best, (i, d)| if d > best.1 { (i, d) } else { best },
        );
    if deviation > SPACING_TOLERANCE {
        return Err(format!(
            "non-uniform slice spacing: the gap after plane {worst} is {:.4} mm against a mean of {mean:.4} mm ({:.1} % off; within 1 % is accepted)",
            gaps[worst],
            deviation * 100.0
        ));
    }
    Ok((planes, Some(mean)))
}

/// The stored pixels' type.
fn stored_type(plane: &Plane) -> Result<ScalarType, String> {
    Ok(match (plane.bits_allocated, plane.signed) {
        (8, false) => ScalarType::U8,
        (8, true) => ScalarType::I8,
        (16, false) => ScalarType::U16,
        (16, true) => ScalarType::I16,
        (32, false) => ScalarType::U32,
        (32, true) => ScalarType::I32,
        (bits, _) => return Err(format!("{bits} bits a pixel: 8, 16 or 32 are read")),
    })
}

/// The type the rescaled values are held in, decided from the headers before any pixel is
/// decoded: the stored type when no plane rescales, i16 when every rescale is integral and
/// keeps the stored range (from BitsStored) inside i16, f32 otherwise.
fn held_type(planes: &[Frame], plane: &Plane) -> Result<ScalarType, String> {
    let stored = stored_type(plane)?;
    if planes.iter().all(|f| f.rescale == (1.0, 0.0)) {
        return Ok(match stored {
            ScalarType::U8 | ScalarType::U16 | ScalarType::I16 => stored,
            ScalarType::I8 => ScalarType::I16,
            _ => ScalarType::F32,
        });
    }
    let bits = plane.bits_stored.clamp(1, plane.bits_allocated) as i32;
    let (lo, hi) = match plane.signed {
        true => (-(2f64.powi(bits - 1)), 2f64.powi(bits - 1) - 1.0),
        false => (0.0, 2f64.powi(bits) - 1.0),
    };
    let i16_exact = planes.iter().all(|f| {
        let (slope, intercept) = f.rescale;
        let ends = [lo * slope + intercept, hi * slope + intercept];
        slope.fract() == 0.0
            && intercept.fract() == 0.0
            && ends.iter().all(|v| (-32768.0..=32767.0).contains(v))
    });
    Ok(if i16_exact {
        ScalarType::I16
    } else {
        ScalarType::F32
    })
}

/// Every plane rescaled into `ty`, in order, one file decoded and one plane converted at a
/// time; then MONOCHROME1 inverted within the data's range (v → lo + hi − v).
fn decode(
    planes: &[Frame],
    plane: &Plane,
    count: usize,
    ty: ScalarType,
    progress: &super::Progress,
) -> Result<VoxelData, String> {
    let raw = ConvertOptions::new().with_modality_lut(ModalityLutOption::None);
    // Reserved whole where the host allows: the headers' sizes were checked against the files'
    // lengths, so this is what the files hold.
    let mut data = match ty {
        ScalarType::U8 => VoxelData::U8(try_vec_with_capacity(count)?.into()),
        ScalarType::U16 => VoxelData::U16(try_vec_with_capacity(count)?.into()),
        ScalarType::I16 => VoxelData::I16(try_vec_with_capacity(count)?.into()),
        _ => VoxelData::F32(try_vec_with_capacity(count)?.into()),
    };
    let mut open: Option<(PathBuf, dicom_object::DefaultDicomObject)> = None;
    for (done, frame) in planes.iter().enumerate() {
        if open.as_ref().is_none_or(|(p, _)| *p != frame.path) {
            // Up to and including the pixel data: what follows it (padding, private trailers)
            // is never needed, nor checked by `lengths`.
            let object = match dicom_object::OpenFileOptions::new()
                .read_to(dicom_dictionary_std::tags::PIXEL_DATA)
                .open_file(&frame.path)
            {
                Ok(object) => Ok(object),
                // Its header was read as a legacy data set: so are its pixels.
                Err(_) if legacy::looks_legacy(&frame.path) => legacy::open(&frame.path),
                Err(e) => Err(e.to_string()),
            }
            .map_err(|e| format!("{}: {e}", frame.path.display()))?;
            open = Some((frame.path.clone(), object));
        }
        let (_, object) = open.as_ref().expect("opened above");
        use dicom_encoding::TransferSyntaxIndex;
        let undecodable = |e: dicom_pixeldata::Error| {
            let ts = &plane.transfer_syntax;
            let name = dicom_transfer_syntax_registry::TransferSyntaxRegistry
                .get(ts)
                .map_or("unknown", |t| t.name());
            format!(
                "{}: transfer syntax {ts} ({name}) could not be decoded: {e}",
                frame.path.display()
            )
        };
        let pixels: Vec<f64> = match plane.bits_allocated {
            32 => {
                let frames = frame_count(object);
                wide::frame_values(object, plane, frame.frame, frames)
                    .map_err(|e| format!("{}: {e}", frame.path.display()))?
            }
            _ => object
                .decode_pixel_data_frame(frame.frame)
                .map_err(undecodable)?
                .to_vec_frame_with_options(0, &raw)
                .map_err(undecodable)?,
        };
        if pixels.len() != (plane.rows * plane.columns) as usize {
            return Err(format!(
                "{}: a frame of {} pixels, Rows × Columns is {}",
                frame.path.display(),
                pixels.len(),
                plane.rows * plane.columns
            ));
        }
        let (slope, intercept) = frame.rescale;
        let values = pixels.into_iter().map(|v| v * slope + intercept);
        match &mut data {
            VoxelData::U8(d) => d.extend(values.map(|v| v as u8)),
            VoxelData::U16(d) => d.extend(values.map(|v| v as u16)),
            VoxelData::I16(d) => d.extend(values.map(|v| v as i16)),
            VoxelData::F32(d) => d.extend(values.map(|v| v as f32)),
        }
        progress.report(done as u64 + 1, planes.len() as u64);
    }
    if plane.monochrome1 {
        invert(&mut data);
    }
    Ok(data)
}

/// The frames a file's NumberOfFrames declares (1 where it has none).
fn frame_count(object: &InMemDicomObject) -> u32 {
    header::numbers(object, dicom_dictionary_std::tags::NUMBER_OF_FRAMES)
        .map_or(1, |v| v[0].max(1.0) as u32)
}

fn invert(data: &mut VoxelData) {
    fn flip<T: Copy + PartialOrd + Into<f64>>(values: &mut [T], back: impl Fn(f64) -> T) {
        let Some(&first) = values.first() else { return };
        let (lo, hi) = values.iter().fold((first, first), |(lo, hi), &v| {
            (if v < lo { v } else { lo }, if v > hi { v } else { hi })
        });
        let sum = lo.into() + hi.into();
        values.iter_mut().for_each(|v| *v = back(sum - (*v).into()));
    }
    match data {
        VoxelData::U8(d) => flip(d, |v| v as u8),
        VoxelData::U16(d) => flip(d, |v| v as u16),
        VoxelData::I16(d) => flip(d, |v| v as i16),
        VoxelData::F32(d) => flip(d, |v| v as f32),
    }
}
