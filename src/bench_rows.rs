//! What one bench configuration measured (`BenchRow`), and the rows as CSV and as a table.
//! Pure CPU: `bench` fills the rows, `plot` draws them.

use serde::{Deserialize, Serialize};

/// One configuration's results.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BenchRow {
    pub volume: String,
    pub mode: String,
    /// `auto` or the count; `-` for image-aligned rows.
    pub inter: String,
    pub culling: String,
    /// `slices` or `marched`.
    pub drawing: String,
    /// Distance between slices in smallest spacings.
    pub step: f64,
    /// `post` or `pre-integrated`.
    pub classification: String,
    /// `uniform` or `per-block` (marched rows; slices sample every plane).
    pub sampling: String,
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
    /// Blocks whose slices were drawn, and blocks skipped behind opaque pixels (medians).
    pub blocks_drawn_median: f64,
    pub blocks_occluded_median: f64,
    pub fragments_median: Option<f64>,
    /// Slice fragments that passed the depth test (were shaded and blended), median.
    pub fragments_shaded_median: Option<f64>,
    /// Fragments a second over the renderer's own GPU time.
    pub fragments_per_s: Option<f64>,
    /// `fragments_per_s` over the ceiling measured in the same run (sliced rows only: a marched
    /// fragment takes many samples).
    pub ceiling_fraction: Option<f64>,
    pub blocks_resident: usize,
    pub blocks_empty: usize,
    pub resident_bytes: u64,
    /// gpu-allocator's reserved peak (the ledger refuses to pass the budget, so only the
    /// allocator's figure could show a breach).
    pub peak: u64,
    pub psnr_db: Option<f64>,
    /// The same for the bench view turned by 30° about +y (`bench::OBLIQUE_DEG`), where the
    /// samples do not line up with voxel centres.
    #[serde(default)]
    pub psnr_oblique_db: Option<f64>,
    /// Why there are no figures (a budget below the coarsest plan), if so.
    pub note: Option<String>,
    /// `bench --distributed`: every rank's figures (empty for one process). The row's own
    /// figures are rank 0's, its wall time the whole composited frame's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ranks: Vec<RankRow>,
}

/// One rank's share of a `bench --distributed` row: its region, its residency under its own
/// budget, and the medians of its frame's parts over the orbit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RankRow {
    pub rank: usize,
    /// The region's blocks, `lo` inclusive to `hi` exclusive on each axis.
    pub region_lo: [usize; 3],
    pub region_hi: [usize; 3],
    /// This rank's budget (each rank has its own), what it holds, and the allocator's peak.
    pub budget_bytes: u64,
    pub resident_bytes: u64,
    pub peak: u64,
    /// Its draw and read-back of its region.
    pub render_ms_median: f64,
    /// The wait for the slowest rank, before compositing.
    pub wait_ms_median: f64,
    /// The compositing, once every rank had arrived.
    pub composite_ms_median: f64,
    /// The bytes of the image it contributes to each frame.
    pub sent_bytes_per_frame: u64,
}

impl BenchRow {
    /// The lesser of its two PSNRs (frame 0, and the view turned 30° where it has one): what the
    /// frontier plots, so that a configuration that only wins along an axis does not look better
    /// than it is.
    pub fn least_psnr(&self) -> Option<f64> {
        let front = self.psnr_db?;
        Some(
            self.psnr_oblique_db
                .map_or(front, |turned| front.min(turned)),
        )
    }
}

/// The rows as CSV, one header line.
pub fn to_csv(rows: &[BenchRow]) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.3}"));
    let mut out = String::from("volume,mode,inter,culling,drawing,step,classification,sampling,budget_share,budget_bytes,block_size,frames,gpu_ms_median,gpu_ms_min,gpu_ms_max,wall_ms_median,cpu_ms_median,slices_median,blocks_drawn_median,blocks_occluded_median,fragments_median,fragments_shaded_median,fragments_per_s,ceiling_fraction,blocks_resident,blocks_empty,resident_bytes,peak,psnr_db,psnr_oblique_db,note\n");
    for r in rows {
        let fields = [
            r.volume.replace(',', ";"),
            r.mode.clone(),
            r.inter.clone(),
            r.culling.clone(),
            r.drawing.clone(),
            r.step.to_string(),
            r.classification.clone(),
            r.sampling.clone(),
            r.budget_share.to_string(),
            r.budget_bytes.to_string(),
            r.block_size.to_string(),
            r.frames.to_string(),
            opt(r.gpu_ms_median),
            opt(r.gpu_ms_min),
            opt(r.gpu_ms_max),
            format!("{:.3}", r.wall_ms_median),
            format!("{:.3}", r.cpu_ms_median),
            format!("{:.0}", r.slices_median),
            format!("{:.0}", r.blocks_drawn_median),
            format!("{:.0}", r.blocks_occluded_median),
            opt(r.fragments_median),
            opt(r.fragments_shaded_median),
            opt(r.fragments_per_s),
            opt(r.ceiling_fraction),
            r.blocks_resident.to_string(),
            r.blocks_empty.to_string(),
            r.resident_bytes.to_string(),
            r.peak.to_string(),
            opt(r.psnr_db),
            opt(r.psnr_oblique_db),
            r.note.clone().unwrap_or_default().replace(',', ";"),
        ];
        out += &fields.join(",");
        out.push('\n');
    }
    out
}

fn millions(n: Option<f64>) -> String {
    n.map_or("n/a".into(), |n| format!("{:.2}", n / 1e6))
}

/// The ranks of distributed rows as a table for the terminal (empty when no row has ranks):
/// where each rank's frame time went, and what it held under its budget.
pub fn ranks_table(rows: &[BenchRow]) -> String {
    let mut out = String::new();
    for r in rows.iter().filter(|r| !r.ranks.is_empty()) {
        if out.is_empty() {
            out += "volume | drawing | step | budget | rank | blocks | render ms | wait ms | composite ms | sent KiB/frame | resident MiB of budget | peak MiB\n";
        }
        for k in &r.ranks {
            out += &format!(
                "{} | {} | {} | {:.0} % | {} | {:?}..{:?} | {:.1} | {:.1} | {:.1} | {:.0} | {:.2} of {:.2} | {:.2}\n",
                r.volume,
                r.drawing,
                r.step,
                r.budget_share * 100.0,
                k.rank,
                k.region_lo,
                k.region_hi,
                k.render_ms_median,
                k.wait_ms_median,
                k.composite_ms_median,
                k.sent_bytes_per_frame as f64 / 1024.0,
                k.resident_bytes as f64 / (1 << 20) as f64,
                k.budget_bytes as f64 / (1 << 20) as f64,
                k.peak as f64 / (1 << 20) as f64,
            );
        }
    }
    out
}

/// The rows as a table for the terminal.
pub fn to_table(rows: &[BenchRow]) -> String {
    let mut out = String::from("volume | mode | inter | culling | drawing | step | classification | sampling | budget | block | gpu ms median (min–max) | wall ms | cpu ms | slices | blocks drawn/occluded | fragments M (shaded) | fragments/s (of ceiling) | blocks resident/empty | resident MiB | PSNR dB (30°)\n");
    for r in rows {
        let head = format!(
            "{} | {} | {} | {} | {} | {} | {} | {} | {:.0} % | {}",
            r.volume,
            r.mode,
            r.inter,
            r.culling,
            r.drawing,
            r.step,
            r.classification,
            r.sampling,
            r.budget_share * 100.0,
            r.block_size
        );
        if let Some(note) = &r.note {
            out += &format!("{head} | {note}\n");
            continue;
        }
        let gpu = match (r.gpu_ms_median, r.gpu_ms_min, r.gpu_ms_max) {
            (Some(m), Some(lo), Some(hi)) => format!("{m:.1} ({lo:.1}–{hi:.1})"),
            _ => "n/a".into(),
        };
        let rate = match (r.fragments_per_s, r.ceiling_fraction) {
            (Some(f), Some(c)) => format!("{:.0} M ({:.0} %)", f / 1e6, c * 100.0),
            _ => "n/a".into(),
        };
        out += &format!(
            "{head} | {gpu} | {:.1} | {:.2} | {:.0} | {:.0}/{:.0} | {} ({}) | {rate} | {}/{} | {:.2} | {}\n",
            r.wall_ms_median,
            r.cpu_ms_median,
            r.slices_median,
            r.blocks_drawn_median,
            r.blocks_occluded_median,
            millions(r.fragments_median),
            millions(r.fragments_shaded_median),
            r.blocks_resident,
            r.blocks_empty,
            r.resident_bytes as f64 / (1 << 20) as f64,
            match (r.psnr_db, r.psnr_oblique_db) {
                (Some(p), Some(q)) => format!("{p:.2} ({q:.2})"),
                (Some(p), None) => format!("{p:.2}"),
                _ => "n/a".into(),
            }
        );
    }
    out
}
