//! Several channels of one volume drawn together (`--channel all`, a scene's `"channels"`):
//! each channel a source of the same lattice (a `Volume` in memory, or a store's channel
//! streamed), read as the renderer reads any source, with the planner's analysis made per
//! channel and summed (`Analysis::of_channels`).

use super::cache::CacheReport;
use super::{BlockVoxels, Kind, Shape, VolumeSource};
use crate::blocking::{Analysis, BlockGrid, BlockIndex};
use crate::scene::MAX_CHANNELS;
use crate::volume::{Provenance, Volume, VolumeError};

/// One channel's source.
pub type Channel = Box<dyn VolumeSource + Send>;

/// Two to `MAX_CHANNELS` channels of one lattice.
pub struct ChannelVolumes {
    label: String,
    channels: Vec<Channel>,
}

impl ChannelVolumes {
    /// Channels held in memory (`new` with each boxed).
    pub fn of_volumes(file: &str, channels: Vec<Volume>) -> Result<ChannelVolumes, VolumeError> {
        let boxed = channels
            .into_iter()
            .map(|v| Box::new(v) as Channel)
            .collect();
        ChannelVolumes::new(file, boxed)
    }

    /// The channels of `file`, which must share dims, spacing and voxel type.
    pub fn new(file: &str, channels: Vec<Channel>) -> Result<ChannelVolumes, VolumeError> {
        let invalid = |reason: String| VolumeError::new(file, reason);
        if !(2..=MAX_CHANNELS).contains(&channels.len()) {
            return Err(invalid(format!(
                "its channel axis holds {}; 2 to {MAX_CHANNELS} channels are drawn together (--channel C reads one)",
                channels.len()
            )));
        }
        let first = &channels[0];
        for (c, channel) in channels.iter().enumerate().skip(1) {
            if channel.dims() != first.dims()
                || channel.spacing() != first.spacing()
                || channel.kind() != first.kind()
            {
                return Err(invalid(format!(
                    "channel {c} is {:?} of {:?} at {:?}, channel 0 {:?} of {:?} at {:?}: channels drawn together share a lattice and a type",
                    channel.dims(),
                    channel.kind(),
                    channel.spacing(),
                    first.dims(),
                    first.kind(),
                    first.spacing()
                )));
            }
        }
        Ok(ChannelVolumes {
            label: format!("{} ({} channels)", first.label(), channels.len()),
            channels,
        })
    }

    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Every channel's volume, where all are held in memory (what the CPU reference and
    /// `info` read).
    pub fn volumes(&self) -> Option<Vec<&Volume>> {
        self.channels.iter().map(|c| c.in_memory()).collect()
    }
}

impl Shape for ChannelVolumes {
    fn label(&self) -> &str {
        &self.label
    }
    fn dims(&self) -> [usize; 3] {
        self.channels[0].dims()
    }
    fn spacing(&self) -> [f64; 3] {
        self.channels[0].spacing()
    }
    fn kind(&self) -> Kind {
        self.channels[0].kind()
    }
}

impl VolumeSource for ChannelVolumes {
    fn value_range(&self) -> (f64, f64) {
        self.channels
            .iter()
            .map(|c| c.value_range())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| {
                (lo.min(a), hi.max(b))
            })
    }
    /// No one volume holds every channel: what needs one (2^{2N} tiles, the status line's
    /// pick) is refused or left out.
    fn in_memory(&self) -> Option<&Volume> {
        None
    }
    fn analysis(&self, grid: &BlockGrid, decimate: bool) -> Result<Analysis, VolumeError> {
        let each = self
            .channels
            .iter()
            .map(|c| c.analysis(grid, decimate))
            .collect::<Result<_, _>>()?;
        // After the analyses: a store's value range is its statistics'.
        let spans: Vec<f64> = self
            .channels
            .iter()
            .map(|c| {
                let (lo, hi) = c.value_range();
                (hi - lo).max(1.0)
            })
            .collect();
        Ok(Analysis::of_channels(each, &spans))
    }
    fn block_voxels(
        &self,
        grid: &BlockGrid,
        b: BlockIndex,
        shift: u32,
        gradients: bool,
    ) -> Result<BlockVoxels<'_>, VolumeError> {
        self.channel_block_voxels(0, grid, b, shift, gradients)
    }
    /// The channels' histograms over the union's range, averaged: each channel's over its own
    /// range (what its source reads, a store's from its coarsest level), its bins moved to the
    /// union's bins their centres fall in.
    fn histogram(&self, bins: usize) -> Result<Vec<f64>, VolumeError> {
        let bins = bins.max(1);
        let (lo, hi) = VolumeSource::value_range(self);
        let width = (hi - lo).max(f64::MIN_POSITIVE);
        let mut counts = vec![0.0f64; bins];
        for channel in &self.channels {
            let (a, b) = channel.value_range();
            let own = channel.histogram(bins)?;
            for (i, share) in own.iter().enumerate() {
                let centre = a + (b - a) * (i as f64 + 0.5) / bins as f64;
                let t = (centre - lo) / width;
                counts[((t * bins as f64).max(0.0) as usize).min(bins - 1)] += share;
            }
        }
        let n = self.channels.len() as f64;
        Ok(counts.into_iter().map(|c| c / n).collect())
    }
    fn channel_count(&self) -> usize {
        self.channels.len()
    }
    fn time_points(&self) -> Option<(usize, usize)> {
        self.channels[0].time_points()
    }
    /// Channel 0's: the file, the time point and the series are every channel's.
    fn source_provenance(&self) -> Option<&Provenance> {
        self.channels[0].source_provenance()
    }
    fn channel_ranges(&self) -> Vec<(f64, f64)> {
        self.channels.iter().map(|c| c.value_range()).collect()
    }
    fn channel_block_voxels(
        &self,
        channel: usize,
        grid: &BlockGrid,
        b: BlockIndex,
        shift: u32,
        gradients: bool,
    ) -> Result<BlockVoxels<'_>, VolumeError> {
        self.channels[channel].block_voxels(grid, b, shift, gradients)
    }
    fn streamed(&self) -> bool {
        self.channels.iter().any(|c| c.streamed())
    }
    fn preferred_block_size(&self) -> Option<usize> {
        self.channels[0].preferred_block_size()
    }
    fn prefetch(&self, grid: &BlockGrid, blocks: &[(BlockIndex, u32)], gradients: bool) {
        for channel in &self.channels {
            channel.prefetch(grid, blocks, gradients);
        }
    }
    fn block_ready(&self, grid: &BlockGrid, b: BlockIndex, shift: u32, gradients: bool) -> bool {
        self.channels
            .iter()
            .all(|c| c.block_ready(grid, b, shift, gradients))
    }
    fn waiting_for(&self) -> Option<String> {
        self.channels.iter().find_map(|c| c.waiting_for())
    }
    /// Every channel's cache's, summed (each holds its share of the host cache).
    fn cache_report(&self) -> Option<CacheReport> {
        let reports: Vec<CacheReport> = self
            .channels
            .iter()
            .filter_map(|c| c.cache_report())
            .collect();
        reports.into_iter().reduce(CacheReport::sum)
    }
}
