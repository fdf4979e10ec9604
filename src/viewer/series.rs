//! A time series as the viewer holds it: how its time points are read, which is shown, whether
//! it plays and at what rate, and the next time point read ahead on a thread of its own (where
//! the host budget holds two time points), with what each step took to its first frame.

use super::shown::TimeState;
use crate::blocking::{Analysis, BlockGrid};
use crate::error::Error;
use crate::source::VolumeSource;
use crate::units::format_bytes;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

/// Reads time point t of the series.
pub type OpenTime = dyn Fn(usize) -> Result<Box<dyn VolumeSource + Send>, Error> + Send + Sync;

/// A time series the viewer plays: how many time points, which is shown first, and how each is
/// read.
pub struct TimeSeries {
    pub count: usize,
    pub first: usize,
    pub open: Arc<OpenTime>,
    /// `--max-host-memory`: a time point is read ahead only where two fit under it.
    pub host_limit: u64,
    /// Whether the next time point is read ahead and staged at all (`--no-prefetch`: never).
    pub prefetch: bool,
    /// Frames a second while playing.
    pub fps: f64,
}

/// A time point read and analysed, ready to be shown.
pub(super) struct Loaded {
    pub(super) time: usize,
    pub(super) volume: Box<dyn VolumeSource + Send>,
    pub(super) analysis: Analysis,
}

/// The series' state in a running viewer.
pub(super) struct Playback {
    pub(super) series: TimeSeries,
    /// The time point shown (what a renderer made again holds).
    pub(super) shown: usize,
    pub(super) playing: bool,
    /// When the shown time point was shown.
    pub(super) shown_at: Option<Instant>,
    /// The next time point being read, on its thread.
    pub(super) reading: Option<(usize, JoinHandle<Result<Loaded, Error>>)>,
    /// The next time point, read.
    pub(super) ready: Option<Loaded>,
    /// A step asked for and not yet presented: when it was asked, and whether it was staged.
    pub(super) asked: Option<(Instant, bool)>,
    /// Each step's time from being asked for to its first frame presented, staged or not.
    pub(super) staged_ms: Vec<f64>,
    pub(super) unstaged_ms: Vec<f64>,
    /// Intervals between presented frames while playing.
    pub(super) playing_interval_ms: Vec<f64>,
    /// Whether two time points fit the host budget (else nothing is read ahead).
    pub(super) host_ahead: bool,
    /// The time point last offered to the device for staging (tried once: a budget without
    /// room is not planned again every frame).
    pub(super) offered: Option<usize>,
}

impl Playback {
    pub(super) fn new(series: TimeSeries, bytes_per_time: u64) -> Playback {
        let host_ahead = series.prefetch && bytes_per_time.saturating_mul(2) <= series.host_limit;
        if series.prefetch && !host_ahead {
            println!(
                "viewer: a time point holds {} and --max-host-memory {}: two do not fit, so none is read ahead",
                format_bytes(bytes_per_time),
                format_bytes(series.host_limit)
            );
        }
        Playback {
            shown: series.first,
            series,
            playing: false,
            shown_at: None,
            reading: None,
            ready: None,
            asked: None,
            staged_ms: Vec::new(),
            unstaged_ms: Vec::new(),
            playing_interval_ms: Vec::new(),
            host_ahead,
            offered: None,
        }
    }

    /// What the panel shows of the series.
    pub(super) fn state(&self) -> TimeState {
        TimeState {
            shown: self.shown,
            count: self.series.count,
            playing: self.playing,
            fps: self.series.fps,
        }
    }

    pub(super) fn after(&self, time: usize) -> usize {
        (time + 1) % self.series.count
    }

    /// Starts reading time point `time` on a thread, unless it is read or being read.
    pub(super) fn read_ahead(&mut self, time: usize, grid: Option<(BlockGrid, bool)>) {
        if !self.host_ahead
            || self.ready.as_ref().is_some_and(|l| l.time == time)
            || self.reading.as_ref().is_some_and(|(t, _)| *t == time)
        {
            return;
        }
        let Some(grid) = grid else { return };
        // An older read goes on to its end on its own; what it read is dropped.
        self.ready = None;
        let open = self.series.open.clone();
        let handle = std::thread::spawn(move || load(&*open, time, &grid));
        self.reading = Some((time, handle));
    }

    /// What was read ahead, once its thread is done (without waiting for it).
    pub(super) fn collect(&mut self) -> Result<(), Error> {
        if self.reading.as_ref().is_some_and(|(_, h)| h.is_finished()) {
            let (_, handle) = self.reading.take().expect("checked");
            let loaded = handle.join().map_err(|_| {
                Error::Scene("the thread reading a time point ahead panicked".into())
            })??;
            self.ready = Some(loaded);
        }
        Ok(())
    }

    /// Time point `time`, read: what was read ahead, what is being read (waited for), or read now.
    pub(super) fn take(&mut self, time: usize, grid: &(BlockGrid, bool)) -> Result<Loaded, Error> {
        if let Some(loaded) = self.ready.take_if(|l| l.time == time) {
            return Ok(loaded);
        }
        if let Some((_, handle)) = self.reading.take_if(|(t, _)| *t == time) {
            return handle.join().map_err(|_| {
                Error::Scene("the thread reading a time point ahead panicked".into())
            })?;
        }
        load(&*self.series.open, time, grid)
    }
}

fn load(
    open: &OpenTime,
    time: usize,
    (grid, decimate): &(BlockGrid, bool),
) -> Result<Loaded, Error> {
    let volume = open(time)?;
    let analysis = volume.analysis(grid, *decimate)?;
    Ok(Loaded {
        time,
        volume,
        analysis,
    })
}
