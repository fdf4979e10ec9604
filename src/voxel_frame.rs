//! The one map between world points, voxel indices and block texels of the scene contract:
//! voxel i of axis a has its centre at (i + ½)·s_a − E_a/2, and texel j of a block image at
//! voxel index origin + j·step. Pure CPU; the renderer's geometry uses it wherever it converts.
//! (The reference ray caster keeps its own formula on purpose: it must not share code with the
//! GPU path.)

use crate::blocking::{BlockGrid, BlockIndex};
use glam::DVec3;

/// The volume's voxel grid placed in world space: centred at the origin, extent dims × spacing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelFrame {
    pub dims: [usize; 3],
    pub spacing: [f64; 3],
    pub extent: [f64; 3],
}

impl VoxelFrame {
    pub fn new(dims: [usize; 3], spacing: [f64; 3]) -> VoxelFrame {
        VoxelFrame {
            dims,
            spacing,
            extent: std::array::from_fn(|a| dims[a] as f64 * spacing[a]),
        }
    }

    /// The smallest spacing: the unit of `step_voxels` and of eq. 4's opacity.
    pub fn min_spacing(&self) -> f64 {
        self.spacing.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// The voxel centre nearest the box centre (the box centre itself where every side has an
    /// odd number of voxels; half a spacing off it along each even side, towards +). Planes
    /// through it pass through voxel centres wherever they are perpendicular to an axis and
    /// their spacing divides that axis's: where trilinear interpolation along the ray is linear
    /// between samples, which is what pre-integration assumes.
    pub fn central_voxel(&self) -> DVec3 {
        DVec3::from(std::array::from_fn(|a| {
            self.world(a, (self.dims[a] / 2) as f64)
        }))
    }

    /// The world coordinate along axis `a` of (fractional) voxel index `index`.
    pub fn world(&self, a: usize, index: f64) -> f64 {
        (index + 0.5) * self.spacing[a] - self.extent[a] / 2.0
    }

    /// The (fractional) voxel index along axis `a` of world coordinate `x`.
    pub fn index(&self, a: usize, x: f64) -> f64 {
        (x + self.extent[a] / 2.0) / self.spacing[a] - 0.5
    }

    /// The voxel index of world point `p` on every axis.
    pub fn index_of(&self, p: DVec3) -> [f64; 3] {
        std::array::from_fn(|a| self.index(a, p[a]))
    }

    /// The world box of block `b`: from voxel centre to voxel centre, except that blocks on the
    /// volume's faces reach the box's faces (the outer half voxel, sampled clamp-to-edge).
    pub fn block_box(&self, grid: &BlockGrid, b: BlockIndex) -> (DVec3, DVec3) {
        self.cells_box(grid, b, [0; 3], grid.cells(b))
    }

    /// The world box of block `b`'s cells [from, to) (block-relative voxels), with the same
    /// rule at the volume's faces. Boxes that share a face compute it from the same voxel
    /// index, so their faces are equal to the bit.
    pub fn cells_box(
        &self,
        grid: &BlockGrid,
        b: BlockIndex,
        from: [usize; 3],
        to: [usize; 3],
    ) -> (DVec3, DVec3) {
        let (o, c, counts) = (grid.origin(b), grid.cells(b), grid.counts());
        let lo = std::array::from_fn(|a| {
            if from[a] == 0 && b[a] == 0 {
                -self.extent[a] / 2.0
            } else {
                self.world(a, (o[a] + from[a]) as f64)
            }
        });
        let hi = std::array::from_fn(|a| {
            if to[a] == c[a] && b[a] + 1 == counts[a] {
                self.extent[a] / 2.0
            } else {
                self.world(a, (o[a] + to[a]) as f64)
            }
        });
        (DVec3::from(lo), DVec3::from(hi))
    }
}

/// Where a block image's texels sit: texel j at voxel index `origin + j·step`, `extent` texels
/// along each axis; texture coordinates are normalised over the extent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TexelFrame {
    pub origin: [f64; 3],
    pub step: f64,
    pub extent: [f64; 3],
}

impl TexelFrame {
    /// The block's texels at `level` (grid step 2^(top − level)).
    pub fn of_block(grid: &BlockGrid, b: BlockIndex, level: u32) -> TexelFrame {
        TexelFrame {
            origin: grid.origin(b).map(|o| o as f64),
            step: grid.step(level) as f64,
            extent: grid.extent(b, level).map(|e| e as f64),
        }
    }

    /// The (fractional) texel index along axis `a` of voxel index `index`.
    pub fn texel(&self, a: usize, index: f64) -> f64 {
        (index - self.origin[a]) / self.step
    }

    /// The normalised texture coordinate along axis `a` of texel index `texel`.
    pub fn coordinate(&self, a: usize, texel: f64) -> f64 {
        (texel + 0.5) / self.extent[a]
    }

    /// World to texture coordinates as one affine map per axis, tex = world · scale + offset
    /// (what a shader applies to a point of the pixel's ray).
    pub fn world_to_texture(&self, voxels: &VoxelFrame) -> ([f64; 3], [f64; 3]) {
        let (s, e) = (voxels.spacing, voxels.extent);
        let scale = std::array::from_fn(|a| 1.0 / (s[a] * self.step * self.extent[a]));
        let offset = std::array::from_fn(|a| {
            ((e[a] / 2.0 / s[a] - 0.5 - self.origin[a]) / self.step + 0.5) / self.extent[a]
        });
        (scale, offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_central_voxel_is_the_box_centre_or_half_a_spacing_off_it() {
        let f = VoxelFrame::new([5, 4, 1], [1.0, 0.5, 2.0]);
        assert_eq!(f.central_voxel(), DVec3::new(0.0, 0.25, 0.0));
        // It is a voxel centre: its index is whole.
        for a in 0..3 {
            let i = f.index(a, f.central_voxel()[a]);
            assert_eq!(i, i.round());
        }
    }

    #[test]
    fn voxel_centres_and_indices_are_inverse() {
        let f = VoxelFrame::new([4, 5, 6], [1.0, 0.5, 2.0]);
        assert_eq!(f.extent, [4.0, 2.5, 12.0]);
        assert_eq!(f.world(0, 0.0), -1.5);
        assert_eq!(f.world(2, 5.0), 5.0);
        for (a, i) in [(0, 1.25), (1, 3.0), (2, 4.5)] {
            assert!((f.index(a, f.world(a, i)) - i).abs() < 1e-12);
        }
        assert_eq!(f.min_spacing(), 0.5);
    }

    #[test]
    fn block_boxes_tile_the_volume_and_reach_its_faces() {
        let f = VoxelFrame::new([20, 9, 8], [1.0, 2.0, 0.5]);
        let grid = BlockGrid::new(f.dims, 3);
        let mut volume = 0.0;
        for id in 0..grid.len() {
            let (lo, hi) = f.block_box(&grid, grid.index(id));
            volume += (hi - lo).element_product();
            // Neighbours share the face exactly.
            let b = grid.index(id);
            if b[0] + 1 < grid.counts()[0] {
                let (next_lo, _) = f.block_box(&grid, [b[0] + 1, b[1], b[2]]);
                assert_eq!(next_lo.x, hi.x);
            }
        }
        let whole: f64 = f.extent.iter().product();
        assert!((volume - whole).abs() < 1e-9 * whole, "{volume} vs {whole}");
        let (lo, _) = f.block_box(&grid, [0, 0, 0]);
        assert_eq!(lo, -DVec3::from(f.extent) / 2.0);
    }

    #[test]
    fn the_affine_texture_map_agrees_with_the_stepwise_one() {
        let f = VoxelFrame::new([40, 40, 40], [1.0, 1.0, 3.0]);
        let grid = BlockGrid::new(f.dims, 4);
        let b = [1, 2, 0];
        let t = TexelFrame::of_block(&grid, b, 2);
        let (scale, offset) = t.world_to_texture(&f);
        for x in [-3.0, 0.25, 7.5] {
            for a in 0..3 {
                let stepwise = t.coordinate(a, t.texel(a, f.index(a, x)));
                assert!((x * scale[a] + offset[a] - stepwise).abs() < 1e-12);
            }
        }
    }
}
