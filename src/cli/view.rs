//! `volslice view`: the windowed viewer on a volume or scene, with the same scene flags as
//! `render`.

use super::overrides::SceneOverrides;
use super::{CompositingArgs, DeviceArgs, UnitsArgs, VolumeArgs, DEMO_TF, DEMO_VOLUME};
use clap::Args;
use std::path::PathBuf;
use std::sync::Arc;
use volslice::animation::AnimationTarget;
use volslice::config::{Drawing, RenderConfig};
use volslice::scene::{parse_tf, Scene};
use volslice::source::VolumeSource;
use volslice::viewer::{self, OpenTime, TimeSeries, ViewerConfig};
use volslice::volume::HostLimits;
use volslice::Error;

#[derive(Args)]
pub struct ViewArgs {
    #[command(flatten)]
    volume: VolumeArgs,
    /// A scene file (JSON); flags override its fields.
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten)]
    overrides: SceneOverrides,
    #[arg(long, help = viewer::script_help())]
    script: Option<PathBuf>,
    /// While dragging, lower the sampling to hold this frame rate (full quality at rest).
    #[arg(long, default_value_t = 15.0)]
    target_fps: f64,
    /// Write every frame the window presents (the volume, as a screenshot saves it) into this
    /// folder as frame-0000.png, frame-0001.png, … (made if missing; its parent must exist).
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// A time series: time points a second while it plays (space plays and pauses).
    #[arg(long, default_value_t = 10.0, value_parser = playback_fps)]
    fps: f64,
    /// A time series: never read the next time point ahead or stage it on the device (each
    /// step reads and uploads its time point when it is asked for).
    #[arg(long)]
    no_prefetch: bool,
    #[command(flatten)]
    device: DeviceArgs,
    #[command(flatten)]
    units: UnitsArgs,
    #[command(flatten)]
    compositing: CompositingArgs,
    /// The drawing the viewer starts with: marched, single-pass (image-aligned mode, one
    /// fragment per pixel through an atlas of the blocks) or slices; M toggles marched and
    /// slices. Default: marched, but slices over 2^{2N} tiles.
    #[arg(long, value_enum)]
    drawing: Option<Drawing>,
}

/// `--record DIR`: a folder for numbered PNGs, made now (a .gif or .png is refused).
fn make_record_folder(dir: &std::path::Path) -> Result<(), Error> {
    let target =
        AnimationTarget::from_output(dir, false).map_err(|e| Error::Usage(e.to_string()))?;
    match target {
        AnimationTarget::Folder(_) => std::fs::create_dir_all(dir).map_err(|e| {
            Error::Usage(format!("--record {}: {e}", dir.display()))
        })?,
        _ => {
            return Err(Error::Usage(format!(
                "--record {}: names a folder for numbered PNGs (render --orbit or --time all writes a GIF or APNG)",
                dir.display()
            )))
        }
    }
    Ok(())
}

/// The time series the volume is one time point of, if its file holds several: each read as
/// `--time t` reads it.
fn time_series(
    args: &ViewArgs,
    volume: &dyn VolumeSource,
    spec: &str,
    scene: &Scene,
) -> Option<TimeSeries> {
    volume
        .time_points()
        .filter(|&(_, count)| count > 1)
        .map(|(first, count)| {
            let (volume_args, spec, scene) = (args.volume.clone(), spec.to_string(), scene.clone());
            let open: Arc<OpenTime> = Arc::new(move |t| {
                Ok(volume_args
                    .at_time(t)
                    .open(&spec, Some(&scene))?
                    .into_sendable())
            });
            TimeSeries {
                count,
                first,
                open,
                host_limit: args
                    .volume
                    .max_host_memory
                    .unwrap_or_else(|| HostLimits::default().max_bytes),
                prefetch: !args.no_prefetch,
                fps: args.fps,
            }
        })
}

/// A time series' lines: each kind of step from being asked for to its first frame, the frame
/// interval while playing, the ledger's peak and the process's peak RSS.
fn print_series(summary: &viewer::Summary) {
    let steps = [
        ("staged ahead", &summary.staged_step_ms),
        ("read or uploaded when asked", &summary.unstaged_step_ms),
    ];
    if steps.iter().all(|(_, ms)| ms.is_empty()) {
        return;
    }
    for (what, ms) in steps {
        if let Some((median, p90)) = super::median_and_p90(ms) {
            println!(
                "viewer: time steps {what}: {} steps, asked to first frame median {median:.2} ms, p90 {p90:.2} ms",
                ms.len()
            );
        }
    }
    if let Some((median, p90)) = super::median_and_p90(&summary.playing_interval_ms) {
        println!(
            "viewer: frame interval while playing: median {median:.2} ms, p90 {p90:.2} ms over {} frames",
            summary.playing_interval_ms.len()
        );
    }
    let rss = volslice::render::report::peak_rss()
        .map_or_else(|| "unknown".into(), volslice::units::format_bytes);
    println!(
        "viewer: series: ledger peak {} of budget {}, process peak RSS {rss}",
        summary.ledger_peak, summary.budget
    );
}

/// `--fps`: time points a second while a series plays.
fn playback_fps(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(f) if (0.1..=240.0).contains(&f) => Ok(f),
        _ => Err(format!("{text}: time points a second in 0.1..=240")),
    }
}

pub fn run(args: ViewArgs) -> Result<(), Error> {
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
    args.overrides.apply(&mut scene)?;
    let spec = scene
        .volume
        .clone()
        .unwrap_or_else(|| DEMO_VOLUME.to_string());
    let script = match &args.script {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| Error::Scene(format!("{}: {e}", path.display())))?;
            Some(viewer::parse_script(&text, path)?)
        }
        None => None,
    };
    if let Some(dir) = &args.record {
        make_record_folder(dir)?;
    }
    let volume = args.volume.open(&spec, Some(&scene))?.into_source();
    let series = time_series(&args, &*volume, &spec, &scene);
    let view = scene.view(&*volume);
    let units = args.units.units_for(&*volume)?;
    let drawing = args.drawing.unwrap_or(RenderConfig::default_drawing(units));
    let render = RenderConfig {
        mode: scene.mode,
        classification: scene.classification,
        blend: scene.blend,
        units,
        drawing,
        compositing: args
            .compositing
            .compositing(units, scene.blend, scene.shading.as_ref()),
        leaping: args.compositing.leaping,
        sampling: args.compositing.sampling(drawing),
        channel_layout: args.units.channel_layout,
        ..RenderConfig::default()
    };
    render.validate(view.shading.enabled)?;
    let summary = viewer::run(ViewerConfig {
        volume,
        volume_spec: spec,
        view,
        render,
        budget: args.device.budget(scene.budget),
        device: args.device.device.clone(),
        validation: std::env::var("VOLSLICE_VALIDATION").is_ok_and(|v| v == "1"),
        script,
        target_fps: args.target_fps,
        series,
        record: args.record.clone(),
    })?;
    if let Some(dir) = &args.record {
        println!(
            "viewer: recorded {} frames to {}",
            summary.recorded,
            AnimationTarget::Folder(dir.clone()).describe(summary.recorded)
        );
    }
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
    for (when, intervals) in [
        ("at rest", &summary.rest_interval_ms),
        ("while dragging", &summary.drag_interval_ms),
    ] {
        if let Some((median, p90)) = super::median_and_p90(intervals) {
            println!(
                "viewer: frame interval {when}: median {median:.2} ms, p90 {p90:.2} ms over {} frames",
                intervals.len()
            );
        }
    }
    if let Some(line) = volslice::viewer::stream::streaming_line(&summary.streaming_ms) {
        println!("viewer: {line}");
    }
    print_series(&summary);
    Ok(())
}
