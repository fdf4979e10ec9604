//! `volslice bench`: the bench issue's scene (512×512, 30° field of view, an orbit of F frames
//! about +y, TF `ramp`, step 1 voxel) over volumes × modes × budgets × block sizes, with frame
//! times, slices, fragments, residency and PSNR against the CPU reference, and the device's
//! fragment ceiling measured in the same run. Composes `render`, `reference` and `metrics`.

use crate::camera::Camera;
use crate::error::Error;
use crate::metrics::psnr;
use crate::reference;
use crate::render::{RenderOptions, SliceRenderer};
use crate::scene::{Mode, Scene, View};
use crate::transfer::TransferFunction;
use crate::vk::{Gpu, GpuDesc};
use crate::volume::{self, RawLayout, Volume};
use glam::DVec3;
use serde::Serialize;
use std::sync::Arc;

/// What to sweep.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    pub volumes: Vec<String>,
    pub modes: Vec<Mode>,
    /// Shares of the raw voxel bytes given to the blocks (the plan's fixed costs come on top).
    pub budgets: Vec<f64>,
    /// Block sides in voxels (8…128).
    pub block_sizes: Vec<u32>,
    pub frames: u32,
    pub size: u32,
    pub early_termination: Option<f32>,
    /// Step of the reference ray caster for the PSNR of frame 0; `None` skips it.
    pub reference_step: Option<f64>,
    pub device: Option<String>,
}

/// One configuration's results.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub volume: String,
    pub mode: String,
    pub budget_share: f64,
    pub budget_bytes: u64,
    pub block_size: u32,
    pub frames: u32,
    pub gpu_ms_median: Option<f64>,
    pub gpu_ms_min: Option<f64>,
    pub gpu_ms_max: Option<f64>,
    pub wall_ms_median: f64,
    pub cpu_ms_median: f64,
    pub slices_median: f64,
    pub fragments_median: Option<f64>,
    /// Fragments a second over the renderer's own GPU time.
    pub fragments_per_s: Option<f64>,
    /// `fragments_per_s` over the ceiling measured in the same run.
    pub ceiling_fraction: Option<f64>,
    pub blocks_resident: usize,
    pub blocks_empty: usize,
    pub resident_bytes: u64,
    pub peak: u64,
    pub psnr_db: Option<f64>,
    /// Why there are no figures (a budget below the coarsest plan), if so.
    pub note: Option<String>,
}

impl BenchRow {
    /// A row naming its configuration, with no figures yet.
    fn blank(volume: &Volume, mode: Mode, share: f64, budget: u64, block_size: u32) -> BenchRow {
        BenchRow {
            volume: volume.label().to_string(),
            mode: if mode == Mode::ObjectAligned {
                "object"
            } else {
                "image"
            }
            .into(),
            budget_share: share,
            budget_bytes: budget,
            block_size,
            frames: 0,
            gpu_ms_median: None,
            gpu_ms_min: None,
            gpu_ms_max: None,
            wall_ms_median: 0.0,
            cpu_ms_median: 0.0,
            slices_median: 0.0,
            fragments_median: None,
            fragments_per_s: None,
            ceiling_fraction: None,
            blocks_resident: 0,
            blocks_empty: 0,
            resident_bytes: 0,
            peak: 0,
            psnr_db: None,
            note: None,
        }
    }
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
    };
    view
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
    };
    let options = RenderOptions {
        block_log2: None,
        ..RenderOptions::default()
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
pub fn run(config: &BenchConfig, progress: &dyn Fn(&str)) -> Result<Vec<BenchRow>, Error> {
    let open = |budget: u64| {
        Gpu::new(&GpuDesc {
            validation: false,
            device: config.device.clone(),
            budget,
            allocation_limit: None,
            window: None,
        })
    };
    let ceiling = {
        let gpu = open(1 << 30)?;
        ceiling(&gpu, config.size)?
    };
    let mut rows = Vec::new();
    for spec in &config.volumes {
        let volume = volume::load(spec, &RawLayout::default())?;
        let view = bench_view(&volume, config.size);
        let truth = config
            .reference_step
            .map(|step| reference::render(&volume, &view, step));
        for &mode in &config.modes {
            for &block_size in &config.block_sizes {
                let block_log2 = Some(block_size.trailing_zeros());
                let options = RenderOptions {
                    mode,
                    block_log2,
                    early_termination: config.early_termination,
                    ..RenderOptions::default()
                };
                // What the plan holds besides the blocks, from a renderer with room for everything.
                let fixed = {
                    let gpu = open(u64::MAX / 4)?;
                    let r = SliceRenderer::new(&gpu, &volume, &view, options)?;
                    r.block_summary().fixed_bytes
                };
                for &share in &config.budgets {
                    let budget = fixed + (share * volume.bytes() as f64) as u64;
                    let gpu = open(budget)?;
                    let mut renderer = match SliceRenderer::new(&gpu, &volume, &view, options) {
                        Ok(r) => r,
                        Err(Error::BudgetTooSmall { minimum, .. }) => {
                            let mut row = BenchRow::blank(&volume, mode, share, budget, block_size);
                            row.note = Some(format!(
                                "does not fit: the coarsest plan needs {minimum} bytes"
                            ));
                            rows.push(row);
                            (0..config.frames).for_each(|_| progress(spec));
                            continue;
                        }
                        Err(e) => return Err(e),
                    };
                    renderer.render(&view)?;
                    let first = renderer.read_back(view.background)?;
                    let (mut gpu_ms, mut wall, mut cpu, mut slices, mut fragments) =
                        (vec![], vec![], vec![], vec![], vec![]);
                    for k in 0..config.frames {
                        let stats = renderer.render(&orbit(&view, k, config.frames))?;
                        gpu_ms.extend(stats.gpu_ms);
                        wall.push(stats.wall_ms);
                        cpu.push(stats.cpu_ms);
                        slices.push(stats.slices as f64);
                        fragments.extend(stats.fragments.map(|f| f as f64));
                        progress(spec);
                    }
                    let summary = renderer.block_summary();
                    let stats = gpu.memory_stats();
                    let (gpu_min, gpu_max) = (
                        gpu_ms.iter().copied().reduce(f64::min),
                        gpu_ms.iter().copied().reduce(f64::max),
                    );
                    let gpu_median = median(&mut gpu_ms);
                    let fragments_median = median(&mut fragments);
                    let fragments_per_s = match (fragments_median, gpu_median) {
                        (Some(f), Some(ms)) if ms > 0.0 => Some(f / (ms / 1e3)),
                        _ => None,
                    };
                    rows.push(BenchRow {
                        frames: config.frames,
                        gpu_ms_median: gpu_median,
                        gpu_ms_min: gpu_min,
                        gpu_ms_max: gpu_max,
                        wall_ms_median: median(&mut wall).unwrap_or(0.0),
                        cpu_ms_median: median(&mut cpu).unwrap_or(0.0),
                        slices_median: median(&mut slices).unwrap_or(0.0),
                        fragments_median,
                        fragments_per_s,
                        ceiling_fraction: fragments_per_s.zip(ceiling).map(|(f, c)| f / c),
                        blocks_resident: summary.per_level.iter().sum(),
                        blocks_empty: summary.empty,
                        resident_bytes: summary.resident_bytes,
                        peak: stats.peak,
                        psnr_db: truth.as_ref().map(|t| psnr(&first, t)),
                        ..BenchRow::blank(&volume, mode, share, budget, block_size)
                    });
                }
            }
        }
    }
    Ok(rows)
}

/// The rows as CSV, one header line.
pub fn to_csv(rows: &[BenchRow]) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.3}"));
    let mut out = String::from("volume,mode,budget_share,budget_bytes,block_size,frames,gpu_ms_median,gpu_ms_min,gpu_ms_max,wall_ms_median,cpu_ms_median,slices_median,fragments_median,fragments_per_s,ceiling_fraction,blocks_resident,blocks_empty,resident_bytes,peak,psnr_db,note\n");
    for r in rows {
        out += &format!(
            "{},{},{},{},{},{},{},{},{},{:.3},{:.3},{:.0},{},{},{},{},{},{},{},{},{}\n",
            r.volume.replace(',', ";"),
            r.mode,
            r.budget_share,
            r.budget_bytes,
            r.block_size,
            r.frames,
            opt(r.gpu_ms_median),
            opt(r.gpu_ms_min),
            opt(r.gpu_ms_max),
            r.wall_ms_median,
            r.cpu_ms_median,
            r.slices_median,
            opt(r.fragments_median),
            opt(r.fragments_per_s),
            opt(r.ceiling_fraction),
            r.blocks_resident,
            r.blocks_empty,
            r.resident_bytes,
            r.peak,
            opt(r.psnr_db),
            r.note.clone().unwrap_or_default().replace(',', ";")
        );
    }
    out
}
