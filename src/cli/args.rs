//! The flags every command shares (the volume and how to read it, the device, compositing,
//! blocking), the typed parsers clap calls, and what commands write (PNG, report) and measure.

use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use volslice::config::{ChannelLayout, Compositing, Drawing, Sampling, Units};
use volslice::gradient::Shading;
use volslice::render::report::ResidencyReport;
use volslice::render::SliceRenderer;
use volslice::scene::{Blend, Scene, MAX_CHANNELS};
use volslice::source::channels::ChannelVolumes;
use volslice::source::host::{self, HostBudget};
use volslice::source::http::{HttpActivity, HttpOptions};
use volslice::source::store::{self, StoreAt, StoreOptions, StoreVolume};
use volslice::source::{self, VolumeSource};
use volslice::units::{format_bytes, parse_bytes};
use volslice::vk::{Gpu, GpuDesc};
use volslice::volume::{
    self, HostLimits, LoadOptions, OrientationMode, ScalarType, Volume, VolumeError,
};
use volslice::Error;

/// The demo's embedded volume and transfer function.
pub const DEMO_VOLUME: &str = "synthetic:shepp-logan:128";
pub const DEMO_TF: &str = "phantom";
/// The device-memory budget when neither the flag nor the scene gives one.
pub const DEFAULT_BUDGET: u64 = 1 << 30;

/// `--time`: one time point, or (render) a span of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeArg {
    At(usize),
    /// Every time point from A to B inclusive; `None`: all of them.
    Span(Option<(usize, usize)>),
}

impl TimeArg {
    fn parse(text: &str) -> Result<TimeArg, String> {
        let index = |t: &str| {
            t.trim()
                .parse::<usize>()
                .map_err(|_| format!("'{text}': a time point (0, 1, …), all, or A..B"))
        };
        if text == "all" {
            return Ok(TimeArg::Span(None));
        }
        match text.split_once("..") {
            Some((a, b)) => match (index(a)?, index(b)?) {
                (a, b) if a <= b => Ok(TimeArg::Span(Some((a, b)))),
                (a, b) => Err(format!("'{text}': the span {a}..{b} runs backwards")),
            },
            None => Ok(TimeArg::At(index(text)?)),
        }
    }
}

/// `--channel`: one channel, or every channel drawn together.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChannelArg {
    One(usize),
    All,
}

impl ChannelArg {
    fn parse(text: &str) -> Result<ChannelArg, String> {
        match text {
            "all" => Ok(ChannelArg::All),
            _ => text
                .parse()
                .map(ChannelArg::One)
                .map_err(|_| format!("'{text}': a channel (0, 1, …) or all")),
        }
    }
}

/// Which volume, and how to read a raw file.
#[derive(Args, Clone, Default)]
pub struct VolumeArgs {
    /// A volume file (.nrrd/.nhdr, .nii/.nii.gz/.hdr, .mhd/.mha, a multi-page .tif, a .dcm),
    /// a folder (an OME-Zarr store, DICOM files, or single-page TIFF slices), a raw file (with --dims and
    /// --type), or synthetic:NAME:N (marschner-lobb, sphere, shepp-logan).
    pub volume: Option<String>,
    /// Raw files: sizes X,Y,Z (x fastest).
    #[arg(long, value_parser = triple::<usize>)]
    pub dims: Option<[usize; 3]>,
    /// Raw files: voxel type u8|u16|i16|f32 (also i8, u32, i32, f64).
    #[arg(long = "type", value_parser = scalar_type)]
    pub scalar_type: Option<ScalarType>,
    /// Voxel spacing SX,SY,SZ (overrides the file's and the scene's).
    #[arg(long, value_parser = triple::<f64>, allow_hyphen_values = true)]
    pub spacing: Option<[f64; 3]>,
    /// Raw files: the data is big-endian.
    #[arg(long)]
    pub big_endian: bool,
    /// The most host memory a volume may take, e.g. 8GiB: a file while it is read and decoded;
    /// a streamed store's statistics, planning and host cache together. Default: 75 % of the
    /// memory this process may use (the machine's, or less under `ulimit -v` or a container's
    /// limit). A volume that needs more is refused before anything is allocated.
    #[arg(long, value_parser = parse_bytes)]
    pub max_host_memory: Option<u64>,
    /// A time series (4D NIfTI, an OME-Zarr's t axis, an ImageJ hyperstack): the time point to read, from 0 (default
    /// 0). `render` also takes `all` or `A..B` (inclusive): the series as an animation, see
    /// --output. (`--frame` is the same flag.)
    #[arg(long = "time", visible_alias = "frame", value_name = "T", value_parser = TimeArg::parse)]
    pub time: Option<TimeArg>,
    /// A multi-channel volume (an OME-Zarr `c` axis, an ImageJ hyperstack, a MetaImage's
    /// ElementNumberOfChannels, a 5D NIfTI's components, a vector NRRD): the channel to read,
    /// from 0 (default 0, with a warning naming the others), or `all`: up to 4 channels drawn
    /// together, each with its own TF, range, colour and visibility (a scene's "channels").
    #[arg(long, value_name = "C", value_parser = ChannelArg::parse)]
    pub channel: Option<ChannelArg>,
    /// DICOM: the SeriesInstanceUID to read from a folder holding several (the error that
    /// says there are several lists them).
    #[arg(long)]
    pub series: Option<String>,
    /// OME-Zarr: which level of the multiscale to read (default 0, the finest).
    #[arg(long)]
    pub level: Option<usize>,
    /// ras: a file that states where the patient is (NIfTI, MetaImage) is permuted and flipped
    /// to the closest RAS orientation (+x right, +y anterior, +z superior) without resampling;
    /// data: the file's voxel order as stored.
    /// (Default: the scene's "orientation", else ras.)
    #[arg(long, value_enum)]
    pub orientation: Option<OrientationMode>,
    /// OME-Zarr stores, streamed: the most bytes of decoded chunks the host cache keeps, e.g.
    /// 1GiB (least recently used go first). Default 1GiB, or a quarter of --max-host-memory
    /// where that is less.
    #[arg(long, value_parser = parse_bytes)]
    pub host_budget: Option<u64>,
    /// http(s):// stores: the most a connection may take to open, e.g. 5s or 500ms.
    #[arg(long, value_parser = parse_duration, default_value = "5s")]
    pub http_connect_timeout: Duration,
    /// http(s):// stores: the most one GET (answer and body) may take.
    #[arg(long, value_parser = parse_duration, default_value = "30s")]
    pub http_timeout: Duration,
    /// http(s):// stores: the longest wait for the next byte of an answer.
    #[arg(long, value_parser = parse_duration, default_value = "10s")]
    pub http_stall_timeout: Duration,
    /// http(s):// stores: how many times a 5xx, a 429 or a dropped connection is tried again
    /// (waiting 0.25 s, then twice as long each time); each retry is logged.
    #[arg(long, default_value_t = 3)]
    pub http_retries: u32,
    /// https:// stores: a PEM file of certificates (a private CA's) trusted beside the
    /// system's roots.
    #[arg(long, value_name = "FILE")]
    pub ca_cert: Option<PathBuf>,
}

/// A duration as `humantime` writes one (5s, 500ms, 1m30s), or a number of seconds.
fn parse_duration(text: &str) -> Result<Duration, String> {
    if let Ok(seconds) = text.parse::<f64>() {
        return match seconds.is_finite() && seconds > 0.0 && seconds < 1e6 {
            true => Ok(Duration::from_secs_f64(seconds)),
            false => Err(format!("{text}: a duration above 0, e.g. 5s or 500ms")),
        };
    }
    match humantime::parse_duration(text) {
        Ok(d) if !d.is_zero() => Ok(d),
        Ok(_) => Err(format!("{text}: a duration above 0, e.g. 5s or 500ms")),
        Err(e) => Err(format!("{text}: {e} (e.g. 5s or 500ms)")),
    }
}

/// A volume opened for rendering: in memory, or a store streamed a block at a time.
pub enum Opened {
    Memory(Box<Volume>),
    Store(Box<StoreVolume>),
    /// Several channels drawn together (`--channel all`).
    Channels(Box<ChannelVolumes>),
}

impl Opened {
    pub fn into_source(self) -> Box<dyn VolumeSource> {
        match self {
            Opened::Memory(v) => v,
            Opened::Store(s) => s,
            Opened::Channels(c) => c,
        }
    }

    /// `into_source`, for a thread to read (a time point read ahead).
    pub fn into_sendable(self) -> Box<dyn VolumeSource + Send> {
        match self {
            Opened::Memory(v) => v,
            Opened::Store(s) => s,
            Opened::Channels(c) => c,
        }
    }

    pub fn source(&self) -> &dyn VolumeSource {
        match self {
            Opened::Memory(v) => v.as_ref(),
            Opened::Store(s) => s.as_ref(),
            Opened::Channels(c) => c.as_ref(),
        }
    }
}

impl VolumeArgs {
    /// The one time point `--time` names; a span is `render`'s alone (it animates it).
    pub fn frame(&self) -> Result<Option<usize>, Error> {
        match self.time {
            None => Ok(None),
            Some(TimeArg::At(t)) => Ok(Some(t)),
            Some(TimeArg::Span(_)) => Err(Error::Usage(
                "--time all or A..B animates a series: only `render` takes it".into(),
            )),
        }
    }

    /// A copy reading time point `t`.
    pub fn at_time(&self, t: usize) -> VolumeArgs {
        VolumeArgs {
            time: Some(TimeArg::At(t)),
            ..self.clone()
        }
    }

    /// Loads `spec` (the positional volume or the scene's), with the flag's spacing or else the
    /// scene's `spacing` applied, oriented as the flag or else the scene says.
    pub fn load(&self, spec: &str, scene: Option<&Scene>) -> Result<Volume, Error> {
        let scene_spacing = scene.and_then(|s| s.spacing);
        if !volume::is_raw(spec)
            && (self.dims.is_some() || self.scalar_type.is_some() || self.big_endian)
        {
            return Err(Error::Usage(format!(
                "--dims, --type and --big-endian describe raw files; {spec} states its own layout"
            )));
        }
        let layout = LoadOptions {
            dims: self.dims,
            scalar_type: self.scalar_type,
            spacing: self.spacing,
            big_endian: self.big_endian,
            host: self
                .max_host_memory
                .map_or_else(HostLimits::default, |max_bytes| HostLimits { max_bytes }),
            frame: self.frame()?.or(scene.and_then(|s| s.selection.frame)),
            channel: match self.channel {
                Some(ChannelArg::One(c)) => Some(c),
                _ => scene.and_then(|s| s.selection.channel),
            },
            series: self
                .series
                .clone()
                .or(scene.and_then(|s| s.selection.series.clone())),
            level: self.level.or(scene.and_then(|s| s.selection.level)),
            progress: loading_bar(spec),
            orientation: self
                .orientation
                .or(scene.map(|s| s.orientation))
                .unwrap_or_default(),
        };
        let mut volume = volume::load(spec, &layout)?;
        if let Some(s) = self.spacing.or(scene_spacing) {
            volume.set_spacing(s)?;
        }
        Ok(volume)
    }

    /// Opens `spec` as `load` does, except that an OME-Zarr store (without `--level` or
    /// `--spacing`) is streamed through the host cache: its image at the time point and channel
    /// asked for, where its chunks are one image deep.
    pub fn open(&self, spec: &str, scene: Option<&Scene>) -> Result<Opened, Error> {
        let every_channel = match self.channel {
            Some(ChannelArg::All) => true,
            Some(ChannelArg::One(_)) => false,
            None => scene.is_some_and(|s| s.channels.is_some()),
        };
        if every_channel {
            return self.open_channels(spec, scene);
        }
        if let Some(store) = self.stream(spec, scene, 1)? {
            return Ok(Opened::Store(Box::new(store)));
        }
        if self.host_budget.is_some() {
            return Err(Error::Usage(format!(
                "--host-budget bounds the cache of a streamed OME-Zarr store; {spec} is read whole"
            )));
        }
        Ok(Opened::Memory(Box::new(self.load(spec, scene)?)))
    }

    /// `spec` as a store streamed at the time point and channel asked for (its host cache a
    /// `share`-th of `--host-budget`'s, for one of `share` channels streamed together), where it
    /// is one that can be and nothing asks for it whole (`--level`, `--spacing`).
    fn stream(
        &self,
        spec: &str,
        scene: Option<&Scene>,
        share: u64,
    ) -> Result<Option<StoreVolume>, Error> {
        let whole = self.level.is_some()
            || self.spacing.is_some()
            || scene.is_some_and(|s| s.spacing.is_some() || s.selection.level.is_some());
        if whole || !store::is_store(spec) {
            return Ok(None);
        }
        let limit = self
            .max_host_memory
            .unwrap_or_else(|| HostLimits::default().max_bytes);
        let options = StoreOptions {
            host: HostBudget {
                limit,
                cache: self.host_budget.unwrap_or(host::default_cache(limit)) / share,
            },
            progress: loading_bar(spec),
            http: HttpOptions {
                connect: self.http_connect_timeout,
                request: self.http_timeout,
                stall: self.http_stall_timeout,
                retries: self.http_retries,
                activity: Arc::default(),
                ca_cert: self.ca_cert.clone(),
            },
        };
        if source::is_remote(spec) {
            show_http_activity(spec, &options.http.activity);
        }
        let at = StoreAt {
            time: self.frame()?.or(scene.and_then(|s| s.selection.frame)),
            channel: match self.channel {
                Some(ChannelArg::One(c)) => Some(c),
                _ => scene.and_then(|s| s.selection.channel),
            },
        };
        Ok(StoreVolume::open_at(spec, &options, at)?)
    }

    /// Every channel of `spec` drawn together: each read (or streamed, from a store) as
    /// `--channel c` reads it. A file of one channel is that volume; more than `MAX_CHANNELS`,
    /// or a scene listing another count, is an error naming the file.
    fn open_channels(&self, spec: &str, scene: Option<&Scene>) -> Result<Opened, Error> {
        let channel = |c: usize| VolumeArgs {
            channel: Some(ChannelArg::One(c)),
            ..self.clone()
        };
        if let Some(streamed) = self.stream_channels(spec, scene)? {
            return Ok(streamed);
        }
        let first = channel(0).load(spec, scene)?;
        let count = first.provenance().channels.map_or(1, |(_, n)| n);
        if let Some(scene) = scene {
            scene.check_channels(count, spec).map_err(Error::Scene)?;
        }
        if count == 1 {
            return Ok(Opened::Memory(Box::new(first)));
        }
        if count > MAX_CHANNELS {
            return Err(VolumeError::new(
                spec,
                format!("its channel axis holds {count}; at most {MAX_CHANNELS} are drawn together: choose one with --channel C"),
            )
            .into());
        }
        let mut channels: Vec<Box<dyn VolumeSource + Send>> = vec![Box::new(first)];
        for c in 1..count {
            channels.push(Box::new(channel(c).load(spec, scene)?));
        }
        Ok(Opened::Channels(Box::new(ChannelVolumes::new(
            spec, channels,
        )?)))
    }

    /// `open_channels` for a store that streams: every channel a `StoreVolume` of its own, the
    /// host cache shared evenly between them. `None` where `spec` is not streamed.
    fn stream_channels(&self, spec: &str, scene: Option<&Scene>) -> Result<Option<Opened>, Error> {
        let channel = |c: usize| VolumeArgs {
            channel: Some(ChannelArg::One(c)),
            ..self.clone()
        };
        // A first look (channel 0, the whole cache) says how many there are to share it.
        let Some(first) = channel(0).stream(spec, scene, 1)? else {
            return Ok(None);
        };
        let count = first.channel().map_or(1, |(_, n)| n);
        if let Some(scene) = scene {
            scene.check_channels(count, spec).map_err(Error::Scene)?;
        }
        if count == 1 {
            return Ok(Some(Opened::Store(Box::new(first))));
        }
        if count > MAX_CHANNELS {
            return Err(VolumeError::new(
                spec,
                format!("its channel axis holds {count}; at most {MAX_CHANNELS} are drawn together: choose one with --channel C"),
            )
            .into());
        }
        drop(first);
        let mut channels: Vec<Box<dyn VolumeSource + Send>> = Vec::new();
        for c in 0..count {
            let opened = channel(c).stream(spec, scene, count as u64)?;
            channels.push(Box::new(opened.ok_or_else(|| {
                VolumeError::new(
                    spec,
                    format!("channel {c} cannot be streamed as channel 0 is"),
                )
            })?));
        }
        Ok(Some(Opened::Channels(Box::new(ChannelVolumes::new(
            spec, channels,
        )?))))
    }

    /// The positional volume, which this command needs.
    pub fn required(&self, command: &str) -> Result<&str, Error> {
        self.volume
            .as_deref()
            .ok_or_else(|| Error::Usage(format!("{command} needs a VOLUME")))
    }
}

/// `--tf`'s help, its presets read from the table (`volslice tf list` describes each).
pub fn tf_help() -> String {
    format!(
        "Transfer function: a preset ({}), {{\"points\": [[v,r,g,b,a], …]}}, or a ParaView \
         preset .json / Slicer .vp file; `volslice tf list` says what each preset is",
        volslice::transfer::TransferFunction::PRESETS.join(", ")
    )
}

/// Set by `-q`: no progress bar or line.
static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// `-q` given: bars and progress lines stay off.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, std::sync::atomic::Ordering::Relaxed);
}

/// `-q` given.
pub fn is_quiet() -> bool {
    QUIET.load(std::sync::atomic::Ordering::Relaxed)
}

/// Whether a progress bar or line may be drawn: stderr is a terminal and `-q` was not given.
pub fn shows_progress() -> bool {
    use std::io::IsTerminal;
    !is_quiet() && std::io::stderr().is_terminal()
}

/// While a remote store is read, a line on stderr (when it is a terminal) saying what has come
/// and what is awaited; cleared while nothing is in flight. The thread ends with the store.
fn show_http_activity(spec: &str, activity: &Arc<HttpActivity>) {
    if !shows_progress() {
        return;
    }
    let weak = Arc::downgrade(activity);
    let name = spec.to_string();
    let spawned = std::thread::Builder::new()
        .name("volslice http progress".into())
        .spawn(move || {
            let style = indicatif::ProgressStyle::with_template("{spinner} {msg}")
                .expect("a valid template");
            let mut bar: Option<indicatif::ProgressBar> = None;
            while let Some(activity) = weak.upgrade() {
                let snapshot = activity.snapshot();
                drop(activity);
                let busy = snapshot.in_flight > 0 || snapshot.idle < Duration::from_secs(1);
                match (
                    busy && snapshot.requests + snapshot.in_flight as u64 > 0,
                    &bar,
                ) {
                    (true, None) => {
                        bar = Some(indicatif::ProgressBar::new_spinner().with_style(style.clone()))
                    }
                    (false, Some(b)) => {
                        b.finish_and_clear();
                        bar = None;
                    }
                    _ => {}
                }
                if let Some(b) = &bar {
                    b.set_message(format!("{name}: {snapshot}"));
                    b.tick();
                }
                std::thread::sleep(Duration::from_millis(200));
            }
            if let Some(b) = bar {
                b.finish_and_clear();
            }
        });
    if let Err(e) = spawned {
        log::warn!("no progress line for {spec}: {e}");
    }
}

/// A bar on stderr for a reader that reads in parts, when stderr is a terminal; silent
/// otherwise (scripts and tests see only the result).
fn loading_bar(spec: &str) -> volume::Progress {
    if !shows_progress() {
        return volume::Progress::default();
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} {elapsed}")
            .expect("a valid template"),
    );
    bar.set_message(format!("reading {spec}"));
    volume::Progress::new(move |done, total| {
        bar.set_length(total);
        bar.set_position(done);
        if done >= total {
            bar.finish_and_clear();
        }
    })
}

/// `--budget`: a size, or `auto`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BudgetSpec {
    Bytes(u64),
    /// What the device can give: VK_EXT_memory_budget's figure, else half its device-local heap.
    Auto,
}

fn budget_spec(text: &str) -> Result<BudgetSpec, String> {
    match text {
        "auto" => Ok(BudgetSpec::Auto),
        _ => parse_bytes(text)
            .map(BudgetSpec::Bytes)
            .map_err(|e| format!("{e} (or auto)")),
    }
}

/// Which device, under which budget.
#[derive(Args, Clone, Default)]
pub struct DeviceArgs {
    /// Device-memory budget: a size (e.g. 256MiB; B, KiB, MiB, GiB) or auto (VK_EXT_memory_budget's
    /// figure, else half the device-local heap; it says what it chose). Default: the scene's,
    /// else 1GiB.
    #[arg(long, value_parser = budget_spec)]
    pub budget: Option<BudgetSpec>,
    /// Vulkan device by index or name substring (default: discrete > integrated > virtual > CPU).
    #[arg(long)]
    pub device: Option<String>,
}

impl DeviceArgs {
    /// The budget given in bytes, else the scene's, else the default; `None` for `auto`, which
    /// needs the device.
    pub fn budget(&self, scene_budget: Option<u64>) -> Option<u64> {
        match self.budget {
            Some(BudgetSpec::Bytes(b)) => Some(b),
            Some(BudgetSpec::Auto) => None,
            None => Some(scene_budget.unwrap_or(DEFAULT_BUDGET)),
        }
    }

    /// Opens the device under the budget (for `auto`, the device's own figure, said on stderr)
    /// and says which it is.
    pub fn open(&self, scene_budget: Option<u64>) -> Result<Arc<Gpu>, Error> {
        let budget = match self.budget(scene_budget) {
            Some(bytes) => bytes,
            None => {
                // Opened under a budget nothing reaches, then given the one the device allows.
                let gpu = Gpu::new(&GpuDesc::new(u64::MAX / 2, self.device.clone()))?;
                let (bytes, why) = gpu.auto_budget();
                note!("budget auto: {} ({bytes} B; {why})", format_bytes(bytes));
                if !gpu.set_budget(bytes) {
                    return Err(Error::Scene(format!(
                        "budget auto: {} is less than the device already holds",
                        format_bytes(bytes)
                    )));
                }
                return Ok(self.said(gpu, bytes));
            }
        };
        let gpu = Gpu::new(&GpuDesc::new(budget, self.device.clone()))?;
        Ok(self.said(gpu, budget))
    }

    fn said(&self, gpu: Arc<Gpu>, budget: u64) -> Arc<Gpu> {
        let info = gpu.info();
        note!(
            "device {}: {} ({}, Vulkan {}), budget {}",
            info.index,
            info.name,
            info.device_type,
            info.api_version,
            format_bytes(budget)
        );
        gpu
    }
}

/// How a frame is composited. The default is the fast path: front to back, a pixel stopped once
/// what is left of its ray can no longer change its 8-bit colour, and whole blocks behind
/// opaque pixels skipped.
#[derive(Args, Clone)]
pub struct CompositingArgs {
    /// Early termination at this accumulated opacity instead (e.g. 0.99: faster, at up to 1 %
    /// of full scale). By default a pixel stops where what is left can no longer change its
    /// 8-bit output: 1 − 0.5/(255·m), m the brightest colour a sample can add (1, or
    /// ambient + diffuse + specular if that is more). Front-to-back compositing with a depth
    /// mask, so slices behind opaque pixels are not shaded, and whole blocks behind them are
    /// skipped.
    #[arg(long)]
    pub early_termination: Option<f32>,
    /// Skip whole blocks behind opaque pixels (the default).
    #[arg(long, overrides_with = "no_occlusion_culling")]
    pub occlusion_culling: bool,
    /// Draw every block, even those behind opaque pixels (2^{2N} tiles always do).
    #[arg(long, overrides_with = "occlusion_culling")]
    pub no_occlusion_culling: bool,
    /// Composite back to front (eq. 7, the paper's order) without early termination.
    #[arg(long, conflicts_with_all = ["early_termination", "no_occlusion_culling"])]
    pub back_to_front: bool,
    /// Marched drawing: uniform (every block at every plane) or per-block (a block at a coarser
    /// level at a step matched to its voxels, so a smaller budget draws faster).
    #[arg(long, value_enum)]
    pub sampling: Option<Sampling>,
    /// Post-classified marched drawing: leap over the cells of a block that the TF makes
    /// transparent (the image is the same within 1/255; off by default, as on lavapipe it costs
    /// more than it saves; refused with slices or pre-integration).
    #[arg(long, overrides_with = "no_leaping")]
    pub leaping: bool,
    /// No leaping (the default).
    #[arg(long, overrides_with = "leaping")]
    pub no_leaping: bool,
}

impl CompositingArgs {
    /// The compositing for these units and blend: 2^{2N} tiles have no block culling, so there
    /// early termination goes without it; max and min have no opacity to stop at (their draw
    /// order is free), so they go without both.
    /// `shading` is the scene's: where it has none, the terms the viewer's shading toggle
    /// would light with.
    pub fn compositing(
        &self,
        units: Units,
        blend: Blend,
        shading: Option<&Shading>,
    ) -> Compositing {
        if self.back_to_front || blend.projects() {
            return Compositing::BackToFront;
        }
        let tiles = matches!(units, Units::Tiles2n { .. });
        let cull = !self.no_occlusion_culling && !tiles;
        match self.early_termination {
            Some(threshold) => Compositing::early(threshold, cull),
            None => Compositing::exact(shading.copied().unwrap_or_default().brightest(), cull),
        }
    }

    /// The sampling asked for, else the default for `drawing`: slices sample every plane.
    pub fn sampling(&self, drawing: Drawing) -> Sampling {
        self.sampling.unwrap_or(Sampling::default_for(drawing))
    }
}

/// 3D blocks or the paper's 2^{2N} tiles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Default)]
pub enum Blocking {
    /// 3D blocks (both modes).
    #[default]
    #[value(name = "3n")]
    Blocks3n,
    /// The paper's 2^{2N} option for object-aligned mode: every 2D slice of every stack cut
    /// into tiles with levels of their own.
    #[value(name = "2n")]
    Tiles2n,
}

/// What the volume is held in on the device.
#[derive(Args, Clone, Default)]
pub struct UnitsArgs {
    /// Block side in voxels for adaptive 2^{3N} blocking: 8, 16, 32, 64 or 128; 0 keeps the
    /// volume as one block. Default: 32, or for a store the block size its statistics suit (the
    /// smallest stored one with at most 4096 blocks).
    #[arg(long, value_parser = block_side)]
    pub block_size: Option<u32>,
    #[arg(long, value_enum, default_value_t = Blocking::Blocks3n)]
    pub blocking: Blocking,
    /// Channels drawn together (--channel all): packed as one block image's components, or
    /// separate, one image a channel (a hidden channel then holds no device bytes).
    #[arg(long, value_enum, default_value_t = ChannelLayout::default())]
    pub channel_layout: ChannelLayout,
}

impl UnitsArgs {
    /// The units for `volume`: the block size given, or else the one the volume prefers.
    pub fn units_for(&self, volume: &dyn VolumeSource) -> Result<Units, Error> {
        let preferred = volume.preferred_block_size().map(|side| side as u32);
        self.with_block_size(self.block_size.or(preferred).unwrap_or(DEFAULT_BLOCK_SIZE))
    }

    /// The units for an in-memory volume (32³ blocks unless a size is given).
    pub fn units(&self) -> Result<Units, Error> {
        self.with_block_size(self.block_size.unwrap_or(DEFAULT_BLOCK_SIZE))
    }

    fn with_block_size(&self, block_size: u32) -> Result<Units, Error> {
        let log2 = (block_size > 0).then(|| block_size.trailing_zeros());
        match (log2, self.blocking) {
            (None, Blocking::Blocks3n) => Ok(Units::Whole),
            (None, Blocking::Tiles2n) => Err(Error::Usage(
                "--blocking 2n needs a block size (not --block-size 0)".into(),
            )),
            (Some(log2), Blocking::Blocks3n) => Ok(Units::blocks(log2)),
            (Some(log2), Blocking::Tiles2n) => Ok(Units::Tiles2n {
                log2,
                decimate: true,
            }),
        }
    }
}

/// Parses `X,Y,Z`.
pub fn triple<T: std::str::FromStr>(text: &str) -> Result<[T; 3], String> {
    let parts: Vec<T> = text
        .split(',')
        .map(|p| p.trim().parse::<T>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{text}': expected three comma-separated numbers"))?;
    parts
        .try_into()
        .map_err(|_| format!("'{text}': expected three comma-separated numbers"))
}

/// Parses `N` comma-separated numbers; `shape` names them in the error (e.g. "LO,HI").
pub fn numbers<const N: usize>(text: &str, shape: &str) -> Result<[f64; N], String> {
    let expected = || format!("'{text}': expected {shape}");
    let parts: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| expected())?;
    parts.try_into().map_err(|_| expected())
}

/// Parses `LO,HI`.
pub fn pair(text: &str) -> Result<[f64; 2], String> {
    numbers(text, "LO,HI")
}

/// Parses `WxH`.
pub fn image_size(text: &str) -> Result<[u32; 2], String> {
    let parts: Vec<u32> = text
        .split(['x', 'X'])
        .map(|p| p.trim().parse::<u32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{text}': expected WxH"))?;
    parts
        .try_into()
        .map_err(|_| format!("'{text}': expected WxH"))
}

fn scalar_type(text: &str) -> Result<ScalarType, String> {
    ScalarType::from_cli(text)
        .ok_or_else(|| format!("'{text}': one of u8, i8, u16, i16, u32, i32, f32, f64"))
}

/// A block side: 0 (no blocking) or a power of two in 8..=128.
/// The block side when neither the command line nor the volume says.
const DEFAULT_BLOCK_SIZE: u32 = 32;

pub fn block_side(text: &str) -> Result<u32, String> {
    match text.parse::<u32>() {
        Ok(n) if n == 0 || (n.is_power_of_two() && (8..=128).contains(&n)) => Ok(n),
        _ => Err(format!("'{text}': 8, 16, 32, 64, 128 or 0 (no blocking)")),
    }
}

pub use volslice::output::{write_png, write_text};

/// Checks every output a command names before it does any work: PNGs by their extension, and
/// none a directory, a device or in a missing folder.
pub fn check_outputs(pngs: &[&Path], others: &[Option<&PathBuf>]) -> Result<(), Error> {
    for png in pngs {
        volslice::output::check_png_target(png)?;
    }
    for path in others.iter().flatten() {
        volslice::output::check_target(path)?;
    }
    Ok(())
}

/// Prints the residency table to stderr and, if asked, writes it as JSON.
pub fn write_report(
    gpu: &Gpu,
    renderer: Option<&SliceRenderer>,
    source: Option<&dyn VolumeSource>,
    streamed: Option<volslice::render::report::StreamTimes>,
    path: Option<&PathBuf>,
) -> Result<(), Error> {
    let report = ResidencyReport::of_render(gpu, renderer, source, streamed);
    note!("{}", report.table().trim_end());
    match path {
        Some(path) => Ok(write_text(path, &report.to_json())?),
        None => Ok(()),
    }
}

pub fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// The median and the 90th percentile (nearest rank) of `values`, or `None` when empty.
pub fn median_and_p90(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    let p90 = {
        sorted.sort_by(f64::total_cmp);
        let rank = (0.9 * sorted.len() as f64).ceil() as usize;
        sorted[rank.clamp(1, sorted.len()) - 1]
    };
    Some((median(&mut sorted), p90))
}
