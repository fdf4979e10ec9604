//! `render --distributed`: sort-last rendering over MPI (issue 38). Each rank draws the blocks
//! of its own kd-region under its own budget into premultiplied RGBA over transparency; the
//! ranks' images are reduced with "over" in visibility order onto rank 0, which puts them over
//! the background and writes the PNG and the report. A rank that fails ends the job on every
//! rank (MPI_Abort), saying which rank and why.

use super::render::RenderArgs;
#[cfg(not(feature = "mpi"))]
use volslice::Error;

/// What a build without MPI says to `--distributed`.
#[cfg(not(feature = "mpi"))]
pub fn run(_args: RenderArgs) -> Result<(), Error> {
    Err(Error::Usage(
        "--distributed needs volslice built with MPI: `cargo build --release --features mpi` (Debian/Ubuntu: apt-get install openmpi-bin libopenmpi-dev libclang-dev), then `mpirun -np N volslice render … --distributed`".into(),
    ))
}

#[cfg(feature = "mpi")]
pub use with_mpi::run;

#[cfg(feature = "mpi")]
mod with_mpi {
    use super::RenderArgs;
    use mpi::collective::UserOperation;
    use mpi::topology::{Color, Communicator, SimpleCommunicator};
    use mpi::traits::*;
    use std::time::Instant;
    use volslice::blocking::split::KdSplit;
    use volslice::blocking::BlockGrid;
    use volslice::config::RenderConfig;
    use volslice::render::report::ResidencyReport;
    use volslice::render::SliceRenderer;
    use volslice::voxel_frame::VoxelFrame;
    use volslice::Error;

    /// One rank's figures, gathered on rank 0: budget, held, peak (bytes), render, composite
    /// and wait (µs), and the bytes of the image it contributes.
    type RankFigures = [u64; 7];
    const FIGURES: usize = 7;

    pub fn run(args: RenderArgs) -> Result<(), Error> {
        let universe = mpi::initialize()
            .ok_or_else(|| Error::Usage("--distributed: MPI was already initialised".into()))?;
        let world = universe.world();
        let (rank, size) = (world.rank(), world.size());
        match render_rank(&world, &args) {
            Ok(()) => Ok(()),
            Err(e) => {
                // The others may be waiting in a collective: end them all, with the reason.
                eprintln!(
                    "error: rank {rank} of {size}: {}",
                    volslice::untrusted::escape_lines(&e.to_string())
                );
                world.abort(1)
            }
        }
    }

    fn render_rank(world: &SimpleCommunicator, args: &RenderArgs) -> Result<(), Error> {
        let (rank, size) = (world.rank() as usize, world.size() as usize);
        if std::env::var("VOLSLICE_TEST_FAIL_RANK").ok() == Some(rank.to_string()) {
            return Err(Error::Scene(
                "failed on purpose (VOLSLICE_TEST_FAIL_RANK)".into(),
            ));
        }
        let output = args.output.clone().unwrap_or_else(|| "render.png".into());
        if rank == 0 {
            super::super::check_outputs(&[&output], &[args.report.as_ref()])?;
        }
        let (scene, spec) = args.scene_and_volume()?;
        let opened = args.volume.open(&spec, Some(&scene))?;
        let volume = opened.source();
        let base = args.config(&scene, volume)?;
        if base.blend.projects() && volume.channel_count() > 1 {
            return Err(Error::Usage(
                "--distributed with --blend max|min takes one channel: several channels' extremes are resolved together, not distributed yet".into(),
            ));
        }
        let Some(log2) = base.units.log2() else {
            return Err(Error::Usage(
                "--distributed divides the volume by blocks: give a --block-size above 0".into(),
            ));
        };
        // Balanced by voxels: a rank's blocks hold about as many as another's.
        let grid = BlockGrid::new(volume.dims(), log2);
        let split = KdSplit::new(&grid, size, |b| {
            grid.cells(b).iter().map(|&c| c.max(1) as f64).product()
        })
        .map_err(|e| Error::Usage(format!("--distributed over {size} ranks: {e}")))?;
        let config = RenderConfig {
            region: Some(split.regions()[rank]),
            ..base
        };
        let gpu = args.device.open(scene.budget)?;
        let view = scene.view(volume);
        let started = Instant::now();
        let mut renderer = SliceRenderer::new(&gpu, volume, &view, config)?;
        renderer.render(&view)?;
        let colour = renderer.read_back_premultiplied()?;
        // Max and min: each pixel's extreme value travels with its colour.
        let mine = match renderer.read_back_projection()? {
            Some(values) => volslice::composite::with_values(&values, &colour),
            None => colour,
        };
        let render_us = started.elapsed().as_micros() as u64;

        let eye = VoxelFrame::new(volume.dims(), volume.spacing()).index_of(view.camera.eye);
        let projects = config.blend.projects();
        let (composited, order, wait_us, composite_us) =
            composite(world, &split, eye, &mine, projects);
        let composited = match projects {
            true => volslice::composite::extreme_colours(&composited),
            false => composited,
        };
        let report = ResidencyReport::of_render(&gpu, Some(&renderer), Some(volume), None);
        let sent = (mine.len() * 4) as u64;
        let figures: RankFigures = [
            report.budget,
            report.held,
            report.peak,
            render_us,
            composite_us,
            wait_us,
            sent,
        ];
        let world_root = world.process_at_rank(0);
        if rank != 0 {
            world_root.gather_into(&figures[..]);
            return Ok(());
        }
        let mut all = vec![0u64; FIGURES * size];
        world_root.gather_into_root(&figures[..], &mut all[..]);
        let image = volslice::composite::onto_background(&composited, scene.image, view.background);
        volslice::output::write_png(&image, &output)?;
        note!(
            "wrote {} ({size} ranks composited front to back: {:?})",
            output.display(),
            order
        );
        rank_report(args, &report, &split, &all, &order)
    }

    /// Rank 0's account of every rank (region, budget, held and peak, times, bytes) on stderr
    /// and, with `--report`, in its residency report's `distributed` section.
    fn rank_report(
        args: &RenderArgs,
        report: &ResidencyReport,
        split: &KdSplit,
        all: &[u64],
        order: &[usize],
    ) -> Result<(), Error> {
        let ranks: Vec<serde_json::Value> = all
            .chunks_exact(FIGURES)
            .enumerate()
            .map(|(r, f)| {
                let region = split.regions()[r];
                serde_json::json!({
                    "rank": r,
                    "region_blocks": { "lo": region.lo, "hi": region.hi },
                    "budget": f[0], "held": f[1], "peak": f[2],
                    "render_ms": f[3] as f64 / 1e3, "composite_ms": f[4] as f64 / 1e3,
                    "wait_ms": f[5] as f64 / 1e3, "image_bytes": f[6],
                })
            })
            .collect();
        for r in &ranks {
            note!(
                "rank {}: blocks {}..{}, held {} of {} B (peak {}), render {} ms, wait {} ms, composite {} ms",
                r["rank"],
                r["region_blocks"]["lo"],
                r["region_blocks"]["hi"],
                r["held"],
                r["budget"],
                r["peak"],
                r["render_ms"],
                r["wait_ms"],
                r["composite_ms"]
            );
        }
        if let Some(path) = &args.report {
            let mut json: serde_json::Value =
                serde_json::from_str(&report.to_json()).expect("the report is JSON");
            json["distributed"] = serde_json::json!({
                "ranks": ranks,
                "order_front_to_back": order,
                "budget_is_per_rank": true,
            });
            let text = serde_json::to_string_pretty(&json).expect("JSON");
            volslice::output::write_text(path, &text)?;
        }
        Ok(())
    }

    /// The ranks' images composited front to back from `eye` onto rank 0 (whose result this
    /// is; the others get zeros): (the image, the order, the wait for the slowest rank and the
    /// compositing, in µs).
    fn composite(
        world: &SimpleCommunicator,
        split: &KdSplit,
        eye: [f64; 3],
        mine: &[f32],
        projects: bool,
    ) -> (Vec<f32>, Vec<usize>, u64, u64) {
        let (rank, size) = (world.rank() as usize, world.size() as usize);
        // Ranks ordered front to back along the view; MPI reduces a non-commutative operation
        // in rank order, so "over" then puts each image in front of those behind it.
        let mut order = split.front_to_back(eye);
        if std::env::var("VOLSLICE_TEST_SWAP_ORDER").is_ok_and(|v| v == "1") && size >= 2 {
            order.swap(0, 1);
        }
        let position = order
            .iter()
            .position(|&r| r == rank)
            .expect("every rank is in the order");
        let ordered = world
            .split_by_color_with_key(Color::with_value(0), position as i32)
            .expect("every rank has the one colour");
        let root = order
            .iter()
            .position(|&r| r == 0)
            .expect("rank 0 is in the order") as i32;
        let over = UserOperation::associative(|front, back| {
            let front: &[f32] = front.downcast().expect("f32 images");
            let back: &mut [f32] = back.downcast().expect("f32 images");
            volslice::composite::over(front, back);
        });
        // Max and min: the larger extreme wins, whatever the order.
        let extreme = UserOperation::commutative(|x, acc| {
            let x: &[f32] = x.downcast().expect("f32 images");
            let acc: &mut [f32] = acc.downcast().expect("f32 images");
            volslice::composite::extreme(x, acc);
        });
        let op = match projects {
            true => &extreme,
            false => &over,
        };
        // The wait for the slowest rank, apart from the compositing itself.
        let wait_started = Instant::now();
        world.barrier();
        let wait_us = wait_started.elapsed().as_micros() as u64;
        let composite_started = Instant::now();
        let mut composited = vec![0.0f32; mine.len()];
        match position as i32 == root {
            true => ordered
                .process_at_rank(root)
                .reduce_into_root(mine, &mut composited[..], op),
            false => ordered.process_at_rank(root).reduce_into(mine, op),
        }
        let composite_us = composite_started.elapsed().as_micros() as u64;

        (composited, order, wait_us, composite_us)
    }
}
