//! Which pixels of an object-aligned frame have a plane sample that sits on the edge of a drawn
//! box, computed in f64 from the scene alone: there whether the sample counts is decided below
//! the rasteriser's sub-pixel precision (sliced quads) or by float rounding of the ray's box
//! interval (marched), and either answer is a correct sampling of the same planes.

use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashSet;
use volslice::blocking::Analysis;
use volslice::blocking::BlockGrid;
use volslice::classify::Classification;
use volslice::scene::View;
use volslice::slicing;
use volslice::volume::Volume;
use volslice::voxel_frame::VoxelFrame;

/// Pixels with a plane sample within `tolerance_px` (on screen) of a lateral edge of a drawn
/// box: a block's visible box (slices) or one of its marched parts, of 2^`log2` blocks.
pub fn edge_decided_pixels(
    volume: &Volume,
    view: &View,
    log2: u32,
    tolerance_px: f64,
) -> HashSet<(u32, u32)> {
    let voxels = VoxelFrame::new(volume.dims(), volume.spacing());
    let grid = BlockGrid::new(volume.dims(), log2);
    let analysis = Analysis::new(volume, &grid, false);
    // What each drawing draws: slices each block's visible box, marched blocks their parts.
    let sliced = Classification::new(&grid, &analysis, view, &voxels, false);
    let marched = Classification::new(&grid, &analysis, view, &voxels, true);
    let drawings: [Vec<Aabb>; 2] = [
        sliced.occupied.iter().flatten().copied().collect(),
        marched
            .parts
            .iter()
            .flatten()
            .map(|&(_, lo, hi)| (lo, hi))
            .collect(),
    ];
    let cam = &view.camera;
    let basis = cam.basis();
    let axis = slicing::choose_axis(basis.forward, None, 0.0);
    let step = view.step_voxels * voxels.min_spacing();
    let k = slicing::subdivision(
        view.inter,
        voxels.spacing[axis],
        cam.pixel_footprint(),
        step,
    );
    // Each plane with the boxes of each drawing that it cuts.
    let slack = 1e-9 * voxels.spacing[axis];
    let planes: Vec<(f64, [Vec<Aabb>; 2])> = (0..=(voxels.dims[axis] - 1) * k as usize)
        .map(|n| {
            let c = voxels.world(axis, n as f64 / k as f64);
            let cut = |boxes: &Vec<Aabb>| -> Vec<Aabb> {
                boxes
                    .iter()
                    .filter(|(lo, hi)| c >= lo[axis] - slack && c <= hi[axis] + slack)
                    .copied()
                    .collect()
            };
            (c, [cut(&drawings[0]), cut(&drawings[1])])
        })
        .collect();
    let tan_half = (cam.fov_y_deg.to_radians() / 2.0).tan();
    let aspect = cam.width as f64 / cam.height as f64;
    let to_pixel = |p: DVec3| -> (f64, f64) {
        let v = p - cam.eye;
        let z = v.dot(basis.forward);
        let x = v.dot(basis.right) / (z * tan_half * aspect);
        let y = v.dot(basis.up) / (z * tan_half);
        (
            (x + 1.0) * 0.5 * cam.width as f64,
            (1.0 - y) * 0.5 * cam.height as f64,
        )
    };
    let pixels: Vec<(u32, u32)> = (0..cam.height)
        .flat_map(|py| (0..cam.width).map(move |px| (px, py)))
        .collect();
    pixels
        .into_par_iter()
        .filter(|&(px, py)| {
            let dir = cam.ray_direction(px, py);
            dir[axis].abs() > 1e-12
                && planes.iter().any(|(c, cut)| {
                    let t = (c - cam.eye[axis]) / dir[axis];
                    let p = cam.eye + dir * t;
                    t > 0.0
                        && cut.iter().any(|boxes| {
                            boxes.iter().any(|&b| {
                                on_silhouette_edge(p, b, boxes, axis, tolerance_px, &to_pixel)
                            })
                        })
                })
        })
        .collect()
}

type Aabb = (DVec3, DVec3);

fn contains((lo, hi): Aabb, p: DVec3) -> bool {
    (0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a])
}

/// Whether the sample `p` on a plane of `axis` that cuts the box lies, on screen, within
/// `tolerance` pixels of an edge of the box's cross-section that no other `drawn` box continues.
fn on_silhouette_edge(
    p: DVec3,
    (lo, hi): Aabb,
    drawn: &[Aabb],
    axis: usize,
    tolerance: f64,
    to_pixel: &impl Fn(DVec3) -> (f64, f64),
) -> bool {
    let lateral = [(axis + 1) % 3, (axis + 2) % 3];
    lateral.iter().enumerate().any(|(i, &b)| {
        let other = lateral[1 - i];
        // Near enough to the box along the other lateral axis for this edge to matter.
        let reach = 0.05 * (hi[other] - lo[other]).max(1e-9);
        if p[other] < lo[other] - reach || p[other] > hi[other] + reach {
            return false;
        }
        [(lo[b], -1.0), (hi[b], 1.0)]
            .into_iter()
            .any(|(face, outward)| {
                // The edge is the line {axis = p's plane, b = face}; on screen, the line through
                // the projections of two of its points.
                let mut q = p;
                q[b] = face;
                let mut r = q;
                r[other] += 0.5 * (hi[other] - lo[other]).max(1e-6);
                let (a, e0, e1) = (to_pixel(p), to_pixel(q), to_pixel(r));
                let (dx, dy) = (e1.0 - e0.0, e1.1 - e0.1);
                let length = (dx * dx + dy * dy).sqrt();
                let distance = if length < 1e-12 {
                    ((a.0 - e0.0).powi(2) + (a.1 - e0.1).powi(2)).sqrt()
                } else {
                    ((a.0 - e0.0) * dy - (a.1 - e0.1) * dx).abs() / length
                };
                // A face another drawn box continues beyond is shared: the two boxes' texels agree
                // there (crack-free), so which one a sample on it belongs to changes nothing.
                let mut beyond = q;
                beyond[b] += outward * 1e-6 * (hi[b] - lo[b]).max(1e-6);
                distance < tolerance && !drawn.iter().any(|&other| contains(other, beyond))
            })
    })
}
