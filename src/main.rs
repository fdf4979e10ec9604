//! The `volslice` command line: parses arguments (clap) into a scene and hands it to the
//! renderer; prints errors as one line naming the file and the reason.

use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use volslice::render::report::ResidencyReport;
use volslice::render::{RenderOptions, SliceRenderer};
use volslice::scene::{parse_tf, CameraSpec, Mode, Scene};
use volslice::slicing::Intermediate;
use volslice::units::{format_bytes, parse_bytes};
use volslice::vk::{Gpu, GpuDesc};
use volslice::volume::{self, RawLayout, ScalarType, Volume};
use volslice::Error;

/// The demo's embedded volume and transfer function.
const DEMO_VOLUME: &str = "synthetic:shepp-logan:128";
const DEMO_TF: &str = "phantom";
const DEFAULT_BUDGET: &str = "1GiB";

#[derive(Parser)]
#[command(
    name = "volslice",
    version,
    about = "Slice-based direct volume rendering on Vulkan under a strict device-memory budget.",
    long_about = "Slice-based direct volume rendering on Vulkan (after Yamazaki, Kase & Ikeuchi) under a strict, measured device-memory budget.\n\nSet VOLSLICE_VALIDATION=1 to run with the Vulkan validation layer; RUST_LOG=info for more detail."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a volume (file or synthetic:NAME:N) or a scene file to a PNG.
    Render(Box<RenderArgs>),
    /// Render the embedded Shepp–Logan phantom to demo.png and print the residency table.
    Demo(DemoArgs),
    /// Describe a volume: dims, type, spacing, value range, histogram, bytes.
    Info(InfoArgs),
    /// The paper's Figure 4 experiment: object-aligned slices without (left) and with (right)
    /// intermediate slices, side by side, with each one's PSNR against the CPU reference.
    Figure4(Figure4Args),
}

#[derive(Args)]
struct Figure4Args {
    /// Output PNG (two panels side by side).
    #[arg(short, long, default_value = "figure4.png")]
    output: PathBuf,
    /// The volume.
    #[arg(long, default_value = "synthetic:marschner-lobb:41")]
    volume: String,
    /// Pixels per voxel at the volume's centre.
    #[arg(long, default_value_t = 4.0)]
    magnification: f64,
    /// Each panel's side in pixels.
    #[arg(long, default_value_t = 360)]
    size: u32,
    /// Direction from the volume's centre to the eye.
    #[arg(long, default_value = "0.8,0.3,1.0")]
    direction: String,
    #[command(flatten)]
    gpu: GpuArgs,
}

#[derive(Args, Clone, Default)]
struct VolumeArgs {
    /// A .nrrd/.nhdr file, a raw file (with --dims and --type), or synthetic:NAME:N
    /// (marschner-lobb, sphere, shepp-logan).
    volume: Option<String>,
    /// Raw files: sizes X,Y,Z (x fastest).
    #[arg(long)]
    dims: Option<String>,
    /// Raw files: voxel type u8|u16|i16|f32 (also i8, u32, i32, f64).
    #[arg(long = "type")]
    scalar_type: Option<String>,
    /// Voxel spacing SX,SY,SZ (overrides the file's).
    #[arg(long)]
    spacing: Option<String>,
    /// Raw files: the data is big-endian.
    #[arg(long)]
    big_endian: bool,
}

#[derive(Args, Clone, Default)]
struct GpuArgs {
    /// Device-memory budget, e.g. 256MiB (B, KiB, MiB, GiB). Default 1GiB.
    #[arg(long)]
    budget: Option<String>,
    /// Vulkan device by index or name substring (default: discrete > integrated > virtual > CPU).
    #[arg(long)]
    device: Option<String>,
    /// Write the residency report as JSON here (a table always goes to stderr).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Block side in voxels for adaptive 2^{3N} blocking: 8, 16, 32 (default), 64 or 128; 0
    /// keeps the volume as one block.
    #[arg(long, default_value_t = 32)]
    block_size: u32,
}

impl GpuArgs {
    fn block_log2(&self) -> Result<Option<u32>, Error> {
        match self.block_size {
            0 => Ok(None),
            n if n.is_power_of_two() && (8..=128).contains(&n) => Ok(Some(n.trailing_zeros())),
            n => Err(Error::Scene(format!(
                "--block-size {n}: 8, 16, 32, 64, 128 or 0 (no blocking)"
            ))),
        }
    }
}

#[derive(Args)]
struct RenderArgs {
    #[command(flatten)]
    volume: VolumeArgs,
    /// A scene file (JSON, see README); flags override its fields.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Output PNG.
    #[arg(short, long, default_value = "render.png")]
    output: PathBuf,
    /// Transfer function: a preset (ramp, grayscale, phantom, ct-bone, mri) or {"points": [[v,r,g,b,a], …]}.
    #[arg(long)]
    tf: Option<String>,
    /// Value range LO,HI that maps to 0..1 (default: the data's min..max).
    #[arg(long)]
    range: Option<String>,
    /// Camera eye X,Y,Z (default: an orbit view framing the volume).
    #[arg(long)]
    eye: Option<String>,
    /// Camera target X,Y,Z (default 0,0,0).
    #[arg(long)]
    target: Option<String>,
    /// Camera up X,Y,Z (default 0,0,1).
    #[arg(long)]
    up: Option<String>,
    /// Vertical field of view in degrees (default 30).
    #[arg(long)]
    fov: Option<f64>,
    /// Image size WxH (default 512x512).
    #[arg(long)]
    size: Option<String>,
    /// Background R,G,B in 0..1 (default black).
    #[arg(long)]
    background: Option<String>,
    /// Distance between slices in units of the smallest voxel spacing (default 1).
    #[arg(long)]
    step: Option<f64>,
    /// Slicing mode: image (image-aligned planes through a 3D image) or object (three stacks of
    /// 2D slices, the one most facing the viewer drawn).
    #[arg(long)]
    mode: Option<String>,
    /// Object-aligned mode: intermediate slices between stored slices, auto or 0..=15
    /// (auto: about one slice per pixel footprint; 0: none).
    #[arg(long)]
    inter: Option<String>,
    /// Render N frames on an orbit about the camera's up axis and print the median frame time.
    #[arg(long)]
    frames: Option<u32>,
    #[command(flatten)]
    gpu: GpuArgs,
}

#[derive(Args)]
struct DemoArgs {
    /// Output PNG.
    #[arg(short, long, default_value = "demo.png")]
    output: PathBuf,
    /// Render N frames on an orbit and print the median frame time.
    #[arg(long)]
    frames: Option<u32>,
    #[command(flatten)]
    gpu: GpuArgs,
}

#[derive(Args)]
struct InfoArgs {
    #[command(flatten)]
    volume: VolumeArgs,
}

fn triple<T: std::str::FromStr>(flag: &str, text: &str) -> Result<[T; 3], Error> {
    let parts: Vec<T> = text
        .split(',')
        .map(|p| p.trim().parse::<T>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            Error::Scene(format!(
                "--{flag} {text}: expected three comma-separated numbers"
            ))
        })?;
    parts.try_into().map_err(|_| {
        Error::Scene(format!(
            "--{flag} {text}: expected three comma-separated numbers"
        ))
    })
}

fn raw_layout(args: &VolumeArgs) -> Result<RawLayout, Error> {
    Ok(RawLayout {
        dims: args
            .dims
            .as_deref()
            .map(|d| triple::<usize>("dims", d))
            .transpose()?,
        scalar_type: args
            .scalar_type
            .as_deref()
            .map(|t| {
                ScalarType::from_cli(t).ok_or_else(|| {
                    Error::Scene(format!(
                        "--type {t}: one of u8, i8, u16, i16, u32, i32, f32, f64"
                    ))
                })
            })
            .transpose()?,
        spacing: args
            .spacing
            .as_deref()
            .map(|s| triple::<f64>("spacing", s))
            .transpose()?,
        big_endian: args.big_endian,
    })
}

fn load_volume(spec: &str, args: &VolumeArgs, spacing: Option<[f64; 3]>) -> Result<Volume, Error> {
    let layout = raw_layout(args)?;
    let mut volume = volume::load(spec, &layout)?;
    if let Some(s) = layout.spacing.or(spacing) {
        volume.set_spacing(s)?;
    }
    Ok(volume)
}

fn open_gpu(args: &GpuArgs, scene_budget: Option<u64>) -> Result<Arc<Gpu>, Error> {
    let budget = match &args.budget {
        Some(b) => parse_bytes(b).map_err(|e| Error::Scene(format!("--budget {e}")))?,
        None => scene_budget.unwrap_or(parse_bytes(DEFAULT_BUDGET).expect("valid default")),
    };
    let gpu = Gpu::new(&GpuDesc::new(budget, args.device.clone()))?;
    let info = gpu.info();
    eprintln!(
        "device {}: {} ({}, Vulkan {}), budget {}",
        info.index,
        info.name,
        info.device_type,
        info.api_version,
        format_bytes(budget)
    );
    Ok(gpu)
}

fn write_png(image: &image::RgbImage, path: &Path) -> Result<(), Error> {
    image.save(path).map_err(|e| Error::Output {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

fn write_report(
    gpu: &Gpu,
    renderer: Option<&SliceRenderer>,
    path: Option<&Path>,
) -> Result<(), Error> {
    let mut report = ResidencyReport::collect(gpu);
    report.blocks = renderer.map(SliceRenderer::block_summary);
    eprint!("{}", report.table());
    if let Some(path) = path {
        std::fs::write(path, report.to_json()).map_err(|e| Error::Output {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
    }
    Ok(())
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// Renders the scene once to `output`, then `frames` frames on an orbit for timing.
fn render_scene(
    scene: &Scene,
    volume: &Volume,
    gpu_args: &GpuArgs,
    output: &Path,
    frames: Option<u32>,
) -> Result<(), Error> {
    let gpu = open_gpu(gpu_args, scene.budget)?;
    let view = scene.view(volume);
    let options = RenderOptions {
        mode: scene.mode,
        block_log2: gpu_args.block_log2()?,
        ..RenderOptions::default()
    };
    let mut renderer = SliceRenderer::new(&gpu, volume, &view, options)?;
    let stats = renderer.render(&view)?;
    let image = renderer.read_back(view.background)?;
    write_png(&image, output)?;
    match stats.axis {
        Some(axis) => eprintln!(
            "wrote {} ({} slices from the {} stack, {} per stored slice)",
            output.display(),
            stats.slices,
            ["x", "y", "z"][axis],
            stats.subdivision
        ),
        None => eprintln!("wrote {} ({} slices)", output.display(), stats.slices),
    }
    if let Some(n) = frames.filter(|&n| n > 0) {
        let mut gpu_ms = Vec::new();
        let mut wall_ms = Vec::new();
        let mut cpu_ms = Vec::new();
        let up = view.camera.basis().up;
        for k in 0..n {
            let mut frame_view = view.clone();
            frame_view.camera = view.camera.orbited(up, k as f64 * 360.0 / n as f64);
            let stats = renderer.render(&frame_view)?;
            if let Some(ms) = stats.gpu_ms {
                gpu_ms.push(ms);
            }
            wall_ms.push(stats.wall_ms);
            cpu_ms.push(stats.cpu_ms);
        }
        let [w, h] = scene.image;
        print!("frames {n} at {w}x{h}: median wall {:.2} ms, median cpu (slicing + recording) {:.3} ms", median(&mut wall_ms), median(&mut cpu_ms));
        if !gpu_ms.is_empty() {
            print!(", median gpu {:.2} ms (timestamps)", median(&mut gpu_ms));
        }
        println!();
    }
    write_report(&gpu, Some(&renderer), gpu_args.report.as_deref())
}

fn run_render(args: RenderArgs) -> Result<(), Error> {
    let mut scene = match &args.scene {
        Some(path) => Scene::from_file(path).map_err(Error::Scene)?,
        None => Scene::default(),
    };
    if let Some(v) = &args.volume.volume {
        scene.volume = Some(v.clone());
    }
    if let Some(tf) = &args.tf {
        scene.tf = parse_tf(tf).map_err(|e| Error::Scene(format!("--tf {e}")))?;
    }
    if let Some(r) = &args.range {
        let parts: Vec<f64> = r.split(',').filter_map(|p| p.trim().parse().ok()).collect();
        let [lo, hi]: [f64; 2] = parts
            .try_into()
            .map_err(|_| Error::Scene(format!("--range {r}: expected LO,HI")))?;
        scene.range = Some([lo, hi]);
    }
    if args.eye.is_some() || args.target.is_some() || args.up.is_some() || args.fov.is_some() {
        let base = scene.camera.clone();
        let eye = match (&args.eye, &base) {
            (Some(e), _) => triple("eye", e)?,
            (None, Some(c)) => c.eye,
            (None, None) => {
                return Err(Error::Scene(
                    "--target/--up/--fov need --eye (or a scene camera)".into(),
                ))
            }
        };
        scene.camera = Some(CameraSpec {
            eye,
            target: args
                .target
                .as_deref()
                .map(|t| triple("target", t))
                .transpose()?
                .or(base.as_ref().map(|c| c.target))
                .unwrap_or([0.0; 3]),
            up: args
                .up
                .as_deref()
                .map(|u| triple("up", u))
                .transpose()?
                .or(base.as_ref().map(|c| c.up))
                .unwrap_or([0.0, 0.0, 1.0]),
            fov_y_deg: args
                .fov
                .or(base.as_ref().map(|c| c.fov_y_deg))
                .unwrap_or(30.0),
        });
    }
    if let Some(size) = &args.size {
        let parts: Vec<u32> = size
            .split(['x', 'X'])
            .filter_map(|p| p.trim().parse().ok())
            .collect();
        scene.image = parts
            .try_into()
            .map_err(|_| Error::Scene(format!("--size {size}: expected WxH")))?;
    }
    if let Some(bg) = &args.background {
        scene.background = triple("background", bg)?;
    }
    if let Some(step) = args.step {
        scene.step_voxels = step;
    }
    if let Some(mode) = &args.mode {
        scene.mode = match mode.as_str() {
            "image" | "image-aligned" => Mode::ImageAligned,
            "object" | "object-aligned" => Mode::ObjectAligned,
            other => return Err(Error::Scene(format!("--mode {other}: image or object"))),
        };
    }
    if let Some(inter) = &args.inter {
        scene.inter =
            Intermediate::parse(inter).map_err(|e| Error::Scene(format!("--inter {e}")))?;
    }
    scene.validate().map_err(Error::Scene)?;
    let spec = scene.volume.clone().ok_or_else(|| {
        Error::Scene("no volume: give VOLUME or a scene file with \"volume\"".into())
    })?;
    let volume = load_volume(&spec, &args.volume, scene.spacing)?;
    render_scene(&scene, &volume, &args.gpu, &args.output, args.frames)
}

fn run_demo(args: DemoArgs) -> Result<(), Error> {
    let scene = Scene {
        volume: Some(DEMO_VOLUME.into()),
        tf: parse_tf(DEMO_TF).map_err(Error::Scene)?,
        step_voxels: 0.5,
        ..Scene::default()
    };
    let volume = volume::load(DEMO_VOLUME, &RawLayout::default())?;
    render_scene(&scene, &volume, &args.gpu, &args.output, args.frames)
}

fn run_figure4(args: Figure4Args) -> Result<(), Error> {
    let volume = volume::load(&args.volume, &RawLayout::default())?;
    let scene = Scene {
        tf: parse_tf("band").map_err(Error::Scene)?,
        image: [args.size, args.size],
        mode: Mode::ObjectAligned,
        ..Scene::default()
    };
    let mut view = scene.view(&volume);
    view.camera = volslice::camera::Camera::at_magnification(
        glam::DVec3::from(triple::<f64>("direction", &args.direction)?),
        glam::DVec3::Y,
        volume.min_spacing(),
        args.magnification,
        args.size,
        args.size,
    );
    let gpu = open_gpu(&args.gpu, None)?;
    let options = RenderOptions {
        mode: Mode::ObjectAligned,
        ..RenderOptions::default()
    };
    let mut renderer = SliceRenderer::new(&gpu, &volume, &view, options)?;
    let truth = volslice::reference::render(&volume, &view, 0.1);
    let gap = 8;
    let mut canvas =
        image::RgbImage::from_pixel(2 * args.size + gap, args.size, image::Rgb([255, 255, 255]));
    for (panel, inter) in [Intermediate::Fixed(0), Intermediate::Auto]
        .into_iter()
        .enumerate()
    {
        view.inter = inter;
        let stats = renderer.render(&view)?;
        let image = renderer.read_back(view.background)?;
        println!(
            "{}: {} slices per stored slice, PSNR {:.2} dB against the reference",
            if panel == 0 { "inter 0" } else { "inter auto" },
            stats.subdivision,
            volslice::metrics::psnr(&image, &truth)
        );
        image::imageops::replace(
            &mut canvas,
            &image,
            (panel as u32 * (args.size + gap)) as i64,
            0,
        );
    }
    write_png(&canvas, &args.output)?;
    eprintln!("wrote {}", args.output.display());
    write_report(&gpu, Some(&renderer), args.gpu.report.as_deref())
}

fn run_info(args: InfoArgs) -> Result<(), Error> {
    let spec = args
        .volume
        .volume
        .clone()
        .ok_or_else(|| Error::Scene("info needs a VOLUME".into()))?;
    let volume = load_volume(&spec, &args.volume, None)?;
    let [x, y, z] = volume.dims();
    let [sx, sy, sz] = volume.spacing();
    let (lo, hi) = volume.value_range();
    println!("volume:   {}", volume.label());
    println!(
        "dims:     {x} × {y} × {z} ({} voxels)",
        volume.voxel_count()
    );
    println!(
        "type:     {} (held as {} bytes a voxel)",
        volume.source_type(),
        volume.data().bytes_per_voxel()
    );
    println!("spacing:  {sx} × {sy} × {sz}");
    let [ex, ey, ez] = volume.extent();
    println!("extent:   {ex} × {ey} × {ez}");
    println!("range:    {lo} .. {hi}");
    println!(
        "bytes:    {} ({} B)",
        format_bytes(volume.bytes()),
        volume.bytes()
    );
    let hist = volume.histogram(10);
    let bars: Vec<String> = hist.iter().map(|f| format!("{f:.3}")).collect();
    println!("histogram (10 bins, min..max): {}", bars.join(" "));
    Ok(())
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => run_render(*args),
        Command::Demo(args) => run_demo(args),
        Command::Info(args) => run_info(args),
        Command::Figure4(args) => run_figure4(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
