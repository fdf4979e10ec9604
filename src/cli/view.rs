//! `volslice view`: the windowed viewer on a volume or scene, with the same scene flags as
//! `render`.

use super::overrides::SceneOverrides;
use super::{CompositingArgs, DeviceArgs, UnitsArgs, VolumeArgs, DEMO_TF, DEMO_VOLUME};
use clap::Args;
use std::path::PathBuf;
use volslice::config::RenderConfig;
use volslice::scene::{parse_tf, Scene};
use volslice::viewer::{self, ViewerConfig};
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
    #[command(flatten)]
    device: DeviceArgs,
    #[command(flatten)]
    units: UnitsArgs,
    #[command(flatten)]
    compositing: CompositingArgs,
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
    let volume = args.volume.open(&spec, Some(&scene))?.into_source();
    let view = scene.view(&*volume);
    let units = args.units.units_for(&*volume)?;
    let render = RenderConfig {
        mode: scene.mode,
        classification: scene.classification,
        blend: scene.blend,
        units,
        drawing: RenderConfig::default_drawing(units),
        compositing: args.compositing.compositing(units, scene.blend),
        leaping: args.compositing.leaping,
        sampling: args
            .compositing
            .sampling(RenderConfig::default_drawing(units)),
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
    Ok(())
}
