//! Which blocks lie behind enough opaque material, seen from the eye, to be hidden: the
//! streaming priority raises blocks that can show first. A block's opacity here is the least
//! the TF gives any value in its range (so every sample inside is at least that opaque), and a
//! ray from the block's centre to the eye adds up the optical depth of the blocks it crosses.
//! It is a priority heuristic, never a reason to leave a block out. Pure CPU.

use crate::blocking::BlockGrid;
use crate::scene::{Blend, View};
use crate::transfer::optical_depth;
use crate::voxel_frame::VoxelFrame;
use glam::DVec3;
use rayon::prelude::*;

/// Optical depth (log2 units, as the LUT's) past which a block counts as hidden: what shows
/// through is under 1/256, below one step of an 8-bit channel.
pub const HIDDEN_DEPTH: f64 = 8.0;

/// Per block, the least optical depth per smallest spacing of any point inside it that is
/// drawn: 0 for blocks the crop box or the clip plane cuts (part of them is not drawn, so
/// they hide nothing for sure), for every block under MIP and MinIP (nothing hides there), and
/// for every block of several channels drawn together (`view.tf` is not what draws them, and
/// `ranges` are not per channel: nothing is counted as hiding rather than guessed).
pub fn densities(
    grid: &BlockGrid,
    ranges: &[(f32, f32)],
    view: &View,
    voxels: &VoxelFrame,
) -> Vec<f64> {
    if view.blend != Blend::Composite || !view.channels.is_empty() {
        return vec![0.0; grid.len()];
    }
    let (lo, hi) = view.range;
    let to_v = |x: f32| ((x as f64 - lo) / (hi - lo)).clamp(0.0, 1.0);
    (0..grid.len())
        .map(|id| {
            let (b_lo, b_hi) = voxels.block_box(grid, grid.index(id));
            let inside_crop = view
                .clip_box
                .is_none_or(|(c_lo, c_hi)| b_lo.cmpge(c_lo).all() && b_hi.cmple(c_hi).all());
            let kept_by_plane = view.clip_plane.is_none_or(|[nx, ny, nz, d]| {
                let n = DVec3::new(nx, ny, nz);
                // The corner furthest against n is kept: so is the whole box.
                let corner = DVec3::select(n.cmpge(DVec3::ZERO), b_lo, b_hi);
                n.dot(corner) >= d
            });
            if !(inside_crop && kept_by_plane) {
                return 0.0;
            }
            let (a, b) = ranges[id];
            optical_depth(view.tf.min_alpha(to_v(a), to_v(b)))
        })
        .collect()
}

/// For each block of `ids`, whether the blocks between its centre and `eye` add up to
/// `HIDDEN_DEPTH` (the block itself does not count).
pub fn hidden(
    grid: &BlockGrid,
    voxels: &VoxelFrame,
    density: &[f64],
    eye: DVec3,
    ids: &[usize],
) -> Vec<bool> {
    let counts = grid.counts();
    // Block boundaries along each axis, as the block boxes have them (faces reach the extent).
    let edges: [Vec<f64>; 3] = std::array::from_fn(|a| {
        let mut e: Vec<f64> = (0..counts[a])
            .map(|i| {
                let mut b = [0; 3];
                b[a] = i;
                voxels.block_box(grid, b).0[a]
            })
            .collect();
        e.push(voxels.extent[a] / 2.0);
        e
    });
    let unit = voxels.min_spacing();
    ids.par_iter()
        .map(|&id| {
            let b = grid.index(id);
            let (lo, hi) = voxels.block_box(grid, b);
            depth_to_eye(grid, &edges, density, b, (lo + hi) * 0.5, eye, unit) >= HIDDEN_DEPTH
        })
        .collect()
}

/// The optical depth from `start` (inside block `b`, which does not count) to `eye` or out of
/// the volume, stopping once it reaches `HIDDEN_DEPTH`: a walk over the blocks the segment
/// crosses (Amanatides & Woo).
fn depth_to_eye(
    grid: &BlockGrid,
    edges: &[Vec<f64>; 3],
    density: &[f64],
    b: [usize; 3],
    start: DVec3,
    eye: DVec3,
    unit: f64,
) -> f64 {
    let length = (eye - start).length();
    if length <= 0.0 {
        return 0.0;
    }
    let dir = (eye - start) / length;
    let mut cell = b.map(|i| i as i64);
    let counts = grid.counts().map(|c| c as i64);
    // Distance along the ray to the next boundary on each axis.
    let next = |cell: [i64; 3], a: usize| -> f64 {
        if dir[a] > 0.0 {
            (edges[a][cell[a] as usize + 1] - start[a]) / dir[a]
        } else if dir[a] < 0.0 {
            (edges[a][cell[a] as usize] - start[a]) / dir[a]
        } else {
            f64::INFINITY
        }
    };
    let (mut t, mut depth) = (0.0, 0.0);
    loop {
        let (a, t_exit) = (0..3)
            .map(|a| (a, next(cell, a)))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .expect("three axes");
        let t_end = t_exit.min(length);
        if cell != b.map(|i| i as i64) {
            depth += density[grid.id(cell.map(|i| i as usize))] * (t_end - t).max(0.0) / unit;
        }
        if depth >= HIDDEN_DEPTH || t_exit >= length {
            return depth;
        }
        t = t_exit;
        cell[a] += if dir[a] > 0.0 { 1 } else { -1 };
        if cell[a] < 0 || cell[a] >= counts[a] {
            return depth;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::TransferFunction;

    /// 128³ voxels in 32³ blocks (4³ of them); blocks with z index 3 (the slab nearest an eye
    /// on +z) hold values the TF makes opaque, the rest values it makes faint.
    fn scene(tf_alpha: f64) -> (BlockGrid, VoxelFrame, Vec<(f32, f32)>, View) {
        let grid = BlockGrid::new([129, 129, 129], 5);
        let voxels = VoxelFrame::new([129, 129, 129], [1.0; 3]);
        let ranges = (0..grid.len())
            .map(|id| {
                if grid.index(id)[2] == 3 {
                    (0.9, 1.0)
                } else {
                    (0.1, 0.2)
                }
            })
            .collect();
        let tf = TransferFunction::new(vec![
            [0.0, 1.0, 1.0, 1.0, 0.01],
            [0.5, 1.0, 1.0, 1.0, 0.01],
            [0.9, 1.0, 1.0, 1.0, tf_alpha],
            [1.0, 1.0, 1.0, 1.0, tf_alpha],
        ])
        .unwrap();
        let view = View {
            camera: crate::camera::Camera {
                eye: DVec3::new(0.0, 0.0, 400.0),
                target: DVec3::ZERO,
                up: DVec3::Y,
                fov_y_deg: 30.0,
                width: 64,
                height: 64,
                shift_px: [0.0; 2],
            },
            range: (0.0, 1.0),
            tf,
            background: [0.0; 3],
            step_voxels: 1.0,
            inter: Default::default(),
            shading: Default::default(),
            blend: Blend::Composite,
            clip_box: None,
            clip_plane: None,
            channels: Vec::new(),
        };
        (grid, voxels, ranges, view)
    }

    fn hidden_blocks(view: &View) -> Vec<[usize; 3]> {
        let (grid, voxels, ranges, _) = scene(0.5);
        let density = densities(&grid, &ranges, view, &voxels);
        let ids: Vec<usize> = (0..grid.len()).collect();
        let hidden = hidden(&grid, &voxels, &density, view.camera.eye, &ids);
        ids.iter()
            .filter(|&&id| hidden[id])
            .map(|&id| grid.index(id))
            .collect()
    }

    #[test]
    fn an_opaque_slab_hides_what_lies_behind_it_and_nothing_else() {
        let (_, _, _, view) = scene(0.5);
        let hidden = hidden_blocks(&view);
        // Everything behind the slab (z < 3), nothing in it.
        assert_eq!(hidden.len(), 48, "{hidden:?}");
        assert!(hidden.iter().all(|b| b[2] < 3));
        // Seen from the other side the slab is last: only faint blocks lie before anything.
        let mut back = view.clone();
        back.camera.eye = DVec3::new(0.0, 0.0, -400.0);
        assert!(hidden_blocks(&back).is_empty());
    }

    #[test]
    fn a_faint_slab_mip_a_clip_that_cuts_the_slab_or_channels_hide_nothing() {
        let (grid, voxels, ranges, view) = scene(0.02);
        let density = densities(&grid, &ranges, &view, &voxels);
        let ids: Vec<usize> = (0..grid.len()).collect();
        assert!(!hidden(&grid, &voxels, &density, view.camera.eye, &ids).contains(&true));
        let (_, _, _, view) = scene(0.5);
        for changed in [
            View {
                blend: Blend::Max,
                ..view.clone()
            },
            View {
                clip_plane: Some([0.0, 0.0, -1.0, -40.0]),
                ..view.clone()
            },
            View {
                clip_box: Some((DVec3::splat(-64.0), DVec3::new(64.0, 64.0, 50.0))),
                ..view.clone()
            },
            // Several channels: the slab's opacity is not view.tf's.
            View {
                channels: vec![
                    crate::transfer::ChannelView {
                        tf: view.tf.clone(),
                        range: (0.0, 1.0),
                        colour: [1.0; 3],
                        visible: true,
                    };
                    2
                ],
                ..view.clone()
            },
        ] {
            assert!(hidden_blocks(&changed).is_empty());
        }
    }
}
