//! `volslice bench`: the bench issue's scene (512×512, 30° field of view, an orbit of F frames
//! about +y, TF `ramp`, step 1 voxel) over volumes × modes × budgets × block sizes, with frame
//! times, slices, fragments, residency and PSNR against the CPU reference, and the device's
//! fragment ceiling measured in the same run. Composes `render`, `reference` and `metrics`.

use crate::bench_rows::{BenchRow, RankRow};
use crate::camera::Camera;
use crate::config::{Compositing, Drawing, RenderConfig, Sampling, Units};
use crate::error::Error;
use crate::metrics::psnr;
use crate::peers::{Peer, PeerRow};
use crate::reference;
use crate::render::{FrameStats, SliceRenderer};
use crate::scene::{Mode, Scene, TfClassification, View};
use crate::slicing::Intermediate;
use crate::sort_last::{self, Ranks};
use crate::transfer::TransferFunction;
use crate::vk::{Gpu, GpuDesc};
use crate::volume::{self, LoadOptions, Volume};
use crate::voxel_frame::VoxelFrame;
use glam::DVec3;
use std::sync::Arc;

/// How much of the frame may be skipped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Culling {
    /// Back to front, every resident block's slices drawn (empty blocks are never resident).
    None,
    /// Front to back with early termination: slices behind opaque pixels fail the depth test.
    #[value(name = "et")]
    EarlyTermination,
    /// Early termination, and whole blocks behind opaque pixels skipped.
    Blocks,
}

impl Culling {
    /// The compositing this culling draws with, stopping at `threshold`.
    pub fn compositing(self, threshold: f32) -> Compositing {
        match self {
            Culling::None => Compositing::BackToFront,
            Culling::EarlyTermination => Compositing::early(threshold, false),
            Culling::Blocks => Compositing::early(threshold, true),
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Culling::None => "none",
            Culling::EarlyTermination => "et",
            Culling::Blocks => "blocks",
        }
    }
}

/// What to sweep.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    pub volumes: Vec<String>,
    pub modes: Vec<Mode>,
    /// Object-aligned mode's intermediate slices (image-aligned rows take the first only).
    pub inters: Vec<Intermediate>,
    pub cullings: Vec<Culling>,
    /// How slices are drawn: blended one by one, or marched.
    pub drawings: Vec<Drawing>,
    /// Distances between slices in smallest spacings (the bench scene's is 1).
    pub steps: Vec<f64>,
    /// Post or pre-integrated classification.
    pub classifications: Vec<TfClassification>,
    /// Uniform or per-block sampling, for the marched rows (sliced rows sample uniformly).
    pub samplings: Vec<Sampling>,
    /// Shares of the raw voxel bytes given to the blocks (the plan's fixed costs come on top).
    pub budgets: Vec<f64>,
    /// Block sides in voxels (8…128).
    pub block_sizes: Vec<u32>,
    pub frames: u32,
    pub size: u32,
    /// The accumulated opacity at which early termination stops a pixel.
    pub threshold: f32,
    /// Step of the reference ray caster for the PSNR of frame 0; `None` skips it.
    pub reference_step: Option<f64>,
    pub device: Option<String>,
    /// Other renderers timed on the same scene, scored against the same reference.
    pub peers: Vec<Peer>,
    /// `bench --distributed`: what the ranks' regions balance.
    pub split: sort_last::SplitBy,
}

/// The sweep's rows, and its peers scored on the volumes they drew.
pub struct BenchResults {
    pub rows: Vec<BenchRow>,
    pub peers: Vec<PeerRow>,
}

/// Refuses, before the sweep, peers it could not score: without the reference, of a volume
/// the sweep does not draw, or of another image size.
fn check_peers(config: &BenchConfig) -> Result<(), Error> {
    for peer in &config.peers {
        let bad =
            |reason: String| Error::Scene(format!("peer {}: {reason}", peer.source.display()));
        if config.reference_step.is_none() {
            return Err(bad(
                "a peer is scored against the reference: drop --no-psnr".into(),
            ));
        }
        if !config.volumes.iter().any(|v| peer.drew(v)) {
            return Err(bad(format!(
                "it drew {}, which the sweep does not",
                peer.volume
            )));
        }
        if peer.size != config.size {
            return Err(bad(format!(
                "drawn at {}², the sweep at {}²",
                peer.size, config.size
            )));
        }
    }
    Ok(())
}

/// The peers that drew `spec`, scored against its reference and named as its rows are.
fn score_peers(
    config: &BenchConfig,
    spec: &str,
    volume: &Volume,
    truths: Option<&(image::RgbImage, image::RgbImage)>,
) -> Result<Vec<PeerRow>, Error> {
    let Some((front, turned)) = truths else {
        return Ok(Vec::new());
    };
    let drawn = config.peers.iter().filter(|p| p.drew(spec));
    let rows = drawn.map(|p| p.score((front, turned), volume.label()));
    Ok(rows.collect::<Result<_, _>>()?)
}

/// A row naming its configuration, with no figures yet.
fn blank_row(volume: &Volume, key: &RowKey, share: f64, budget: u64) -> BenchRow {
    BenchRow {
        volume: volume.label().to_string(),
        mode: key.mode.label().into(),
        inter: match (key.mode, key.inter) {
            (Mode::ImageAligned, _) => "-".into(),
            (_, Intermediate::Auto) => "auto".into(),
            (_, Intermediate::Fixed(n)) => n.to_string(),
        },
        culling: key.culling.label().into(),
        drawing: key.drawing.label().into(),
        step: key.step,
        classification: key.classification.label().into(),
        sampling: key.sampling.label().into(),
        budget_share: share,
        budget_bytes: budget,
        block_size: key.block_size,
        frames: 0,
        gpu_ms_median: None,
        gpu_ms_min: None,
        gpu_ms_max: None,
        wall_ms_median: 0.0,
        cpu_ms_median: 0.0,
        slices_median: 0.0,
        blocks_drawn_median: 0.0,
        blocks_occluded_median: 0.0,
        fragments_median: None,
        fragments_shaded_median: None,
        fragments_per_s: None,
        ceiling_fraction: None,
        blocks_resident: 0,
        blocks_empty: 0,
        resident_bytes: 0,
        peak: 0,
        psnr_db: None,
        psnr_oblique_db: None,
        note: None,
        ranks: Vec::new(),
    }
}

/// One configuration but the budget.
struct RowKey {
    mode: Mode,
    inter: Intermediate,
    culling: Culling,
    drawing: Drawing,
    step: f64,
    classification: TfClassification,
    sampling: Sampling,
    block_size: u32,
}

/// The configurations of `config` but the budget: image-aligned rows have no intermediate
/// slices, so they take only the first.
fn row_keys(config: &BenchConfig) -> Vec<RowKey> {
    let mut keys = Vec::new();
    for &mode in &config.modes {
        let inters = match mode {
            Mode::ImageAligned => &config.inters[..config.inters.len().min(1)],
            Mode::ObjectAligned => &config.inters[..],
        };
        for &inter in inters {
            for &drawing in &config.drawings {
                for &classification in &config.classifications {
                    // Sampling is the marched drawing's axis: a sliced row samples every
                    // block at every plane, whatever `--samplings` says.
                    let samplings = match drawing {
                        Drawing::Marched | Drawing::SinglePass => &config.samplings[..],
                        _ => &[Sampling::Uniform][..],
                    };
                    for &sampling in samplings {
                        for &step in &config.steps {
                            for &culling in &config.cullings {
                                for &block_size in &config.block_sizes {
                                    keys.push(RowKey {
                                        mode,
                                        inter,
                                        culling,
                                        drawing,
                                        step,
                                        classification,
                                        sampling,
                                        block_size,
                                    });
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    keys
}

/// Frames the sweep renders (for a progress bar).
pub fn total_frames(config: &BenchConfig) -> u64 {
    (config.volumes.len() * row_keys(config).len() * config.budgets.len()) as u64
        * config.frames as u64
}

/// The bench issue's scene for `volume`: eye on +z at d = h + h / (0.8·tan 15°), h half the
/// largest side, looking at the origin with +y up; TF `ramp` over the data's range; step 1.
pub fn bench_view(volume: &Volume, size: u32) -> View {
    let scene = Scene {
        tf: TransferFunction::preset("ramp").expect("preset"),
        image: [size, size],
        ..Scene::default()
    };
    let mut view = scene.view(volume);
    let h = volume.extent().iter().copied().fold(0.0, f64::max) / 2.0;
    let d = h + h / (0.8 * 15f64.to_radians().tan());
    view.camera = Camera {
        eye: DVec3::new(0.0, 0.0, d),
        target: DVec3::ZERO,
        up: DVec3::Y,
        fov_y_deg: 30.0,
        width: size,
        height: size,
        shift_px: [0.0; 2],
    };
    view
}

/// The turn about +y of the second view whose PSNR a row reports: frame 0 looks along an axis,
/// where how the samples fall on voxel centres moves the PSNR by up to 10 dB (docs/scene-format.md,
/// Classification); at this angle they fall anywhere.
pub const OBLIQUE_DEG: f64 = 30.0;

/// The bench view turned by `OBLIQUE_DEG` about +y.
pub fn oblique(view: &View) -> View {
    let mut v = view.clone();
    v.camera = view.camera.orbited(DVec3::Y, OBLIQUE_DEG);
    v
}

/// Frame `k` of `frames`: the camera turned by k·360/F degrees about +y.
pub fn orbit(view: &View, k: u32, frames: u32) -> View {
    let mut v = view.clone();
    v.camera = view
        .camera
        .orbited(DVec3::Y, k as f64 * 360.0 / frames.max(1) as f64);
    v
}

fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    Some(values[values.len() / 2])
}

/// The device's ceiling in fragments a second: full-screen slices of one constant-free volume
/// doing one 3D fetch, a TF lookup and a blend, nothing culled (one block, every voxel visible).
pub fn ceiling(gpu: &Arc<Gpu>, size: u32) -> Result<Option<f64>, Error> {
    let volume = volume::synthetic::from_spec("marschner-lobb:64")?;
    let scene = Scene {
        tf: TransferFunction::new(vec![[0.0, 0.5, 0.5, 0.5, 0.02], [1.0, 1.0, 1.0, 1.0, 0.02]])
            .map_err(Error::Scene)?,
        image: [size, size],
        ..Scene::default()
    };
    let mut view = scene.view(&volume);
    // A narrow field of view from far away: every slice covers the whole image.
    view.camera = Camera {
        eye: DVec3::new(0.0, 0.0, 3000.0),
        target: DVec3::ZERO,
        up: DVec3::Y,
        fov_y_deg: 1.0,
        width: size,
        height: size,
        shift_px: [0.0; 2],
    };
    // Slices, one fragment a sample: the rate the slice rows are compared with.
    let options = RenderConfig {
        units: Units::Whole,
        drawing: Drawing::Slices,
        ..RenderConfig::default()
    };
    let mut renderer = SliceRenderer::new(gpu, &volume, &view, options)?;
    let mut rates = Vec::new();
    for _ in 0..5 {
        let stats = renderer.render(&view)?;
        if let (Some(ms), Some(f)) = (stats.gpu_ms, stats.fragments) {
            rates.push(f as f64 / (ms / 1e3));
        }
    }
    Ok(median(&mut rates))
}

/// Runs the sweep, calling `progress` once per rendered frame.
pub fn run(config: &BenchConfig, progress: &dyn Fn(&str)) -> Result<BenchResults, Error> {
    run_on(config, progress, None)
}

/// Runs the sweep as one rank of `ranks` (`bench --distributed`): every rank calls it with the
/// same `config`; each row's budget is each rank's, and each draws the region of the blocks
/// that `sort_last::split` gives it. Rank 0's rows hold every rank's figures (`BenchRow::ranks`)
/// and the PSNR of the composited image; the other ranks' rows are theirs alone.
pub fn run_distributed(
    config: &BenchConfig,
    progress: &dyn Fn(&str),
    ranks: &dyn Ranks,
) -> Result<BenchResults, Error> {
    run_on(config, progress, Some(ranks))
}

fn run_on(
    config: &BenchConfig,
    progress: &dyn Fn(&str),
    ranks: Option<&dyn Ranks>,
) -> Result<BenchResults, Error> {
    check_peers(config)?;
    let root = ranks.is_none_or(|r| r.rank() == 0);
    let sweep = Sweep {
        config,
        // Ranks share the machine's device: the ceiling is a single process's figure.
        ceiling: match ranks {
            None => ceiling(&open(config, 1 << 30)?, config.size)?,
            Some(_) => None,
        },
        progress,
    };
    let (mut rows, mut peers) = (Vec::new(), Vec::new());
    for spec in &config.volumes {
        let volume = volume::load(spec, &LoadOptions::default())?;
        let view = bench_view(&volume, config.size);
        // Only rank 0 sees the composited image, so only it needs the reference.
        let truths = config.reference_step.filter(|_| root).map(|step| {
            let turned = oblique(&view);
            rayon::join(
                || reference::render(&volume, &view, step),
                || reference::render(&volume, &turned, step),
            )
        });
        let truth = truths.as_ref().map(|(front, _)| front);
        peers.extend(score_peers(config, spec, &volume, truths.as_ref())?);
        let scene = BenchScene {
            spec,
            volume: &volume,
            truth,
            truth_oblique: truths.as_ref().map(|(_, turned)| turned),
        };
        for key in row_keys(config) {
            let mut view = view.clone();
            view.inter = key.inter;
            view.step_voxels = key.step;
            let mut options = RenderConfig {
                mode: key.mode,
                classification: key.classification,
                units: Units::blocks(key.block_size.trailing_zeros()),
                compositing: key.culling.compositing(config.threshold),
                drawing: key.drawing,
                sampling: key.sampling,
                ..RenderConfig::default()
            };
            let split = match ranks {
                Some(ranks) => {
                    let split =
                        sort_last::split(&volume, &view, &options, ranks.size(), config.split)?;
                    options.region = Some(split.regions()[ranks.rank()]);
                    Some(split)
                }
                None => None,
            };
            // What the plan holds besides the blocks, from a renderer with room for everything.
            let fixed = {
                let gpu = open(config, u64::MAX / 4)?;
                let r = SliceRenderer::new(&gpu, &volume, &view, options)?;
                r.block_summary().fixed_bytes
            };
            for &share in &config.budgets {
                let budget = fixed + (share * volume.bytes() as f64) as u64;
                let row = RowRun {
                    key: &key,
                    share,
                    budget,
                    options,
                };
                rows.push(match (ranks, &split) {
                    (Some(ranks), Some(split)) => {
                        sweep.row_over_ranks(ranks, split, &scene, &view, row)?
                    }
                    _ => sweep.row(&scene, &view, row)?,
                });
            }
        }
    }
    Ok(BenchResults { rows, peers })
}

/// A GPU for the sweep, without validation, under `budget`.
fn open(config: &BenchConfig, budget: u64) -> Result<Arc<Gpu>, Error> {
    Ok(Gpu::new(&GpuDesc {
        validation: false,
        device: config.device.clone(),
        budget,
        allocation_limit: None,
        window: None,
        faults: Default::default(),
    })?)
}

/// What every row of a sweep shares.
struct Sweep<'a> {
    config: &'a BenchConfig,
    /// Fragments a second of full-screen slices on this device.
    ceiling: Option<f64>,
    progress: &'a dyn Fn(&str),
}

/// One volume of the sweep and its reference images (frame 0, and turned by `OBLIQUE_DEG`).
struct BenchScene<'a> {
    spec: &'a str,
    volume: &'a Volume,
    truth: Option<&'a image::RgbImage>,
    truth_oblique: Option<&'a image::RgbImage>,
}

/// One row's configuration.
struct RowRun<'a> {
    key: &'a RowKey,
    share: f64,
    budget: u64,
    options: RenderConfig,
}

/// The per-frame figures of an orbit.
#[derive(Default)]
struct Series {
    gpu_ms: Vec<f64>,
    wall: Vec<f64>,
    cpu: Vec<f64>,
    slices: Vec<f64>,
    fragments: Vec<f64>,
    shaded: Vec<f64>,
    drawn: Vec<f64>,
    occluded: Vec<f64>,
}

impl Series {
    /// One frame's figures, its wall time `wall_ms` as the row counts it.
    fn push(&mut self, stats: &FrameStats, wall_ms: f64) {
        self.gpu_ms.extend(stats.gpu_ms);
        self.wall.push(wall_ms);
        self.cpu.push(stats.cpu_ms);
        self.slices.push(stats.slices as f64);
        self.fragments.extend(stats.fragments.map(|f| f as f64));
        self.shaded.extend(stats.fragments_shaded.map(|f| f as f64));
        self.drawn.push(stats.blocks_drawn as f64);
        self.occluded.push(stats.blocks_occluded as f64);
    }
}

impl Sweep<'_> {
    /// Renders one configuration under its budget: frame 0 (the warm-up, and the PSNR), then
    /// the orbit; a budget below the coarsest plan gives a row with a note instead.
    fn row(&self, scene: &BenchScene, view: &View, run: RowRun) -> Result<BenchRow, Error> {
        let config = self.config;
        let blank = blank_row(scene.volume, run.key, run.share, run.budget);
        let gpu = open(config, run.budget)?;
        let mut renderer = match SliceRenderer::new(&gpu, scene.volume, view, run.options) {
            Ok(r) => r,
            Err(Error::BudgetTooSmall { minimum, .. }) => {
                (0..config.frames).for_each(|_| (self.progress)(scene.spec));
                return Ok(BenchRow {
                    note: Some(format!(
                        "does not fit: the coarsest plan needs {minimum} bytes"
                    )),
                    ..blank
                });
            }
            Err(e) => return Err(e),
        };
        renderer.render(view)?;
        let first = renderer.read_back(view.background)?;
        let turned = match scene.truth_oblique {
            Some(truth) => {
                renderer.render(&oblique(view))?;
                Some(psnr(&renderer.read_back(view.background)?, truth))
            }
            None => None,
        };
        let mut s = Series::default();
        for k in 0..config.frames {
            let stats = renderer.render(&orbit(view, k, config.frames))?;
            s.push(&stats, stats.wall_ms);
            (self.progress)(scene.spec);
        }
        let measured = Measured {
            first: scene.truth.map(|t| psnr(&first, t)),
            turned,
            peak: gpu.memory_stats().allocator_reserved_peak,
        };
        Ok(self.finish(blank, s, &renderer, measured, run.key))
    }

    /// A row as one rank of several (`bench --distributed`): this rank draws its region of
    /// `split` under its own budget, and every frame is composited across the ranks. Rank 0's
    /// row takes every rank's figures; its wall time is the composited frame's.
    fn row_over_ranks(
        &self,
        ranks: &dyn Ranks,
        split: &crate::blocking::split::KdSplit,
        scene: &BenchScene,
        view: &View,
        run: RowRun,
    ) -> Result<BenchRow, Error> {
        let config = self.config;
        let blank = blank_row(scene.volume, run.key, run.share, run.budget);
        let gpu = open(config, run.budget)?;
        let made = SliceRenderer::new(&gpu, scene.volume, view, run.options);
        let minimum = match &made {
            Err(Error::BudgetTooSmall { minimum, .. }) => *minimum,
            _ => 0,
        };
        // Every rank draws or none does: one that stopped would leave the rest in a collective.
        let largest = ranks.max(minimum);
        let mut renderer = match made {
            Ok(r) if largest == 0 => r,
            Ok(_) | Err(Error::BudgetTooSmall { .. }) => {
                (0..config.frames).for_each(|_| (self.progress)(scene.spec));
                return Ok(BenchRow {
                    note: Some(format!(
                        "does not fit on every rank: the coarsest plan of the largest region needs {largest} bytes a rank"
                    )),
                    ..blank
                });
            }
            Err(e) => return Err(e),
        };
        let voxels = VoxelFrame::new(scene.volume.dims(), scene.volume.spacing());
        let size = [config.size; 2];
        let mut frame = |v: &View| sort_last::frame(ranks, split, &mut renderer, v, &voxels);
        let scored = |image: &[f32], truth: Option<&image::RgbImage>| {
            truth.map(|t| {
                psnr(
                    &crate::composite::onto_background(image, size, view.background),
                    t,
                )
            })
        };
        let first = scored(&frame(view)?.image, scene.truth);
        let turned = match config.reference_step {
            Some(_) => scored(&frame(&oblique(view))?.image, scene.truth_oblique),
            None => None,
        };
        let mut s = Series::default();
        let (mut render, mut wait, mut composite) = (Vec::new(), Vec::new(), Vec::new());
        let mut sent = 0;
        for k in 0..config.frames {
            let started = std::time::Instant::now();
            let f = frame(&orbit(view, k, config.frames))?;
            s.push(&f.stats, started.elapsed().as_secs_f64() * 1e3);
            render.push(f.render_us as f64 / 1e3);
            wait.push(f.wait_us as f64 / 1e3);
            composite.push(f.composite_us as f64 / 1e3);
            sent = f.sent_bytes;
            (self.progress)(scene.spec);
        }
        let summary = renderer.block_summary();
        let peak = gpu.memory_stats().allocator_reserved_peak;
        let region = split.regions()[ranks.rank()];
        let us = |v: &mut [f64]| (median(v).unwrap_or(0.0) * 1e3) as u64;
        let mine = [
            [region.lo, region.hi]
                .concat()
                .iter()
                .map(|&b| b as u64)
                .collect::<Vec<_>>(),
            vec![run.budget, summary.resident_bytes, peak],
            vec![us(&mut render), us(&mut wait), us(&mut composite), sent],
        ]
        .concat();
        let all = ranks.gather(&mine);
        let measured = Measured {
            first,
            turned,
            peak,
        };
        Ok(BenchRow {
            ranks: all
                .chunks_exact(mine.len())
                .enumerate()
                .map(rank_row)
                .collect(),
            ..self.finish(blank, s, &renderer, measured, run.key)
        })
    }

    /// The row of an orbit's figures.
    fn finish(
        &self,
        blank: BenchRow,
        mut s: Series,
        renderer: &SliceRenderer,
        measured: Measured,
        key: &RowKey,
    ) -> BenchRow {
        let summary = renderer.block_summary();
        let gpu_median = median(&mut s.gpu_ms);
        let fragments_median = median(&mut s.fragments);
        let fragments_per_s = match (fragments_median, gpu_median) {
            (Some(f), Some(ms)) if ms > 0.0 => Some(f / (ms / 1e3)),
            _ => None,
        };
        BenchRow {
            frames: self.config.frames,
            gpu_ms_median: gpu_median,
            gpu_ms_min: s.gpu_ms.iter().copied().reduce(f64::min),
            gpu_ms_max: s.gpu_ms.iter().copied().reduce(f64::max),
            wall_ms_median: median(&mut s.wall).unwrap_or(0.0),
            cpu_ms_median: median(&mut s.cpu).unwrap_or(0.0),
            slices_median: median(&mut s.slices).unwrap_or(0.0),
            blocks_drawn_median: median(&mut s.drawn).unwrap_or(0.0),
            blocks_occluded_median: median(&mut s.occluded).unwrap_or(0.0),
            fragments_median,
            fragments_shaded_median: median(&mut s.shaded),
            fragments_per_s,
            // A marched fragment takes many samples: its rate is not the ceiling's.
            ceiling_fraction: fragments_per_s
                .zip(self.ceiling)
                .filter(|_| key.drawing == Drawing::Slices)
                .map(|(f, c)| f / c),
            blocks_resident: summary.per_level.iter().sum(),
            blocks_empty: summary.empty,
            resident_bytes: summary.resident_bytes,
            peak: measured.peak,
            psnr_db: measured.first,
            psnr_oblique_db: measured.turned,
            ..blank
        }
    }
}

/// What a row measured besides its orbit: PSNR at frame 0 and turned, and the allocator's peak.
struct Measured {
    first: Option<f64>,
    turned: Option<f64>,
    peak: u64,
}

/// One rank's gathered figures (`row_over_ranks`'s order) as its row.
fn rank_row((rank, f): (usize, &[u64])) -> RankRow {
    RankRow {
        rank,
        region_lo: [f[0], f[1], f[2]].map(|b| b as usize),
        region_hi: [f[3], f[4], f[5]].map(|b| b as usize),
        budget_bytes: f[6],
        resident_bytes: f[7],
        peak: f[8],
        render_ms_median: f[9] as f64 / 1e3,
        wait_ms_median: f[10] as f64 / 1e3,
        composite_ms_median: f[11] as f64 / 1e3,
        sent_bytes_per_frame: f[12],
    }
}
