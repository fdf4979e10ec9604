//! OME-Zarr (NGFF 0.4 on Zarr v2, 0.5 on Zarr v3) through `zarrs`: the multiscale's level 0 or
//! `--level L`, spacing from the level's and the multiscale's `coordinateTransformations`
//! scales, axis order from `axes` (x, y, z of type space; a time or channel axis reads index
//! 0, or `--time T` on time). The array is read a slab of chunks at a time into the volume,
//! after its size is checked against the host-memory limit. Pure CPU.

use super::input::try_vec_with_capacity;
use super::{voxel_count, LoadOptions, Provenance, ScalarType, Volume, VolumeError, VoxelData};
use serde_json::Value;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;
use zarrs::array::{Array, DataType};
use zarrs::array_subset::ArraySubset;
use zarrs::filesystem::FilesystemStore;
use zarrs::group::Group;

/// Whether `path` is a Zarr store: named `.zarr`, or a folder holding Zarr metadata.
pub fn is_store(path: &Path) -> bool {
    let named = path
        .file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.to_ascii_lowercase().ends_with(".zarr"));
    named || is_partial(path) || path.join(".zattrs").is_file() || path.join("zarr.json").is_file()
}

/// One level of a multiscale: where its array is and its scale per axis.
#[derive(Clone, Debug)]
pub(crate) struct Level {
    pub path: String,
    pub scale: Vec<f64>,
}

/// The multiscale's axes and levels.
#[derive(Clone, Debug)]
pub(crate) struct Multiscale {
    pub version: String,
    pub axes: Vec<(String, String, Option<String>)>,
    pub levels: Vec<Level>,
}

/// What the folder an unfinished `volslice convert` writes in ends with (`source::staging`).
pub const PARTIAL_SUFFIX: &str = ".volslice-partial";
/// The marker in that folder, locked while its convert runs.
pub const CONVERT_MARKER: &str = "volslice-convert.lock";

/// Whether `dir` is the folder of an unfinished `volslice convert` (by its name or its marker).
pub fn is_partial(dir: &Path) -> bool {
    let named = dir
        .file_name()
        .is_some_and(|n| n.to_string_lossy().ends_with(PARTIAL_SUFFIX));
    named || dir.join(CONVERT_MARKER).is_file()
}

/// `reason` why `dir` is not an image, unless `dir` is an unfinished convert's: then that.
pub(crate) fn unless_partial(dir: &Path, reason: String) -> String {
    match is_partial(dir) {
        true => "a partial store left by a `volslice convert` that did not finish (or is still \
                 running): convert again, or remove it (rm -r)"
            .to_string(),
        false => reason,
    }
}

/// Reads level `options.level` (default 0) of the store's first multiscale.
pub fn read(path: &Path, options: &LoadOptions) -> Result<Volume, VolumeError> {
    let name = path.display().to_string();
    let fail = |reason: String| VolumeError::new(&name, reason);
    let store =
        Arc::new(FilesystemStore::new(path).map_err(|e| fail(format!("not a Zarr store: {e}")))?);
    let group = Group::open(store.clone(), "/")
        .map_err(|e| fail(unless_partial(path, format!("not a Zarr group: {e}"))))?;
    let multiscale = multiscale(group.attributes()).map_err(|e| fail(unless_partial(path, e)))?;
    let level_index = options.level.unwrap_or(0);
    let level = multiscale.levels.get(level_index).ok_or_else(|| {
        fail(format!(
            "--level {level_index}: the multiscale has {} levels (0..={})",
            multiscale.levels.len(),
            multiscale.levels.len().saturating_sub(1)
        ))
    })?;
    let array_path = format!("/{}", level.path.trim_start_matches('/'));
    let array = Array::open(store, &array_path)
        .map_err(|e| fail(format!("level {level_index} ({}): {e}", level.path)))?;
    let shape = array.shape().to_vec();
    if shape.len() != multiscale.axes.len() {
        return Err(fail(format!(
            "level {level_index} has {} dimensions, the axes name {}",
            shape.len(),
            multiscale.axes.len()
        )));
    }
    let spatial = |axis: &str| {
        multiscale
            .axes
            .iter()
            .position(|(n, _, _)| n == axis)
            .ok_or_else(|| fail(format!("no '{axis}' axis among {:?}", multiscale.axes)))
    };
    let [ix, iy, iz] = [spatial("x")?, spatial("y")?, spatial("z")?];
    if !(iz < iy && iy < ix) || (iz + 1..shape.len()).any(|i| ![iy, ix].contains(&i)) {
        return Err(fail(format!(
            "axes {:?}: NGFF orders them ending z, y, x",
            multiscale.axes
        )));
    }
    let dims = [ix, iy, iz].map(|i| shape[i] as usize);
    let count = voxel_count(&name, dims)?;
    let ty = scalar_type(array.data_type()).map_err(&fail)?;
    options.host.check(count, ty).map_err(&fail)?;
    let picks = (options.frame, options.channel);
    let fixed = other_axes(&multiscale, &shape, [ix, iy, iz], picks).map_err(&fail)?;
    let parts = Parts {
        fixed: &fixed,
        progress: &options.progress,
    };
    let data = read_slabs(&array, &shape, [ix, iy, iz], parts, ty, count).map_err(&fail)?;
    let spacing = [ix, iy, iz].map(|i| level.scale[i]);
    let unit = multiscale.axes[ix]
        .2
        .clone()
        .unwrap_or_else(|| "unitless".into());
    let provenance = Provenance {
        format: format!(
            "OME-Zarr {} (level {level_index} of {})",
            multiscale.version,
            multiscale.levels.len()
        ),
        details: vec![
            ("levels".into(), levels_text(&multiscale, level_index)),
            ("unit".into(), unit),
        ],
        frames: axis_length(&multiscale, &shape, "time").map(|n| (options.frame.unwrap_or(0), n)),
        channels: axis_length(&multiscale, &shape, "channel")
            .filter(|&n| n > 1)
            .map(|n| (options.channel.unwrap_or(0), n)),
        ..Provenance::default()
    };
    Ok(Volume::new(&name, dims, spacing, data, ty)?.with_provenance(provenance))
}

/// How long the (first) axis of `kind` is, if there is one.
fn axis_length(multiscale: &Multiscale, shape: &[u64], kind: &str) -> Option<usize> {
    let axis = multiscale.axes.iter().position(|(_, k, _)| k == kind)?;
    Some(shape[axis] as usize)
}

/// The one index each non-spatial axis reads: the time point and channel asked for (0 by
/// default; a channel not asked for among several is said, never dropped silently).
pub(crate) fn other_axes(
    multiscale: &Multiscale,
    shape: &[u64],
    spatial: [usize; 3],
    (frame, channel): (Option<usize>, Option<usize>),
) -> Result<Vec<u64>, String> {
    let mut fixed = vec![0u64; shape.len()];
    for (i, (axis, kind, _)) in multiscale.axes.iter().enumerate() {
        if spatial.contains(&i) {
            continue;
        }
        let (index, flag, what) = match kind.as_str() {
            "time" => (frame, "--time", "time points"),
            _ => (channel, "--channel", "channels"),
        };
        let at = index.unwrap_or(0) as u64;
        if at >= shape[i] {
            return Err(format!(
                "{flag} {at}: axis '{axis}' has {} {what} (0..={})",
                shape[i],
                shape[i].saturating_sub(1)
            ));
        }
        if shape[i] > 1 && index.is_none() && kind != "time" {
            log::warn!(
                "axis '{axis}' holds {} {what}; 0 is read ({flag} C picks another)",
                shape[i]
            );
        }
        fixed[i] = at;
    }
    let picks = [
        (frame, "time", "--time picks a time point"),
        (channel, "channel", "--channel picks a channel"),
    ];
    // Index 0 of an axis a store lacks is its one image, as every other reader has it.
    for (asked, kind, what) in picks {
        if asked.is_some_and(|i| i > 0) && !multiscale.axes.iter().any(|(_, k, _)| k == kind) {
            return Err(format!("{what}, and this store has no {kind} axis"));
        }
    }
    Ok(fixed)
}

fn levels_text(multiscale: &Multiscale, current: usize) -> String {
    multiscale
        .levels
        .iter()
        .enumerate()
        .map(|(i, l)| format!("{}{}", l.path, if i == current { " (read)" } else { "" }))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The first multiscale of the group's attributes (0.4: `multiscales`; 0.5: `ome.multiscales`).
pub(crate) fn multiscale(
    attributes: &serde_json::Map<String, Value>,
) -> Result<Multiscale, String> {
    let (ome, version) = match attributes.get("ome") {
        Some(ome) => (
            ome,
            ome.get("version").and_then(Value::as_str).unwrap_or("0.5"),
        ),
        None => (&Value::Object(attributes.clone()), "0.4"),
    };
    let multiscales = ome
        .get("multiscales")
        .and_then(Value::as_array)
        .ok_or("no multiscales in the group's attributes: not an OME-Zarr image")?;
    let first = multiscales.first().ok_or("an empty list of multiscales")?;
    let version = first
        .get("version")
        .and_then(Value::as_str)
        .unwrap_or(version)
        .to_string();
    let axes: Vec<(String, String, Option<String>)> = first
        .get("axes")
        .and_then(Value::as_array)
        .ok_or("the multiscale has no axes")?
        .iter()
        .map(|axis| match axis {
            Value::String(name) => Ok((name.clone(), kind_of(name).into(), None)),
            Value::Object(a) => {
                let name = a
                    .get("name")
                    .and_then(Value::as_str)
                    .ok_or("an axis without a name")?;
                let kind = a
                    .get("type")
                    .and_then(Value::as_str)
                    .unwrap_or(kind_of(name));
                let unit = a.get("unit").and_then(Value::as_str).map(str::to_string);
                Ok((name.to_string(), kind.to_string(), unit))
            }
            _ => Err("an axis that is neither a name nor an object".to_string()),
        })
        .collect::<Result<_, _>>()?;
    let global = scale_of(first, axes.len())?;
    let levels = first
        .get("datasets")
        .and_then(Value::as_array)
        .ok_or("the multiscale has no datasets")?
        .iter()
        .map(|d| {
            let path = d
                .get("path")
                .and_then(Value::as_str)
                .ok_or("a dataset without a path")?;
            let own = scale_of(d, axes.len())?;
            let scale = own.iter().zip(&global).map(|(a, b)| a * b).collect();
            Ok(Level {
                path: path.to_string(),
                scale,
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    if levels.is_empty() {
        return Err("the multiscale lists no datasets".into());
    }
    Ok(Multiscale {
        version,
        axes,
        levels,
    })
}

fn kind_of(axis: &str) -> &'static str {
    match axis {
        "x" | "y" | "z" => "space",
        "t" => "time",
        _ => "channel",
    }
}

/// The product of the `scale` transformations of `node` (1 on every axis without one).
fn scale_of(node: &Value, axes: usize) -> Result<Vec<f64>, String> {
    let mut scale = vec![1.0; axes];
    let Some(list) = node
        .get("coordinateTransformations")
        .and_then(Value::as_array)
    else {
        return Ok(scale);
    };
    for transform in list
        .iter()
        .filter(|t| t.get("type").and_then(Value::as_str) == Some("scale"))
    {
        let values: Vec<f64> = transform
            .get("scale")
            .and_then(Value::as_array)
            .ok_or("a scale transformation without a scale list (a 'path' to one is not read)")?
            .iter()
            .map(|v| {
                v.as_f64()
                    .filter(|s| s.is_finite() && *s > 0.0)
                    .ok_or("a scale that is not a positive number")
            })
            .collect::<Result<_, _>>()?;
        if values.len() != axes {
            return Err(format!(
                "a scale of {} values for {axes} axes",
                values.len()
            ));
        }
        scale.iter_mut().zip(values).for_each(|(s, v)| *s *= v);
    }
    Ok(scale)
}

pub(crate) fn scalar_type(data_type: &DataType) -> Result<ScalarType, String> {
    Ok(match data_type {
        DataType::UInt8 => ScalarType::U8,
        DataType::Int8 => ScalarType::I8,
        DataType::UInt16 => ScalarType::U16,
        DataType::Int16 => ScalarType::I16,
        DataType::UInt32 => ScalarType::U32,
        DataType::Int32 => ScalarType::I32,
        DataType::Float32 => ScalarType::F32,
        DataType::Float64 => ScalarType::F64,
        other => {
            return Err(format!(
                "data type {other:?}: u8, i8, u16, i16, u32, i32, f32 or f64 are read"
            ))
        }
    })
}

/// The indices the non-spatial axes read, and whom to tell of each slab.
struct Parts<'a> {
    fixed: &'a [u64],
    progress: &'a super::Progress,
}

/// The volume, x fastest, read one z slab of chunks at a time.
fn read_slabs(
    array: &Array<FilesystemStore>,
    shape: &[u64],
    [ix, iy, iz]: [usize; 3],
    Parts { fixed, progress }: Parts,
    ty: ScalarType,
    count: usize,
) -> Result<VoxelData, String> {
    let slab = array
        .chunk_shape(&vec![0; shape.len()])
        .map_err(|e| e.to_string())?[iz]
        .get();
    // Absent chunks are the fill value, so a store may rightly declare more than it holds on
    // disk: the voxels are reserved whole, and a host that refuses is an error, not an abort.
    let mut data = match ty {
        ScalarType::U8 => VoxelData::U8(try_vec_with_capacity(count)?.into()),
        ScalarType::U16 => VoxelData::U16(try_vec_with_capacity(count)?.into()),
        ScalarType::I8 | ScalarType::I16 => VoxelData::I16(try_vec_with_capacity(count)?.into()),
        _ => VoxelData::F32(try_vec_with_capacity(count)?.into()),
    };
    let mut z = 0;
    while z < shape[iz] {
        let end = (z + slab).min(shape[iz]);
        let ranges: Vec<Range<u64>> = (0..shape.len())
            .map(|i| match i {
                _ if i == iz => z..end,
                _ if i == iy || i == ix => 0..shape[i],
                _ => fixed[i]..fixed[i] + 1,
            })
            .collect();
        let subset = ArraySubset::new_with_ranges(&ranges);
        // C order with the axes ending z, y, x (as NGFF orders them) is x fastest.
        macro_rules! take {
            ($t:ty, $into:expr, $target:expr) => {{
                let values: Vec<$t> = array
                    .retrieve_array_subset_elements(&subset)
                    .map_err(|e| format!("z {z}..{end}: {e}"))?;
                $target.extend(values.into_iter().map($into));
            }};
        }
        match (&mut data, ty) {
            (VoxelData::U8(d), _) => take!(u8, |v| v, d),
            (VoxelData::U16(d), _) => take!(u16, |v| v, d),
            (VoxelData::I16(d), ScalarType::I8) => take!(i8, i16::from, d),
            (VoxelData::I16(d), _) => take!(i16, |v| v, d),
            (VoxelData::F32(d), ScalarType::U32) => take!(u32, |v| v as f32, d),
            (VoxelData::F32(d), ScalarType::I32) => take!(i32, |v| v as f32, d),
            (VoxelData::F32(d), ScalarType::F64) => take!(f64, |v| v as f32, d),
            (VoxelData::F32(d), _) => take!(f32, |v| v, d),
        }
        z = end;
        progress.report(z, shape[iz]);
    }
    Ok(data)
}
