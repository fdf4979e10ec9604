//! 2^{2N} blocking for object-aligned mode (`--blocking 2n`): every 2D slice of every stack is
//! cut into tiles that each have their own resolution. Tiles of one in-plane column at one level
//! share a 2D-array image; a slab between two stored slices samples both tiles' images (which may
//! differ in resolution) and mixes them (eq. 8). Planning, residency and per-frame geometry; the
//! CPU side lives in `blocking` (`TileSet`, `tile_errors`, `tile_ranges`, `tile_texel`).

use super::encoding::Encoding;
use super::images::{FixedImages, VERTEX_BYTES};
use super::plan::fixed_costs;
use super::upload::{upload_jobs, Destination};
use crate::blocking::{self, TileSet};
use crate::blocking::{Level, Plan};
use crate::draw::{DrawList, TileVertex, VERTICES_PER_QUAD};
use crate::error::Error;
use crate::residency::Category;
use crate::scene::View;
use crate::slicing;
use crate::vk::{Frame, Gpu, GpuError, GpuImage, ImageDesc};
use crate::volume::Volume;
use crate::voxel_frame::VoxelFrame;
use glam::DVec3;
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};
use std::sync::Arc;

/// A group the plan wants: the tiles of (axis, column) at `level` over these stored slices.
pub(super) struct WantedGroup {
    axis: usize,
    column: usize,
    level: u32,
    layers: Vec<usize>,
    signature: Vec<Level>,
}

/// One image: the tiles of (axis, column) at `level`, one array layer per stored slice.
pub(super) struct TileGroup {
    axis: usize,
    column: usize,
    level: u32,
    /// The stored slices (voxel index along the axis) of the array layers, in order.
    layers: Vec<usize>,
    /// What the texels depend on: the level of every in-plane neighbour at every layer.
    signature: Vec<Level>,
    /// Shared with the descriptor sets that name it.
    pub(super) image: Arc<GpuImage>,
}

/// The 2^{2N} state of a renderer.
pub(super) struct Tiles {
    pub(super) sets: [TileSet; 3],
    offsets: [usize; 3],
    errors: Vec<Vec<f64>>,
    ranges: Vec<(f32, f32)>,
    pub(super) levels: Vec<Level>,
    pub(super) groups: Vec<TileGroup>,
    /// (axis, column, layer) → (group, array layer).
    slot: HashMap<(usize, usize, usize), (usize, u32)>,
    /// Descriptor set index → (group of the nearer-index slice, group of the next).
    pub(super) pairs: Vec<(usize, usize)>,
    pair_index: HashMap<(usize, usize), usize>,
    costs: HashMap<[usize; 2], u64>,
    /// What the plan counted besides the tiles.
    pub(super) fixed_bytes: u64,
}

impl Tiles {
    /// Eq. 10's 2D analog and the min/max of every tile of the three stacks.
    /// With `decimate` false every resident tile stays at full resolution.
    pub(super) fn analyse(volume: &Volume, log2: u32, decimate: bool) -> Tiles {
        let sets = [0, 1, 2].map(|axis| TileSet::new(volume.dims(), log2, axis));
        let mut offsets = [0usize; 3];
        let mut errors = Vec::new();
        let mut ranges = Vec::new();
        for (axis, set) in sets.iter().enumerate() {
            offsets[axis] = errors.len();
            if decimate {
                errors.extend(blocking::tile_errors(volume, set));
            } else {
                let mut full = vec![f64::INFINITY; log2 as usize + 1];
                full[log2 as usize] = 0.0;
                errors.extend(std::iter::repeat_n(full, set.len()));
            }
            ranges.extend(blocking::tile_ranges(volume, set));
        }
        Tiles {
            sets,
            offsets,
            errors,
            ranges,
            levels: Vec::new(),
            groups: Vec::new(),
            slot: HashMap::new(),
            pairs: Vec::new(),
            pair_index: HashMap::new(),
            costs: HashMap::new(),
            fixed_bytes: 0,
        }
    }

    fn unit(&self, axis: usize, column: usize, layer: usize) -> usize {
        self.offsets[axis] + self.sets[axis].id(column, layer)
    }

    fn unit_parts(&self, unit: usize) -> (usize, usize, usize) {
        let axis = (0..3)
            .rev()
            .find(|&a| unit >= self.offsets[a])
            .expect("offset 0 is axis 0");
        let local = unit - self.offsets[axis];
        let columns = self.sets[axis].plane.len();
        (axis, local % columns, local / columns)
    }

    pub(super) fn top(&self) -> u32 {
        self.sets[0].plane.log2()
    }

    /// The most vertices a frame can need, capped as for blocks.
    pub(super) fn vertex_capacity(&self, max_bytes: u64) -> u64 {
        let per_column: Vec<u64> = (0..3)
            .flat_map(|axis| {
                let quads =
                    (self.sets[axis].layers as u64 - 1) * slicing::MAX_SUBDIVISION as u64 + 2;
                std::iter::repeat_n(quads * VERTICES_PER_QUAD, self.sets[axis].plane.len())
            })
            .collect();
        let largest = per_column
            .iter()
            .copied()
            .max()
            .unwrap_or(VERTICES_PER_QUAD);
        let biggest_axis = (0..3)
            .map(|axis| {
                self.sets[axis].plane.len() as u64
                    * ((self.sets[axis].layers as u64 - 1) * slicing::MAX_SUBDIVISION as u64 + 2)
            })
            .max()
            .unwrap_or(1)
            * VERTICES_PER_QUAD;
        biggest_axis.min(max_bytes / VERTEX_BYTES).max(largest)
    }

    /// Plans every tile's level under the GPU's budget, counting the group images as the device
    /// charges them.
    pub(super) fn plan(
        &mut self,
        gpu: &Arc<Gpu>,
        view: &View,
        encoding: &Encoding,
        images: &FixedImages,
        max_geometry: u64,
        budget: u64,
    ) -> Result<(), Error> {
        // What the viewer's controls hold is not the tiles' to plan.
        let budget = budget.saturating_sub(super::plan::held_by_controls(gpu));
        let empty = blocking::empty_blocks(&self.ranges, &view.tf, view.range);
        let top = self.top();
        let mut largest_layer = 0u64;
        for axis in 0..3 {
            for column in 0..self.sets[axis].plane.len() {
                for level in 0..=top {
                    let [w, h] = self.sets[axis].extent(column, level);
                    if let std::collections::hash_map::Entry::Vacant(slot) =
                        self.costs.entry([w, h])
                    {
                        let desc = ImageDesc::new_2d_array(
                            encoding.format,
                            [w as u32, h as u32],
                            1,
                            Category::Stacks,
                            "cost probe",
                        );
                        slot.insert(gpu.image_bytes(&desc)?);
                    }
                    largest_layer = largest_layer.max((w * h * encoding.bytes_per_voxel) as u64);
                }
            }
        }
        let fixed = fixed_costs(
            gpu,
            images,
            self.vertex_capacity(max_geometry),
            largest_layer,
            false,
        )?;
        let bytes_of = |unit: usize, level: u32| {
            let (axis, column, _) = self.unit_parts(unit);
            self.costs[&self.sets[axis].extent(column, level)]
        };
        // A group image can cost a little more than its layers one by one (alignment): plan
        // again with the overshoot taken off until the real images fit.
        let mut target = budget;
        for _ in 0..8 {
            let planned = blocking::plan_units(
                self.errors.len(),
                top,
                &self.errors,
                &empty,
                target,
                fixed.total(),
                &bytes_of,
            );
            let (levels, _) = planned.map_err(|e| Error::BudgetTooSmall {
                budget,
                minimum: e.minimum + budget.saturating_sub(target),
                detail: "2^{2N} tiles at their coarsest, plus target, LUT, geometry and staging"
                    .into(),
            })?;
            let real = self.group_bytes(gpu, encoding, &levels)?;
            if real + fixed.total() <= budget {
                self.levels = levels;
                self.fixed_bytes = fixed.total();
                return Ok(());
            }
            target = target.saturating_sub(real + fixed.total() - budget + 4096);
        }
        Err(Error::BudgetTooSmall {
            budget,
            minimum: budget + 1,
            detail: "the tile images did not converge under the budget".into(),
        })
    }

    /// The groups `levels` make: (axis, column, level) → its stored slices.
    fn grouping(&self, levels: &[Level]) -> Vec<(usize, usize, u32, Vec<usize>)> {
        let mut map: HashMap<(usize, usize, u32), Vec<usize>> = HashMap::new();
        for (unit, level) in levels.iter().enumerate() {
            if let Some(level) = level {
                let (axis, column, layer) = self.unit_parts(unit);
                map.entry((axis, column, *level)).or_default().push(layer);
            }
        }
        let mut groups: Vec<(usize, usize, u32, Vec<usize>)> = map
            .into_iter()
            .map(|((a, c, l), mut layers)| {
                layers.sort_unstable();
                (a, c, l, layers)
            })
            .collect();
        groups.sort_by_key(|g| (g.0, g.1, g.2));
        groups
    }

    fn group_bytes(&self, gpu: &Gpu, encoding: &Encoding, levels: &[Level]) -> Result<u64, Error> {
        let mut total = 0;
        for (axis, column, level, layers) in self.grouping(levels) {
            let [w, h] = self.sets[axis].extent(column, level);
            let desc = ImageDesc::new_2d_array(
                encoding.format,
                [w as u32, h as u32],
                layers.len() as u32,
                Category::Stacks,
                "cost probe",
            );
            total += gpu.image_bytes(&desc)?;
        }
        Ok(total)
    }

    fn signature(&self, axis: usize, column: usize, layers: &[usize]) -> Vec<Level> {
        let plane = &self.sets[axis].plane;
        let b = plane.index(column);
        let counts = plane.counts();
        let mut out = Vec::new();
        for &layer in layers {
            for dv in -1i64..=1 {
                for du in -1i64..=1 {
                    let (nu, nv) = (b[0] as i64 + du, b[1] as i64 + dv);
                    let inside =
                        nu >= 0 && nv >= 0 && nu < counts[0] as i64 && nv < counts[1] as i64;
                    out.push(if inside {
                        self.levels[self.unit(axis, plane.id([nu as usize, nv as usize, 0]), layer)]
                    } else {
                        None
                    });
                }
            }
        }
        out
    }

    /// The groups `self.levels` needs, and frees the resident ones whose texels changed (the
    /// first half of bringing the groups in line with the plan; `make_resident` the second).
    pub(super) fn retain_wanted(&mut self) -> Vec<WantedGroup> {
        let wanted: Vec<WantedGroup> = self
            .grouping(&self.levels)
            .into_iter()
            .map(|(axis, column, level, layers)| {
                let signature = self.signature(axis, column, &layers);
                WantedGroup {
                    axis,
                    column,
                    level,
                    layers,
                    signature,
                }
            })
            .collect();
        let keep: HashMap<(usize, usize, u32, &[usize]), &Vec<Level>> = wanted
            .iter()
            .map(|w| {
                (
                    (w.axis, w.column, w.level, w.layers.as_slice()),
                    &w.signature,
                )
            })
            .collect();
        self.groups.retain(|g| {
            keep.get(&(g.axis, g.column, g.level, g.layers.as_slice()))
                .is_some_and(|s| **s == g.signature)
        });
        wanted
    }

    /// Makes and uploads the `wanted` groups that are not resident, then indexes slots and
    /// pairs. Returns how many images were uploaded and their bytes.
    pub(super) fn make_resident(
        &mut self,
        gpu: &Arc<Gpu>,
        frame: &mut Frame,
        volume: &Volume,
        encoding: &Encoding,
        wanted: Vec<WantedGroup>,
    ) -> Result<(usize, u64), Error> {
        let allowed = super::plan::image_allocations_allowed(gpu);
        if wanted.len() > allowed {
            return Err(GpuError::Unsupported(format!(
                "2^{{2N}} blocking needs {} tile images and {} allows {allowed} allocations: use a larger --block-size",
                wanted.len(),
                gpu.info().name
            ))
            .into());
        }
        let present: HashSet<(usize, usize, u32)> = self
            .groups
            .iter()
            .map(|g| (g.axis, g.column, g.level))
            .collect();
        let first_new = self.groups.len();
        for w in wanted {
            if !present.contains(&(w.axis, w.column, w.level)) {
                let group = self.create_group(gpu, encoding, w)?;
                self.groups.push(group);
            }
        }
        let bytes = self.upload_groups(gpu, frame, volume, encoding, first_new)?;
        self.index_slots();
        Ok((self.groups.len() - first_new, bytes))
    }

    fn create_group(
        &self,
        gpu: &Arc<Gpu>,
        encoding: &Encoding,
        w: WantedGroup,
    ) -> Result<TileGroup, Error> {
        let [width, height] = self.sets[w.axis].extent(w.column, w.level);
        let name = format!(
            "tiles {} column {} level {}",
            ["x", "y", "z"][w.axis],
            w.column,
            w.level
        );
        let desc = ImageDesc::new_2d_array(
            encoding.format,
            [width as u32, height as u32],
            w.layers.len() as u32,
            Category::Stacks,
            &name,
        );
        Ok(TileGroup {
            image: Arc::new(gpu.create_image(desc)?),
            axis: w.axis,
            column: w.column,
            level: w.level,
            layers: w.layers,
            signature: w.signature,
        })
    }

    /// Uploads the groups from `first` on; returns the bytes.
    fn upload_groups(
        &self,
        gpu: &Arc<Gpu>,
        frame: &mut Frame,
        volume: &Volume,
        encoding: &Encoding,
        first: usize,
    ) -> Result<u64, Error> {
        let fresh = &self.groups[first..];
        let jobs: Vec<(&GpuImage, usize, u64)> = fresh
            .iter()
            .map(|g| {
                let [w, h] = self.sets[g.axis].extent(g.column, g.level);
                let bytes = (w * h * encoding.bytes_per_voxel) as u64;
                (&*g.image, g.layers.len(), bytes)
            })
            .collect();
        let slices: HashMap<(usize, usize), Plan> = fresh
            .iter()
            .flat_map(|g| g.layers.iter().map(move |&x| (g.axis, x)))
            .map(|(axis, x)| {
                let levels =
                    &self.levels[self.offsets[axis]..self.offsets[axis] + self.sets[axis].len()];
                ((axis, x), blocking::slice_plan(&self.sets[axis], levels, x))
            })
            .collect();
        let fill = |index: usize, slot: usize, out: &mut [u8]| {
            let g = &fresh[index];
            let set = &self.sets[g.axis];
            let layer = g.layers[slot];
            let slice = &slices[&(g.axis, layer)];
            let [w, _] = set.extent(g.column, g.level);
            let bpv = encoding.bytes_per_voxel;
            out.par_chunks_mut(w * bpv)
                .enumerate()
                .for_each(|(row, bytes)| {
                    for (col, texel) in bytes.chunks_exact_mut(bpv).enumerate() {
                        let value =
                            blocking::tile_texel(volume, set, slice, g.column, layer, [col, row]);
                        encoding.write(value, texel);
                    }
                });
        };
        let jobs: Vec<_> = (jobs.into_iter())
            .map(|(image, layers, bytes)| (Destination::whole(image), layers, bytes))
            .collect();
        upload_jobs(gpu, frame, &jobs, &fill)
    }

    /// Which group and layer holds each stored slice of each column, and one descriptor set
    /// per pair of groups that some slab spans.
    fn index_slots(&mut self) {
        self.slot.clear();
        for (index, g) in self.groups.iter().enumerate() {
            for (slot, &layer) in g.layers.iter().enumerate() {
                self.slot
                    .insert((g.axis, g.column, layer), (index, slot as u32));
            }
        }
        self.pairs.clear();
        self.pair_index.clear();
        for axis in 0..3 {
            let set = &self.sets[axis];
            for column in 0..set.plane.len() {
                for x in 0..set.layers {
                    let next = (x + 1).min(set.layers - 1);
                    if let (Some(&(a, _)), Some(&(b, _))) = (
                        self.slot.get(&(axis, column, x)),
                        self.slot.get(&(axis, column, next)),
                    ) {
                        if let std::collections::hash_map::Entry::Vacant(e) =
                            self.pair_index.entry((a, b))
                        {
                            e.insert(self.pairs.len());
                            self.pairs.push((a, b));
                        }
                    }
                }
            }
        }
    }

    /// The world box of every column with any resident tile, and its finest level over `top`.
    pub(super) fn column_boxes(
        &self,
        spacing: [f64; 3],
        extent: [f64; 3],
    ) -> Vec<(DVec3, DVec3, f32)> {
        let top = self.top().max(1) as f32;
        let mut finest: HashMap<(usize, usize), u32> = HashMap::new();
        for g in &self.groups {
            let e = finest.entry((g.axis, g.column)).or_insert(0);
            *e = (*e).max(g.level);
        }
        finest
            .into_iter()
            .map(|((axis, column), level)| {
                let (lo, hi) = self.column_box(axis, column, spacing, extent);
                (lo, hi, level as f32 / top)
            })
            .collect()
    }

    /// The world box of `column` of stack `axis`: the whole volume along the axis; in the plane
    /// from voxel centre to voxel centre, reaching the box's faces on the volume's edges.
    fn column_box(
        &self,
        axis: usize,
        column: usize,
        spacing: [f64; 3],
        extent: [f64; 3],
    ) -> (DVec3, DVec3) {
        let plane = &self.sets[axis].plane;
        let b = plane.index(column);
        let (o, c, counts) = (plane.origin(b), plane.cells(b), plane.counts());
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let world = |a: usize, i: usize| (i as f64 + 0.5) * spacing[a] - extent[a] / 2.0;
        let mut lo = DVec3::ZERO;
        let mut hi = DVec3::ZERO;
        lo[axis] = -extent[axis] / 2.0;
        hi[axis] = extent[axis] / 2.0;
        for (n, a) in [(0, u), (1, v)] {
            lo[a] = if b[n] == 0 {
                -extent[a] / 2.0
            } else {
                world(a, o[n])
            };
            hi[a] = if b[n] + 1 == counts[n] {
                extent[a] / 2.0
            } else {
                world(a, o[n] + c[n])
            };
        }
        (lo, hi)
    }

    pub(super) fn bytes(&self) -> u64 {
        self.groups.iter().map(|g| g.image.bytes()).sum()
    }

    pub(super) fn per_level(&self) -> (Vec<usize>, usize) {
        let mut per_level = vec![0usize; self.top() as usize + 1];
        let mut empty = 0;
        for level in &self.levels {
            match level {
                Some(l) => per_level[*l as usize] += 1,
                None => empty += 1,
            }
        }
        (per_level, empty)
    }

    pub(super) fn rms_error(&self) -> f64 {
        let total: f64 = self
            .levels
            .iter()
            .zip(&self.errors)
            .filter_map(|(l, e)| l.map(|l| e[l as usize]))
            .sum();
        (total / self.levels.len().max(1) as f64).sqrt()
    }

    /// The frame's quads for stack `axis` with `k` slices per stored slice: per column (back to
    /// front), far to near; appends vertices to `out` and (set, first, count) draws to `draws`,
    /// merging consecutive quads that share a set. Returns the number of quads.
    pub(super) fn geometry(
        &self,
        axis: usize,
        k: u32,
        voxels: &VoxelFrame,
        eye: DVec3,
        forward: DVec3,
        list: &mut DrawList,
    ) -> usize {
        let (spacing, extent) = (voxels.spacing, voxels.extent);
        let (out, draws) = (&mut list.vertices, &mut list.draws);
        let set = &self.sets[axis];
        let plane = &set.plane;
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let mut columns: Vec<usize> = (0..plane.len()).collect();
        let eye_index = voxels.index_of(eye);
        blocking::back_to_front(plane, &mut columns, [eye_index[u], eye_index[v], 0.0]);
        let direction = if forward[axis] >= 0.0 { 1.0 } else { -1.0 };
        let count = (set.layers - 1) * k as usize + 1;
        let mut positions: Vec<usize> = (0..count).collect();
        let coordinate = |n: usize| voxels.world(axis, n as f64 / k as f64);
        positions.sort_by(|&a, &b| {
            ((coordinate(b) - eye[axis]) * direction)
                .total_cmp(&((coordinate(a) - eye[axis]) * direction))
        });
        let mut quads = 0;
        for column in columns {
            let b = plane.index(column);
            let o = plane.origin(b);
            let (lo, hi) = self.column_box(axis, column, spacing, extent);
            for &n in &positions {
                let i = (n / k as usize).min(set.layers - 1);
                let t = (n % k as usize) as f64 / k as f64;
                let next = (i + 1).min(set.layers - 1);
                let (Some(&(ga, sa)), Some(&(gb, sb))) = (
                    self.slot.get(&(axis, column, i)),
                    self.slot.get(&(axis, column, next)),
                ) else {
                    continue;
                };
                let pair = self.pair_index[&(ga, gb)];
                let tex = |g: usize, p: DVec3| -> [f32; 2] {
                    let step = plane.step(self.groups[g].level) as f64;
                    let [w, h] = set.extent(column, self.groups[g].level);
                    let lu = (voxels.index(u, p[u]) - o[0] as f64) / step;
                    let lv = (voxels.index(v, p[v]) - o[1] as f64) / step;
                    [
                        ((lu + 0.5) / w as f64) as f32,
                        ((lv + 0.5) / h as f64) as f32,
                    ]
                };
                let quad = slicing::axis_quad(lo, hi, axis, coordinate(n), 0.0);
                let first = out.len() as u32;
                slicing::triangulate(std::slice::from_ref(&quad), out, |p, _| {
                    let [ua, va] = tex(ga, p);
                    let [ub, vb] = tex(gb, p);
                    TileVertex {
                        position: p.as_vec3().to_array(),
                        first_uv: [ua, va],
                        second_uv: [ub, vb],
                        first_layer: sa as f32,
                        second_layer: sb as f32,
                        weight: t as f32,
                        ..TileVertex::default()
                    }
                    .slot()
                });
                let added = out.len() as u32 - first;
                match draws.last_mut() {
                    Some(last) if last.0 == pair && last.1 + last.2 == first => last.2 += added,
                    _ => draws.push((pair, first, added)),
                }
                quads += 1;
            }
        }
        quads
    }
}
