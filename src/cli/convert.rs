//! `volslice convert INPUT OUTPUT.ome.zarr`: any readable volume written as an OME-Zarr
//! multiscale (NGFF 0.5) with chunks of the block size and the planner's per-block statistics,
//! every time point and channel it holds (or those `--time` and `--channel` pick) on t and c
//! axes, each image with statistics of its own.

use super::args::{ChannelArg, TimeArg};
use super::Opened;
use super::VolumeArgs;
use clap::Args;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use volslice::source::write::{self, Borrowed, Compression, Series};
use volslice::source::PlaneSource;
use volslice::units::format_bytes;
use volslice::volume::synthetic::{Synthetic, MAX_STREAMED_N};
use volslice::volume::{self, VolumeError};
use volslice::Error;

#[derive(Args)]
pub struct ConvertArgs {
    #[command(flatten)]
    volume: VolumeArgs,
    /// The store to write (a new folder, conventionally NAME.ome.zarr).
    output: PathBuf,
    /// Chunk side in voxels: the block size the store is for (8 to 256, a power of two).
    #[arg(long, default_value_t = 32)]
    chunk: usize,
    /// Block sizes to store the planner's statistics for, comma-separated: the chunk side first,
    /// then larger powers of two up to 128. Default: the chunk side, and each double of it while
    /// the volume has over 4096 blocks of it (what a device with few allocations needs).
    #[arg(long, value_delimiter = ',')]
    stats_sizes: Option<Vec<usize>>,
    /// How chunks are compressed.
    #[arg(long, value_enum, default_value_t = Compression::Zstd)]
    compression: Compression,
    /// Store chunks in shards of this side (Zarr v3 sharding, as OME-Zarr 0.5 writes large
    /// images): a power of two over --chunk, up to 512. A shard is one file holding its chunks
    /// and their index; a reader over HTTP takes one chunk by a byte range.
    #[arg(long, value_name = "SIDE")]
    shard: Option<usize>,
    /// Replace a store already at OUTPUT (only a Zarr store is replaced, and the old one stays
    /// until the new one is whole).
    #[arg(long, short = 'f')]
    force: bool,
}

/// Set by Ctrl-C (SIGINT, SIGTERM, SIGHUP): the writer stops after its slab and removes what it
/// wrote. A second Ctrl-C exits at once; the partial store it leaves beside OUTPUT is removed by
/// the next convert to OUTPUT.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn on_interrupt() {
    if INTERRUPTED.swap(true, Ordering::Relaxed) {
        std::process::exit(130);
    }
}

pub fn run(args: ConvertArgs) -> Result<(), Error> {
    let spec = args.volume.required("convert")?;
    // A synthetic volume is made a plane at a time and a store read a chunk slab at a time, so
    // neither is ever whole in memory; other formats are read whole first, an image at a time.
    let synthetic;
    let input;
    let series: &dyn Series = match spec.strip_prefix("synthetic:") {
        Some(rest) => {
            synthetic = SyntheticSeries(Synthetic::parse(rest, MAX_STREAMED_N)?);
            &synthetic
        }
        None => {
            input = InputSeries::open(&args.volume, spec)?;
            &input
        }
    };
    let (times, channels) = series.counts();
    let first = series.image(0, 0)?;
    let (dims, kind) = (first.dims(), first.kind());
    drop(first);
    let started = std::time::Instant::now();
    let bar = progress_bar(&args.output);
    let sizes = args
        .stats_sizes
        .clone()
        .unwrap_or_else(|| write::stats_sizes(dims, args.chunk));
    // A handler may be set only once a process; a second convert in one process (tests) keeps
    // the first's.
    let _ = ctrlc::set_handler(on_interrupt);
    let output = write::Output {
        path: &args.output,
        replace: args.force,
        cancel: Some(&INTERRUPTED),
        shard: args.shard,
    };
    let written = write::write_series(
        series,
        output,
        (args.chunk, &sizes),
        args.compression,
        &mut |done, total| bar(done, total),
    );
    let written = match written {
        Err(e) if INTERRUPTED.load(Ordering::Relaxed) => {
            return Err(Error::Interrupted(e.to_string()))
        }
        written => written?,
    };
    let [nx, ny, nz] = dims;
    let bytes = (nx * ny * nz * kind.bytes() * times * channels) as u64;
    let images = match (times, channels) {
        (1, 1) => String::new(),
        (t, c) => format!(" {t} time point(s) × {c} channel(s),"),
    };
    let sharded = match args.shard {
        Some(side) => format!(" in shards of {side}³"),
        None => String::new(),
    };
    note!(
        "wrote {}:{images} {} levels {:?}, {} chunks of {}³{sharded}, statistics for {:?} blocks, {} of voxels, value range {:?}, in {:.2} s",
        args.output.display(),
        written.levels.len(),
        written.levels,
        written.chunks,
        args.chunk,
        sizes,
        format_bytes(bytes),
        written.value_range,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// A synthetic volume: one image, made a plane at a time.
struct SyntheticSeries(Synthetic);

impl Series for SyntheticSeries {
    fn counts(&self) -> (usize, usize) {
        (1, 1)
    }
    fn image(&self, _: usize, _: usize) -> Result<Box<dyn PlaneSource + '_>, VolumeError> {
        Ok(Box::new(Borrowed(&self.0)))
    }
}

/// A file's or a store's images: the time points and channels `--time` and `--channel` pick
/// (every one by default), each read (or a store's streamed) when its turn comes. The first is
/// read to learn how many there are, and kept.
struct InputSeries<'a> {
    args: &'a VolumeArgs,
    spec: &'a str,
    times: Vec<usize>,
    channels: Vec<usize>,
    first: Opened,
}

impl<'a> InputSeries<'a> {
    fn open(args: &'a VolumeArgs, spec: &'a str) -> Result<InputSeries<'a>, Error> {
        let time = match args.time {
            Some(TimeArg::At(t)) => t,
            Some(TimeArg::Span(Some((a, _)))) => a,
            _ => 0,
        };
        let channel = match args.channel {
            Some(ChannelArg::One(c)) => c,
            _ => 0,
        };
        let first = image_args(args, spec, time, channel).open(spec, None)?;
        let source = first.source();
        let held_times = source.time_points().map_or(1, |(_, n)| n);
        let held_channels = source
            .source_provenance()
            .and_then(|p| p.channels)
            .map_or(1, |(_, n)| n);
        let times = match args.time {
            Some(TimeArg::At(t)) => vec![t],
            Some(TimeArg::Span(Some((a, b)))) if b < held_times => (a..=b).collect(),
            Some(TimeArg::Span(Some((_, b)))) => {
                return Err(VolumeError::new(
                    spec,
                    format!(
                        "--time ..{b}: the file holds {held_times} time points (0..={})",
                        held_times - 1
                    ),
                )
                .into())
            }
            _ => (0..held_times).collect(),
        };
        let channels = match args.channel {
            Some(ChannelArg::One(c)) => vec![c],
            _ => (0..held_channels).collect(),
        };
        Ok(InputSeries {
            args,
            spec,
            times,
            channels,
            first,
        })
    }
}

/// `args` reading time point `t`, channel `c` of `spec`: each axis named explicitly (so that
/// no reader warns of an axis not asked for) where `spec`'s format has one.
fn image_args(args: &VolumeArgs, spec: &str, t: usize, c: usize) -> VolumeArgs {
    let format = volume::Format::of(std::path::Path::new(spec));
    let synthetic = spec.starts_with("synthetic:");
    let time = (t > 0 || (!synthetic && format.has_time_axis())).then_some(TimeArg::At(t));
    let channel =
        (c > 0 || (!synthetic && format.has_channel_axis())).then_some(ChannelArg::One(c));
    VolumeArgs {
        time: time.or(args.time),
        channel: channel.or(args.channel),
        ..args.clone()
    }
}

impl Series for InputSeries<'_> {
    fn counts(&self) -> (usize, usize) {
        (self.times.len(), self.channels.len())
    }
    fn image(&self, t: usize, c: usize) -> Result<Box<dyn PlaneSource + '_>, VolumeError> {
        if (t, c) == (0, 0) {
            return Ok(Box::new(Borrowed(plane_source(&self.first, self.spec)?)));
        }
        let opened = image_args(self.args, self.spec, self.times[t], self.channels[c])
            .open(self.spec, None)
            .map_err(|e| match e {
                Error::Volume(v) => v,
                other => VolumeError::new(self.spec, other.to_string()),
            })?;
        match opened {
            Opened::Memory(v) => Ok(v),
            Opened::Store(s) => Ok(s),
            Opened::Channels(_) => Err(several_channels(self.spec)),
        }
    }
}

/// What `convert` reads of one image: one channel at one time point.
fn plane_source<'a>(opened: &'a Opened, spec: &str) -> Result<&'a dyn PlaneSource, VolumeError> {
    match opened {
        Opened::Memory(v) => Ok(v.as_ref()),
        Opened::Store(s) => Ok(s.as_ref()),
        Opened::Channels(_) => Err(several_channels(spec)),
    }
}

fn several_channels(spec: &str) -> VolumeError {
    VolumeError::new(spec, "several channels opened where one was asked for")
}

/// A bar on stderr when it is a terminal; silent otherwise.
fn progress_bar(output: &std::path::Path) -> impl Fn(usize, usize) {
    let bar = super::shows_progress().then(|| {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} slabs {elapsed}")
                .expect("a valid template"),
        );
        bar.set_message(format!("writing {}", output.display()));
        bar
    });
    move |done, total| {
        if let Some(bar) = &bar {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            if done >= total {
                bar.finish_and_clear();
            }
        }
    }
}
