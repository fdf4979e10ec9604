//! Other renderers timed on the bench scene (`bench --peer FILE`, written by
//! `scripts/peer_vtk.py`): their frame 0 scored against the bench's own CPU reference, and the
//! bench's rows compared with them at equal quality. Pure CPU: `bench` scores, the CLI prints.

use crate::bench_rows::BenchRow;

use crate::metrics::psnr;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// What a peer measured, as its JSON file states it.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Peer {
    /// Which renderer, e.g. "VTK 9.7.2 vtkFixedPointVolumeRayCastMapper".
    pub peer: String,
    /// The volume it drew: the same text as one of the bench's volumes, or a path to the same
    /// file.
    pub volume: String,
    /// Its image side in pixels (the bench's `--size`).
    pub size: u32,
    /// Median wall-clock frame time over its orbit, in ms.
    pub median_ms: f64,
    /// Its frame 0 as PNG, relative to the JSON file.
    pub frame0: PathBuf,
    /// Optionally, its frame of the bench view turned by `bench::OBLIQUE_DEG` about +y.
    #[serde(default)]
    pub frame_oblique: Option<PathBuf>,
    /// Where the file was read from (not in the JSON).
    #[serde(skip)]
    pub source: PathBuf,
}

impl Peer {
    /// Reads a peer's JSON file; an unreadable or malformed one is an error naming it.
    pub fn read(path: &Path) -> Result<Peer, PeerError> {
        let bad = |reason: String| PeerError(format!("peer {}: {reason}", path.display()));
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let mut peer: Peer = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        if !(peer.median_ms.is_finite() && peer.median_ms > 0.0) {
            return Err(bad(format!("median_ms {} is not a time", peer.median_ms)));
        }
        let folder = path.parent().unwrap_or(Path::new("."));
        peer.frame0 = folder.join(&peer.frame0);
        peer.frame_oblique = peer.frame_oblique.map(|f| folder.join(f));
        peer.source = path.to_path_buf();
        Ok(peer)
    }

    /// Whether the peer drew the bench volume `spec` (the same text, or the same file).
    pub fn drew(&self, spec: &str) -> bool {
        let canonical = |p: &str| std::fs::canonicalize(p).ok();
        self.volume == spec || canonical(&self.volume).is_some_and(|a| Some(a) == canonical(spec))
    }

    /// The peer's frame 0 scored against `truths.0`, the bench's reference of its volume (whose
    /// rows are labelled `bench_volume`), and its oblique frame, where it has one, against
    /// `truths.1`; a missing image or one of another size is an error naming the file.
    pub fn score(
        &self,
        truths: (&image::RgbImage, &image::RgbImage),
        bench_volume: &str,
    ) -> Result<PeerRow, PeerError> {
        let scored = |file: &Path, truth: &image::RgbImage| {
            let bad = |reason: String| {
                PeerError(format!(
                    "peer {}: {}: {reason}",
                    self.source.display(),
                    file.display()
                ))
            };
            let frame = image::open(file).map_err(|e| bad(e.to_string()))?.to_rgb8();
            if frame.dimensions() != truth.dimensions() {
                return Err(bad(format!(
                    "{}×{}, but the bench draws {}×{}",
                    frame.width(),
                    frame.height(),
                    truth.width(),
                    truth.height()
                )));
            }
            Ok(psnr(&frame, truth))
        };
        let psnr_oblique_db = match &self.frame_oblique {
            Some(file) => Some(scored(file, truths.1)?),
            None => None,
        };
        Ok(PeerRow {
            peer: self.peer.clone(),
            volume: self.volume.clone(),
            bench_volume: bench_volume.to_string(),
            median_ms: self.median_ms,
            psnr_db: scored(&self.frame0, truths.0)?,
            psnr_oblique_db,
        })
    }
}

/// A peer's figures on the bench scene.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PeerRow {
    pub peer: String,
    pub volume: String,
    /// The bench volume it is compared with (its `BenchRow::volume`).
    pub bench_volume: String,
    pub median_ms: f64,
    pub psnr_db: f64,
    /// At the oblique view, where the peer drew it.
    pub psnr_oblique_db: Option<f64>,
}

impl PeerRow {
    /// The lesser of its two PSNRs, as `BenchRow::least_psnr`.
    pub fn least_psnr(&self) -> f64 {
        self.psnr_oblique_db
            .map_or(self.psnr_db, |turned| self.psnr_db.min(turned))
    }
}

/// One bench row as the comparison names it: its configuration, wall time and PSNR.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Contender {
    pub config: String,
    pub wall_ms: f64,
    pub psnr_db: f64,
    pub psnr_oblique_db: Option<f64>,
}

/// A peer against the bench rows of its volume.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Comparison {
    pub peer: PeerRow,
    /// The fastest row whose PSNR is at least the peer's, and its time over the peer's.
    pub fastest_at_its_quality: Option<(Contender, f64)>,
    /// The best PSNR among rows no slower than the peer, and its gain in dB.
    pub best_in_its_time: Option<(Contender, f64)>,
}

fn contender(r: &BenchRow) -> Option<Contender> {
    let config = format!(
        "{} {} {}, step {}, {}, {} sampling, {:.0} %, {}³",
        r.mode,
        r.drawing,
        r.culling,
        r.step,
        r.classification,
        r.sampling,
        r.budget_share * 100.0,
        r.block_size
    );
    Some(Contender {
        config,
        wall_ms: r.wall_ms_median,
        psnr_db: r.psnr_db?,
        psnr_oblique_db: r.psnr_oblique_db,
    })
}

impl Contender {
    /// Its PSNR less the peer's, at the view where it gains least: frame 0, and the oblique
    /// view where both have it (a row must match the peer at both to be at its quality).
    fn least_gain(&self, peer: &PeerRow) -> f64 {
        let front = self.psnr_db - peer.psnr_db;
        match (self.psnr_oblique_db, peer.psnr_oblique_db) {
            (Some(row), Some(theirs)) => front.min(row - theirs),
            _ => front,
        }
    }
}

/// Each peer against the rows of its volume, by wall-clock median (the peers time wall clock)
/// and by `Contender::least_gain` (a row is at the peer's quality if it is at both views).
/// Rows without a PSNR (or with a note) take no part.
pub fn compare(peers: &[PeerRow], rows: &[BenchRow]) -> Vec<Comparison> {
    peers
        .iter()
        .map(|peer| {
            let contenders: Vec<Contender> = rows
                .iter()
                .filter(|r| r.volume == peer.bench_volume && r.note.is_none())
                .filter_map(contender)
                .collect();
            let fastest = contenders
                .iter()
                .filter(|c| c.least_gain(peer) >= 0.0)
                .min_by(|a, b| a.wall_ms.total_cmp(&b.wall_ms))
                .map(|c| (c.clone(), c.wall_ms / peer.median_ms));
            let best = contenders
                .iter()
                .filter(|c| c.wall_ms <= peer.median_ms)
                .max_by(|a, b| a.least_gain(peer).total_cmp(&b.least_gain(peer)))
                .map(|c| (c.clone(), c.least_gain(peer)));
            Comparison {
                peer: peer.clone(),
                fastest_at_its_quality: fastest,
                best_in_its_time: best,
            }
        })
        .collect()
}

/// The comparisons as a table for the terminal.
pub fn to_table(comparisons: &[Comparison]) -> String {
    let mut out = String::from("peer | volume | peer wall ms | peer PSNR dB (30°) | fastest row at ≥ its PSNR: wall ms, dB (30°) (× the peer's time) | best row within its time: wall ms, dB (30°) (+ dB, the lesser gain)\n");
    let db = |front: f64, oblique: Option<f64>| match oblique {
        Some(o) => format!("{front:.2} ({o:.2})"),
        None => format!("{front:.2}"),
    };
    // A contender with what follows its figures (its ratio or its gain), or "none".
    let cell = |found: Option<(&Contender, String)>| {
        found.map_or("none".into(), |(r, then)| {
            let quality = db(r.psnr_db, r.psnr_oblique_db);
            format!("{}: {:.1}, {quality} ({then})", r.config, r.wall_ms)
        })
    };
    for c in comparisons {
        let p = &c.peer;
        let fastest = cell(
            c.fastest_at_its_quality
                .as_ref()
                .map(|(r, ratio)| (r, format!("{ratio:.2}×"))),
        );
        let best = cell(
            c.best_in_its_time
                .as_ref()
                .map(|(r, gain)| (r, format!("{gain:+.2} dB"))),
        );
        out += &format!(
            "{} | {} | {:.1} | {} | {fastest} | {best}\n",
            p.peer,
            p.bench_volume,
            p.median_ms,
            db(p.psnr_db, p.psnr_oblique_db)
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(volume: &str, step: f64, wall_ms: f64, psnr_db: Option<f64>) -> BenchRow {
        let json = serde_json::json!({
            "volume": volume, "mode": "image", "inter": "-", "culling": "blocks",
            "drawing": "marched", "step": step, "classification": "post", "sampling": "per-block",
            "budget_share": 4.0, "budget_bytes": 1, "block_size": 32, "frames": 3,
            "gpu_ms_median": null, "gpu_ms_min": null, "gpu_ms_max": null,
            "wall_ms_median": wall_ms, "cpu_ms_median": 0.0, "slices_median": 0.0,
            "blocks_drawn_median": 0.0, "blocks_occluded_median": 0.0, "fragments_median": null,
            "fragments_shaded_median": null, "fragments_per_s": null, "ceiling_fraction": null,
            "blocks_resident": 0, "blocks_empty": 0, "resident_bytes": 0, "peak": 0,
            "psnr_db": psnr_db, "note": null
        });
        serde_json::from_value(json).unwrap()
    }

    fn peer(volume: &str, median_ms: f64, psnr_db: f64) -> PeerRow {
        PeerRow {
            peer: "p".into(),
            volume: volume.into(),
            bench_volume: volume.into(),
            median_ms,
            psnr_db,
            psnr_oblique_db: None,
        }
    }

    #[test]
    fn the_frontier_takes_the_worse_of_the_two_views() {
        let mut r = row("a", 1.0, 10.0, Some(50.0));
        assert_eq!(r.least_psnr(), Some(50.0));
        r.psnr_oblique_db = Some(46.0);
        assert_eq!(r.least_psnr(), Some(46.0));
        r.psnr_oblique_db = Some(53.0);
        assert_eq!(r.least_psnr(), Some(50.0));
        assert_eq!(row("a", 1.0, 10.0, None).least_psnr(), None);
        let mut p = peer("a", 10.0, 44.0);
        assert_eq!(p.least_psnr(), 44.0);
        p.psnr_oblique_db = Some(41.5);
        assert_eq!(p.least_psnr(), 41.5);
    }

    #[test]
    fn the_fastest_row_at_the_peers_quality_and_the_best_in_its_time() {
        let rows = [
            row("a", 1.0, 60.0, Some(50.0)),
            row("a", 2.0, 40.0, Some(45.0)),
            row("a", 3.0, 30.0, Some(41.0)),
            row("a", 4.0, 20.0, None),
            row("b", 4.0, 1.0, Some(99.0)),
        ];
        let c = &compare(&[peer("a", 50.0, 44.0)], &rows)[0];
        let (fastest, ratio) = c.fastest_at_its_quality.clone().unwrap();
        assert_eq!((fastest.wall_ms, fastest.psnr_db), (40.0, 45.0));
        assert!((ratio - 0.8).abs() < 1e-12);
        assert!(fastest.config.contains("step 2"), "{}", fastest.config);
        let (best, gain) = c.best_in_its_time.clone().unwrap();
        assert_eq!((best.wall_ms, best.psnr_db), (40.0, 45.0));
        assert!((gain - 1.0).abs() < 1e-12);
        // A peer no row reaches, and one faster than every row.
        let c = &compare(&[peer("a", 10.0, 60.0)], &rows)[0];
        assert!(c.fastest_at_its_quality.is_none() && c.best_in_its_time.is_none());
        assert!(to_table(&compare(&[peer("a", 10.0, 60.0)], &rows)).contains("none | none"));
        // With the oblique view, a row is at the peer's quality only if it is there too, and
        // gains what it gains at the worse of the two.
        let mut turned = rows.clone();
        for (r, oblique) in turned.iter_mut().zip([47.0, 40.0, 43.0]) {
            r.psnr_oblique_db = Some(oblique);
        }
        let mut p = peer("a", 50.0, 44.0);
        p.psnr_oblique_db = Some(42.0);
        let c = &compare(&[p], &turned)[0];
        let (fastest, ratio) = c.fastest_at_its_quality.clone().unwrap();
        // Step 2 is above the peer at frame 0 but 2 dB below it at 30°: only step 1 is at its
        // quality.
        assert_eq!(
            (fastest.wall_ms, fastest.psnr_oblique_db),
            (60.0, Some(47.0))
        );
        assert!((ratio - 1.2).abs() < 1e-12, "{ratio}");
        let (best, gain) = c.best_in_its_time.clone().unwrap();
        assert_eq!(best.wall_ms, 40.0);
        assert!(
            (gain - (-2.0)).abs() < 1e-12,
            "step 2: +1 at frame 0, -2 at 30°: {gain}"
        );
    }
}

/// A peer's file that cannot be read or scored, named with the reason.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PeerError(pub String);
