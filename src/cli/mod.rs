//! The `volslice` command line: one file per command, the flags every command shares, and the
//! typed parsers clap calls; errors print as one line naming the file and the reason. Composes
//! the library; owns no rendering logic.

/// `eprintln!` unless `-q`: what a command says of its work (the device, what it wrote, the
/// residency table). Errors and warnings are printed whatever `-q` says.
macro_rules! note {
    ($($t:tt)*) => {
        if !$crate::cli::is_quiet() {
            eprintln!($($t)*)
        }
    };
}

mod args;
mod bench;
mod block;
mod convert;
mod distributed;
mod figures;
mod info;
mod legacy;
mod overrides;
mod render;
mod tf_export;
mod view;

pub use args::{
    block_side, check_outputs, image_size, is_quiet, median, median_and_p90, numbers, pair,
    set_quiet, shows_progress, tf_help, triple, write_png, write_report, write_text,
    CompositingArgs, DeviceArgs, Opened, UnitsArgs, VolumeArgs, DEMO_TF, DEMO_VOLUME,
};

use clap::{ArgAction, CommandFactory, Parser, Subcommand};
use volslice::Error;

#[derive(Parser)]
#[command(
    name = "volslice",
    version,
    about = "Slice-based direct volume rendering on Vulkan under a strict device-memory budget.",
    long_about = "Slice-based direct volume rendering on Vulkan (after Yamazaki, Kase & Ikeuchi) under a strict, measured device-memory budget.\n\nSet VOLSLICE_VALIDATION=1 to run with the Vulkan validation layer; RUST_LOG=info for more detail."
)]
pub struct Cli {
    /// Print only errors (no warnings, no progress).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Print more: -v what each step did, -vv the details (RUST_LOG overrides both).
    #[arg(short, long, global = true, action = ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

/// Transfer functions.
#[derive(Subcommand)]
enum Tf {
    /// Print every preset with what it is for.
    List,
    /// Write a TF (a preset, inline points, a ParaView .json or Slicer .vp file) as a ParaView
    /// colour-map preset over data values, to open in ParaView.
    Export(Box<tf_export::TfExportArgs>),
}

/// The paper's experiments.
#[derive(Subcommand)]
enum Paper {
    /// Figure 4: object-aligned slices without (left) and with (right) intermediate slices, side
    /// by side, with each one's PSNR against the CPU reference.
    Figure4(figures::Figure4Args),
    /// Figure 11: the same volume unshaded (left) and shaded (right).
    Figure11(figures::Figure11Args),
}

#[derive(Subcommand)]
enum Command {
    /// Render a volume (file or synthetic:NAME:N) or a scene file to a PNG.
    Render(Box<render::RenderArgs>),
    /// Render the embedded Shepp–Logan phantom to demo.png and print the residency table.
    Demo(render::DemoArgs),
    /// Describe a volume: dims, type, spacing, value range, histogram, bytes.
    Info(info::InfoArgs),
    #[command(about = view_about())]
    View(Box<view::ViewArgs>),
    /// Benchmark the renderer on the bench scene (512×512, 30°, an orbit of 40 frames about +y,
    /// TF ramp, step 1): per volume × mode × budget × block size, frame times (median, min, max),
    /// slices, fragments and their share of the device's ceiling, residency, and PSNR of frame 0
    /// against the CPU reference.
    Bench(bench::BenchArgs),
    /// Plan adaptive 2^{3N} blocking without a device and print the analog of the paper's
    /// Table 1 (bytes original, lossless, at the budget, lossless 2^{2N}; RMS error; blocks per
    /// level; planner time). Sizes are data bytes (texels × bytes per voxel); `render` plans
    /// what the device charges.
    Block(block::BlockArgs),
    /// The paper's experiments: `paper figure4`, `paper figure11`.
    #[command(subcommand)]
    Paper(Paper),
    /// Print a completion script for SHELL (bash, zsh, fish, elvish, powershell) on stdout, e.g.
    /// `volslice completions bash > ~/.local/share/bash-completion/completions/volslice`.
    Completions { shell: clap_complete::Shell },
    /// Print the man page (roff) on stdout, e.g. `volslice man > volslice.1`.
    Man,
    /// The old spelling of `paper figure11` (kept for one release).
    #[command(hide = true)]
    Figure11(figures::Figure11Args),
    /// Transfer functions: `tf list` (the presets), `tf export` (as a ParaView preset).
    #[command(subcommand)]
    Tf(Tf),
    /// The old spelling of `tf export` (kept for one release).
    #[command(hide = true)]
    TfExport(tf_export::TfExportArgs),
    /// Write a volume (any readable one, or synthetic:NAME:N) as an OME-Zarr multiscale (NGFF
    /// 0.5): chunks of the block size, levels by 2× means, and per block its value range and
    /// eq. 10's errors in the group's "volslice" attribute.
    Convert(convert::ConvertArgs),
    /// The old spelling of `paper figure4` (kept for one release).
    #[command(hide = true)]
    Figure4(figures::Figure4Args),
}

/// `view`'s help: the viewer's own table of keys, so that the two cannot drift.
fn view_about() -> String {
    format!(
        "Open the windowed viewer (the embedded phantom without a volume). Keys: {}",
        volslice::viewer::CONTROLS
    )
}

/// Parses the process's arguments, old spellings rewritten (`legacy`); the warnings about them
/// are returned to be logged once logging is set up.
pub fn parse() -> (Cli, Vec<String>) {
    let (args, warnings) = legacy::modernise(std::env::args_os().collect());
    (Cli::parse_from(args), warnings)
}

/// Says that `old` is now spelled `new`, for a spelling kept one release.
pub fn renamed(old: &str, new: &str) {
    log::warn!("`{old}` is now `{new}`; the old spelling goes in the next release");
}

impl Cli {
    /// The log level the flags ask for (RUST_LOG, when set, wins).
    pub fn log_filter(&self) -> &'static str {
        match (self.quiet, self.verbose) {
            (true, _) => "error",
            (false, 0) => "warn",
            (false, 1) => "info",
            (false, _) => "debug",
        }
    }

    pub fn run(self) -> Result<(), Error> {
        set_quiet(self.quiet);
        match self.command {
            Command::Render(args) if args.distributed => distributed::run(*args),
            Command::Bench(args) if args.distributed => distributed::bench(args),
            Command::Render(args) => render::run_render(*args),
            Command::Demo(args) => render::run_demo(args),
            Command::Info(args) => info::run(args),
            Command::View(args) => view::run(*args),
            Command::Paper(Paper::Figure4(args)) => figures::run_figure4(args),
            Command::Paper(Paper::Figure11(args)) => figures::run_figure11(args),
            Command::Figure4(args) => {
                renamed("volslice figure4", "volslice paper figure4");
                figures::run_figure4(args)
            }
            Command::Figure11(args) => {
                renamed("volslice figure11", "volslice paper figure11");
                figures::run_figure11(args)
            }
            Command::Completions { shell } => {
                let mut command = Cli::command();
                clap_complete::generate(shell, &mut command, "volslice", &mut std::io::stdout());
                Ok(())
            }
            Command::Man => {
                let page = clap_mangen::Man::new(Cli::command());
                let mut out = Vec::new();
                page.render(&mut out)
                    .and_then(|_| std::io::Write::write_all(&mut std::io::stdout(), &out))
                    .map_err(|e| Error::Scene(format!("writing the man page: {e}")))
            }
            Command::Block(args) => block::run(args),
            Command::Bench(args) => bench::run(args),
            Command::Tf(Tf::Export(args)) => tf_export::run(*args),
            Command::Tf(Tf::List) => {
                let table = volslice::transfer::TransferFunction::PRESET_TABLE;
                let width = table.iter().map(|(name, _)| name.len()).max().unwrap_or(0);
                for (name, what) in table {
                    println!("{name:<width$}  {what}");
                }
                Ok(())
            }
            Command::TfExport(args) => {
                renamed("volslice tf-export", "volslice tf export");
                tf_export::run(args)
            }
            Command::Convert(args) => convert::run(args),
        }
    }
}
