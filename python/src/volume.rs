//! `_Volume`: a volume in memory for Python, read from a file or made from a numpy array
//! without a copy, with what Python shows of it (dims, spacing, range, provenance, the voxels
//! as a read-only array in (z, y, x) order).

use crate::array::ArrayVoxels;
use crate::errors::{to_python, volslice_error};
use numpy::ndarray::ArrayView3;
use numpy::{Element, PyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use volslice::source::channels::ChannelVolumes;
use volslice::source::VolumeSource;
use volslice::volume::{
    self, LoadOptions, OrientationMode, ScalarType, Selection, Volume, VoxelBuffer, VoxelData,
};

/// The voxels a `_Volume` holds: one volume, or several channels of one lattice.
pub enum Held {
    One(Box<Volume>),
    Channels(ChannelVolumes),
}

impl Held {
    pub fn source(&self) -> &dyn VolumeSource {
        match self {
            Held::One(v) => v.as_ref(),
            Held::Channels(c) => c,
        }
    }
}

#[pyclass(frozen, name = "_Volume", module = "volslice._volslice")]
pub struct PyVolume {
    pub held: Arc<Held>,
    /// Distinct for every volume made, so that a renderer knows when it is handed another.
    pub id: u64,
    /// The file it was read from, and what of it was picked (a saved scene names both).
    pub path: Option<String>,
    pub selection: Selection,
    pub orientation: OrientationMode,
}

fn next_id() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// `channels` volumes over the C-contiguous `array` of `dims` (x, y, z), channel slowest.
#[allow(clippy::too_many_arguments)]
fn channel_volumes<T: Element + Clone>(
    py: Python<'_>,
    array: &Bound<'_, PyAny>,
    dims: [usize; 3],
    spacing: [f64; 3],
    channels: usize,
    label: &str,
    wrap: fn(VoxelBuffer<T>) -> VoxelData,
    kind: ScalarType,
) -> PyResult<Vec<Volume>> {
    let count = volume::voxel_count(label, dims).map_err(|e| to_python(py, e.into()))?;
    (0..channels)
        .map(|c| {
            let voxels = ArrayVoxels::<T>::new(array, c * count..(c + 1) * count)?
                .ok_or_else(|| volslice_error(py, "the array holds fewer voxels than its shape"))?;
            let voxels = VoxelBuffer::shared(Arc::new(voxels));
            Volume::new(label, dims, spacing, wrap(voxels), kind)
                .map_err(|e| to_python(py, e.into()))
        })
        .collect()
}

#[pymethods]
impl PyVolume {
    /// A volume over a C-contiguous array of u1, u2, i2 or f4 of shape (z, y, x), or
    /// (c, z, y, x) with `channels`, read in place; `spacing` is (x, y, z).
    #[allow(clippy::too_many_arguments)] // Python's arguments, one each
    #[staticmethod]
    #[pyo3(signature = (array, kind, spacing, channels, label))]
    fn from_array(
        py: Python<'_>,
        array: &Bound<'_, PyAny>,
        kind: &str,
        spacing: [f64; 3],
        channels: bool,
        label: &str,
    ) -> PyResult<PyVolume> {
        let shape: Vec<usize> = array.getattr("shape")?.extract()?;
        let (count, zyx) = match (channels, shape.as_slice()) {
            (false, &[z, y, x]) => (1, [z, y, x]),
            (true, &[c, z, y, x]) => (c, [z, y, x]),
            _ => return Err(volslice_error(py, format!("an array of shape {shape:?}"))),
        };
        let dims = [zyx[2], zyx[1], zyx[0]];
        let volumes = match kind {
            "u1" => channel_volumes::<u8>(
                py,
                array,
                dims,
                spacing,
                count,
                label,
                VoxelData::U8,
                ScalarType::U8,
            ),
            "u2" => channel_volumes::<u16>(
                py,
                array,
                dims,
                spacing,
                count,
                label,
                VoxelData::U16,
                ScalarType::U16,
            ),
            "i2" => channel_volumes::<i16>(
                py,
                array,
                dims,
                spacing,
                count,
                label,
                VoxelData::I16,
                ScalarType::I16,
            ),
            "f4" => channel_volumes::<f32>(
                py,
                array,
                dims,
                spacing,
                count,
                label,
                VoxelData::F32,
                ScalarType::F32,
            ),
            other => Err(volslice_error(py, format!("voxels of type {other}"))),
        }?;
        let held = match channels {
            false => Held::One(Box::new(volumes.into_iter().next().expect("one channel"))),
            true => Held::Channels(
                ChannelVolumes::of_volumes(label, volumes).map_err(|e| to_python(py, e.into()))?,
            ),
        };
        Ok(PyVolume {
            held: Arc::new(held),
            id: next_id(),
            path: None,
            selection: Selection::default(),
            orientation: OrientationMode::Data,
        })
    }

    /// Reads a file or folder as `volslice render` does, with the GIL released.
    #[staticmethod]
    #[pyo3(signature = (path, series=None, time=None, level=None, channel=None, orientation="ras"))]
    fn load(
        py: Python<'_>,
        path: String,
        series: Option<String>,
        time: Option<usize>,
        level: Option<usize>,
        channel: Option<usize>,
        orientation: &str,
    ) -> PyResult<PyVolume> {
        let orientation = match orientation {
            "ras" => OrientationMode::Ras,
            "data" => OrientationMode::Data,
            other => {
                return Err(volslice_error(
                    py,
                    format!("orientation={other:?}: \"ras\" or \"data\""),
                ))
            }
        };
        let selection = Selection {
            frame: time,
            series,
            level,
            channel,
        };
        let options = LoadOptions {
            frame: time,
            channel,
            series: selection.series.clone(),
            level,
            orientation,
            ..LoadOptions::default()
        };
        let loaded = py.detach(|| volume::load(&path, &options));
        let volume = loaded.map_err(|e| to_python(py, e.into()))?;
        Ok(PyVolume {
            held: Arc::new(Held::One(Box::new(volume))),
            id: next_id(),
            path: Some(path),
            selection,
            orientation,
        })
    }

    /// Dims (x, y, z).
    #[getter]
    fn dims(&self) -> [usize; 3] {
        self.held.source().dims()
    }

    /// Spacing (x, y, z).
    #[getter]
    fn spacing(&self) -> [f64; 3] {
        self.held.source().spacing()
    }

    /// The data's smallest and largest finite value (over every channel).
    #[getter]
    fn range(&self) -> (f64, f64) {
        self.held.source().value_range()
    }

    #[getter]
    fn channels(&self) -> usize {
        self.held.source().channel_count()
    }

    #[getter]
    fn path(&self) -> Option<String> {
        self.path.clone()
    }

    /// The voxel type held: u1, u2, i2 or f4.
    #[getter]
    fn kind(&self) -> &'static str {
        match self.first_data() {
            VoxelData::U8(_) => "u1",
            VoxelData::U16(_) => "u2",
            VoxelData::I16(_) => "i2",
            VoxelData::F32(_) => "f4",
        }
    }

    /// Whether the voxels are read in place from the array they were made from.
    #[getter]
    fn shares_array(&self) -> bool {
        self.first_data().is_shared()
    }

    /// The address of the first voxel held (to check that an array is read in place).
    #[getter]
    fn data_address(&self) -> usize {
        match self.first_data() {
            VoxelData::U8(v) => v.as_ptr() as usize,
            VoxelData::U16(v) => v.as_ptr() as usize,
            VoxelData::I16(v) => v.as_ptr() as usize,
            VoxelData::F32(v) => v.as_ptr() as usize,
        }
    }

    /// (the time point read, how many the file holds), for a series.
    #[getter]
    fn time_points(&self) -> Option<(usize, usize)> {
        self.held.source().time_points()
    }

    /// Where the voxels came from, as `volslice info` says it.
    #[getter]
    fn provenance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        let Some(p) = self.held.source().source_provenance() else {
            dict.set_item("format", "array")?;
            return Ok(dict);
        };
        dict.set_item("format", &p.format)?;
        dict.set_item("frames", p.frames)?;
        dict.set_item("channels", p.channels)?;
        dict.set_item("origin", p.origin)?;
        dict.set_item("directions", p.directions.map(|d| d.0))?;
        dict.set_item("orientation", p.orientation.as_ref().map(|o| o.to_string()))?;
        let details = PyDict::new(py);
        for (k, v) in &p.details {
            details.set_item(k, v)?;
        }
        dict.set_item("details", details)?;
        dict.set_item("value_unit", p.value_unit.as_deref())?;
        Ok(dict)
    }

    /// The voxels as a numpy array of shape (z, y, x) over this volume's own memory (one
    /// channel); the caller makes it read-only.
    fn voxels<'py>(this: Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = this.py();
        let Held::One(volume) = this.get().held.as_ref() else {
            return Err(volslice_error(
                py,
                "a volume of several channels: index the array it was made from",
            ));
        };
        let [x, y, z] = volume.dims();
        let container = this.clone().into_any();
        macro_rules! view {
            ($v:expr) => {{
                let view = ArrayView3::from_shape((z, y, x), &$v[..])
                    .map_err(|e| volslice_error(py, e.to_string()))?;
                // SAFETY: the voxels belong to this frozen volume, which never changes or
                // moves them; the array holds `container`, and so the volume, alive.
                Ok(unsafe { PyArray3::borrow_from_array(&view, container) }.into_any())
            }};
        }
        match volume.data() {
            VoxelData::U8(v) => view!(v),
            VoxelData::U16(v) => view!(v),
            VoxelData::I16(v) => view!(v),
            VoxelData::F32(v) => view!(v),
        }
    }
}

impl PyVolume {
    fn first_data(&self) -> &VoxelData {
        match self.held.as_ref() {
            Held::One(v) => v.data(),
            Held::Channels(c) => c.channels()[0]
                .in_memory()
                .expect("channels made from arrays are in memory")
                .data(),
        }
    }
}
