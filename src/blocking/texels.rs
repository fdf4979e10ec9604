//! The crack-free texels each block uploads (shared faces constrained to the coarsest neighbour),
//! their gradients, and the re-upload signature.

use super::plan::original;
use super::*;

/// Texel `j` of block `b` at its planned level, in the data's units: the original sample, or on
/// a shared face, edge or corner the value its coarsest resident neighbour gives it.
pub fn texel<V: Voxels + ?Sized>(volume: &V, plan: &Plan, b: BlockIndex, j: [usize; 3]) -> f32 {
    texel_of(plan, b, j, &|p| [original(volume, p) as f64, 0.0, 0.0, 0.0])[0] as f32
}

/// The scalar texels of one block at its planned level, with what every texel shares worked
/// out once: inside the block a texel is its original sample, and only texels on its faces
/// take the constrained path. The same values as `texel`, to the bit.
pub struct BlockTexels<'a> {
    plan: &'a Plan,
    b: BlockIndex,
    step: usize,
    origin: [usize; 3],
    cells: [usize; 3],
    /// No neighbour is coarser than the block, so every texel, its faces' too, is its original
    /// sample: the coarsest block holding a face point is the block itself.
    unconstrained: bool,
}

impl<'a> BlockTexels<'a> {
    pub fn new(plan: &'a Plan, b: BlockIndex) -> BlockTexels<'a> {
        let grid = &plan.grid;
        let level = plan.levels[grid.id(b)].expect("resident block");
        BlockTexels {
            plan,
            b,
            step: grid.step(level),
            origin: grid.origin(b),
            cells: grid.cells(b),
            unconstrained: grid.len() == 1
                || signature(plan, b)
                    .iter()
                    .all(|n| n.is_none_or(|l| l == level)),
        }
    }

    /// Texel `j`, as `texel(volume, plan, b, j)`.
    #[inline]
    pub fn at<V: Voxels + ?Sized>(&self, volume: &V, j: [usize; 3]) -> f32 {
        let (o, c) = (self.origin, self.cells);
        let p: [usize; 3] = std::array::from_fn(|a| o[a] + j[a] * self.step);
        let inside = || (0..3).all(|a| p[a] != o[a] && p[a] < o[a] + c[a]);
        match self.unconstrained || inside() {
            true => original(volume, p),
            false => texel(volume, self.plan, self.b, j),
        }
    }
}

/// Gradient texel `j` of block `b` (see `gradient::encode`), made from the full-resolution
/// gradients at the block's lattice and constrained on shared faces like the scalar texels, so
/// that shading is continuous across blocks too.
pub fn gradient_texel<V: Voxels + ?Sized>(
    volume: &V,
    spacing: [f64; 3],
    plan: &Plan,
    b: BlockIndex,
    j: [usize; 3],
    range: (f64, f64),
) -> [f64; 4] {
    texel_of(plan, b, j, &|p| {
        crate::gradient::encode_at(volume, spacing, p, range)
    })
}

/// Texel `j` of block `b` of the field `value` (given at lattice points, clamped into the volume).
pub(super) fn texel_of(
    plan: &Plan,
    b: BlockIndex,
    j: [usize; 3],
    value: &dyn Fn([usize; 3]) -> [f64; 4],
) -> [f64; 4] {
    let grid = &plan.grid;
    let level = plan.levels[grid.id(b)].expect("resident block");
    let step = grid.step(level);
    let o = grid.origin(b);
    let p = [o[0] + j[0] * step, o[1] + j[1] * step, o[2] + j[2] * step];
    let cells = grid.cells(b);
    let on_boundary = (0..3).any(|a| p[a] == o[a] || p[a] >= o[a] + cells[a]);
    if on_boundary && grid.len() > 1 {
        constrained(plan, p, value)
    } else {
        value(p)
    }
}

/// All texels of block `b` at its planned level, x fastest.
pub fn block_texels<V: Voxels + ?Sized>(volume: &V, plan: &Plan, b: BlockIndex) -> Vec<f32> {
    let level = plan.levels[plan.grid.id(b)].expect("resident block");
    let e = plan.grid.extent(b, level);
    let texels = BlockTexels::new(plan, b);
    let mut out = Vec::with_capacity(e.iter().product());
    for z in 0..e[2] {
        for y in 0..e[1] {
            for x in 0..e[0] {
                out.push(texels.at(volume, [x, y, z]));
            }
        }
    }
    out
}

/// What a block's texels depend on: its level and those of its 26 neighbours that are coarser
/// (a neighbour as fine or finer leaves the shared samples on the block's own lattice, so its
/// level is clamped to the block's). Two plans that give a block the same signature give it the
/// same texels, so it need not be uploaded again; raising a neighbour above the block does not
/// change it.
pub fn signature(plan: &Plan, b: BlockIndex) -> Vec<Level> {
    let counts = plan.grid.counts();
    let own = plan.levels[plan.grid.id(b)].unwrap_or(u32::MAX);
    let mut out = Vec::with_capacity(27);
    for dz in -1i64..=1 {
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let n = [b[0] as i64 + dx, b[1] as i64 + dy, b[2] as i64 + dz];
                let inside = (0..3).all(|a| n[a] >= 0 && n[a] < counts[a] as i64);
                out.push(if inside {
                    plan.levels[plan.grid.id(n.map(|x| x as usize))].map(|l| l.min(own))
                } else {
                    None
                });
            }
        }
    }
    out
}

/// V(p): the value every block containing lattice point `p` agrees on.
fn constrained(plan: &Plan, p: [usize; 3], value: &dyn Fn([usize; 3]) -> [f64; 4]) -> [f64; 4] {
    let grid = &plan.grid;
    let mut coarsest = u32::MAX;
    grid.containing(p, |b| {
        if let Some(level) = plan.levels[grid.id(b)] {
            coarsest = coarsest.min(level);
        }
    });
    if coarsest == u32::MAX {
        return value(p);
    }
    let step = grid.step(coarsest);
    if p.iter().all(|c| c % step == 0) {
        return value(p);
    }
    // Interpolate on the coarsest block's lattice from its (constrained) corner values.
    let base = p.map(|c| c / step * step);
    let frac = [0, 1, 2].map(|a| (p[a] - base[a]) as f64 / step as f64);
    let mut out = [0.0; 4];
    for corner in 0..8 {
        let mut q = base;
        let mut weight = 1.0;
        for a in 0..3 {
            let up = corner >> a & 1 == 1;
            if frac[a] == 0.0 {
                if up {
                    weight = 0.0;
                }
                continue;
            }
            if up {
                q[a] += step;
                weight *= frac[a];
            } else {
                weight *= 1.0 - frac[a];
            }
        }
        if weight > 0.0 {
            let v = constrained(plan, q, value);
            for c in 0..4 {
                out[c] += weight * v[c];
            }
        }
    }
    out
}
