//! The blocking module's tests: ownership, lossless levels, eq. 9–10 against a direct
//! evaluation, shared faces across levels, the plan and its minimum, occupancy.
use super::plan::original;
use super::*;
use crate::volume::{ScalarType, VoxelData};
use proptest::prelude::*;

#[test]
fn block_ids_and_indices_are_inverse() {
    let grid = BlockGrid::new([70, 40, 20], 4);
    assert_eq!(grid.counts(), [5, 3, 2]);
    assert!(!grid.is_empty());
    for id in 0..grid.len() {
        assert_eq!(grid.id(grid.index(id)), id);
    }
    assert_eq!(grid.id([1, 2, 1]), 1 + 5 * (2 + 3));
}

fn volume_from(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> f32) -> Volume {
    let mut data = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                data.push(f(i, j, k));
            }
        }
    }
    Volume::new(
        "test",
        dims,
        [1.0; 3],
        VoxelData::F32(data.into()),
        ScalarType::F32,
    )
    .unwrap()
}

#[test]
fn occupied_cells_bound_the_visible_voxels_at_sub_box_granularity() {
    // One bright voxel at (13, 6, 20) in a 32³ block of zeros: only the sub-boxes whose closed
    // range holds it are visible.
    let volume = volume_from([33, 33, 33], |i, j, k| {
        if (i, j, k) == (13, 6, 20) {
            1.0
        } else {
            0.0
        }
    });
    let grid = BlockGrid::new(volume.dims(), 5);
    let sub = sub_ranges(&volume, &grid);
    assert_eq!(sub[0].counts, [8, 8, 8]);
    let tf = TransferFunction::preset("ramp").unwrap();
    let b = grid.index(0);
    let (from, to) = occupied_cells(&grid, b, &sub[0], &tf, (0.0, 1.0)).unwrap();
    // x = 13 lies inside sub-box 3 (cells 12..16); y = 6 in sub-box 1; z = 20 is on the
    // face between sub-boxes 4 and 5, which both hold it.
    assert_eq!((from, to), ([12, 4, 16], [16, 8, 24]));
    // The leap masks' sub-boxes: those two, each with its index and its own cells.
    let visible: Vec<_> = visible_sub_boxes(&grid, b, &sub[0], &tf, (0.0, 1.0)).collect();
    assert_eq!(
        visible,
        vec![
            ([3, 1, 4], [12, 4, 16], [16, 8, 20]),
            ([3, 1, 5], [12, 4, 20], [16, 8, 24])
        ]
    );
    // A TF that hides the bright value leaves nothing visible.
    let dark =
        TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0, 0.0], [1.0, 1.0, 1.0, 1.0, 0.0]]).unwrap();
    assert_eq!(occupied_cells(&grid, b, &sub[0], &dark, (0.0, 1.0)), None);
    assert_eq!(
        visible_sub_boxes(&grid, b, &sub[0], &dark, (0.0, 1.0)).count(),
        0
    );
}

/// Eq. 9–10 evaluated literally: every owned voxel reconstructed by the 8-corner formula.
fn direct_error(volume: &Volume, grid: &BlockGrid, b: BlockIndex, level: u32) -> f64 {
    let step = grid.step(level) as f64;
    let o = grid.origin(b);
    let owned = grid.owned(b);
    let mut sum = 0.0;
    for k in owned[2].clone() {
        for j in owned[1].clone() {
            for i in owned[0].clone() {
                let local = [i - o[0], j - o[1], k - o[2]].map(|x| x as f64 / step);
                let base = local.map(f64::floor);
                let t = [0, 1, 2].map(|a| local[a] - base[a]);
                let mut v = 0.0;
                for corner in 0..8 {
                    let mut w = 1.0;
                    let mut p = [0usize; 3];
                    for a in 0..3 {
                        let up = corner >> a & 1;
                        w *= if up == 1 { t[a] } else { 1.0 - t[a] };
                        p[a] = o[a] + ((base[a] as usize + up) as f64 * step) as usize;
                    }
                    v += w * original(volume, p) as f64;
                }
                let d = original(volume, [i, j, k]) as f64 - v;
                sum += d * d;
            }
        }
    }
    sum
}

#[test]
fn errors_match_a_direct_evaluation_of_eq_9_and_10() {
    let v = volume_from([21, 17, 13], |i, j, k| {
        ((i * 7 + j * 3) % 11) as f32 + (k as f32 * 0.3).sin() * 5.0
    });
    let grid = BlockGrid::new(v.dims(), 3);
    let errors = level_errors(&v, &grid);
    for (id, block_errors) in errors.iter().enumerate() {
        let b = grid.index(id);
        for level in 0..=3 {
            let direct = direct_error(&v, &grid, b, level);
            let fast = block_errors[level as usize];
            assert!(
                (direct - fast).abs() <= 1e-3 * direct.max(1.0),
                "block {b:?} level {level}: {fast} vs {direct}"
            );
        }
        assert_eq!(block_errors[3], 0.0);
    }
}

#[test]
fn linear_fields_reduce_losslessly() {
    let v = volume_from([33, 33, 33], |i, j, k| {
        i as f32 * 2.0 + j as f32 - k as f32 * 0.5
    });
    let grid = BlockGrid::new(v.dims(), 4);
    for e in level_errors(&v, &grid) {
        assert!(e.iter().all(|&r| r < 1e-6), "{e:?}");
    }
}

#[test]
fn plan_lowers_the_cheapest_blocks_and_reports_the_minimum() {
    let v = volume_from([33, 17, 17], |i, _, _| {
        if i <= 16 {
            3.0
        } else {
            ((i * 13) % 7) as f32
        }
    });
    let grid = BlockGrid::new(v.dims(), 4);
    let errors = level_errors(&v, &grid);
    let empty = vec![false; grid.len()];
    let bytes = |b: BlockIndex, l: u32| grid.extent(b, l).iter().product::<usize>() as u64;
    let full: u64 = (0..grid.len()).map(|id| bytes(grid.index(id), 4)).sum();
    let p = plan(&grid, &errors, &empty, full, FixedCosts::default(), &bytes).unwrap();
    // The constant half goes all the way down for free; the noisy half stays at full resolution.
    assert_eq!(p.levels[grid.id([0, 0, 0])], Some(0));
    assert_eq!(p.levels[grid.id([1, 0, 0])], Some(4));
    assert_eq!(p.error, 0.0);
    let err = plan(&grid, &errors, &empty, 10, FixedCosts::default(), &bytes).unwrap_err();
    assert_eq!(
        err.minimum,
        (0..grid.len())
            .map(|id| bytes(grid.index(id), 0))
            .sum::<u64>()
    );
    let squeezed = plan(
        &grid,
        &errors,
        &empty,
        full / 2,
        FixedCosts::default(),
        &bytes,
    )
    .unwrap();
    assert!(squeezed.total_bytes() <= full / 2);
    assert!(squeezed.error > 0.0);
}

#[test]
fn a_blocks_texels_made_together_are_each_texel_made_alone() {
    // Three levels side by side on a field that no lattice interpolates exactly, so that every
    // face texel's constraint changes it.
    let v = volume_from([25, 17, 9], |i, j, k| {
        ((i * 31 + j * 17 + k * 7) % 23) as f32
    });
    let grid = BlockGrid::new(v.dims(), 3);
    let levels = [3, 1, 2, 0, 2, 3].map(Some).to_vec();
    let plan = Plan {
        grid: grid.clone(),
        levels,
        block_bytes: 0,
        fixed: FixedCosts::default(),
        error: 0.0,
        per_level: vec![],
        empty: 0,
    };
    let mut constrained = 0;
    for id in 0..grid.len() {
        let b = grid.index(id);
        let e = grid.extent(b, plan.levels[id].unwrap());
        let together = block_texels(&v, &plan, b);
        for (i, t) in together.iter().enumerate() {
            let j = [i % e[0], i / e[0] % e[1], i / (e[0] * e[1])];
            let alone = texel(&v, &plan, b, j);
            assert_eq!(t.to_bits(), alone.to_bits(), "block {b:?} texel {j:?}");
            let step = grid.step(plan.levels[id].unwrap());
            let p: [usize; 3] = std::array::from_fn(|a| grid.origin(b)[a] + j[a] * step);
            constrained += usize::from(alone != original(&v, p));
        }
    }
    assert!(
        constrained > 0,
        "no texel was constrained: the test needs mixed levels"
    );
}

#[test]
fn shared_faces_agree_between_levels() {
    let v = volume_from([17, 9, 9], |i, j, k| {
        ((i * 31 + j * 17 + k * 7) % 23) as f32
    });
    let grid = BlockGrid::new(v.dims(), 3);
    let plan = Plan {
        grid: grid.clone(),
        levels: vec![Some(3), Some(1)],
        block_bytes: 0,
        fixed: FixedCosts::default(),
        error: 0.0,
        per_level: vec![],
        empty: 0,
    };
    let fine = block_texels(&v, &plan, [0, 0, 0]);
    let coarse = block_texels(&v, &plan, [1, 0, 0]);
    let fe = grid.extent([0, 0, 0], 3);
    let ce = grid.extent([1, 0, 0], 1);
    // The fine block's x = 8 face must be the bilinear interpolation of the coarse block's x = 0 face.
    for k in 0..9 {
        for j in 0..9 {
            let f = fine[(k * fe[1] + j) * fe[0] + 8];
            let (cj, ck) = (j as f32 / 4.0, k as f32 / 4.0);
            let (j0, k0) = (cj.floor() as usize, ck.floor() as usize);
            let (tj, tk) = (cj - j0 as f32, ck - k0 as f32);
            let at = |j: usize, k: usize| coarse[(k.min(2) * ce[1] + j.min(2)) * ce[0]];
            let c = (1.0 - tj) * (1.0 - tk) * at(j0, k0)
                + tj * (1.0 - tk) * at(j0 + 1, k0)
                + (1.0 - tj) * tk * at(j0, k0 + 1)
                + tj * tk * at(j0 + 1, k0 + 1);
            assert!((f - c).abs() < 1e-4, "face sample ({j}, {k}): {f} vs {c}");
        }
    }
}

#[test]
fn back_to_front_puts_the_eyes_block_last() {
    let grid = BlockGrid::new([65, 65, 65], 4);
    let mut ids: Vec<usize> = (0..grid.len()).collect();
    back_to_front(&grid, &mut ids, [-10.0, 40.0, 40.0]);
    let last = grid.index(*ids.last().unwrap());
    assert_eq!(last, [0, 2, 2]);
    assert_eq!(grid.index(ids[0])[0], 3);
}

proptest! {
    #[test]
    fn every_voxel_has_exactly_one_owner(nx in 1usize..70, ny in 1usize..40, nz in 1usize..40, log2 in 3u32..6) {
        let grid = BlockGrid::new([nx, ny, nz], log2);
        let mut owners = vec![0u8; nx * ny * nz];
        for id in 0..grid.len() {
            let r = grid.owned(grid.index(id));
            for k in r[2].clone() { for j in r[1].clone() { for i in r[0].clone() {
                owners[i + nx * (j + ny * k)] += 1;
                prop_assert_eq!(grid.owner([i, j, k]), grid.index(id));
            }}}
        }
        prop_assert!(owners.iter().all(|&c| c == 1));
        // Each block's samples at every level cover its owned range.
        for id in 0..grid.len() {
            let b = grid.index(id);
            for level in 0..=log2 {
                let (e, cells) = (grid.extent(b, level), grid.cells(b));
                for (extent, cells) in e.iter().zip(cells) {
                    prop_assert!((extent - 1) * grid.step(level) >= cells);
                }
            }
        }
    }
}

fn noise(i: usize, j: usize, k: usize) -> f32 {
    ((i * 31 + j * 17 + k * 7) % 23) as f32
}

#[test]
fn block_and_tile_ranges_are_the_closed_ranges_min_and_max() {
    let v = volume_from([13, 10, 7], noise);
    let grid = BlockGrid::new(v.dims(), 2);
    let ranges = block_ranges(&v, &grid);
    assert_eq!(ranges.len(), grid.len());
    for (id, &range) in ranges.iter().enumerate() {
        let b = grid.index(id);
        let (o, c) = (grid.origin(b), grid.cells(b));
        let mut expected = (f32::INFINITY, f32::NEG_INFINITY);
        for k in o[2]..=o[2] + c[2] {
            for j in o[1]..=o[1] + c[1] {
                for i in o[0]..=o[0] + c[0] {
                    let x = noise(i, j, k);
                    expected = (expected.0.min(x), expected.1.max(x));
                }
            }
        }
        assert_eq!(range, expected, "block {b:?}");
    }
    // Tiles of the z stack: their in-plane closed range on their layer and both neighbours.
    let tiles = TileSet::new(v.dims(), 2, 2);
    assert_eq!(tiles.len(), tiles.plane.len() * 7);
    let ranges = tile_ranges(&v, &tiles);
    for layer in [0usize, 3, 6] {
        let column = 1;
        let b = tiles.plane.index(column);
        let (o, c) = (tiles.plane.origin(b), tiles.plane.cells(b));
        let mut expected = (f32::INFINITY, f32::NEG_INFINITY);
        for k in layer.saturating_sub(1)..=(layer + 1).min(6) {
            for j in o[1]..=o[1] + c[1] {
                for i in o[0]..=o[0] + c[0] {
                    let x = noise(i, j, k);
                    expected = (expected.0.min(x), expected.1.max(x));
                }
            }
        }
        assert_eq!(
            ranges[tiles.id(column, layer)],
            expected,
            "tile {column} layer {layer}"
        );
    }
}

#[test]
fn tile_errors_vanish_exactly_where_the_bilinear_reconstruction_is_exact() {
    // In-plane linear: every level exact; noise: the coarser levels err, the full one does not.
    let linear = volume_from([9, 9, 3], |i, j, k| (2 * i + 3 * j + 40 * k) as f32);
    let noisy = volume_from([9, 9, 3], noise);
    let tiles = TileSet::new([9, 9, 3], 3, 2);
    for errors in tile_errors(&linear, &tiles) {
        assert!(errors.iter().all(|&e| e.abs() < 1e-6), "{errors:?}");
    }
    for errors in tile_errors(&noisy, &tiles) {
        assert_eq!(errors[3], 0.0, "{errors:?}");
        assert!(errors[0] > 0.0 && errors[1] > 0.0, "{errors:?}");
    }
    // Lossless 2^{2N} bytes: a linear slice keeps 2 × 2 texels, noise keeps all 9 × 9.
    let grid = BlockGrid::new([9, 9, 3], 3);
    assert_eq!(lossless_2n_bytes(&linear, &grid), 3 * 4 * 4);
    assert_eq!(lossless_2n_bytes(&noisy, &grid), 3 * 81 * 4);
}

#[test]
fn full_level_texels_are_the_voxels() {
    let v = volume_from([17, 9, 9], noise);
    let grid = BlockGrid::new(v.dims(), 3);
    let plan = Plan {
        grid: grid.clone(),
        levels: vec![Some(3), Some(3)],
        block_bytes: 0,
        fixed: FixedCosts::default(),
        error: 0.0,
        per_level: vec![],
        empty: 0,
    };
    for j in [[0, 0, 0], [3, 5, 8], [8, 8, 8]] {
        assert_eq!(texel(&v, &plan, [1, 0, 0], j), noise(8 + j[0], j[1], j[2]));
    }
    assert_eq!(plan.total_bytes(), FixedCosts::default().total());
}

#[test]
fn host_bytes_bounds_what_an_analysis_holds_for_each_voxel_type() {
    // u8-valued data packs its sub-box ranges as u8, fractional data as f32.
    let integral = volume_from([65, 33, 33], |i, j, k| ((i * 7 + j * 3 + k) % 256) as f32);
    let fractional = volume_from([65, 33, 33], |i, j, k| (i + j + k) as f32 * 0.37);
    for (volume, value_bytes) in [(&integral, 1), (&fractional, 4)] {
        for log2 in [3, 4, 5] {
            let grid = BlockGrid::new(volume.dims(), log2);
            let held = Analysis::new(volume, &grid, true).held_bytes();
            let bound = Analysis::host_bytes(&grid, value_bytes);
            let planning = grid.len() as u64 * PLANNING_BYTES_PER_BLOCK;
            assert!(held <= bound - planning, "{log2}: {held} > {bound}");
            // Tight where every block is whole (64 × 32 × 32 cells).
            assert!(held * 2 > bound - planning, "{log2}: {held} ≪ {bound}");
        }
    }
}
