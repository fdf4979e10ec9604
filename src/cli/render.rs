//! `volslice render` and `volslice demo`: one frame to a PNG, then optionally an orbit of
//! frames for timing, and the residency report.

use super::args::TimeArg;
use super::overrides::SceneOverrides;
use super::{
    median, write_png, write_report, CompositingArgs, DeviceArgs, UnitsArgs, VolumeArgs, DEMO_TF,
    DEMO_VOLUME,
};
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;
use volslice::animation::AnimationTarget;
use volslice::config::{Drawing, RenderConfig};
use volslice::render::report::StreamTimes;
use volslice::render::{FrameStats, SliceRenderer};
use volslice::scene::{parse_tf, Scene, TfClassification, View};
use volslice::source::VolumeSource;
use volslice::units::format_bytes;
use volslice::volume::{self, LoadOptions};
use volslice::Error;

#[derive(Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub(super) volume: VolumeArgs,
    /// A scene file (JSON, see docs/scene-format.md); flags override its fields.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Output PNG; `-` writes it to standard output. With --orbit: a folder of numbered PNGs,
    /// a .gif, or a .png with --animate. [default: render.png, with --orbit orbit.gif]
    #[arg(short, long)]
    pub(super) output: Option<PathBuf>,
    #[command(flatten)]
    overrides: SceneOverrides,
    /// Render N frames on an orbit about the camera's up axis and print the median frame time.
    #[arg(long)]
    frames: Option<u32>,
    /// Write N frames of a whole orbit about the camera's up axis (frame k turned k·360/N°) as
    /// an animation: see --output.
    #[arg(long, value_name = "N", conflicts_with = "frames",
          value_parser = clap::value_parser!(u32).range(1..=100_000))]
    orbit: Option<u32>,
    /// Saved scenes as keyframes (two or more, of one volume drawn one way): the camera moved
    /// on its orbit, the TF's points, the range, the background, the step and the clip
    /// interpolated from each to the next, --between frames apart, into an animation (see
    /// --output) [default output: keyframes.gif].
    #[arg(long, num_args = 2.., value_name = "SCENE", conflicts_with_all = ["scene", "orbit", "frames"])]
    keyframes: Vec<PathBuf>,
    /// With --keyframes: frames from each keyframe to the next [default: 24].
    #[arg(long, value_name = "N", requires = "keyframes",
          value_parser = clap::value_parser!(u32).range(1..=10_000))]
    between: Option<u32>,
    /// With --orbit, --keyframes or --time all|A..B and a .png output: one animated PNG (APNG)
    /// rather than an error.
    #[arg(long)]
    animate: bool,
    /// With --orbit, --keyframes or --time all|A..B: the animation's frames a second (GIF and APNG)
    /// [default: 24].
    #[arg(long, value_parser = positive_fps)]
    fps: Option<f64>,
    #[command(flatten)]
    compositing: CompositingArgs,
    /// marched (each block's slices composited in the fragment shader: the same planes, one
    /// fragment per pixel and block), single-pass (one fragment per pixel marching every block
    /// through an atlas: image-aligned mode, 3D blocks) or slices (one blended polygon per
    /// slice and block, the paper's way). Default: marched, but slices over 2^{2N} tiles.
    #[arg(long, value_enum)]
    drawing: Option<Drawing>,
    #[command(flatten)]
    pub(super) device: DeviceArgs,
    #[command(flatten)]
    units: UnitsArgs,
    /// Write the residency report as JSON here (a table always goes to stderr).
    #[arg(long)]
    pub(super) report: Option<PathBuf>,
    /// Sort-last rendering over MPI (`mpirun -np N volslice render … --distributed`): each
    /// process draws its own kd-region of the blocks under its own --budget, and the images are
    /// composited in visibility order onto rank 0, which writes the PNG and the report. Needs a
    /// build with `--features mpi`; without mpirun it runs as one process.
    #[arg(long, conflicts_with_all = ["frames", "orbit", "keyframes", "animate"])]
    pub(super) distributed: bool,
    /// `--distributed`: what the ranks' kd-regions balance: voxels, or the plan's cost (each
    /// block's visible voxels under the TF).
    #[arg(long, value_enum, default_value = "voxels", requires = "distributed")]
    #[cfg_attr(not(feature = "mpi"), allow(dead_code))]
    pub(super) split: volslice::sort_last::SplitBy,
}

#[derive(Args)]
pub struct DemoArgs {
    /// Output PNG; `-` writes it to standard output.
    #[arg(short, long, default_value = "demo.png")]
    output: PathBuf,
    /// Render N frames on an orbit and print the median frame time.
    #[arg(long)]
    frames: Option<u32>,
    #[command(flatten)]
    device: DeviceArgs,
    #[command(flatten)]
    units: UnitsArgs,
    #[command(flatten)]
    compositing: CompositingArgs,
    /// Write the residency report as JSON here (a table always goes to stderr).
    #[arg(long)]
    report: Option<PathBuf>,
}

impl RenderArgs {
    /// The scene (its file, then the flags over it) and the volume it names.
    pub(super) fn scene_and_volume(&self) -> Result<(Scene, String), Error> {
        let mut scene = match &self.scene {
            Some(path) => Scene::from_file(path).map_err(Error::Scene)?,
            None => Scene::default(),
        };
        if let Some(v) = &self.volume.volume {
            scene.volume = Some(v.clone());
        }
        self.overrides.apply(&mut scene)?;
        let spec = scene.volume.clone().ok_or_else(|| {
            Error::Usage("no volume: give VOLUME or a scene file with \"volume\"".into())
        })?;
        Ok((scene, spec))
    }

    /// The renderer's configuration from the scene and the flags, for `volume`'s block size.
    pub(super) fn config(
        &self,
        scene: &Scene,
        volume: &dyn VolumeSource,
    ) -> Result<RenderConfig, Error> {
        let units = self.units.units_for(volume)?;
        let drawing = self.drawing.unwrap_or(RenderConfig::default_drawing(units));
        Ok(RenderConfig {
            mode: scene.mode,
            classification: scene.classification,
            blend: scene.blend,
            units,
            drawing,
            compositing: self
                .compositing
                .compositing(units, scene.blend, scene.shading.as_ref()),
            leaping: self.compositing.leaping,
            sampling: self.compositing.sampling(drawing),
            channel_layout: self.units.channel_layout,
            ..RenderConfig::default()
        })
    }
}

/// An animation's frames a second: `--fps`, else 24.
fn fps(args: &RenderArgs) -> f64 {
    args.fps.unwrap_or(24.0)
}

fn positive_fps(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(f) if f.is_finite() && (0.1..=1000.0).contains(&f) => Ok(f),
        _ => Err(format!("{text}: frames a second in 0.1..=1000")),
    }
}

pub fn run_render(args: RenderArgs) -> Result<(), Error> {
    if let Some(TimeArg::Span(span)) = args.volume.time {
        return run_series(args, span);
    }
    if !args.keyframes.is_empty() {
        return run_keyframes(args);
    }
    if args.orbit.is_none() && (args.animate || args.fps.is_some()) {
        return Err(Error::Usage(
            "--animate and --fps are for animations: give --orbit N, --keyframes or --time all|A..B".into(),
        ));
    }
    let animation = match args.orbit {
        Some(_) => {
            let output = args.output.clone().unwrap_or_else(|| "orbit.gif".into());
            let target = AnimationTarget::from_output(&output, args.animate)
                .map_err(|e| Error::Usage(e.to_string()))?;
            Some(target)
        }
        None => None,
    };
    let output = args.output.clone().unwrap_or_else(|| "render.png".into());
    match animation {
        Some(_) => super::check_outputs(&[], &[args.report.as_ref()])?,
        None => super::check_outputs(&[&output], &[args.report.as_ref()])?,
    }
    let (scene, spec) = args.scene_and_volume()?;
    let opened_at = Instant::now();
    let opened = args.volume.open(&spec, Some(&scene))?;
    let volume = opened.source();
    let config = RenderConfig {
        progressive: volume.streamed(),
        ..args.config(&scene, volume)?
    };
    let job = RenderJob {
        device: &args.device,
        output: &output,
        frames: args.frames,
        report: args.report.as_ref(),
        opened_at,
        animation: animation.map(|target| (target, args.orbit.unwrap_or(1), fps(&args))),
    };
    job.run(&scene, volume, config)
}

pub fn run_demo(args: DemoArgs) -> Result<(), Error> {
    super::check_outputs(&[&args.output], &[args.report.as_ref()])?;
    let volume = volume::load(DEMO_VOLUME, &LoadOptions::default())?;
    let scene = Scene {
        volume: Some(DEMO_VOLUME.into()),
        tf: parse_tf(DEMO_TF).map_err(Error::Scene)?,
        step_voxels: 0.5,
        // The phantom's TF has a narrow peak at its edges' values, which post-classification
        // samples into rings; pre-integration integrates it between the samples.
        classification: TfClassification::PreIntegrated,
        // Shaded, and cut open by a plane through the middle so that the ellipsoids inside
        // show, seen from the cut's side.
        shading: Some(Default::default()),
        clip: Some(volslice::scene::Clip {
            crop: None,
            plane: Some([0.0, 1.0, 0.0, 0.0]),
        }),
        camera: Some(demo_camera(&volume)),
        ..Scene::default()
    };
    let units = args.units.units()?;
    let config = RenderConfig {
        units,
        classification: scene.classification,
        compositing: args
            .compositing
            .compositing(units, scene.blend, scene.shading.as_ref()),
        leaping: args.compositing.leaping,
        sampling: args.compositing.sampling(RenderConfig::default().drawing),
        ..RenderConfig::default()
    };
    let job = RenderJob {
        device: &args.device,
        output: &args.output,
        frames: args.frames,
        report: args.report.as_ref(),
        opened_at: Instant::now(),
        animation: None,
    };
    job.run(&scene, &volume, config)
}

/// `render --keyframes A.json B.json …`: the views between each keyframe and the next drawn by
/// one renderer (re-planned where the TF, range or crop box changes, as the viewer's edits are)
/// into an animation.
fn run_keyframes(args: RenderArgs) -> Result<(), Error> {
    if args
        .volume
        .time
        .is_some_and(|t| matches!(t, TimeArg::Span(_)))
    {
        return Err(Error::Usage(
            "--keyframes with --time all|A..B: animate one of them at a time".into(),
        ));
    }
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| "keyframes.gif".into());
    let target = AnimationTarget::from_output(&output, args.animate)
        .map_err(|e| Error::Usage(e.to_string()))?;
    super::check_outputs(&[], &[args.report.as_ref()])?;
    let mut scenes = Vec::new();
    for path in &args.keyframes {
        let mut scene = Scene::from_file(path).map_err(Error::Scene)?;
        if let Some(v) = &args.volume.volume {
            scene.volume = Some(v.clone());
        }
        args.overrides.apply(&mut scene)?;
        scenes.push(scene);
    }
    let (first, first_path) = (&scenes[0], args.keyframes[0].display());
    for (path, scene) in args.keyframes.iter().zip(&scenes).skip(1) {
        let differs = [
            ("volume", scene.volume != first.volume),
            ("image", scene.image != first.image),
            ("mode", scene.mode != first.mode),
            (
                "classification",
                scene.classification != first.classification,
            ),
            ("blend", scene.blend != first.blend),
            (
                "shading",
                scene.shading.is_some() != first.shading.is_some(),
            ),
            ("time", scene.selection.frame != first.selection.frame),
        ];
        if let Some((field, _)) = differs.iter().find(|(_, d)| *d) {
            return Err(Error::Scene(format!(
                "{}: its \"{field}\" differs from {first_path}'s: keyframes move the camera, TF, range and clip over one volume drawn one way",
                path.display()
            )));
        }
    }
    let spec = first
        .volume
        .clone()
        .ok_or_else(|| Error::Usage(format!("{first_path} names no \"volume\": give VOLUME")))?;
    let opened = args.volume.open(&spec, Some(first))?;
    let volume = opened.source();
    let views: Vec<View> = scenes.iter().map(|s| s.view(volume)).collect();
    let config = args.config(first, volume)?;
    let gpu = args.device.open(first.budget)?;
    let mut renderer = SliceRenderer::new(&gpu, volume, &views[0], config)?;
    let between = args.between.unwrap_or(24);
    let n = volslice::keyframes::frame_count(between, views.len());
    // What the renderer was last classified and planned for.
    let mut planned = views[0].clone();
    let bar = frames_bar(n);
    volslice::animation::write(&target, n, fps(&args), |k| -> Result<_, Error> {
        let (i, s) = volslice::keyframes::segment(k, between, views.len());
        let view = volslice::keyframes::between(&views[i], &views[i + 1], s);
        if (&view.tf, view.range, view.clip_box, &view.channels)
            != (
                &planned.tf,
                planned.range,
                planned.clip_box,
                &planned.channels,
            )
        {
            renderer.set_transfer_function(volume, &view)?;
            planned = view.clone();
        }
        renderer.render(&view)?;
        let image = renderer.read_back(view.background)?;
        bar.inc(1);
        Ok(image)
    })?;
    bar.finish_and_clear();
    note!(
        "wrote {} ({n} frames between {} keyframes)",
        target.describe(n),
        views.len()
    );
    write_report(
        &gpu,
        Some(&renderer),
        Some(volume),
        None,
        args.report.as_ref(),
    )
}

/// `render --time all|A..B`: each time point of the span rendered with the same camera and
/// value range (the first time point's unless the scene or `--range` gives one) into an
/// animation; each gets its own renderer, made and dropped in turn under the one budget.
fn run_series(args: RenderArgs, span: Option<(usize, usize)>) -> Result<(), Error> {
    if args.orbit.is_some() {
        return Err(Error::Usage(
            "--orbit with --time all|A..B: animate one of them at a time".into(),
        ));
    }
    let output = args.output.clone().unwrap_or_else(|| "series.gif".into());
    let target = AnimationTarget::from_output(&output, args.animate)
        .map_err(|e| Error::Usage(e.to_string()))?;
    super::check_outputs(&[], &[args.report.as_ref()])?;
    let (mut scene, spec) = args.scene_and_volume()?;
    let first_t = span.map_or(0, |(a, _)| a);
    // Opened as a single time point is (several channels with --channel all), in memory.
    let opening = scene.clone();
    let open = |t: usize| -> Result<Box<dyn VolumeSource>, Error> {
        Ok(args
            .volume
            .at_time(t)
            .open(&spec, Some(&opening))?
            .into_source())
    };
    let first = open(first_t)?;
    let count = first.time_points().map_or(1, |(_, n)| n);
    let (a, b) = span.unwrap_or((0, count - 1));
    if b >= count {
        return Err(Error::Usage(format!(
            "{spec}: --time {a}..{b}: its time axis holds {count} time point{} (0..={})",
            if count == 1 { "" } else { "s" },
            count - 1
        )));
    }
    let ranges = first.channel_ranges();
    if scene.range.is_none() && ranges.is_empty() {
        let (lo, hi) = first.value_range();
        scene.range = Some([lo, if hi > lo { hi } else { lo + 1.0 }]);
    }
    match scene.range {
        Some([lo, hi]) => {
            note!("series: time points {a}..={b} of {count}, the range {lo}..{hi} for all")
        }
        // Several channels: each keeps its own first time point's range (its contrast limits)
        // throughout, unless the scene gives one.
        None => {
            let mut specs = scene.channels.clone().unwrap_or_default();
            specs.resize(ranges.len(), Default::default());
            for (spec, (lo, hi)) in specs.iter_mut().zip(&ranges) {
                spec.range
                    .get_or_insert([*lo, if hi > lo { *hi } else { lo + 1.0 }]);
            }
            note!(
                "series: time points {a}..={b} of {count}, each channel's range for all: {:?}",
                specs
                    .iter()
                    .map(|s| s.range.expect("set"))
                    .collect::<Vec<_>>()
            );
            scene.channels = Some(specs);
        }
    }
    let config = args.config(&scene, &*first)?;
    let gpu = args.device.open(scene.budget)?;
    let frames = (b - a + 1) as u32;
    let mut first = Some(first);
    let mut last = None;
    volslice::animation::write(&target, frames, fps(&args), |k| -> Result<_, Error> {
        let t = a + k as usize;
        let volume = match first.take() {
            Some(v) => v,
            None => open(t)?,
        };
        let view = scene.view(&*volume);
        // The one before goes first, so that two renderers never share the budget.
        last = None;
        let mut renderer = SliceRenderer::new(&gpu, &*volume, &view, config)?;
        renderer.render(&view)?;
        let image = renderer.read_back(view.background)?;
        last = Some((renderer, volume));
        Ok(image)
    })?;
    note!("wrote {} ({frames} time points)", target.describe(frames));
    let (renderer, volume) = last.expect("one frame at least");
    write_report(
        &gpu,
        Some(&renderer),
        Some(&*volume),
        None,
        args.report.as_ref(),
    )
}

/// A camera from the cut's side that frames the phantom: a sphere of 0.45 of the volume's
/// largest side (the head ellipse's longest semi-axis is 0.46 of it) fills 95 % of the vertical
/// field of view.
fn demo_camera(volume: &volume::Volume) -> volslice::scene::CameraSpec {
    let fov_y_deg: f64 = 30.0;
    let extent = volume.extent();
    let radius = 0.45 * extent.iter().copied().fold(0.0, f64::max);
    let distance = radius / (0.95 * fov_y_deg.to_radians() / 2.0).sin();
    let direction = glam::DVec3::new(0.55, -0.7, 0.4).normalize() * distance;
    volslice::scene::CameraSpec {
        eye: direction.to_array(),
        target: [0.0; 3],
        up: [0.0, 0.0, 1.0],
        fov_y_deg,
    }
}

/// Where a render goes and what it measures.
struct RenderJob<'a> {
    device: &'a DeviceArgs,
    output: &'a PathBuf,
    frames: Option<u32>,
    report: Option<&'a PathBuf>,
    /// When the volume began to be opened (time to the first image counts from here).
    opened_at: Instant,
    /// `--orbit N`: where its frames go, how many, and at what rate.
    animation: Option<(AnimationTarget, u32, f64)>,
}

impl RenderJob<'_> {
    /// Renders the scene once to the output, then the orbit's frames for timing.
    fn run(
        &self,
        scene: &Scene,
        volume: &dyn VolumeSource,
        config: RenderConfig,
    ) -> Result<(), Error> {
        let gpu = self.device.open(scene.budget)?;
        let view = scene.view(volume);
        let mut renderer = SliceRenderer::new(&gpu, volume, &view, config)?;
        let streamed = match renderer.refining() {
            true => Some(self.refine(&mut renderer, volume, &view)?),
            false => None,
        };
        if let Some((target, n, fps)) = &self.animation {
            write_orbit(&mut renderer, &view, target, *n, *fps)?;
            note!("wrote {} ({n} frames of an orbit)", target.describe(*n));
            return write_report(&gpu, Some(&renderer), Some(volume), streamed, self.report);
        }
        let stats = renderer.render(&view)?;
        write_png(&renderer.read_back(view.background)?, self.output)?;
        let output = self.output.display();
        match stats.axis {
            Some(axis) => note!(
                "wrote {output} ({} slices from the {} stack, {} per stored slice)",
                stats.slices,
                ["x", "y", "z"][axis],
                stats.subdivision
            ),
            None => note!("wrote {output} ({} slices)", stats.slices),
        }
        if let Some(n) = self.frames.filter(|&n| n > 0) {
            let frames = orbit(&mut renderer, &view, n)?;
            let summary = frames.summary(scene.image, n, config.cull_blocks());
            // With `-o -` standard output holds the PNG.
            match volslice::output::is_stdout(self.output) {
                true => eprintln!("{summary}"),
                false => println!("{summary}"),
            }
        }
        write_report(&gpu, Some(&renderer), Some(volume), streamed, self.report)
    }
}

impl RenderJob<'_> {
    /// Progressive residency: draws the first image from the coarsest levels, then frames
    /// while the blocks are raised to the plan (as the viewer would), and says when each came.
    fn refine(
        &self,
        renderer: &mut SliceRenderer,
        volume: &dyn VolumeSource,
        view: &View,
    ) -> Result<StreamTimes, Error> {
        renderer.render(view)?;
        let first_image_s = self.opened_at.elapsed().as_secs_f64();
        let planned = renderer.block_summary().per_level.iter().sum::<usize>();
        note!(
            "streamed: first image {first_image_s:.2} s after opening ({planned} blocks at their coarsest level); refining in steps of up to {}",
            format_bytes(REFINE_BYTES)
        );
        let mut steps = 0;
        while renderer.refining() {
            let step = renderer.refine(volume, view, REFINE_BYTES)?;
            renderer.render(view)?;
            steps += 1;
            log::info!(
                "{} of {} blocks at their planned level",
                step.planned - step.remaining,
                step.planned
            );
        }
        let refined_s = self.opened_at.elapsed().as_secs_f64();
        note!("streamed: the plan {refined_s:.2} s after opening, in {steps} steps");
        Ok(StreamTimes {
            first_image_s,
            refined_s,
            steps,
        })
    }
}

/// Texel bytes a refinement step raises before the next frame.
const REFINE_BYTES: u64 = 32 << 20;

/// Per-frame figures of an orbit.
#[derive(Default)]
struct OrbitFrames {
    gpu_ms: Vec<f64>,
    wall_ms: Vec<f64>,
    cpu_ms: Vec<f64>,
    fragments: Vec<f64>,
    shaded: Vec<f64>,
    occluded: Vec<f64>,
    /// Time from one frame's start to the next one's: what the orbit sustains.
    interval_ms: Vec<f64>,
}

impl OrbitFrames {
    fn push(&mut self, stats: &FrameStats) {
        self.gpu_ms.extend(stats.gpu_ms);
        self.wall_ms.push(stats.wall_ms);
        self.cpu_ms.push(stats.cpu_ms);
        self.fragments.extend(stats.fragments.map(|f| f as f64));
        self.shaded.extend(stats.fragments_shaded.map(|f| f as f64));
        self.occluded.push(stats.blocks_occluded as f64);
    }

    /// One line of medians.
    fn summary(mut self, [w, h]: [u32; 2], n: u32, culling: bool) -> String {
        let mut line = format!(
            "frames {n} at {w}x{h}: median wall {:.2} ms, median cpu (slicing + recording) {:.3} ms",
            median(&mut self.wall_ms),
            median(&mut self.cpu_ms)
        );
        if let Some((interval, p90)) = super::median_and_p90(&self.interval_ms) {
            line += &format!(", median interval {interval:.2} ms (p90 {p90:.2})");
        }
        if !self.gpu_ms.is_empty() {
            line += &format!(
                ", median gpu {:.2} ms (timestamps)",
                median(&mut self.gpu_ms)
            );
        }
        if !self.fragments.is_empty() {
            line += &format!(", median {:.0} fragments", median(&mut self.fragments));
        }
        if !self.shaded.is_empty() {
            line += &format!(" ({:.0} shaded)", median(&mut self.shaded));
        }
        if culling {
            line += &format!(", median {:.0} blocks occluded", median(&mut self.occluded));
        }
        line
    }
}

/// The camera of frame `k` of an `n`-frame orbit: turned k·360/n degrees about its up axis.
pub fn orbit_view(view: &View, k: u32, n: u32) -> View {
    let mut frame_view = view.clone();
    let up = view.camera.basis().up;
    frame_view.camera = view.camera.orbited(up, k as f64 * 360.0 / n as f64);
    frame_view
}

/// Renders the `n` frames of an orbit and writes them to `target`, with a progress bar on a
/// terminal.
fn write_orbit(
    renderer: &mut SliceRenderer,
    view: &View,
    target: &AnimationTarget,
    n: u32,
    fps: f64,
) -> Result<(), Error> {
    let bar = frames_bar(n);
    volslice::animation::write(target, n, fps, |k| -> Result<_, Error> {
        let frame_view = orbit_view(view, k, n);
        renderer.render(&frame_view)?;
        let image = renderer.read_back(frame_view.background)?;
        bar.inc(1);
        Ok(image)
    })?;
    bar.finish_and_clear();
    Ok(())
}

/// A progress bar over `n` frames on a terminal (hidden otherwise).
fn frames_bar(n: u32) -> indicatif::ProgressBar {
    match super::args::shows_progress() {
        true => indicatif::ProgressBar::new(n as u64).with_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {eta} left")
                .expect("a valid template"),
        ),
        false => indicatif::ProgressBar::hidden(),
    }
}

/// Draws `n` frames on an orbit about the camera's up axis, each recorded while the device
/// draws the one before (`SliceRenderer::draw`), then waits for the last.
fn orbit(renderer: &mut SliceRenderer, view: &View, n: u32) -> Result<OrbitFrames, Error> {
    let mut frames = OrbitFrames::default();
    let mut last = Instant::now();
    for k in 0..n {
        let frame_view = orbit_view(view, k, n);
        for done in renderer.draw(&frame_view)? {
            frames.push(&done);
        }
        let now = Instant::now();
        frames.interval_ms.push((now - last).as_secs_f64() * 1e3);
        last = now;
    }
    for done in renderer.finish()? {
        frames.push(&done);
    }
    Ok(frames)
}
