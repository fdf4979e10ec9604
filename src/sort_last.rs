//! One sort-last frame over several ranks (issue 38): the kd-split of the block grid that each
//! rank draws a region of (balanced by voxels or by the plan's cost), its draw read back as premultiplied RGBA, and the composite in
//! visibility order through `Ranks`, the collectives the command line implements over MPI.
//! Above `render` and beside `bench`, which both `render --distributed` and
//! `bench --distributed` call; it knows nothing of MPI.

use crate::blocking::split::KdSplit;
use crate::blocking::BlockGrid;
use crate::classify::Classification;
use crate::config::RenderConfig;
use crate::error::Error;
use crate::render::{FrameStats, SliceRenderer};
use crate::scene::View;
use crate::source::VolumeSource;
use crate::voxel_frame::VoxelFrame;
use std::time::Instant;

/// The collectives a sort-last frame needs; every rank calls each in the same order.
pub trait Ranks {
    /// This process's rank, 0 to `size() - 1`.
    fn rank(&self) -> usize;
    fn size(&self) -> usize;
    /// The largest of every rank's `value`, on every rank.
    fn max(&self, value: u64) -> u64;
    /// Every rank's `mine` composited in `order` (ranks, front first): by "over"
    /// (`composite::over`) or, with `projects`, by the larger extreme (`composite::extreme`).
    /// The result is rank 0's; the others get an empty image.
    fn composite(&self, order: &[usize], mine: &[f32], projects: bool) -> Composited;
    /// Every rank's `figures`, rank after rank, on rank 0; empty on the others.
    fn gather(&self, figures: &[u64]) -> Vec<u64>;
}

/// What `Ranks::composite` gives back.
pub struct Composited {
    /// The composited image on rank 0 (as `mine` is laid out); empty on the others.
    pub image: Vec<f32>,
    /// The wait for the slowest rank to arrive, before compositing began (µs).
    pub wait_us: u64,
    /// The compositing itself (µs).
    pub composite_us: u64,
}

/// A block that the TF leaves empty still costs its rank something (its classification, its
/// share of the page tables): this share of what its voxels would cost visible.
const EMPTY_BLOCK_COST: f64 = 0.01;

/// What the kd-split balances between the ranks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum SplitBy {
    /// Each rank about as many voxels as another. Measured the faster of the two on MNI152
    /// (docs/benchmarks.md), so the default.
    #[default]
    Voxels,
    /// Each rank about as many visible voxels under the TF as another: the plan's texels and
    /// samples at full resolution, a block the TF empties almost nothing.
    Cost,
}

/// The split of `config`'s block grid of `volume` over `ranks` ranks, balanced `by` voxels or
/// by the plan's cost: a block's visible voxels under `view`'s TF (what its rank uploads and
/// samples), a block the TF empties almost nothing. Under max and min, or with several
/// channels, every voxel counts, since each can set a pixel. Every rank computes the same split.
pub fn split(
    volume: &dyn VolumeSource,
    view: &View,
    config: &RenderConfig,
    ranks: usize,
    by: SplitBy,
) -> Result<KdSplit, Error> {
    let Some(log2) = config.units.log2() else {
        return Err(Error::Usage(
            "--distributed divides the volume by blocks: give a --block-size above 0".into(),
        ));
    };
    let grid = BlockGrid::new(volume.dims(), log2);
    let voxels = |b| {
        grid.cells(b)
            .iter()
            .map(|&c| c.max(1) as f64)
            .product::<f64>()
    };
    let by_voxels = by == SplitBy::Voxels;
    let classes = match by_voxels || config.blend.projects() || !view.channels.is_empty() {
        true => None,
        false => {
            let analysis = volume.analysis(&grid, false)?;
            let frame = VoxelFrame::new(volume.dims(), volume.spacing());
            Some((
                Classification::new(&grid, &analysis, view, &frame, false),
                frame,
            ))
        }
    };
    let cost = |b| match &classes {
        None => voxels(b),
        Some((classes, frame)) => {
            let id = grid.id(b);
            match (classes.empty[id], classes.occupied[id]) {
                (false, Some((lo, hi))) => {
                    let size = hi - lo;
                    (0..3)
                        .map(|a| size[a] / frame.spacing[a])
                        .product::<f64>()
                        .max(1.0)
                }
                _ => EMPTY_BLOCK_COST * voxels(b),
            }
        }
    };
    KdSplit::new(&grid, ranks, cost)
        .map_err(|e| Error::Usage(format!("--distributed over {ranks} ranks: {e}")))
}

/// One rank's share of a frame.
pub struct RankFrame {
    /// Rank 0: the composited image, premultiplied RGBA over transparency (four floats a
    /// pixel, max and min resolved to their colours). Empty on the other ranks.
    pub image: Vec<f32>,
    /// The ranks front to back, as they were composited.
    pub order: Vec<usize>,
    /// This rank's renderer's figures for its region.
    pub stats: FrameStats,
    /// This rank's draw and read-back (µs).
    pub render_us: u64,
    pub wait_us: u64,
    pub composite_us: u64,
    /// The bytes of the image this rank contributes.
    pub sent_bytes: u64,
}

/// Draws `view` of this rank's region with `renderer`, reads it back and composites it with
/// every other rank's in visibility order from the eye. `volume_frame` is the whole volume's,
/// whose voxel indices the split's regions are in.
pub fn frame(
    ranks: &dyn Ranks,
    split: &KdSplit,
    renderer: &mut SliceRenderer,
    view: &View,
    volume_frame: &VoxelFrame,
) -> Result<RankFrame, Error> {
    let started = Instant::now();
    let stats = renderer.render(view)?;
    let colour = renderer.read_back_premultiplied()?;
    // Max and min: each pixel's extreme value travels with its colour.
    let projection = renderer.read_back_projection()?;
    let projects = projection.is_some();
    let mine = match projection {
        Some(values) => crate::composite::with_values(&values, &colour),
        None => colour,
    };
    let render_us = started.elapsed().as_micros() as u64;
    // Ranks ordered front to back along the view: "over" puts each in front of those behind.
    let order = split.front_to_back(volume_frame.index_of(view.camera.eye));
    let composited = ranks.composite(&order, &mine, projects);
    let image = match projects && !composited.image.is_empty() {
        true => crate::composite::extreme_colours(&composited.image),
        false => composited.image,
    };
    Ok(RankFrame {
        image,
        order,
        stats,
        render_us,
        wait_us: composited.wait_us,
        composite_us: composited.composite_us,
        sent_bytes: (mine.len() * 4) as u64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Units;
    use crate::scene::Scene;
    use crate::transfer::TransferFunction;
    use crate::volume::{ScalarType, Volume, VoxelData};

    /// A 64 × 16 × 16 volume whose first 16 columns alone hold anything the ramp shows.
    fn one_end_full() -> Volume {
        let values = (0..64 * 16 * 16)
            .map(|i| if i % 64 < 16 { 200u8 } else { 0 })
            .collect::<Vec<_>>();
        Volume::new(
            "one end",
            [64, 16, 16],
            [1.0; 3],
            VoxelData::U8(values.into()),
            ScalarType::U8,
        )
        .unwrap()
    }

    #[test]
    fn the_split_follows_what_the_tf_shows_not_the_voxels() {
        let volume = one_end_full();
        let config = RenderConfig {
            units: Units::blocks(4),
            ..RenderConfig::default()
        };
        let scene = Scene {
            tf: TransferFunction::preset("ramp").unwrap(),
            ..Scene::default()
        };
        // Four blocks along x, the first alone visible: by voxels two ranks would take two
        // blocks each (rank 0 every visible voxel); by the plan's cost the first block is a
        // rank's alone.
        let view = scene.view(&volume);
        let split = super::split(&volume, &view, &config, 2, SplitBy::Cost).unwrap();
        assert_eq!(split.regions()[0].hi[0], 1, "{:?}", split.regions());
        let even = super::split(&volume, &view, &config, 2, SplitBy::Voxels).unwrap();
        assert_eq!(even.regions()[0].hi[0], 2, "{:?}", even.regions());
        // Under max, every voxel can set a pixel: the voxels decide.
        let max = RenderConfig {
            blend: crate::scene::Blend::Max,
            ..config
        };
        let split = super::split(&volume, &view, &max, 2, SplitBy::Cost).unwrap();
        assert_eq!(split.regions()[0].hi[0], 2, "{:?}", split.regions());
    }
}
