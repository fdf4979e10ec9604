//! The blocking planner on Marschner–Lobb 256³ and 512³ (u8): eq. 10 for every block and
//! level, then the greedy plan to half the data bytes. `cargo bench --bench planner`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use volslice::blocking::{self, BlockGrid, FixedCosts};
use volslice::volume::synthetic;

fn planner(c: &mut Criterion) {
    let mut group = c.benchmark_group("planner");
    group.sample_size(10);
    for n in [256usize, 512] {
        let volume = synthetic::from_spec(&format!("marschner-lobb:{n}")).unwrap();
        group.throughput(Throughput::Bytes(volume.bytes()));
        group.bench_function(format!("marschner-lobb {n}³ to 50 %"), |b| {
            b.iter(|| {
                let grid = BlockGrid::new(volume.dims(), 5);
                let errors = blocking::level_errors(&volume, &grid);
                let empty = vec![false; grid.len()];
                let bytes = |block: blocking::BlockIndex, level: u32| {
                    grid.extent(block, level).iter().product::<usize>() as u64
                };
                blocking::plan(
                    &grid,
                    &errors,
                    &empty,
                    volume.bytes() / 2,
                    FixedCosts::default(),
                    &bytes,
                )
                .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, planner);
criterion_main!(benches);
