//! The viewer's status-line pick (issue 34): `pick::pick` against the reference ray caster's own
//! pick (its own rays, sampler, TF and opacity correction), pixel by pixel, for composite (where
//! the opacity passes one half), MIP and MinIP (the extreme sample), with a crop box and a clip
//! plane, on an anisotropic volume. Pure CPU.

mod common;

use common::view_from;
use volslice::pick;
use volslice::reference;
use volslice::scene::{Blend, View};
use volslice::volume::{synthetic, Volume, Voxels};

/// Picks every 3rd pixel of `view` both ways; returns how many picked something. The points
/// must lie within one sample spacing of each other, the voxels within one of each other on
/// every axis (the same voxel for nearly all), and the values be the picked voxels'.
fn agrees_with_the_reference(label: &str, volume: &Volume, view: &View) -> usize {
    let unit = volume.spacing().into_iter().fold(f64::INFINITY, f64::min);
    let (mut picked, mut same_voxel, mut missed_alike) = (0, 0, 0);
    for py in (0..view.camera.height).step_by(3) {
        for px in (0..view.camera.width).step_by(3) {
            let ours = pick::pick(volume, view, px as f64 + 0.5, py as f64 + 0.5);
            let theirs = reference::pick(volume, view, (px, py), 0.25);
            match (ours, theirs) {
                (None, None) => missed_alike += 1,
                (Some(ours), Some((point, voxel))) => {
                    picked += 1;
                    let gap = (glam::DVec3::from(ours.world) - point).length();
                    assert!(
                        gap <= 1.0 * unit,
                        "{label} ({px}, {py}): {:?} vs {point} ({gap:.3} apart)",
                        ours.world
                    );
                    for a in 0..3 {
                        assert!(
                            ours.voxel[a].abs_diff(voxel[a]) <= 1,
                            "{label} ({px}, {py}): voxel {:?} vs {voxel:?}",
                            ours.voxel
                        );
                    }
                    same_voxel += usize::from(ours.voxel == voxel);
                    assert_eq!(ours.value, volume.at(ours.voxel) as f64, "{label}");
                }
                (ours, theirs) => panic!("{label} ({px}, {py}): {ours:?} vs {theirs:?}"),
            }
        }
    }
    println!(
        "{label}: {picked} picked ({same_voxel} the same voxel), {missed_alike} missed by both"
    );
    assert!(
        missed_alike > 0,
        "{label}: every ray hit: the view is too close to tell misses"
    );
    assert!(
        same_voxel * 10 >= picked * 8,
        "{label}: {same_voxel} of {picked} the same voxel"
    );
    picked
}

/// A blob about an off-centre point, or its complement: along any line its value has one
/// maximum (minimum), so MIP (MinIP) picks one point, not one of a plateau's.
fn blob(inverted: bool) -> Volume {
    let mut volume = common::u16_volume([28, 24, 20], |i, j, k| {
        let d = [i as f64 - 13.0, j as f64 - 10.0, k as f64 - 12.0];
        let g = (-(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / (2.0 * 36.0)).exp();
        (65535.0 * if inverted { 1.0 - g } else { g }).round() as u16
    });
    volume.set_spacing([1.0, 1.4, 0.8]).unwrap();
    volume
}

#[test]
fn picks_agree_with_the_reference_for_every_blend() {
    let mut ml = synthetic::from_spec("marschner-lobb:32").unwrap();
    ml.set_spacing([1.0, 1.4, 0.8]).unwrap();
    for (blend, volume, tf) in [
        (Blend::Composite, ml, "ramp"),
        (Blend::Max, blob(false), "grayscale"),
        (Blend::Min, blob(true), "grayscale"),
    ] {
        let mut view = view_from(&volume, tf, [0.6, 1.0, 0.4], [0.0, 0.0, 1.0], 48, 0.5);
        view.blend = blend;
        let n = agrees_with_the_reference(&format!("{blend:?}"), &volume, &view);
        assert!(n > 60, "{blend:?}: only {n} pixels picked something");
        // Cut: a crop box and a clip plane move what the rays reach.
        view.clip_box = Some(([-12.0, -20.0, -10.0].into(), [14.0, 9.0, 12.0].into()));
        view.clip_plane = Some([0.0, 0.6, 0.8, -2.0]);
        let n = agrees_with_the_reference(&format!("{blend:?} cut"), &volume, &view);
        assert!(n > 30, "{blend:?} cut: only {n} pixels picked something");
    }
}

/// Where the ray meets an opaque shell, the composite pick lies on the shell's near side, and
/// the MIP pick at the brightest voxel along the ray: both known without any ray caster.
#[test]
fn picks_land_where_the_volume_says() {
    let volume = common::u16_volume([24, 24, 24], |i, j, k| {
        let r = [i, j, k].map(|c| c as f64 - 11.5);
        let d = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
        // A shell of radius 8 (opaque under the TF below) and a bright core of 2³ voxels about
        // the centre (index 11.5, where the centre pixel's ray runs).
        let core = [i, j, k].iter().all(|c| (11..=12).contains(c));
        match ((d - 8.0).abs() < 1.0, core) {
            (_, true) => 60000,
            (true, false) => 30000,
            _ => 0,
        }
    });
    let mut view = view_from(
        &volume,
        "grayscale",
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        33,
        0.5,
    );
    view.range = (0.0, 65535.0);
    view.tf = volslice::transfer::TransferFunction::new(vec![
        [0.0, 1.0, 1.0, 1.0, 0.0],
        [0.3, 1.0, 1.0, 1.0, 0.0],
        [0.4, 1.0, 1.0, 1.0, 0.95],
        [1.0, 1.0, 1.0, 1.0, 0.95],
    ])
    .unwrap();
    // The centre pixel looks along +y through the volume's centre (world origin).
    let centre = pick::pick(&volume, &view, 16.5, 16.5).expect("the shell");
    let y = centre.world[1];
    assert!(
        (-9.5..=-6.5).contains(&y),
        "the shell's near side is at y ≈ −8: {y}"
    );
    assert!(centre.value >= 30000.0, "{centre:?}");
    view.blend = Blend::Max;
    let brightest = pick::pick(&volume, &view, 16.5, 16.5).expect("the core");
    assert_eq!(brightest.value, 60000.0, "{brightest:?}");
    assert!(
        brightest.voxel.iter().all(|c| (11..=12).contains(c)),
        "{brightest:?}"
    );
    assert!(brightest.world[1].abs() <= 1.0, "{brightest:?}");
    // Off the volume: nothing.
    assert_eq!(pick::pick(&volume, &view, 0.5, 0.5), None);
}
