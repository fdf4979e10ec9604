//! `volslice bench --plot`: the bench rows as one PNG of five panels, drawn with plotters —
//! Figure 10's analog (block size against frame time and against resident bytes), budget
//! against frame time and PSNR, and the quality/speed frontier (PSNR against frame time, one
//! line per configuration through the steps swept) — and with peers a sixth: the frontier by
//! wall clock with each peer as a point. Depends on `bench_rows`, `peers` and `error`; no Vulkan.

use crate::bench_rows::BenchRow;
use crate::output::OutputError;
use crate::peers::PeerRow;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;

/// Where a TrueType font for the labels is looked for (plotters draws text with ab_glyph, which
/// needs the font's bytes); `VOLSLICE_FONT` comes first.
const FONT_PATHS: [&str; 5] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
];

/// Registers the first font found as "sans-serif", once per process (bench calls it before a
/// long sweep, so that a missing font fails at once).
pub fn register_font() -> Result<(), OutputError> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let candidates = std::env::var("VOLSLICE_FONT")
            .into_iter()
            .chain(FONT_PATHS.iter().map(|p| p.to_string()));
        for path in candidates {
            if let Ok(bytes) = std::fs::read(&path) {
                // The font lives as long as the process: plotters keeps a reference to it.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                return plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                    .map_err(|_| format!("{path} is not a TrueType font"));
            }
        }
        Err(format!(
            "no font for the plot's labels: install fonts-dejavu-core or set VOLSLICE_FONT (looked in {})",
            FONT_PATHS.join(", ")
        ))
    })
    .clone()
    .map_err(|reason| OutputError {
        path: "--plot".into(),
        reason,
    })
}

/// One line of a panel: its label and (x, y) points in x order.
type Series = BTreeMap<String, Vec<(f64, f64)>>;

fn series_label(r: &BenchRow) -> String {
    let volume = short_volume(&r.volume);
    let inter = if r.inter == "-" {
        String::new()
    } else {
        format!(" inter {}", r.inter)
    };
    let sampling = match r.sampling.as_str() {
        "per-block" => " per-block",
        _ => "",
    };
    format!(
        "{volume} {}{inter}, {}{sampling}, culling {}",
        r.mode, r.drawing, r.culling
    )
}

/// Groups `rows` that pass `keep` into series of (x, y) points.
fn collect(
    rows: &[BenchRow],
    keep: impl Fn(&BenchRow) -> bool,
    x: impl Fn(&BenchRow) -> f64,
    y: impl Fn(&BenchRow) -> Option<f64>,
) -> Series {
    collect_by(rows, keep, series_label, |r| Some(x(r)), y)
}

/// The frontier's series: one per volume, mode, drawing, classification and culling, its
/// points the steps swept.
fn frontier_label(r: &BenchRow) -> String {
    format!("{} {}", series_label(r), r.classification)
}

/// Groups `rows` that pass `keep` into series named by `label`, of (x, y) points.
fn collect_by(
    rows: &[BenchRow],
    keep: impl Fn(&BenchRow) -> bool,
    label: impl Fn(&BenchRow) -> String,
    x: impl Fn(&BenchRow) -> Option<f64>,
    y: impl Fn(&BenchRow) -> Option<f64>,
) -> Series {
    let mut series = Series::new();
    for r in rows.iter().filter(|r| r.note.is_none() && keep(r)) {
        if let (Some(x), Some(y)) = (x(r), y(r)) {
            series.entry(label(r)).or_default().push((x, y));
        }
    }
    for points in series.values_mut() {
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    series
}

/// The range of every point's coordinate `pick`, widened a little (and never empty).
fn span(series: &Series, pick: impl Fn(&(f64, f64)) -> f64, from_zero: bool) -> (f64, f64) {
    let values = series.values().flatten().map(pick);
    let (lo, hi) = values.fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return (0.0, 1.0);
    }
    let lo = if from_zero { lo.min(0.0) } else { lo };
    let pad = ((hi - lo) * 0.08).max(1e-6 * hi.abs().max(1.0));
    (if from_zero { lo } else { lo - pad }, hi + pad)
}

struct Panel<'a> {
    title: String,
    x_label: &'a str,
    y_label: &'a str,
    series: Series,
    /// x values are log2 of the block side: label them as the side.
    x_is_log2: bool,
    /// The y axis starts at 0 (not for PSNR against time, whose points sit high).
    y_from_zero: bool,
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
) -> Result<(), String> {
    let (x0, x1) = span(&panel.series, |p| p.0, false);
    let (y0, y1) = span(&panel.series, |p| p.1, panel.y_from_zero);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    let log2 = panel.x_is_log2;
    chart
        .configure_mesh()
        .x_desc(panel.x_label)
        .y_desc(panel.y_label)
        .x_labels(if log2 { 13 } else { 8 })
        .x_label_formatter(&|x| {
            if log2 {
                // Only whole powers of two name a block side.
                if (x - x.round()).abs() < 0.02 {
                    format!("{:.0}", 2f64.powf(x.round()))
                } else {
                    String::new()
                }
            } else {
                format!("{x:.0}")
            }
        })
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, (label, points)) in panel.series.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                colour.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
            .map_err(|e| e.to_string())?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.7))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .position(match panel.y_from_zero {
            true => SeriesLabelPosition::UpperRight,
            false => SeriesLabelPosition::LowerRight,
        })
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// The five panels of `rows`, and with `peers` a sixth. Block-size panels use each series'
/// largest budget; budget panels use the block size nearest 32 (the paper's Table 1 size).
fn panels(rows: &[BenchRow], peers: &[PeerRow]) -> Vec<Panel<'static>> {
    let top_budget = rows.iter().map(|r| r.budget_share).fold(f64::MIN, f64::max);
    let block = rows
        .iter()
        .map(|r| r.block_size)
        .min_by_key(|&b| (b as i64 - 32).abs())
        .unwrap_or(32);
    // The block and budget panels take the sweep's finest step and first classification, so
    // that each of their lines is one configuration; the frontier takes every step.
    let finest = rows.iter().map(|r| r.step).fold(f64::MAX, f64::min);
    let first_class = rows
        .first()
        .map(|r| r.classification.clone())
        .unwrap_or_default();
    let one = |r: &BenchRow| r.step == finest && r.classification == first_class;
    let at_top = |r: &BenchRow| r.budget_share == top_budget && one(r);
    let at_block = |r: &BenchRow| r.block_size == block && one(r);
    let frontier_rows = |r: &BenchRow| r.budget_share == top_budget && r.block_size == block;
    let log2_side = |r: &BenchRow| (r.block_size as f64).log2();
    let percent = |r: &BenchRow| r.budget_share * 100.0;
    let mut panels = vec![
        Panel {
            title: "Frame time against block size (Figure 10)".into(),
            x_label: "block side (voxels)",
            y_label: "median GPU ms",
            series: collect(rows, at_top, log2_side, |r| r.gpu_ms_median),
            x_is_log2: true,
            y_from_zero: true,
        },
        Panel {
            title: "Resident block bytes against block size".into(),
            x_label: "block side (voxels)",
            y_label: "resident MiB",
            series: collect(rows, at_top, log2_side, |r| {
                Some(r.resident_bytes as f64 / (1 << 20) as f64)
            }),
            x_is_log2: true,
            y_from_zero: true,
        },
        Panel {
            title: format!("Frame time against budget ({block}³ blocks)"),
            x_label: "budget (% of the raw voxels)",
            y_label: "median GPU ms",
            series: collect(rows, at_block, percent, |r| r.gpu_ms_median),
            x_is_log2: false,
            y_from_zero: true,
        },
        Panel {
            title: format!("PSNR against budget ({block}³ blocks)"),
            x_label: "budget (% of the raw voxels)",
            y_label: "PSNR of frame 0 (dB)",
            series: collect(rows, at_block, percent, |r| r.psnr_db),
            x_is_log2: false,
            y_from_zero: true,
        },
        Panel {
            title: "Quality against speed: PSNR against frame time over the steps".into(),
            x_label: "median GPU ms (wall where the device has no timestamps)",
            y_label: FRONTIER_PSNR,
            series: collect_by(
                rows,
                frontier_rows,
                frontier_label,
                |r| Some(r.gpu_ms_median.unwrap_or(r.wall_ms_median)),
                BenchRow::least_psnr,
            ),
            x_is_log2: false,
            y_from_zero: false,
        },
    ];
    if !peers.is_empty() {
        panels.push(peer_panel(rows, peers, frontier_rows));
    }
    panels
}

/// The frontier panels' quality axis: each point at the worse of its two views.
const FRONTIER_PSNR: &str = "PSNR, the lesser of frame 0 and 30° (dB)";

/// The frontier of the rows that pass `keep` by wall clock (as peers are timed), with each peer
/// a point.
fn peer_panel(
    rows: &[BenchRow],
    peers: &[PeerRow],
    keep: impl Fn(&BenchRow) -> bool,
) -> Panel<'static> {
    let mut series = collect_by(
        rows,
        keep,
        frontier_label,
        |r| Some(r.wall_ms_median),
        BenchRow::least_psnr,
    );
    for p in peers {
        let label = format!("{} ({})", p.peer, short_volume(&p.bench_volume));
        series.insert(label, vec![(p.median_ms, p.least_psnr())]);
    }
    Panel {
        title: "Against other renderers: PSNR against wall-clock frame time".into(),
        x_label: "median wall ms",
        y_label: FRONTIER_PSNR,
        series,
        x_is_log2: false,
        y_from_zero: false,
    }
}

/// A volume's file stem, as the legends name it.
fn short_volume(volume: &str) -> String {
    Path::new(volume)
        .file_stem()
        .map_or(volume.to_string(), |s| s.to_string_lossy().into_owned())
}

/// Draws the panels of `rows` (and `peers`) into a PNG at `path`.
pub fn bench_figure(rows: &[BenchRow], peers: &[PeerRow], path: &Path) -> Result<(), OutputError> {
    register_font()?;
    let panels = panels(rows, peers);
    let (width, height) = (1600u32, 1800u32);
    let mut pixels = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        let drawn = (|| -> Result<(), String> {
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            for (area, panel) in root.split_evenly((3, 2)).iter().zip(&panels) {
                draw_panel(area, panel)?;
            }
            root.present().map_err(|e| e.to_string())
        })();
        drawn.map_err(|reason| OutputError {
            path: path.display().to_string(),
            reason,
        })?;
    }
    let image = image::RgbImage::from_raw(width, height, pixels).expect("a full buffer");
    crate::output::write_png(&image, path)
}
