//! `volslice convert INPUT OUTPUT.ome.zarr`: any readable volume written as an OME-Zarr
//! multiscale (NGFF 0.5) with chunks of the block size and the planner's per-block statistics.

use super::Opened;
use super::VolumeArgs;
use clap::Args;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use volslice::source::write::{self, Compression};
use volslice::source::PlaneSource;
use volslice::units::format_bytes;
use volslice::volume::synthetic::{Synthetic, MAX_STREAMED_N};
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
    // neither is ever whole in memory; other formats are read whole first.
    let streamed;
    let opened;
    let source: &dyn PlaneSource = match spec.strip_prefix("synthetic:") {
        Some(rest) => {
            streamed = Synthetic::parse(rest, MAX_STREAMED_N)?;
            &streamed
        }
        None => {
            opened = args.volume.open(spec, None)?;
            match &opened {
                Opened::Memory(v) => v.as_ref(),
                Opened::Store(s) => s.as_ref(),
                Opened::Channels(_) => {
                    return Err(Error::Usage(format!(
                        "convert writes one channel: choose it with --channel C ({spec})"
                    )))
                }
            }
        }
    };
    let started = std::time::Instant::now();
    let bar = progress_bar(&args.output);
    let sizes = args
        .stats_sizes
        .clone()
        .unwrap_or_else(|| write::stats_sizes(source.dims(), args.chunk));
    // A handler may be set only once a process; a second convert in one process (tests) keeps
    // the first's.
    let _ = ctrlc::set_handler(on_interrupt);
    let output = write::Output {
        path: &args.output,
        replace: args.force,
        cancel: Some(&INTERRUPTED),
    };
    let written = write::write_with_sizes(
        source,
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
    let [nx, ny, nz] = source.dims();
    let bytes = (nx * ny * nz * source.kind().bytes()) as u64;
    note!(
        "wrote {}: {} levels {:?}, {} chunks of {}³, statistics for {:?} blocks, {} of voxels, value range {:?}, in {:.2} s",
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
