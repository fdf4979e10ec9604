//! `volslice bench`: the sweep's flags turned into a `BenchConfig`, a progress bar, and the
//! rows as a table, JSON, CSV and plot.

use super::write_text;
use clap::Args;
use std::path::PathBuf;
use volslice::bench::{BenchConfig, BenchResults, Culling};
use volslice::config::{exact_stop_opacity, Compositing, Drawing, RenderConfig, Sampling};
use volslice::gradient::Shading;
use volslice::peers::Peer;
use volslice::scene::{Mode, TfClassification};
use volslice::slicing::Intermediate;
use volslice::sort_last::SplitBy;
use volslice::Error;

#[derive(Args)]
pub struct BenchArgs {
    /// Volumes (files or synthetic:NAME:N); default synthetic:marschner-lobb:256.
    volumes: Vec<String>,
    /// Frames of the orbit (after one warm-up frame).
    #[arg(long, default_value_t = 40)]
    frames: u32,
    /// Image size WxH in pixels; the bench scene (and its peers') is square, so W = H.
    #[arg(long, default_value = "512x512", value_parser = square)]
    size: u32,
    /// Modes, comma-separated. Every axis defaults to what `render` draws by default, so a
    /// bench without flags measures the configuration a user gets.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "image")]
    modes: Vec<Mode>,
    /// Shares of the raw size for the blocks, in percent, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "100", value_parser = percent)]
    budgets: Vec<f64>,
    /// Block sides, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "32", value_parser = side)]
    block_sizes: Vec<u32>,
    /// Object-aligned mode's intermediate slices, comma-separated (auto or 0..15).
    #[arg(long, value_delimiter = ',', default_value = "auto", value_parser = Intermediate::parse)]
    inters: Vec<Intermediate>,
    /// Culling, comma-separated: none (back to front), et (early termination), blocks (early
    /// termination and whole blocks behind opaque pixels skipped).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "blocks")]
    culling: Vec<Culling>,
    /// Drawings, comma-separated: slices (one blended polygon per slice and block), marched
    /// (each block's slices composited in the fragment shader) or single-pass (one fragment
    /// per pixel through the atlas of every block).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "marched")]
    drawing: Vec<Drawing>,
    /// Distances between slices in smallest spacings, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1", value_parser = step)]
    steps: Vec<f64>,
    /// Classifications, comma-separated: post, pre-integrated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "post")]
    classifications: Vec<TfClassification>,
    /// Samplings, comma-separated: uniform, per-block (marched and single-pass rows only).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "per-block")]
    samplings: Vec<Sampling>,
    /// The accumulated opacity at which early termination stops a pixel (default: exact to 8
    /// bits, as `render`'s).
    #[arg(long)]
    early_termination: Option<f32>,
    /// Skip the PSNR of frame 0 against the CPU reference (it costs seconds per volume).
    #[arg(long)]
    no_psnr: bool,
    /// Step of the CPU reference that frame 0's PSNR is measured against, in smallest
    /// spacings: fine enough that it is not what limits the PSNR of a pre-integrated row.
    #[arg(long, default_value = "0.25", value_parser = step)]
    reference_step: f64,
    /// Write the rows as JSON here (`-`: standard output).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write the rows as CSV here.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Draw the rows as a PNG here: Figure 10's analog (block size against frame time and
    /// resident bytes) and budget against frame time and PSNR.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Vulkan device by index or name substring.
    #[arg(long)]
    device: Option<String>,
    /// Another renderer's figures on the bench scene (JSON from scripts/peer_vtk.py --json;
    /// repeatable): its frame 0 is scored against the same reference, and the fastest row at
    /// its PSNR and the best row within its frame time are printed after the table.
    #[arg(long = "peer")]
    peers: Vec<PathBuf>,
    /// Sort-last over MPI (`mpirun -np N volslice bench … --distributed`): each rank draws
    /// its kd-region of the blocks under its own budget (each `--budgets` share is a rank's),
    /// and every frame is composited across the ranks; the rows add each rank's render, wait
    /// and composite medians, its residency and the bytes it sends a frame. Needs a build with
    /// `--features mpi`.
    #[arg(long)]
    pub(super) distributed: bool,
    /// `--distributed`: what the ranks' kd-regions balance: voxels, or the plan's cost (each
    /// block's visible voxels under the TF).
    #[arg(long, value_enum, default_value = "voxels", requires = "distributed")]
    split: SplitBy,
}

fn percent(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(p) if p.is_finite() && p >= 0.0 => Ok(p / 100.0),
        _ => Err(format!("'{text}': a percentage")),
    }
}

fn step(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && (0.01..=100.0).contains(&s) => Ok(s),
        _ => Err(format!("'{text}': a step in 0.01..=100 smallest spacings")),
    }
}

fn side(text: &str) -> Result<u32, String> {
    match text.trim().parse::<u32>() {
        Ok(n) if n.is_power_of_two() && (8..=128).contains(&n) => Ok(n),
        _ => Err(format!("'{text}': 8, 16, 32, 64 or 128")),
    }
}

/// `--size WxH` with W = H: the side.
fn square(text: &str) -> Result<u32, String> {
    match super::image_size(text)? {
        [w, h] if w == h && w > 0 => Ok(w),
        _ => Err(format!(
            "'{text}': the bench scene is square: give WxW, e.g. 512x512"
        )),
    }
}

pub fn run(args: BenchArgs) -> Result<(), Error> {
    let config = args.sweep()?;
    let bar = progress_bar(&config);
    let results = volslice::bench::run(&config, &|volume| {
        bar.set_message(volume.to_string());
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    args.write(&results)
}

/// The sweep's progress on the terminal (hidden where standard error is not one).
pub(super) fn progress_bar(config: &BenchConfig) -> indicatif::ProgressBar {
    let bar = match super::shows_progress() {
        true => indicatif::ProgressBar::new(volslice::bench::total_frames(config)),
        false => indicatif::ProgressBar::hidden(),
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {elapsed} {msg}")
            .expect("a valid template"),
    );
    bar
}

impl BenchArgs {
    /// The sweep the flags ask for, its outputs checked writable first.
    pub(super) fn sweep(&self) -> Result<BenchConfig, Error> {
        let args = self;
        // The bench scene's lighting is the default's.
        let threshold = args
            .early_termination
            .unwrap_or_else(|| exact_stop_opacity(Shading::default().brightest()));
        let plot: Vec<&std::path::Path> = args.plot.iter().map(|p| p.as_path()).collect();
        super::check_outputs(&plot, &[args.report.as_ref(), args.csv.as_ref()])?;
        // The threshold is checked as the renderer would, before the sweep starts.
        RenderConfig {
            compositing: Compositing::early(threshold, true),
            ..RenderConfig::default()
        }
        .validate(false)?;
        let volumes = if args.volumes.is_empty() {
            vec!["synthetic:marschner-lobb:256".to_string()]
        } else {
            args.volumes.clone()
        };
        if args.plot.is_some() {
            volslice::plot::register_font()?;
        }
        Ok(BenchConfig {
            volumes,
            modes: args.modes.clone(),
            inters: args.inters.clone(),
            cullings: args.culling.clone(),
            drawings: args.drawing.clone(),
            steps: args.steps.clone(),
            classifications: args.classifications.clone(),
            samplings: args.samplings.clone(),
            budgets: args.budgets.clone(),
            block_sizes: args.block_sizes.clone(),
            frames: args.frames.max(1),
            size: args.size,
            threshold,
            reference_step: (!args.no_psnr).then_some(args.reference_step),
            device: args.device.clone(),
            peers: args
                .peers
                .iter()
                .map(|p| Peer::read(p))
                .collect::<Result<_, _>>()?,
            split: args.split,
        })
    }

    /// The rows as a table on standard output, and as the JSON, CSV and plot asked for.
    pub(super) fn write(&self, results: &BenchResults) -> Result<(), Error> {
        let BenchResults { rows, peers } = results;
        print!("{}", volslice::bench_rows::to_table(rows));
        let ranks = volslice::bench_rows::ranks_table(rows);
        if !ranks.is_empty() {
            println!();
            print!("{ranks}");
        }
        if !peers.is_empty() {
            println!();
            print!(
                "{}",
                volslice::peers::to_table(&volslice::peers::compare(peers, rows))
            );
        }
        if let Some(path) = &self.report {
            write_text(
                path,
                &serde_json::to_string_pretty(rows).expect("rows serialise"),
            )?;
        }
        if let Some(path) = &self.csv {
            write_text(path, &volslice::bench_rows::to_csv(rows))?;
        }
        if let Some(path) = &self.plot {
            volslice::plot::bench_figure(rows, peers, path)?;
            note!("wrote {}", path.display());
        }
        Ok(())
    }
}
