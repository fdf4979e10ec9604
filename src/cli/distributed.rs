//! `render --distributed`: sort-last rendering over MPI (issue 38). Each rank draws the blocks
//! of its own kd-region under its own budget into premultiplied RGBA over transparency; the
//! ranks' images are reduced with "over" in visibility order onto rank 0, which puts them over
//! the background and writes the PNG and the report. A rank that fails ends the job on every
//! rank (MPI_Abort), saying which rank and why.

use super::bench::BenchArgs;
use super::render::RenderArgs;
#[cfg(not(feature = "mpi"))]
use volslice::Error;

/// What a build without MPI says to `--distributed`.
#[cfg(not(feature = "mpi"))]
fn without_mpi(command: &str) -> Error {
    Error::Usage(format!(
        "--distributed needs volslice built with MPI: `cargo build --release --features mpi` (Debian/Ubuntu: apt-get install openmpi-bin libopenmpi-dev libclang-dev), then `mpirun -np N volslice {command} … --distributed`"
    ))
}

#[cfg(not(feature = "mpi"))]
pub fn run(_args: RenderArgs) -> Result<(), Error> {
    Err(without_mpi("render"))
}

#[cfg(not(feature = "mpi"))]
pub fn bench(_args: BenchArgs) -> Result<(), Error> {
    Err(without_mpi("bench"))
}

#[cfg(feature = "mpi")]
pub use with_mpi::{bench, run};

#[cfg(feature = "mpi")]
mod with_mpi {
    use super::{BenchArgs, RenderArgs};
    use mpi::collective::{SystemOperation, UserOperation};
    use mpi::topology::{Color, Communicator, SimpleCommunicator};
    use mpi::traits::*;
    use std::time::Instant;
    use volslice::blocking::split::KdSplit;
    use volslice::config::RenderConfig;
    use volslice::render::report::ResidencyReport;
    use volslice::render::SliceRenderer;
    use volslice::sort_last::{self, Composited, Ranks};
    use volslice::voxel_frame::VoxelFrame;
    use volslice::Error;

    /// One rank's figures, gathered on rank 0: budget, held, peak (bytes), render, composite
    /// and wait (µs), and the bytes of the image it contributes.
    const FIGURES: usize = 7;

    /// `sort_last::Ranks` over an MPI communicator.
    pub struct MpiRanks<'a> {
        pub world: &'a SimpleCommunicator,
    }

    /// Runs `job` on every rank of `mpirun`'s world (one rank without it); a rank whose job
    /// fails ends the job on every rank (the others may be waiting in a collective), naming
    /// itself and the reason.
    pub fn on_every_rank(job: impl FnOnce(&MpiRanks) -> Result<(), Error>) -> Result<(), Error> {
        let universe = mpi::initialize()
            .ok_or_else(|| Error::Usage("--distributed: MPI was already initialised".into()))?;
        let world = universe.world();
        let ranks = MpiRanks { world: &world };
        let fail_here =
            std::env::var("VOLSLICE_TEST_FAIL_RANK").ok() == Some(ranks.rank().to_string());
        let outcome = match fail_here {
            true => Err(Error::Scene(
                "failed on purpose (VOLSLICE_TEST_FAIL_RANK)".into(),
            )),
            false => job(&ranks),
        };
        match outcome {
            Ok(()) => Ok(()),
            Err(e) => {
                eprintln!(
                    "error: rank {} of {}: {}",
                    ranks.rank(),
                    ranks.size(),
                    volslice::untrusted::escape_lines(&e.to_string())
                );
                world.abort(1)
            }
        }
    }

    impl Ranks for MpiRanks<'_> {
        fn rank(&self) -> usize {
            self.world.rank() as usize
        }

        fn size(&self) -> usize {
            self.world.size() as usize
        }

        fn max(&self, value: u64) -> u64 {
            let mut largest = 0u64;
            self.world
                .all_reduce_into(&value, &mut largest, SystemOperation::max());
            largest
        }

        fn gather(&self, figures: &[u64]) -> Vec<u64> {
            let root = self.world.process_at_rank(0);
            if self.rank() != 0 {
                root.gather_into(figures);
                return Vec::new();
            }
            let mut all = vec![0u64; figures.len() * self.size()];
            root.gather_into_root(figures, &mut all[..]);
            all
        }

        fn composite(&self, order: &[usize], mine: &[f32], projects: bool) -> Composited {
            let (rank, size) = (self.rank(), self.size());
            let mut order = order.to_vec();
            if std::env::var("VOLSLICE_TEST_SWAP_ORDER").is_ok_and(|v| v == "1") && size >= 2 {
                order.swap(0, 1);
            }
            // MPI reduces a non-commutative operation in rank order: a communicator ranked
            // front to back makes "over" put each image in front of those behind it.
            let position = order
                .iter()
                .position(|&r| r == rank)
                .expect("every rank is in the order");
            let ordered = self
                .world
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
            self.world.barrier();
            let wait_us = wait_started.elapsed().as_micros() as u64;
            let composite_started = Instant::now();
            let mut image = Vec::new();
            match position as i32 == root {
                true => {
                    image = vec![0.0f32; mine.len()];
                    ordered
                        .process_at_rank(root)
                        .reduce_into_root(mine, &mut image[..], op)
                }
                false => ordered.process_at_rank(root).reduce_into(mine, op),
            }
            Composited {
                image,
                wait_us,
                composite_us: composite_started.elapsed().as_micros() as u64,
            }
        }
    }

    pub fn run(args: RenderArgs) -> Result<(), Error> {
        on_every_rank(|ranks| render_rank(ranks, &args))
    }

    /// `bench --distributed`: every rank runs the same sweep; rank 0 shows the progress and
    /// writes the rows, with every rank's figures.
    pub fn bench(args: BenchArgs) -> Result<(), Error> {
        on_every_rank(|ranks| {
            let root = ranks.rank() == 0;
            let config = args.sweep()?;
            let bar = match root {
                true => super::super::bench::progress_bar(&config),
                false => indicatif::ProgressBar::hidden(),
            };
            let results = volslice::bench::run_distributed(
                &config,
                &|volume| {
                    bar.set_message(volume.to_string());
                    bar.inc(1);
                },
                ranks,
            )?;
            bar.finish_and_clear();
            match root {
                true => args.write(&results),
                false => Ok(()),
            }
        })
    }

    fn render_rank(ranks: &MpiRanks, args: &RenderArgs) -> Result<(), Error> {
        let (rank, size) = (ranks.rank(), ranks.size());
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
        let view = scene.view(volume);
        let split = sort_last::split(volume, &view, &base, size, args.split)?;
        let config = RenderConfig {
            region: Some(split.regions()[rank]),
            ..base
        };
        let gpu = args.device.open(scene.budget)?;
        // Render time here runs from making the renderer (the reads, the plan and the upload)
        // to the image read back: what this one image cost the rank.
        let started = Instant::now();
        let mut renderer = SliceRenderer::new(&gpu, volume, &view, config)?;
        let made_us = started.elapsed().as_micros() as u64;
        let voxels = VoxelFrame::new(volume.dims(), volume.spacing());
        let frame = sort_last::frame(ranks, &split, &mut renderer, &view, &voxels)?;
        let report = ResidencyReport::of_render(&gpu, Some(&renderer), Some(volume), None);
        let figures: [u64; FIGURES] = [
            report.budget,
            report.held,
            report.peak,
            made_us + frame.render_us,
            frame.composite_us,
            frame.wait_us,
            frame.sent_bytes,
        ];
        let all = ranks.gather(&figures);
        if rank != 0 {
            return Ok(());
        }
        let image =
            volslice::composite::onto_background(&frame.image, scene.image, view.background);
        volslice::output::write_png(&image, &output)?;
        note!(
            "wrote {} ({size} ranks composited front to back: {:?})",
            output.display(),
            frame.order
        );
        rank_report(args, &report, &split, &all, &frame.order)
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
}
