//! The CPU parts besides the planner: NRRD reading (raw and gzip), gradient texels, LUT baking
//! and one frame's slice geometry. `cargo bench --bench cpu`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use flate2::{write::GzEncoder, Compression};
use glam::DVec3;
use std::io::Write;
use volslice::gradient;
use volslice::slicing;
use volslice::transfer::{TransferFunction, LUT_ENTRIES};
use volslice::volume::{self, synthetic, LoadOptions};

fn nrrd_read(c: &mut Criterion) {
    let volume = synthetic::from_spec("marschner-lobb:256").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let header = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 256 256 256\nspacings: 1 1 1\n";
    let raw = dir.path().join("raw.nrrd");
    let mut bytes = format!("{header}encoding: raw\n\n").into_bytes();
    bytes.extend_from_slice(&volume.le_bytes());
    std::fs::write(&raw, &bytes).unwrap();
    let gz = dir.path().join("gz.nrrd");
    let mut encoder = GzEncoder::new(
        format!("{header}encoding: gzip\n\n").into_bytes(),
        Compression::default(),
    );
    encoder.write_all(&volume.le_bytes()).unwrap();
    std::fs::write(&gz, encoder.finish().unwrap()).unwrap();
    let mut group = c.benchmark_group("nrrd read 256³ u8");
    group.sample_size(10);
    group.throughput(Throughput::Bytes(volume.bytes()));
    for (name, path) in [("raw", raw), ("gzip", gz)] {
        group.bench_function(name, |b| {
            b.iter(|| volume::load(path.to_str().unwrap(), &LoadOptions::default()).unwrap())
        });
    }
    group.finish();
}

fn gradients(c: &mut Criterion) {
    let volume = synthetic::from_spec("marschner-lobb:128").unwrap();
    let mut group = c.benchmark_group("gradient texels");
    group.sample_size(10);
    group.throughput(Throughput::Elements(volume.voxel_count() as u64));
    group.bench_function("marschner-lobb 128³", |b| {
        b.iter(|| {
            let [nx, ny, nz] = volume.dims();
            let mut sum = 0.0;
            for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        sum += gradient::encode(&volume, [i, j, k], (0.0, 255.0))[3];
                    }
                }
            }
            sum
        })
    });
    group.finish();
}

fn lut(c: &mut Criterion) {
    let tf = TransferFunction::preset("ct-bone").unwrap();
    let mut group = c.benchmark_group("lut");
    group.throughput(Throughput::Elements(LUT_ENTRIES as u64));
    group.bench_function("bake 4096 entries", |b| b.iter(|| tf.bake_lut(LUT_ENTRIES)));
    // Issue 15 asks for a TF change to rebuild the pre-integration table in ≤ 30 ms.
    group.bench_function("pre-integration table 256²", |b| {
        b.iter(|| volslice::transfer::preintegration_table(&tf, 256))
    });
    group.finish();
}

fn geometry(c: &mut Criterion) {
    let mut group = c.benchmark_group("slice geometry");
    let dir = DVec3::new(0.3, -0.5, 0.8);
    group.bench_function("image-aligned 256³ box, step 1", |b| {
        b.iter(|| {
            let slices = slicing::image_aligned([256.0; 3], dir, 1.0, f64::NEG_INFINITY);
            let mut out = Vec::new();
            slicing::triangulate(&slices, &mut out, |p, layer| {
                [p.x as f32, p.y as f32, p.z as f32, layer as f32]
            });
            out.len()
        })
    });
    group.finish();
}

/// Sort-last compositing's arithmetic alone (issue 38): one 1024² premultiplied RGBA image
/// "over" another, what each round of the reduction does per pixel.
fn composite(c: &mut Criterion) {
    let pixels = 1024 * 1024;
    let front: Vec<f32> = (0..4 * pixels).map(|i| (i % 7) as f32 / 8.0).collect();
    let mut back = vec![0.25f32; 4 * pixels];
    let mut group = c.benchmark_group("composite");
    group.throughput(Throughput::Elements(pixels as u64));
    group.bench_function("over, 1024² RGBA f32", |b| {
        b.iter(|| volslice::composite::over(&front, &mut back))
    });
    group.finish();
}

criterion_group!(benches, nrrd_read, gradients, lut, geometry, composite);
criterion_main!(benches);
