//! Several channels of one volume drawn together (`--channel all`, a scene's `"channels"`):
//! each channel a `Volume` of the same lattice, read as the renderer reads any source, with
//! the planner's analysis made per channel and summed (`Analysis::of_channels`).

use super::{BlockVoxels, Kind, Shape, VolumeSource};
use crate::blocking::{Analysis, BlockGrid, BlockIndex};
use crate::scene::MAX_CHANNELS;
use crate::volume::{Provenance, Volume, VolumeError};

/// Two to `MAX_CHANNELS` channels of one lattice, held in memory.
pub struct ChannelVolumes {
    label: String,
    channels: Vec<Volume>,
}

impl ChannelVolumes {
    /// The channels of `file`, which must share dims, spacing and voxel type.
    pub fn new(file: &str, channels: Vec<Volume>) -> Result<ChannelVolumes, VolumeError> {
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
                || Kind::of(channel.data()) != Kind::of(first.data())
            {
                return Err(invalid(format!(
                    "channel {c} is {:?} of {:?} at {:?}, channel 0 {:?} of {:?} at {:?}: channels drawn together share a lattice and a type",
                    channel.dims(),
                    Kind::of(channel.data()),
                    channel.spacing(),
                    first.dims(),
                    Kind::of(first.data()),
                    first.spacing()
                )));
            }
        }
        Ok(ChannelVolumes {
            label: format!("{} ({} channels)", first.label(), channels.len()),
            channels,
        })
    }

    pub fn channels(&self) -> &[Volume] {
        &self.channels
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
        Kind::of(self.channels[0].data())
    }
}

impl VolumeSource for ChannelVolumes {
    fn value_range(&self) -> (f64, f64) {
        self.channels
            .iter()
            .map(Volume::value_range)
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
            .map(|v| Analysis::new(v, grid, decimate))
            .collect();
        let spans: Vec<f64> = self
            .channels
            .iter()
            .map(|v| {
                let (lo, hi) = v.value_range();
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
    /// The channels' histograms over the union's range, averaged.
    fn histogram(&self, bins: usize) -> Result<Vec<f64>, VolumeError> {
        let (lo, hi) = VolumeSource::value_range(self);
        let width = (hi - lo).max(f64::MIN_POSITIVE);
        let mut counts = vec![0.0f64; bins.max(1)];
        let mut total = 0.0;
        for volume in &self.channels {
            let data = volume.data();
            for i in 0..data.len() {
                let t = (data.get(i) as f64 - lo) / width;
                counts[((t * bins as f64) as usize).min(bins - 1)] += 1.0;
            }
            total += data.len() as f64;
        }
        Ok(counts.into_iter().map(|c| c / total.max(1.0)).collect())
    }
    fn channel_count(&self) -> usize {
        self.channels.len()
    }
    fn time_points(&self) -> Option<(usize, usize)> {
        self.channels[0].provenance().frames
    }
    /// Channel 0's: the file, the time point and the series are every channel's.
    fn source_provenance(&self) -> Option<&Provenance> {
        Some(self.channels[0].provenance())
    }
    fn channel_ranges(&self) -> Vec<(f64, f64)> {
        self.channels.iter().map(Volume::value_range).collect()
    }
    fn channel_block_voxels(
        &self,
        channel: usize,
        _: &BlockGrid,
        _: BlockIndex,
        _: u32,
        _: bool,
    ) -> Result<BlockVoxels<'_>, VolumeError> {
        Ok(BlockVoxels::Whole(&self.channels[channel]))
    }
    fn streamed(&self) -> bool {
        false
    }
}
