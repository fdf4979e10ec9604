//! How a volume is to be read: a raw file's layout as the user states it, the host-memory
//! limit, which frame, series or level, the orientation, and a progress callback.

use super::data::ScalarType;
use super::input::HostLimits;
use super::orientation::OrientationMode;

/// How to read a volume: the layout of a raw file as the user states it (`--dims`, `--type`,
/// `--spacing`, `--big-endian`), and the host-memory limit every reader keeps to.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    pub dims: Option<[usize; 3]>,
    pub scalar_type: Option<ScalarType>,
    pub spacing: Option<[f64; 3]>,
    pub big_endian: bool,
    pub host: HostLimits,
    /// Which frame of a 4D file (NIfTI), 0 by default.
    pub frame: Option<usize>,
    /// Which channel of a multi-channel file (an OME-Zarr `c` axis, a MetaImage's
    /// `ElementNumberOfChannels`, a 5D NIfTI's dim[5]), 0 by default.
    pub channel: Option<usize>,
    /// Which DICOM series of a folder holding several (its SeriesInstanceUID).
    pub series: Option<String>,
    /// Which level of an OME-Zarr multiscale, 0 (the finest) by default.
    pub level: Option<usize>,
    /// Told (done, total) as a reader that reads in parts (DICOM planes, TIFF pages, OME-Zarr
    /// slabs) finishes each; the CLI draws it as a bar.
    pub progress: Progress,
    pub orientation: OrientationMode,
}

/// A reader's progress callback: (parts done, parts in all). Silent by default.
#[derive(Clone, Default)]
pub struct Progress(Option<std::sync::Arc<dyn Fn(u64, u64) + Send + Sync>>);

impl Progress {
    pub fn new(report: impl Fn(u64, u64) + Send + Sync + 'static) -> Progress {
        Progress(Some(std::sync::Arc::new(report)))
    }

    pub fn report(&self, done: u64, total: u64) {
        if let Some(report) = &self.0 {
            report(done, total);
        }
    }
}

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "Progress(on)"
        } else {
            "Progress(off)"
        })
    }
}
