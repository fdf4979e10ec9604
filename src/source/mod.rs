//! Where the renderer's voxels come from, a block at a time: a `Volume` in memory, or a chunked
//! multi-resolution store on disk or behind HTTP (`store`) read through a host cache under a
//! byte budget (`cache`), with the planner's per-block statistics kept beside it (`stats`); and
//! `write`, which makes such a store from any input a plane at a time. Pure CPU: depends on
//! `volume`, `blocking` and `classify`, and nothing above them.

pub mod aws_profile;
pub mod cache;
pub mod channels;
mod chunks;
pub mod host;
pub mod http;
pub mod object;
pub mod staging;
pub mod stats;
pub mod store;
pub mod write;

use crate::blocking::Analysis;
use crate::blocking::{BlockGrid, BlockIndex};
use crate::volume::synthetic::Synthetic;
use crate::volume::voxels::level_dims;
use crate::volume::{Brick, Provenance, ScalarType, Volume, VolumeError, VoxelData, Voxels};

/// The in-memory form of the voxels (what `VoxelData` holds and the device encodes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    U8,
    U16,
    I16,
    F32,
}

impl Kind {
    pub fn of(data: &VoxelData) -> Kind {
        match data {
            VoxelData::U8(_) => Kind::U8,
            VoxelData::U16(_) => Kind::U16,
            VoxelData::I16(_) => Kind::I16,
            VoxelData::F32(_) => Kind::F32,
        }
    }

    pub fn bytes(self) -> usize {
        match self {
            Kind::U8 => 1,
            Kind::U16 | Kind::I16 => 2,
            Kind::F32 => 4,
        }
    }

    /// The scalar type a file of this kind states.
    pub fn scalar_type(self) -> ScalarType {
        match self {
            Kind::U8 => ScalarType::U8,
            Kind::U16 => ScalarType::U16,
            Kind::I16 => ScalarType::I16,
            Kind::F32 => ScalarType::F32,
        }
    }
}

/// The voxels one block is made from: the whole volume in memory, or a brick read for it.
pub enum BlockVoxels<'a> {
    Whole(&'a Volume),
    Brick(Brick),
}

impl Voxels for BlockVoxels<'_> {
    fn dims(&self) -> [usize; 3] {
        match self {
            BlockVoxels::Whole(v) => Voxels::dims(*v),
            BlockVoxels::Brick(b) => b.dims(),
        }
    }

    #[inline]
    fn at(&self, p: [usize; 3]) -> f32 {
        match self {
            BlockVoxels::Whole(v) => v.at(p),
            BlockVoxels::Brick(b) => b.at(p),
        }
    }
}

/// What every source of voxels states about itself.
pub trait Shape: Sync {
    fn label(&self) -> &str;
    /// Dims (x, y, z) at full resolution.
    fn dims(&self) -> [usize; 3];
    fn spacing(&self) -> [f64; 3];
    fn kind(&self) -> Kind;

    /// World extent: dims × spacing, as `Volume::extent`.
    fn extent(&self) -> [f64; 3] {
        let (d, s) = (self.dims(), self.spacing());
        [0, 1, 2].map(|a| d[a] as f64 * s[a])
    }
}

impl Shape for Volume {
    fn label(&self) -> &str {
        Volume::label(self)
    }
    fn dims(&self) -> [usize; 3] {
        Volume::dims(self)
    }
    fn spacing(&self) -> [f64; 3] {
        Volume::spacing(self)
    }
    fn kind(&self) -> Kind {
        Kind::of(self.data())
    }
}

impl Shape for Synthetic {
    fn label(&self) -> &str {
        &self.label
    }
    fn dims(&self) -> [usize; 3] {
        [self.n; 3]
    }
    fn spacing(&self) -> [f64; 3] {
        [1.0; 3]
    }
    fn kind(&self) -> Kind {
        Kind::U8
    }
}

/// What the renderer reads a volume through.
pub trait VolumeSource: Shape {
    /// The data's [min, max].
    fn value_range(&self) -> (f64, f64);
    /// The whole volume, when it is in memory (2^{2N} tiles and the histogram need it).
    fn in_memory(&self) -> Option<&Volume>;
    /// What the planner needs per block of `grid` (see `Analysis::new`).
    fn analysis(&self, grid: &BlockGrid, decimate: bool) -> Result<Analysis, VolumeError>;
    /// The voxels block `b` of `grid` needs at a step of 2^`shift` voxels: its closed sample
    /// range, and one voxel more around it at full resolution when `gradients` are made.
    fn block_voxels(
        &self,
        grid: &BlockGrid,
        b: BlockIndex,
        shift: u32,
        gradients: bool,
    ) -> Result<BlockVoxels<'_>, VolumeError>;
    /// The share of voxels in each of `bins` bins over the value range (a store's from its
    /// coarsest level).
    fn histogram(&self, bins: usize) -> Result<Vec<f64>, VolumeError>;
    /// What the host cache holds and has done, for sources that read through one.
    fn cache_report(&self) -> Option<cache::CacheReport> {
        None
    }
    /// Starts reading, on a thread of its own, what `block_voxels` will be asked for next:
    /// `blocks` (block, shift), most urgent first, replacing any earlier request. Sources in
    /// memory have nothing to read.
    fn prefetch(&self, _grid: &BlockGrid, _blocks: &[(BlockIndex, u32)], _gradients: bool) {}
    /// Whether `block_voxels` for these arguments would return without waiting on a store (a
    /// source in memory always would): what the viewer raises, so that a stalled store never
    /// holds a frame.
    fn block_ready(
        &self,
        _grid: &BlockGrid,
        _b: BlockIndex,
        _shift: u32,
        _gradients: bool,
    ) -> bool {
        true
    }
    /// What a remote source is waiting for, when its reads are slow to come: for the viewer.
    fn waiting_for(&self) -> Option<String> {
        None
    }
    /// The block side this source's stored statistics suit best, where it has any (a store);
    /// `None` leaves the choice to the caller.
    fn preferred_block_size(&self) -> Option<usize> {
        None
    }
    /// (the time point held, how many the file holds), for one time point of a series.
    fn time_points(&self) -> Option<(usize, usize)> {
        None
    }
    /// Where the voxels came from and what of the file was selected (a saved scene names the
    /// same), for sources read from one file whole.
    fn source_provenance(&self) -> Option<&Provenance> {
        None
    }
    /// How many channels are drawn together (one, or up to `scene::MAX_CHANNELS`).
    fn channel_count(&self) -> usize {
        1
    }
    /// Each channel's data range where several are drawn together; empty for one.
    fn channel_ranges(&self) -> Vec<(f64, f64)> {
        Vec::new()
    }
    /// `block_voxels` of channel `channel` (0 for a source of one).
    fn channel_block_voxels(
        &self,
        channel: usize,
        grid: &BlockGrid,
        b: BlockIndex,
        shift: u32,
        gradients: bool,
    ) -> Result<BlockVoxels<'_>, VolumeError> {
        debug_assert_eq!(channel, 0, "a source of one channel");
        self.block_voxels(grid, b, shift, gradients)
    }
    /// Whether blocks are read from a store as they are needed (and so drawn progressively),
    /// rather than all held in memory.
    fn streamed(&self) -> bool {
        self.in_memory().is_none()
    }
}

impl<T: VolumeSource + ?Sized> crate::scene::Bounds for T {
    fn extent(&self) -> [f64; 3] {
        Shape::extent(self)
    }
    fn value_range(&self) -> (f64, f64) {
        VolumeSource::value_range(self)
    }
    fn channel_ranges(&self) -> Vec<(f64, f64)> {
        VolumeSource::channel_ranges(self)
    }
}

impl VolumeSource for Volume {
    fn value_range(&self) -> (f64, f64) {
        Volume::value_range(self)
    }
    fn in_memory(&self) -> Option<&Volume> {
        Some(self)
    }
    fn time_points(&self) -> Option<(usize, usize)> {
        self.provenance().frames
    }
    fn source_provenance(&self) -> Option<&Provenance> {
        Some(self.provenance())
    }
    fn analysis(&self, grid: &BlockGrid, decimate: bool) -> Result<Analysis, VolumeError> {
        Ok(Analysis::new(self, grid, decimate))
    }
    fn histogram(&self, bins: usize) -> Result<Vec<f64>, VolumeError> {
        Ok(Volume::histogram(self, bins))
    }
    fn block_voxels(
        &self,
        _: &BlockGrid,
        _: BlockIndex,
        _: u32,
        _: bool,
    ) -> Result<BlockVoxels<'_>, VolumeError> {
        Ok(BlockVoxels::Whole(self))
    }
}

/// Whether `spec` names a remote store: `http://`, `https://`, or object storage (`s3://`,
/// `gs://`, `az://`).
pub fn is_remote(spec: &str) -> bool {
    spec.starts_with("http://") || spec.starts_with("https://") || object::is_object_url(spec)
}

/// The region of the full lattice block `b` reads, [lo, hi] inclusive per axis.
pub fn block_region(grid: &BlockGrid, b: BlockIndex, border: usize) -> ([usize; 3], [usize; 3]) {
    let (o, c, d) = (grid.origin(b), grid.cells(b), grid.dims());
    let lo = std::array::from_fn(|a| o[a].saturating_sub(border));
    let hi = std::array::from_fn(|a| (o[a] + c[a] + border).min(d[a] - 1));
    (lo, hi)
}

/// What `write` reads: a volume one z plane at a time.
pub trait PlaneSource: Shape {
    /// Plane `z` at every 2^`shift`-th x and y (and the last), `level_dims` a side, x fastest.
    fn plane(&self, z: usize, shift: u32) -> Result<VoxelData, VolumeError>;
}

/// Indices of the full lattice that level `shift` of an axis of `n` keeps.
fn lattice(n: usize, shift: u32) -> impl Iterator<Item = usize> {
    let count = level_dims([n, 1, 1], shift)[0];
    (0..count).map(move |i| (i << shift).min(n - 1))
}

impl PlaneSource for Volume {
    fn plane(&self, z: usize, shift: u32) -> Result<VoxelData, VolumeError> {
        let [nx, ny, _] = Volume::dims(self);
        let points: Vec<usize> = lattice(ny, shift)
            .flat_map(|y| lattice(nx, shift).map(move |x| self.index(x, y, z)))
            .collect();
        Ok(match self.data() {
            VoxelData::U8(v) => VoxelData::U8(points.iter().map(|&i| v[i]).collect()),
            VoxelData::U16(v) => VoxelData::U16(points.iter().map(|&i| v[i]).collect()),
            VoxelData::I16(v) => VoxelData::I16(points.iter().map(|&i| v[i]).collect()),
            VoxelData::F32(v) => VoxelData::F32(points.iter().map(|&i| v[i]).collect()),
        })
    }
}

impl PlaneSource for Synthetic {
    fn plane(&self, z: usize, shift: u32) -> Result<VoxelData, VolumeError> {
        use rayon::prelude::*;
        let xs: Vec<usize> = lattice(self.n, shift).collect();
        let ys: Vec<usize> = lattice(self.n, shift).collect();
        let mut out = vec![0u8; xs.len() * ys.len()];
        out.par_chunks_mut(xs.len()).zip(&ys).for_each(|(row, &y)| {
            for (v, &x) in row.iter_mut().zip(&xs) {
                *v = self.value(x, y, z);
            }
        });
        Ok(VoxelData::U8(out.into()))
    }
}
