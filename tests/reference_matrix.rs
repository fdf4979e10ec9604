//! Every drawing against the independent CPU reference (issue 13): sliced and marched, image-
//! and object-aligned, 2^{2N} tiles, shaded, and early termination wherever it applies, on
//! volumes the other tests do not cover: anisotropic spacing (1 × 1.5 × 3), f32 voxels with
//! negative values, and i16 with negative values (CT's Hounsfield units).
//!
//! Each volume is one analytic field (Marschner–Lobb's, sampled in world space so that every
//! spacing shows the same shape) stored three ways. The reference renders at step 0.1 voxel,
//! the GPU at 0.5, from an oblique view at 128².

mod common;

use common::{assert_psnr_floor, output_dir, view_from, with_gpu};
use std::f64::consts::PI;
use volslice::config::*;
use volslice::gradient::Shading;
use volslice::reference;
use volslice::render::SliceRenderer;
use volslice::scene::{Mode, View};
use volslice::volume::{ScalarType, Volume, VoxelData};

/// Marschner–Lobb's test signal at p ∈ [−1, 1]³, in [0, 1].
fn marschner_lobb(p: [f64; 3]) -> f64 {
    let (alpha, f_m) = (0.25, 6.0);
    let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let rho_r = (2.0 * PI * f_m * (PI * r / 2.0).cos()).cos();
    (1.0 - (PI * p[2] / 2.0).sin() + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha))
}

/// The field at each voxel centre of `dims` × `spacing`, mapped through `store`.
fn field<T>(dims: [usize; 3], spacing: [f64; 3], store: impl Fn(f64) -> T) -> Vec<T> {
    let extent: Vec<f64> = (0..3).map(|a| dims[a] as f64 * spacing[a]).collect();
    let mut out = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = [i, j, k].map(|v| v as f64);
                let q = [0, 1, 2].map(|a| 2.0 * (p[a] + 0.5) * spacing[a] / extent[a] - 1.0);
                out.push(store(marschner_lobb(q)));
            }
        }
    }
    out
}

/// The three volumes: (name, volume).
fn volumes() -> Vec<(&'static str, Volume)> {
    let aniso = ([48, 32, 16], [1.0, 1.5, 3.0]);
    let cube = ([40, 40, 40], [1.0, 1.0, 1.0]);
    let ct = ([40, 40, 32], [1.0, 1.0, 1.25]);
    vec![
        (
            "u16 1x1.5x3",
            Volume::new(
                "anisotropic u16",
                aniso.0,
                aniso.1,
                VoxelData::U16(field(aniso.0, aniso.1, |v| (v * 4000.0).round() as u16).into()),
                ScalarType::U16,
            )
            .unwrap(),
        ),
        (
            "f32 signed",
            Volume::new(
                "f32 with negative values",
                cube.0,
                cube.1,
                VoxelData::F32(field(cube.0, cube.1, |v| (v * 3.5 - 1.25) as f32).into()),
                ScalarType::F32,
            )
            .unwrap(),
        ),
        (
            "i16 HU",
            Volume::new(
                "i16 in Hounsfield units",
                ct.0,
                ct.1,
                VoxelData::I16(field(ct.0, ct.1, |v| (v * 2000.0 - 1000.0).round() as i16).into()),
                ScalarType::I16,
            )
            .unwrap(),
        ),
    ]
}

struct Case {
    name: &'static str,
    config: RenderConfig,
    shaded: bool,
}

fn config(mode: Mode, drawing: Drawing, units: Units, compositing: Compositing) -> RenderConfig {
    RenderConfig {
        mode,
        drawing,
        units,
        compositing,
        ..RenderConfig::default()
    }
}

fn cases() -> Vec<Case> {
    use Drawing::*;
    use Mode::*;
    let blocks = Units::blocks(4);
    let tiles = Units::Tiles2n {
        log2: 4,
        decimate: true,
    };
    let btf = Compositing::BackToFront;
    let culled = Compositing::early(0.95, true);
    let early = Compositing::early(0.95, false);
    let case = |name, config, shaded| Case {
        name,
        config,
        shaded,
    };
    vec![
        case(
            "image marched",
            config(ImageAligned, Marched, blocks, btf),
            false,
        ),
        case(
            "image sliced",
            config(ImageAligned, Slices, blocks, btf),
            false,
        ),
        case(
            "object marched",
            config(ObjectAligned, Marched, blocks, btf),
            false,
        ),
        case(
            "object sliced",
            config(ObjectAligned, Slices, blocks, btf),
            false,
        ),
        case(
            "object tiles",
            config(ObjectAligned, Slices, tiles, btf),
            false,
        ),
        case(
            "image marched early",
            config(ImageAligned, Marched, blocks, culled),
            false,
        ),
        case(
            "image sliced early",
            config(ImageAligned, Slices, blocks, culled),
            false,
        ),
        case(
            "object marched early",
            config(ObjectAligned, Marched, blocks, culled),
            false,
        ),
        case(
            "object sliced early",
            config(ObjectAligned, Slices, blocks, early),
            false,
        ),
        case(
            "object tiles early",
            config(ObjectAligned, Slices, tiles, early),
            false,
        ),
        case(
            "image marched shaded",
            config(ImageAligned, Marched, blocks, btf),
            true,
        ),
        case(
            "image sliced shaded",
            config(ImageAligned, Slices, blocks, culled),
            true,
        ),
        case(
            "object marched shaded",
            config(ObjectAligned, Marched, blocks, culled),
            true,
        ),
        case(
            "object sliced shaded",
            config(ObjectAligned, Slices, blocks, btf),
            true,
        ),
    ]
}

fn view(volume: &Volume, shaded: bool) -> View {
    let mut view = view_from(volume, "band", [0.6, -0.5, 0.62], [0.0, 0.0, 1.0], 128, 0.5);
    view.shading = Shading {
        enabled: shaded,
        ..Shading::default()
    };
    view
}

/// The floors in dB for (u16 1 × 1.5 × 3, f32 signed, i16 HU), about 1 dB under what lavapipe
/// measured (llvmpipe 22.3, Debian 12), shown beside each.
const FLOORS: [(&str, [f64; 3]); 14] = [
    ("image marched", [46.2, 45.8, 45.8]),  // 47.27 / 46.80 / 46.83
    ("image sliced", [46.2, 45.8, 45.8]),   // 47.27 / 46.80 / 46.81
    ("object marched", [41.7, 41.1, 43.5]), // 42.78 / 42.14 / 44.52
    ("object sliced", [41.7, 41.1, 43.5]),  // 42.78 / 42.14 / 44.50
    ("object tiles", [41.7, 41.1, 43.5]),   // 42.78 / 42.14 / 44.50
    ("image marched early", [38.3, 39.9, 43.9]), // 39.35 / 40.92 / 44.99
    ("image sliced early", [42.8, 42.7, 42.7]), // 43.89 / 43.79 / 43.73
    ("object marched early", [37.6, 38.5, 42.4]), // 38.66 / 39.50 / 43.46
    ("object sliced early", [41.3, 40.6, 42.7]), // 42.34 / 41.62 / 43.76
    ("object tiles early", [41.2, 40.6, 42.6]), // 42.25 / 41.66 / 43.67
    ("image marched shaded", [47.0, 46.3, 46.3]), // 48.06 / 47.35 / 47.35
    ("image sliced shaded", [44.8, 44.3, 44.3]), // 45.88 / 45.37 / 45.39
    ("object marched shaded", [39.4, 38.8, 42.8]), // 40.41 / 39.87 / 43.86
    ("object sliced shaded", [42.1, 40.1, 43.3]), // 43.11 / 41.11 / 44.34
];

/// Early termination at 0.95 costs what the threshold allows; the marched path loses more than
/// the sliced one because it stops each ray within a block once it is 95 % opaque, where the
/// sliced path stops only at its next mark.
fn floor(volume_index: usize, case: &str) -> f64 {
    FLOORS
        .iter()
        .find(|(name, _)| *name == case)
        .map(|(_, floors)| floors[volume_index])
        .unwrap_or_else(|| panic!("no floor for {case}"))
}

#[test]
fn every_drawing_matches_the_reference_on_anisotropic_f32_and_i16_volumes() {
    let mut failures = Vec::new();
    with_gpu(256 << 20, |gpu| {
        for (volume_index, (volume_name, volume)) in volumes().into_iter().enumerate() {
            let truths =
                [false, true].map(|shaded| reference::render(&volume, &view(&volume, shaded), 0.1));
            for case in cases() {
                let view = view(&volume, case.shaded);
                let truth = &truths[usize::from(case.shaded)];
                let mut renderer = SliceRenderer::new(gpu, &volume, &view, case.config).unwrap();
                renderer.render(&view).unwrap();
                let image = renderer.read_back(view.background).unwrap();
                let label = format!("{volume_name} / {}", case.name);
                let tag = label.replace([' ', '/', '.'], "_");
                image
                    .save(output_dir().join(format!("matrix_{tag}_gpu.png")))
                    .unwrap();
                truth
                    .save(output_dir().join(format!("matrix_{tag}_ref.png")))
                    .unwrap();
                let floor = floor(volume_index, case.name);
                match std::panic::catch_unwind(|| {
                    assert_psnr_floor(&label, &image, truth, [0, 0, 0], floor)
                }) {
                    Ok(db) => println!("{label}: {db:.2} dB (floor {floor})"),
                    Err(_) => failures.push(label),
                }
            }
        }
    });
    assert!(failures.is_empty(), "below their floors: {failures:?}");
}

/// A volume one voxel thick is a slab of that voxel's thickness, sampled clamp-to-edge (issue
/// 14): each axis in turn, both modes and both drawings, against the reference.
#[test]
fn one_voxel_thick_slabs_match_the_reference() {
    use Drawing::*;
    use Mode::*;
    let mut failures = Vec::new();
    with_gpu(256 << 20, |gpu| {
        for dims in [[1, 24, 24], [24, 1, 24], [24, 24, 1]] {
            let spacing = dims.map(|d| if d == 1 { 3.0 } else { 1.0 });
            // A smooth field: where one stored slice stands for the slab (object-aligned mode
            // across it), its one sample per ray is close to the slab's integral.
            let data: Vec<u16> = (0..dims.iter().product::<usize>())
                .map(|n| {
                    let (i, j) = (n % dims[0], (n / dims[0]) % dims[1]);
                    let k = n / (dims[0] * dims[1]);
                    let q = [i, j, k].map(|v| v as f64);
                    let r2: f64 = (0..3)
                        .filter(|&a| dims[a] > 1)
                        .map(|a| (2.0 * (q[a] + 0.5) / dims[a] as f64 - 1.0).powi(2))
                        .sum();
                    ((-r2 / 0.3).exp() * 4000.0).round() as u16
                })
                .collect();
            let volume = Volume::new(
                "slab",
                dims,
                spacing,
                VoxelData::U16(data.into()),
                ScalarType::U16,
            )
            .unwrap();
            let mut view = view_from(&volume, "ramp", [0.5, -0.6, 0.62], [0.0, 0.0, 1.0], 96, 0.5);
            view.shading.enabled = false;
            let truth = reference::render(&volume, &view, 0.05);
            for (mode, drawing) in [
                (ImageAligned, Marched),
                (ImageAligned, Slices),
                (ObjectAligned, Marched),
                (ObjectAligned, Slices),
            ] {
                let c = config(mode, drawing, Units::blocks(4), Compositing::BackToFront);
                let mut renderer = SliceRenderer::new(gpu, &volume, &view, c).unwrap();
                renderer.render(&view).unwrap();
                let image = renderer.read_back(view.background).unwrap();
                let label = format!("{dims:?} {mode:?} {drawing:?}");
                let db = volslice::metrics::psnr(&image, &truth);
                println!("{label}: {db:.2} dB");
                let tag = label.replace([' ', '[', ']', ','], "_");
                image
                    .save(output_dir().join(format!("slab_{tag}_gpu.png")))
                    .unwrap();
                truth
                    .save(output_dir().join(format!("slab_{tag}_ref.png")))
                    .unwrap();
                if std::panic::catch_unwind(|| {
                    assert_psnr_floor(&label, &image, &truth, [0, 0, 0], slab_floor(&label))
                })
                .is_err()
                {
                    failures.push(label);
                }
            }
        }
    });
    assert!(failures.is_empty(), "below their floors: {failures:?}");
}

/// About 1 dB under lavapipe's measurement, shown beside each. Object-aligned across a 1-voxel
/// z (the one stored slice standing for the slab) is the coarsest: one sample per ray where the
/// reference integrates the oblique path; with the slice's opacity corrected for s/k instead of
/// the slab's thickness it fell to 20.0 dB.
fn slab_floor(label: &str) -> f64 {
    const FLOORS: [(&str, f64); 12] = [
        ("[1, 24, 24] ImageAligned Marched", 49.8),  // 50.86
        ("[1, 24, 24] ImageAligned Slices", 49.8),   // 50.88
        ("[1, 24, 24] ObjectAligned Marched", 49.1), // 50.12
        ("[1, 24, 24] ObjectAligned Slices", 49.1),  // 50.14
        ("[24, 1, 24] ImageAligned Marched", 49.3),  // 50.32
        ("[24, 1, 24] ImageAligned Slices", 49.3),   // 50.34
        ("[24, 1, 24] ObjectAligned Marched", 48.7), // 49.78
        ("[24, 1, 24] ObjectAligned Slices", 48.7),  // 49.76
        ("[24, 24, 1] ImageAligned Marched", 48.9),  // 49.97
        ("[24, 24, 1] ImageAligned Slices", 48.7),   // 49.71
        ("[24, 24, 1] ObjectAligned Marched", 36.4), // 37.44
        ("[24, 24, 1] ObjectAligned Slices", 36.4),  // 37.47
    ];
    FLOORS
        .iter()
        .find(|(name, _)| *name == label)
        .unwrap_or_else(|| panic!("no floor for {label}"))
        .1
}
