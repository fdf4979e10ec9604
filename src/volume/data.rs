//! A volume in memory: its dims, spacing, voxels (x fastest: voxel (i, j, k) at index
//! `i + dims[0]·(j + dims[1]·k)`), value range and provenance, with the scalar types it may
//! hold and the error every reader returns. Pure CPU.

use super::buffer::VoxelBuffer;
use super::orientation::{Directions, OrientationNote};
use crate::untrusted::escape;
use std::fmt;

/// Scalar types a file may hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScalarType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    F32,
    F64,
}

impl ScalarType {
    pub fn size(self) -> usize {
        match self {
            ScalarType::U8 | ScalarType::I8 => 1,
            ScalarType::U16 | ScalarType::I16 => 2,
            ScalarType::U32 | ScalarType::I32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    /// Bytes a voxel takes once decoded (after the widening described above).
    pub fn decoded_size(self) -> usize {
        match self {
            ScalarType::U8 => 1,
            ScalarType::I8 | ScalarType::U16 | ScalarType::I16 => 2,
            ScalarType::U32 | ScalarType::I32 | ScalarType::F32 | ScalarType::F64 => 4,
        }
    }

    /// The short names the CLI takes (`--type`).
    pub fn from_cli(name: &str) -> Option<Self> {
        Some(match name {
            "u8" | "uint8" => ScalarType::U8,
            "i8" | "int8" => ScalarType::I8,
            "u16" | "uint16" => ScalarType::U16,
            "i16" | "int16" => ScalarType::I16,
            "u32" | "uint32" => ScalarType::U32,
            "i32" | "int32" => ScalarType::I32,
            "f32" | "float" => ScalarType::F32,
            "f64" | "double" => ScalarType::F64,
            _ => return None,
        })
    }
}

impl fmt::Display for ScalarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            ScalarType::U8 => "u8",
            ScalarType::I8 => "i8",
            ScalarType::U16 => "u16",
            ScalarType::I16 => "i16",
            ScalarType::U32 => "u32",
            ScalarType::I32 => "i32",
            ScalarType::F32 => "f32",
            ScalarType::F64 => "f64",
        };
        f.write_str(name)
    }
}

/// Voxels in the form they are kept in memory and uploaded from.
#[derive(Clone, Debug, PartialEq)]
pub enum VoxelData {
    U8(VoxelBuffer<u8>),
    U16(VoxelBuffer<u16>),
    I16(VoxelBuffer<i16>),
    F32(VoxelBuffer<f32>),
}

impl VoxelData {
    pub fn len(&self) -> usize {
        match self {
            VoxelData::U8(v) => v.len(),
            VoxelData::U16(v) => v.len(),
            VoxelData::I16(v) => v.len(),
            VoxelData::F32(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn bytes_per_voxel(&self) -> usize {
        match self {
            VoxelData::U8(_) => 1,
            VoxelData::U16(_) | VoxelData::I16(_) => 2,
            VoxelData::F32(_) => 4,
        }
    }

    /// Whether the voxels are another owner's memory read in place (`VoxelBuffer::shared`).
    pub fn is_shared(&self) -> bool {
        match self {
            VoxelData::U8(v) => v.is_shared(),
            VoxelData::U16(v) => v.is_shared(),
            VoxelData::I16(v) => v.is_shared(),
            VoxelData::F32(v) => v.is_shared(),
        }
    }

    /// The value of voxel `index` in the data's own units.
    #[inline]
    pub fn get(&self, index: usize) -> f32 {
        match self {
            VoxelData::U8(v) => v[index] as f32,
            VoxelData::U16(v) => v[index] as f32,
            VoxelData::I16(v) => v[index] as f32,
            VoxelData::F32(v) => v[index],
        }
    }

    /// All values as f32 (exact for every 8- and 16-bit type).
    pub fn to_f32(&self) -> Vec<f32> {
        (0..self.len()).map(|i| self.get(i)).collect()
    }

    fn min_max(&self) -> Option<(f64, f64)> {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for i in 0..self.len() {
            let v = self.get(i) as f64;
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        (lo <= hi).then_some((lo, hi))
    }
}

/// Why a volume could not be had: always names its source and the reason, with any control
/// character either holds escaped (both may repeat what a file says).
#[derive(Debug, thiserror::Error)]
#[error("{}: {}", escape(source_name), escape(reason))]
pub struct VolumeError {
    pub source_name: String,
    pub reason: String,
}

impl VolumeError {
    pub fn new(source_name: impl Into<String>, reason: impl Into<String>) -> Self {
        VolumeError {
            source_name: source_name.into(),
            reason: reason.into(),
        }
    }
}

/// Which volume of a file holding several was read: a NIfTI frame or OME-Zarr time point, a
/// DICOM series, an OME-Zarr level (what a saved scene must name to read it again).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Selection {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<usize>,
}

/// Where a volume came from, as `info` reports it: the format, the frame of a 4D file, the
/// orientation the file states and what was done with it, and format-specific facts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Provenance {
    pub format: String,
    /// (the frame read, how many the file holds), for files with a time axis.
    pub frames: Option<(usize, usize)>,
    /// (the channel read, how many the file holds), for files with a channel axis.
    pub channels: Option<(usize, usize)>,
    /// The voxel axes' RAS directions, where the file states them.
    pub directions: Option<Directions>,
    /// The file's first voxel's centre in RAS millimetres, where the file states it (in the
    /// file's indexing, before `load` reorients: `Volume::ras_mm` maps an index to RAS).
    pub origin: Option<[f64; 3]>,
    pub orientation: Option<OrientationNote>,
    /// Facts worth a line of `info` (rescale applied, spacing assumed, …).
    pub details: Vec<(String, String)>,
    /// The values' unit, where the file states one (an RT Dose's Gy).
    pub value_unit: Option<String>,
    /// Patient-identifying fields (DICOM), which `info` prints only with `--show-patient`.
    pub patient: Vec<(String, String)>,
    /// What `load` was asked to pick.
    pub selection: Selection,
}

/// A scalar volume on a regular grid.
#[derive(Clone, Debug)]
pub struct Volume {
    dims: [usize; 3],
    spacing: [f64; 3],
    data: VoxelData,
    source_type: ScalarType,
    range: (f64, f64),
    label: String,
    provenance: Provenance,
}

/// The most channels a reader takes from a file that interleaves them (a header claiming more
/// is corrupt, or is not a volume).
pub const MAX_CHANNELS: usize = 64;

/// The channel to read of `channels` (`asked`, else 0, with a warning naming the others when
/// none was asked for); out of range, an error naming `axis` (what the file calls them).
pub fn chosen_channel(
    name: &str,
    asked: Option<usize>,
    channels: usize,
    axis: &str,
) -> Result<usize, String> {
    let picked = asked.unwrap_or(0);
    if picked >= channels {
        return Err(format!(
            "--channel {picked}: {axis} holds {channels} (0..={})",
            channels.saturating_sub(1)
        ));
    }
    if asked.is_none() && channels > 1 {
        log::warn!("{name}: {axis} holds {channels}; 0 is read (--channel C picks another)");
    }
    Ok(picked)
}

/// Component `pick` of every voxel of `bytes`, whose voxels each hold `channels` components of
/// `size` bytes one after another (a MetaImage's or an NRRD's interleaved channels).
pub fn interleaved_channel(bytes: Vec<u8>, size: usize, channels: usize, pick: usize) -> Vec<u8> {
    if channels == 1 {
        return bytes;
    }
    bytes
        .chunks_exact(size * channels)
        .flat_map(|voxel| &voxel[pick * size..(pick + 1) * size])
        .copied()
        .collect()
}

/// The largest side any reader accepts, far above any device's 3D image limit, so that a corrupt
/// header fails here with a message rather than as an allocation.
pub const MAX_SIDE: usize = 1 << 16;

impl Volume {
    /// Builds a volume, checking that the voxel count matches the dims and that spacing is positive.
    /// Non-finite float voxels are replaced by the smallest finite value (they have no colour).
    pub fn new(
        label: impl Into<String>,
        dims: [usize; 3],
        spacing: [f64; 3],
        mut data: VoxelData,
        source_type: ScalarType,
    ) -> Result<Self, VolumeError> {
        let label = label.into();
        let count = voxel_count(&label, dims)?;
        if data.len() != count {
            return Err(VolumeError::new(
                label,
                format!(
                    "{} voxels for dims {}×{}×{} ({count} expected)",
                    data.len(),
                    dims[0],
                    dims[1],
                    dims[2]
                ),
            ));
        }
        check_spacing(spacing).map_err(|e| VolumeError::new(&label, e))?;
        let Some(range) = data.min_max() else {
            return Err(VolumeError::new(label, "no finite voxel value"));
        };
        if let VoxelData::F32(values) = &mut data {
            let replaced = values.iter().filter(|v| !v.is_finite()).count();
            if replaced > 0 {
                log::warn!("{label}: {replaced} non-finite voxels set to {}", range.0);
                values
                    .iter_mut()
                    .filter(|v| !v.is_finite())
                    .for_each(|v| *v = range.0 as f32);
            }
        }
        Ok(Volume {
            dims,
            spacing,
            data,
            source_type,
            range,
            label,
            provenance: Provenance::default(),
        })
    }

    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }

    /// The RAS position in millimetres of a (continuous) voxel index of this volume, where the
    /// file states its origin and axes: back through what `load` did to reorient it to the
    /// file's index, then through the file's transform. `None` where the file states neither.
    pub fn ras_mm(&self, index: [f64; 3]) -> Option<[f64; 3]> {
        let p = &self.provenance;
        let (origin, directions) = (p.origin?, p.directions?);
        let (mut file_index, mut file_spacing) = (index, self.spacing);
        if let Some(note) = p.orientation.as_ref().filter(|n| n.applied) {
            let how = note.found;
            for (r, &at) in index.iter().enumerate() {
                let a = how.axes[r];
                file_index[a] = match how.flips[r] {
                    true => (self.dims[r] - 1) as f64 - at,
                    false => at,
                };
                file_spacing[a] = self.spacing[r];
            }
        }
        let mut ras = glam::DVec3::from(origin);
        for a in 0..3 {
            let axis = glam::DVec3::from(directions.0[a]).normalize_or_zero();
            ras += axis * (file_index[a] * file_spacing[a]);
        }
        Some(ras.to_array())
    }

    /// The volume with its provenance set (readers call this last).
    pub fn with_provenance(mut self, provenance: Provenance) -> Self {
        self.provenance = provenance;
        self
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    pub fn spacing(&self) -> [f64; 3] {
        self.spacing
    }
    pub fn set_spacing(&mut self, spacing: [f64; 3]) -> Result<(), VolumeError> {
        check_spacing(spacing).map_err(|e| VolumeError::new(&self.label, e))?;
        self.spacing = spacing;
        Ok(())
    }
    pub fn data(&self) -> &VoxelData {
        &self.data
    }
    /// The scalar type of the source, before any widening.
    pub fn source_type(&self) -> ScalarType {
        self.source_type
    }
    /// The data's smallest and largest finite value.
    pub fn value_range(&self) -> (f64, f64) {
        self.range
    }
    pub fn label(&self) -> &str {
        &self.label
    }
    pub fn voxel_count(&self) -> usize {
        self.data.len()
    }
    /// Bytes of voxels as held in memory (and uploaded).
    pub fn bytes(&self) -> u64 {
        (self.data.len() * self.data.bytes_per_voxel()) as u64
    }
    /// The box's extent E = dims × spacing.
    pub fn extent(&self) -> [f64; 3] {
        [
            self.dims[0] as f64 * self.spacing[0],
            self.dims[1] as f64 * self.spacing[1],
            self.dims[2] as f64 * self.spacing[2],
        ]
    }
    pub fn min_spacing(&self) -> f64 {
        self.spacing[0].min(self.spacing[1]).min(self.spacing[2])
    }
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Fractions of voxels in `bins` equal bins from min to max.
    pub fn histogram(&self, bins: usize) -> Vec<f64> {
        let (lo, hi) = self.range;
        let mut counts = vec![0usize; bins.max(1)];
        let width = (hi - lo).max(f64::MIN_POSITIVE);
        for i in 0..self.data.len() {
            let t = (self.data.get(i) as f64 - lo) / width;
            let bin = ((t * bins as f64) as usize).min(bins - 1);
            counts[bin] += 1;
        }
        let total = self.data.len() as f64;
        counts.into_iter().map(|c| c as f64 / total).collect()
    }

    /// Raw voxel bytes, little endian, x fastest (the bytes `manifest.json` hashes), in the
    /// source's type where it was kept and in the widened type otherwise.
    pub fn le_bytes(&self) -> Vec<u8> {
        match &self.data {
            VoxelData::U8(v) => v.to_vec(),
            VoxelData::U16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            VoxelData::I16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            VoxelData::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
}

/// The spacings a volume may have: finite, and between `MIN_SPACING` and `MAX_SPACING`, so that
/// the box and the squares of its distances stay well inside the device's f32 range.
pub const MIN_SPACING: f64 = 1e-12;
pub const MAX_SPACING: f64 = 1e12;

pub fn check_spacing(spacing: [f64; 3]) -> Result<(), String> {
    match spacing
        .iter()
        .enumerate()
        .find(|(_, s)| !(**s >= MIN_SPACING && **s <= MAX_SPACING))
    {
        None => Ok(()),
        Some((axis, s)) => Err(format!(
            "spacing {s} on axis {axis} (of {} × {} × {}): each spacing must be finite and between {MIN_SPACING:e} and {MAX_SPACING:e}",
            spacing[0], spacing[1], spacing[2]
        )),
    }
}

/// dims[0]·dims[1]·dims[2], refusing zero, oversize or overflowing dims.
pub fn voxel_count(source_name: &str, dims: [usize; 3]) -> Result<usize, VolumeError> {
    if dims.iter().any(|&d| d == 0 || d > MAX_SIDE) {
        return Err(VolumeError::new(
            source_name,
            format!(
                "dims {}×{}×{} must each be between 1 and {MAX_SIDE}",
                dims[0], dims[1], dims[2]
            ),
        ));
    }
    dims.iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| VolumeError::new(source_name, "dims overflow the address space"))
}

/// Decodes `count` voxels of `ty` from `bytes` (which must hold exactly that many) into the
/// in-memory form.
pub fn decode_voxels(bytes: &[u8], ty: ScalarType, big_endian: bool) -> VoxelData {
    macro_rules! read {
        ($t:ty) => {
            bytes.chunks_exact(std::mem::size_of::<$t>()).map(|c| {
                let array = c.try_into().expect("chunks_exact yields exact chunks");
                if big_endian {
                    <$t>::from_be_bytes(array)
                } else {
                    <$t>::from_le_bytes(array)
                }
            })
        };
    }
    match ty {
        ScalarType::U8 => VoxelData::U8(bytes.to_vec().into()),
        ScalarType::I8 => VoxelData::I16(bytes.iter().map(|&b| b as i8 as i16).collect()),
        ScalarType::U16 => VoxelData::U16(read!(u16).collect()),
        ScalarType::I16 => VoxelData::I16(read!(i16).collect()),
        ScalarType::U32 => VoxelData::F32(read!(u32).map(|v| v as f32).collect()),
        ScalarType::I32 => VoxelData::F32(read!(i32).map(|v| v as f32).collect()),
        ScalarType::F32 => VoxelData::F32(read!(f32).collect()),
        ScalarType::F64 => VoxelData::F32(read!(f64).map(|v| v as f32).collect()),
    }
}
