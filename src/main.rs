//! The `volslice` command line: parses arguments (clap) into a scene and hands it to the
//! renderer; prints errors as one line naming the file and the reason.

use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use volslice::config::{Compositing, Drawing, RenderConfig, Units};
use volslice::render::report::ResidencyReport;
use volslice::render::SliceRenderer;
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
    /// Open the windowed viewer (the embedded phantom without a volume). Controls: left-drag
    /// orbit, wheel or right-drag zoom, middle-drag pan, 1/2 object/image-aligned, I intermediate
    /// slices, S shading, L + drag the light, T TF presets, [ ] halve/double the budget, R reset,
    /// P screenshot, Esc/Q quit.
    View(ViewArgs),
    /// Benchmark the renderer on the bench scene (512×512, 30°, an orbit of 40 frames about +y,
    /// TF ramp, step 1): per volume × mode × budget × block size, frame times (median, min, max),
    /// slices, fragments and their share of the device's ceiling, residency, and PSNR of frame 0
    /// against the CPU reference.
    Bench(BenchArgs),
    /// Plan adaptive 2^{3N} blocking without a device and print the analog of the paper's
    /// Table 1 (bytes original, lossless, at the budget, lossless 2^{2N}; RMS error; blocks per
    /// level; planner time). Sizes are data bytes (texels × bytes per voxel); `render` plans
    /// what the device charges.
    Block(BlockArgs),
    /// The paper's Figure 11: the same volume unshaded (left) and shaded (right).
    Figure11(Figure11Args),
    /// The paper's Figure 4 experiment: object-aligned slices without (left) and with (right)
    /// intermediate slices, side by side, with each one's PSNR against the CPU reference.
    Figure4(Figure4Args),
}

#[derive(Args)]
struct BenchArgs {
    /// Volumes (files or synthetic:NAME:N); default synthetic:marschner-lobb:256.
    volumes: Vec<String>,
    /// Frames of the orbit (after one warm-up frame).
    #[arg(long, default_value_t = 40)]
    frames: u32,
    /// Image side in pixels.
    #[arg(long, default_value_t = 512)]
    size: u32,
    /// Modes, comma-separated.
    #[arg(long, default_value = "object,image")]
    modes: String,
    /// Shares of the raw size for the blocks, in percent, comma-separated.
    #[arg(long, default_value = "100,47,14")]
    budgets: String,
    /// Block sides, comma-separated.
    #[arg(long, default_value = "16,32,64")]
    block_sizes: String,
    /// Object-aligned mode's intermediate slices, comma-separated (auto or 0..15).
    #[arg(long, default_value = "auto")]
    inters: String,
    /// Culling, comma-separated: none (back to front), et (early termination), blocks (early
    /// termination and whole blocks behind opaque pixels skipped).
    #[arg(long, default_value = "none,blocks")]
    culling: String,
    /// Drawings, comma-separated: slices (one blended polygon per slice and block) or marched
    /// (each block's slices composited in the fragment shader).
    #[arg(long, default_value = "slices,marched")]
    drawing: String,
    /// The accumulated opacity at which early termination stops a pixel.
    #[arg(long, default_value_t = 0.99)]
    early_termination: f32,
    /// Skip the PSNR of frame 0 against the CPU reference (it costs seconds per volume).
    #[arg(long)]
    no_psnr: bool,
    /// Write the rows as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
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
}

#[derive(Args)]
struct BlockArgs {
    #[command(flatten)]
    volume: VolumeArgs,
    /// Bytes for the blocks: a size (256MiB) or a percentage of the original (14%).
    #[arg(long, default_value = "100%")]
    budget: String,
    /// Block side in voxels: 8, 16, 32, 64 or 128.
    #[arg(long, default_value_t = 32)]
    block_size: u32,
    /// Count blocks empty under this TF (a preset or JSON points) as not resident.
    #[arg(long)]
    tf: Option<String>,
    /// Value range LO,HI for --tf (default: the data's min..max).
    #[arg(long)]
    range: Option<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Draw the plan as in Figure 6: the middle z-slice with each block outlined in its level's colour.
    #[arg(long)]
    map: Option<PathBuf>,
}

#[derive(Args)]
struct Figure11Args {
    /// Output PNG (two panels side by side).
    #[arg(short, long, default_value = "figure11.png")]
    output: PathBuf,
    /// The volume.
    #[arg(long, default_value = "synthetic:marschner-lobb:64")]
    volume: String,
    /// Transfer function.
    #[arg(long, default_value = "band")]
    tf: String,
    /// Each panel's side in pixels.
    #[arg(long, default_value_t = 360)]
    size: u32,
    /// Slicing mode: image or object.
    #[arg(long, default_value = "image")]
    mode: String,
    #[command(flatten)]
    gpu: GpuArgs,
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
    /// 3n: 3D blocks (both modes); 2n: the paper's 2^{2N} option for object-aligned mode, every
    /// 2D slice of every stack cut into tiles with levels of their own.
    #[arg(long, default_value = "3n")]
    blocking: String,
}

impl GpuArgs {
    fn units(&self) -> Result<Units, Error> {
        let tiles = match self.blocking.as_str() {
            "3n" => false,
            "2n" => true,
            other => return Err(Error::Scene(format!("--blocking {other}: 3n or 2n"))),
        };
        Ok(match (self.block_log2()?, tiles) {
            (None, false) => Units::Whole,
            (None, true) => {
                return Err(Error::Scene(
                    "--blocking 2n needs a block size (not --block-size 0)".into(),
                ))
            }
            (Some(log2), false) => Units::blocks(log2),
            (Some(log2), true) => Units::Tiles2n {
                log2,
                decimate: true,
            },
        })
    }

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
    /// Gradient shading (§5.2): on or off (default: the scene's, else off).
    #[arg(long)]
    shading: Option<String>,
    /// Early termination at this accumulated opacity (e.g. 0.99): front-to-back compositing
    /// with a depth mask, so slices behind opaque pixels are not shaded, and whole blocks behind
    /// them are skipped (occlusion queries).
    #[arg(long)]
    early_termination: Option<f32>,
    /// With --early-termination: draw every block, even those behind opaque pixels.
    #[arg(long)]
    no_occlusion_culling: bool,
    /// marched (each block's slices composited in the fragment shader: the same planes, one
    /// fragment per pixel and block) or slices (one blended polygon per slice and block, the
    /// paper's way).
    /// Default: marched, but slices over 2^{2N} tiles.
    #[arg(long, value_enum)]
    drawing: Option<Drawing>,
    /// Direction towards the light X,Y,Z in world space (default: a headlight); turns shading on.
    #[arg(long)]
    light: Option<String>,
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
struct ViewArgs {
    #[command(flatten)]
    volume: VolumeArgs,
    /// A scene file (JSON); flags override its fields.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Transfer function preset or JSON points.
    #[arg(long)]
    tf: Option<String>,
    /// Window size WxH (default: the scene's image, 512x512).
    #[arg(long)]
    size: Option<String>,
    /// Slicing mode: image or object.
    #[arg(long)]
    mode: Option<String>,
    /// Drive the viewer from a file, one command a line: orbit DX DY, zoom F, mode object|image,
    /// inter auto|N, shading on|off, budget SIZE, resize W H, wait N, screenshot PATH, quit.
    #[arg(long)]
    script: Option<PathBuf>,
    /// While dragging, lower the sampling to hold this frame rate (full quality at rest).
    #[arg(long, default_value_t = 15.0)]
    target_fps: f64,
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

fn parse_size(text: &str) -> Result<[u32; 2], Error> {
    let parts: Vec<u32> = text
        .split(['x', 'X'])
        .filter_map(|p| p.trim().parse().ok())
        .collect();
    parts
        .try_into()
        .map_err(|_| Error::Scene(format!("--size {text}: expected WxH")))
}

fn parse_mode(text: &str) -> Result<Mode, Error> {
    match text {
        "image" | "image-aligned" => Ok(Mode::ImageAligned),
        "object" | "object-aligned" => Ok(Mode::ObjectAligned),
        other => Err(Error::Scene(format!("--mode {other}: image or object"))),
    }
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

/// Renders the scene once to `output`, then `frames` frames on an orbit for timing. `drawing`
/// gives early termination, culling and marching; the scene and the GPU flags the rest.
fn render_scene(
    scene: &Scene,
    volume: &Volume,
    gpu_args: &GpuArgs,
    output: &Path,
    frames: Option<u32>,
    options: RenderConfig,
) -> Result<(), Error> {
    let gpu = open_gpu(gpu_args, scene.budget)?;
    let view = scene.view(volume);
    let culling = options.cull_blocks();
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
        let mut fragments = Vec::new();
        let mut shaded = Vec::new();
        let mut occluded = Vec::new();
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
            if let Some(f) = stats.fragments {
                fragments.push(f as f64);
            }
            if let Some(f) = stats.fragments_shaded {
                shaded.push(f as f64);
            }
            occluded.push(stats.blocks_occluded as f64);
        }
        let [w, h] = scene.image;
        print!("frames {n} at {w}x{h}: median wall {:.2} ms, median cpu (slicing + recording) {:.3} ms", median(&mut wall_ms), median(&mut cpu_ms));
        if !gpu_ms.is_empty() {
            print!(", median gpu {:.2} ms (timestamps)", median(&mut gpu_ms));
        }
        if !fragments.is_empty() {
            print!(", median {:.0} fragments", median(&mut fragments));
        }
        if !shaded.is_empty() {
            print!(" ({:.0} shaded)", median(&mut shaded));
        }
        if culling {
            print!(", median {:.0} blocks occluded", median(&mut occluded));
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
        scene.image = parse_size(size)?;
    }
    if let Some(bg) = &args.background {
        scene.background = triple("background", bg)?;
    }
    if let Some(step) = args.step {
        scene.step_voxels = step;
    }
    if let Some(mode) = &args.mode {
        scene.mode = parse_mode(mode)?;
    }
    match args.shading.as_deref() {
        None => {}
        Some("on") => scene.shading = Some(scene.shading.unwrap_or_default()),
        Some("off") => scene.shading = None,
        Some(other) => return Err(Error::Scene(format!("--shading {other}: on or off"))),
    }
    if let Some(light) = &args.light {
        let mut shading = scene.shading.unwrap_or_default();
        shading.light_dir = Some(triple("light", light)?);
        scene.shading = Some(shading);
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
    let units = args.gpu.units()?;
    let tiles = matches!(units, Units::Tiles2n { .. });
    let config = RenderConfig {
        mode: scene.mode,
        units,
        drawing: args.drawing.unwrap_or(RenderConfig::default_drawing(units)),
        // 2^{2N} tiles have no block culling: there it is off unless asked for.
        compositing: match args.early_termination {
            Some(t) => Compositing::early(t, !args.no_occlusion_culling && !tiles),
            None => Compositing::BackToFront,
        },
        ..RenderConfig::default()
    };
    render_scene(
        &scene,
        &volume,
        &args.gpu,
        &args.output,
        args.frames,
        config,
    )
}

/// An early-termination threshold is an accumulated opacity in (0, 1].
fn check_threshold(t: f32) -> Result<(), Error> {
    if t > 0.0 && t <= 1.0 {
        Ok(())
    } else {
        Err(Error::Scene(format!(
            "--early-termination {t}: a threshold in (0, 1]"
        )))
    }
}

fn run_demo(args: DemoArgs) -> Result<(), Error> {
    let scene = Scene {
        volume: Some(DEMO_VOLUME.into()),
        tf: parse_tf(DEMO_TF).map_err(Error::Scene)?,
        step_voxels: 0.5,
        ..Scene::default()
    };
    let volume = volume::load(DEMO_VOLUME, &RawLayout::default())?;
    render_scene(
        &scene,
        &volume,
        &args.gpu,
        &args.output,
        args.frames,
        RenderConfig {
            units: args.gpu.units()?,
            ..RenderConfig::default()
        },
    )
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
    let options = RenderConfig {
        mode: Mode::ObjectAligned,
        ..RenderConfig::default()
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

#[derive(serde::Serialize)]
struct BlockTable {
    volume: String,
    dims: [usize; 3],
    block_size: usize,
    blocks: usize,
    original_bytes: u64,
    lossless_3n_bytes: u64,
    budget_bytes: u64,
    at_budget_3n_bytes: u64,
    lossless_2n_bytes_one_stack: u64,
    rms_error: f64,
    per_level: Vec<usize>,
    empty: usize,
    planner_ms: f64,
}

fn run_block(args: BlockArgs) -> Result<(), Error> {
    use volslice::blocking::{self, BlockGrid, FixedCosts};
    let spec = args
        .volume
        .volume
        .clone()
        .ok_or_else(|| Error::Scene("block needs a VOLUME".into()))?;
    let volume = load_volume(&spec, &args.volume, None)?;
    let log2 = match args.block_size {
        n if n.is_power_of_two() && (8..=128).contains(&n) => n.trailing_zeros(),
        n => {
            return Err(Error::Scene(format!(
                "--block-size {n}: 8, 16, 32, 64 or 128"
            )))
        }
    };
    let original = volume.bytes();
    let budget = match args.budget.strip_suffix('%') {
        Some(p) => {
            let percent: f64 = p
                .trim()
                .parse()
                .map_err(|_| Error::Scene(format!("--budget {}: a size or N%", args.budget)))?;
            (original as f64 * percent / 100.0) as u64
        }
        None => parse_bytes(&args.budget).map_err(|e| Error::Scene(format!("--budget {e}")))?,
    };
    let started = std::time::Instant::now();
    let grid = BlockGrid::new(volume.dims(), log2);
    let errors = blocking::level_errors(&volume, &grid);
    let empty = match &args.tf {
        Some(tf) => {
            let tf = parse_tf(tf).map_err(|e| Error::Scene(format!("--tf {e}")))?;
            let range = match &args.range {
                Some(r) => {
                    let parts: Vec<f64> =
                        r.split(',').filter_map(|p| p.trim().parse().ok()).collect();
                    let [lo, hi]: [f64; 2] = parts
                        .try_into()
                        .map_err(|_| Error::Scene(format!("--range {r}: expected LO,HI")))?;
                    (lo, hi)
                }
                None => volume.value_range(),
            };
            blocking::empty_blocks(&blocking::block_ranges(&volume, &grid), &tf, range)
        }
        None => vec![false; grid.len()],
    };
    let bpv = volume.data().bytes_per_voxel() as u64;
    let data_bytes = |b: blocking::BlockIndex, level: u32| {
        grid.extent(b, level).iter().product::<usize>() as u64 * bpv
    };
    let lossless = blocking::plan(
        &grid,
        &errors,
        &empty,
        u64::MAX,
        FixedCosts::default(),
        &data_bytes,
    )
    .expect("an unlimited budget fits");
    let plan = blocking::plan(
        &grid,
        &errors,
        &empty,
        budget,
        FixedCosts::default(),
        &data_bytes,
    )
    .map_err(|e| Error::BudgetTooSmall {
        budget,
        minimum: e.minimum,
        detail: "blocks at their coarsest level".into(),
    })?;
    let planner_ms = started.elapsed().as_secs_f64() * 1e3;
    let two_n = blocking::lossless_2n_bytes(&volume, &grid);
    let table = BlockTable {
        volume: volume.label().to_string(),
        dims: volume.dims(),
        block_size: grid.side(),
        blocks: grid.len(),
        original_bytes: original,
        lossless_3n_bytes: lossless.block_bytes,
        budget_bytes: budget,
        at_budget_3n_bytes: plan.block_bytes,
        lossless_2n_bytes_one_stack: two_n,
        rms_error: plan.rms_error(),
        per_level: plan.per_level.clone(),
        empty: plan.empty,
        planner_ms,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&table).expect("the table serialises")
        );
    } else {
        let mb = |b: u64| b as f64 / (1u64 << 20) as f64;
        let share = |b: u64| 100.0 * b as f64 / original as f64;
        println!(
            "{} ({}×{}×{}), blocks of {}³: {} ({} empty)",
            table.volume,
            table.dims[0],
            table.dims[1],
            table.dims[2],
            table.block_size,
            table.blocks,
            table.empty
        );
        println!(
            "  original                  {:>9.2} MiB  100.0 %",
            mb(original)
        );
        println!(
            "  2^3N lossless             {:>9.2} MiB  {:>5.1} %",
            mb(table.lossless_3n_bytes),
            share(table.lossless_3n_bytes)
        );
        println!(
            "  2^3N at budget {:>9.2} MiB {:>9.2} MiB  {:>5.1} %",
            mb(budget),
            mb(table.at_budget_3n_bytes),
            share(table.at_budget_3n_bytes)
        );
        println!(
            "  2^2N lossless (one stack) {:>9.2} MiB  {:>5.1} %",
            mb(two_n),
            share(two_n)
        );
        println!(
            "  RMS error at budget       {:.4} (data units; range {:?})",
            table.rms_error,
            volume.value_range()
        );
        println!(
            "  blocks per level (0 = 1 voxel … {} = full): {:?}",
            log2, table.per_level
        );
        println!(
            "  planner: {:.0} ms (eq. 10 for every block and level, then the greedy plan)",
            planner_ms
        );
    }
    if let Some(path) = &args.map {
        write_png(&block_map(&volume, &plan), path)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Figure 6: the middle z-slice of the volume, scaled up, with every block that crosses it
/// outlined in its level's colour (red = coarsest, yellow, green = full; grey = empty).
fn block_map(volume: &Volume, plan: &volslice::blocking::Plan) -> image::RgbImage {
    let [nx, ny, nz] = volume.dims();
    let k = nz / 2;
    let scale = (768 / nx.max(ny)).max(1) as u32;
    let (lo, hi) = volume.value_range();
    let mut img = image::RgbImage::new(nx as u32 * scale, ny as u32 * scale);
    for (x, y, p) in img.enumerate_pixels_mut() {
        let (i, j) = ((x / scale) as usize, ny - 1 - (y / scale) as usize);
        let v = ((volume.data().get(volume.index(i, j, k)) as f64 - lo)
            / (hi - lo).max(f64::MIN_POSITIVE)
            * 200.0) as u8;
        *p = image::Rgb([v, v, v]);
    }
    let grid = &plan.grid;
    let top = grid.log2().max(1) as f64;
    let colour = |level: Option<u32>| match level {
        None => image::Rgb([90, 90, 90]),
        Some(l) => {
            let t = l as f64 / top;
            let (r, g) = if t < 0.5 {
                (255.0, 510.0 * t)
            } else {
                (510.0 * (1.0 - t), 255.0)
            };
            image::Rgb([r as u8, g as u8, 40])
        }
    };
    let bz = grid.owner([0, 0, k])[2];
    for by in 0..grid.counts()[1] {
        for bx in 0..grid.counts()[0] {
            let b = [bx, by, bz];
            let c = colour(plan.levels[grid.id(b)]);
            let o = grid.origin(b);
            let cells = grid.cells(b);
            let (x0, x1) = (
                o[0] as u32 * scale,
                ((o[0] + cells[0]) as u32 * scale).min(img.width() - 1),
            );
            let (y0, y1) = (
                (ny - 1 - (o[1] + cells[1]).min(ny - 1)) as u32 * scale,
                ((ny - 1 - o[1]) as u32 * scale).min(img.height() - 1),
            );
            for inset in 0..2u32 {
                for x in x0..=x1 {
                    img.put_pixel(x, (y0 + inset).min(y1), c);
                    img.put_pixel(x, y1.saturating_sub(inset).max(y0), c);
                }
                for y in y0..=y1 {
                    img.put_pixel((x0 + inset).min(x1), y, c);
                    img.put_pixel(x1.saturating_sub(inset).max(x0), y, c);
                }
            }
        }
    }
    img
}

/// Panels left to right with an 8-pixel white gap.
fn side_by_side(panels: &[image::RgbImage]) -> image::RgbImage {
    let gap = 8;
    let width = panels.iter().map(|p| p.width()).sum::<u32>()
        + gap * (panels.len() as u32).saturating_sub(1);
    let height = panels.iter().map(|p| p.height()).max().unwrap_or(0);
    let mut canvas = image::RgbImage::from_pixel(width, height, image::Rgb([255, 255, 255]));
    let mut x = 0;
    for panel in panels {
        image::imageops::replace(&mut canvas, panel, x as i64, 0);
        x += panel.width() + gap;
    }
    canvas
}

fn run_figure11(args: Figure11Args) -> Result<(), Error> {
    let volume = volume::load(&args.volume, &RawLayout::default())?;
    let mode = parse_mode(&args.mode)?;
    let gpu = open_gpu(&args.gpu, None)?;
    let mut panels = Vec::new();
    let mut last = None;
    for shaded in [false, true] {
        let scene = Scene {
            tf: parse_tf(&args.tf).map_err(|e| Error::Scene(format!("--tf {e}")))?,
            image: [args.size, args.size],
            step_voxels: 0.5,
            shading: shaded.then(volslice::gradient::Shading::default),
            ..Scene::default()
        };
        let view = scene.view(&volume);
        let options = RenderConfig {
            mode,
            units: args.gpu.units()?,
            ..RenderConfig::default()
        };
        let mut renderer = SliceRenderer::new(&gpu, &volume, &view, options)?;
        renderer.render(&view)?;
        panels.push(renderer.read_back(view.background)?);
        println!(
            "{}: {} of block images",
            if shaded { "shaded" } else { "unshaded" },
            format_bytes(renderer.volume_bytes())
        );
        last = Some(renderer);
    }
    write_png(&side_by_side(&panels), &args.output)?;
    eprintln!("wrote {}", args.output.display());
    write_report(&gpu, last.as_ref(), args.gpu.report.as_deref())
}

fn run_view(args: ViewArgs) -> Result<(), Error> {
    let mut scene = match &args.scene {
        Some(path) => Scene::from_file(path).map_err(Error::Scene)?,
        None => Scene {
            tf: parse_tf(DEMO_TF).map_err(Error::Scene)?,
            ..Scene::default()
        },
    };
    if let Some(v) = &args.volume.volume {
        scene.volume = Some(v.clone());
    }
    let spec = scene
        .volume
        .clone()
        .unwrap_or_else(|| DEMO_VOLUME.to_string());
    if let Some(tf) = &args.tf {
        scene.tf = parse_tf(tf).map_err(|e| Error::Scene(format!("--tf {e}")))?;
    }
    if let Some(size) = &args.size {
        scene.image = parse_size(size)?;
    }
    if let Some(mode) = &args.mode {
        scene.mode = parse_mode(mode)?;
    }
    let script = match &args.script {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| Error::Scene(format!("{}: {e}", path.display())))?;
            Some(volslice::viewer::parse_script(&text, path)?)
        }
        None => None,
    };
    let volume = load_volume(&spec, &args.volume, scene.spacing)?;
    let view = scene.view(&volume);
    let budget = match &args.gpu.budget {
        Some(b) => parse_bytes(b).map_err(|e| Error::Scene(format!("--budget {e}")))?,
        None => scene
            .budget
            .unwrap_or(parse_bytes(DEFAULT_BUDGET).expect("valid default")),
    };
    let summary = volslice::viewer::run(volslice::viewer::ViewerConfig {
        volume,
        volume_spec: spec,
        view,
        mode: scene.mode,
        budget,
        device: args.gpu.device.clone(),
        block_log2: args.gpu.block_log2()?,
        validation: std::env::var("VOLSLICE_VALIDATION").is_ok_and(|v| v == "1"),
        script,
        target_fps: args.target_fps,
    })?;
    println!(
        "viewer: {} frames, median frame {:.2} ms at rest, {:.2} ms over {} frames while dragging, peak {} of budget {}, {} budget violations",
        summary.frames,
        summary.median_frame_ms,
        summary.median_drag_ms,
        summary.drag_frames,
        summary.peak,
        summary.budget,
        summary.budget_violations
    );
    Ok(())
}

fn run_bench(args: BenchArgs) -> Result<(), Error> {
    let list = |text: &str| {
        text.split(',')
            .map(str::trim)
            .filter(|t| !t.is_empty())
            .map(String::from)
            .collect::<Vec<_>>()
    };
    let modes = list(&args.modes)
        .iter()
        .map(|m| parse_mode(m))
        .collect::<Result<Vec<_>, _>>()?;
    let budgets = list(&args.budgets)
        .iter()
        .map(|b| {
            b.parse::<f64>()
                .map(|p| p / 100.0)
                .map_err(|_| Error::Scene(format!("--budgets {b}: a percentage")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let block_sizes = list(&args.block_sizes)
        .iter()
        .map(|b| match b.parse::<u32>() {
            Ok(n) if n.is_power_of_two() && (8..=128).contains(&n) => Ok(n),
            _ => Err(Error::Scene(format!(
                "--block-sizes {b}: 8, 16, 32, 64 or 128"
            ))),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let volumes = if args.volumes.is_empty() {
        vec!["synthetic:marschner-lobb:256".to_string()]
    } else {
        args.volumes.clone()
    };
    let inters = list(&args.inters)
        .iter()
        .map(|i| Intermediate::parse(i).map_err(|e| Error::Scene(format!("--inters {e}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let cullings = list(&args.culling)
        .iter()
        .map(|c| {
            volslice::bench::Culling::parse(c).map_err(|e| Error::Scene(format!("--culling {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let drawings = list(&args.drawing)
        .iter()
        .map(|d| {
            <Drawing as clap::ValueEnum>::from_str(d, false)
                .map_err(|e| Error::Scene(format!("--drawing {d}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let threshold = args.early_termination;
    check_threshold(threshold)?;
    let config = volslice::bench::BenchConfig {
        volumes,
        modes,
        inters,
        cullings,
        drawings,
        budgets,
        block_sizes,
        frames: args.frames.max(1),
        size: args.size,
        threshold,
        reference_step: (!args.no_psnr).then_some(0.5),
        device: args.device.clone(),
    };
    if args.plot.is_some() {
        volslice::plot::register_font()?;
    }
    let bar = indicatif::ProgressBar::new(volslice::bench::total_frames(&config));
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {elapsed} {msg}")
            .expect("a valid template"),
    );
    let rows = volslice::bench::run(&config, &|volume| {
        bar.set_message(volume.to_string());
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    print!("{}", volslice::bench::to_table(&rows));
    let write = |path: &Path, text: String| {
        std::fs::write(path, text).map_err(|e| Error::Output {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
    };
    if let Some(path) = &args.json {
        write(
            path,
            serde_json::to_string_pretty(&rows).expect("rows serialise"),
        )?;
    }
    if let Some(path) = &args.csv {
        write(path, volslice::bench::to_csv(&rows))?;
    }
    if let Some(path) = &args.plot {
        volslice::plot::bench_figure(&rows, path)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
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
        Command::View(args) => run_view(args),
        Command::Figure4(args) => run_figure4(args),
        Command::Figure11(args) => run_figure11(args),
        Command::Block(args) => run_block(args),
        Command::Bench(args) => run_bench(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
