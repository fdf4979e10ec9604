//! What lies under a pixel: its ray marched through the volume to where the opacity it has
//! gathered passes one half (composite), or to its extreme sample (MIP, MinIP), and that point
//! as a voxel index, RAS millimetres and the stored value there. Pure CPU; the viewer's status
//! line shows it. (The reference ray caster picks with its own code, to test this.)

use crate::scene::{Blend, View};
use crate::transfer::corrected_alpha;
use crate::volume::{Volume, Voxels};
use crate::voxel_frame::VoxelFrame;
use glam::DVec3;

/// Samples per smallest spacing along the ray.
const SAMPLES_PER_VOXEL: f64 = 4.0;
/// The gathered opacity a composite pick stops at.
const PICK_OPACITY: f64 = 0.5;

/// A picked point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Picked {
    /// The voxel nearest the point.
    pub voxel: [usize; 3],
    /// The point in world units (the volume centred at the origin, axes in RAS order).
    pub world: [f64; 3],
    /// The point in the file's RAS millimetres, where the file states its origin and axes.
    pub ras_mm: Option<[f64; 3]>,
    /// The stored value of `voxel`, in the data's units.
    pub value: f64,
}

impl Picked {
    /// The status line's text: the voxel, its RAS millimetres (or the world point, about the
    /// volume's centre, where the file states no origin), and its value.
    pub fn describe(&self) -> String {
        let value = match self.value.fract() == 0.0 && self.value.abs() < 1e15 {
            true => format!("{:.0}", self.value),
            false => format!("{:.5}", self.value),
        };
        let [i, j, k] = self.voxel;
        let place = match self.ras_mm {
            Some([r, a, s]) => format!("RAS ({r:.1}, {a:.1}, {s:.1}) mm"),
            None => {
                let [x, y, z] = self.world;
                format!("({x:.1}, {y:.1}, {z:.1}) from the centre")
            }
        };
        format!("voxel ({i}, {j}, {k}) · {place} · value {value}")
    }
}

/// The point under image point (x, y) (pixels from the top-left corner), or `None` where the
/// ray misses what the view shows or (composite) never gathers half its opacity.
pub fn pick(volume: &Volume, view: &View, x: f64, y: f64) -> Option<Picked> {
    let frame = VoxelFrame::new(volume.dims(), volume.spacing());
    let eye = view.camera.eye;
    let dir = view.camera.ray_through(x, y);
    let (t0, t1) = shown_span(&frame, view, eye, dir)?;
    let step = frame.min_spacing() / SAMPLES_PER_VOXEL;
    let (lo, hi) = view.range;
    let normalised = |v: f64| ((v - lo) / (hi - lo)).clamp(0.0, 1.0);
    let value_at = |t: f64| trilinear(volume, &frame, eye + dir * t);
    let steps = ((t1 - t0) / step).ceil().max(1.0) as usize;
    let sample_t = |n: usize| t0 + (n as f64 + 0.5) * step;
    let t = match view.blend {
        Blend::Composite => {
            let mut gathered = 0.0;
            (0..steps).map(sample_t).find(|&t| {
                let a = view.tf.eval(normalised(value_at(t)))[3];
                gathered += (1.0 - gathered) * corrected_alpha(a, step / frame.min_spacing());
                gathered >= PICK_OPACITY
            })?
        }
        Blend::Max | Blend::Min => {
            let sign = if view.blend == Blend::Max { 1.0 } else { -1.0 };
            (0..steps)
                .map(sample_t)
                .map(|t| (t, sign * value_at(t)))
                .fold(None, |best: Option<(f64, f64)>, (t, v)| match best {
                    Some((_, b)) if b >= v => best,
                    _ => Some((t, v)),
                })?
                .0
        }
    };
    let world = eye + dir * t;
    let index = frame.index_of(world);
    let voxel: [usize; 3] =
        std::array::from_fn(|a| index[a].round().clamp(0.0, (frame.dims[a] - 1) as f64) as usize);
    Some(Picked {
        voxel,
        world: world.to_array(),
        ras_mm: volume.ras_mm(index),
        value: volume.at(voxel) as f64,
    })
}

/// Where the ray is inside the volume's box, the crop box and the clip plane's kept side.
fn shown_span(frame: &VoxelFrame, view: &View, eye: DVec3, dir: DVec3) -> Option<(f64, f64)> {
    let half = DVec3::from(frame.extent) * 0.5;
    let (mut lo, mut hi) = (-half, half);
    if let Some((a, b)) = view.clip_box {
        (lo, hi) = (lo.max(a), hi.min(b));
    }
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        if dir[a].abs() < 1e-300 {
            if eye[a] < lo[a] || eye[a] > hi[a] {
                return None;
            }
            continue;
        }
        let (ta, tb) = ((lo[a] - eye[a]) / dir[a], (hi[a] - eye[a]) / dir[a]);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    if let Some([nx, ny, nz, d]) = view.clip_plane {
        let n = DVec3::new(nx, ny, nz);
        let (toward, need) = (n.dot(dir), d - n.dot(eye));
        if toward > 0.0 {
            t0 = t0.max(need / toward);
        } else if toward < 0.0 {
            t1 = t1.min(need / toward);
        } else if need > 0.0 {
            return None;
        }
    }
    (t1 > t0).then_some((t0, t1))
}

/// The value at world point `p`, trilinear between voxel centres, clamped to the edge voxels.
fn trilinear(voxels: &impl Voxels, frame: &VoxelFrame, p: DVec3) -> f64 {
    let index = frame.index_of(p);
    let mut base = [0usize; 3];
    let mut next = [0usize; 3];
    let mut frac = [0.0; 3];
    for a in 0..3 {
        let c = index[a].clamp(0.0, (frame.dims[a] - 1) as f64);
        base[a] = c.floor() as usize;
        next[a] = (base[a] + 1).min(frame.dims[a] - 1);
        frac[a] = c - c.floor();
    }
    (0..8)
        .map(|corner: usize| {
            let mut p = [0usize; 3];
            let mut weight = 1.0;
            for a in 0..3 {
                let upper = corner >> a & 1 == 1;
                p[a] = if upper { next[a] } else { base[a] };
                weight *= if upper { frac[a] } else { 1.0 - frac[a] };
            }
            weight * voxels.at(p) as f64
        })
        .sum()
}
