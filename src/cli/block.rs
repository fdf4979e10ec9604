//! `volslice block`: the analog of the paper's Table 1 from the CPU planner alone (no device),
//! and the Figure 6 map of the plan.

use super::{figures, pair, write_png, VolumeArgs};
use clap::Args;
use std::path::PathBuf;
use volslice::blocking::{self, BlockGrid, FixedCosts, Plan};
use volslice::scene::parse_tf_spec;
use volslice::units::parse_bytes;
use volslice::volume::Volume;
use volslice::Error;

#[derive(Args)]
pub struct BlockArgs {
    #[command(flatten)]
    volume: VolumeArgs,
    /// Bytes for the blocks: a size (256MiB) or a percentage of the original (14%).
    #[arg(long, default_value = "100%", value_parser = size_or_share)]
    budget: SizeOrShare,
    /// Block side in voxels: 8, 16, 32, 64 or 128.
    #[arg(long, default_value_t = 32, value_parser = blocked_side)]
    block_size: u32,
    /// Count blocks empty under this TF (as --tf of render) as not resident.
    #[arg(long)]
    tf: Option<String>,
    /// Value range LO,HI for --tf (default: the data's min..max).
    #[arg(long, value_parser = pair)]
    range: Option<[f64; 2]>,
    /// Write the table as JSON here instead of printing it (`-`: standard output).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Draw the plan as in Figure 6: the middle z-slice with each block outlined in its level's colour.
    #[arg(long)]
    map: Option<PathBuf>,
}

/// A byte count, or a share of the volume's bytes.
#[derive(Clone, Copy, Debug)]
enum SizeOrShare {
    Bytes(u64),
    Percent(f64),
}

fn size_or_share(text: &str) -> Result<SizeOrShare, String> {
    match text.strip_suffix('%') {
        Some(p) => match p.trim().parse::<f64>() {
            Ok(p) if p.is_finite() && p >= 0.0 => Ok(SizeOrShare::Percent(p)),
            _ => Err(format!(
                "'{text}': a size (e.g. 256MiB) or a finite share N% of at least 0"
            )),
        },
        None => parse_bytes(text).map(SizeOrShare::Bytes),
    }
}

fn blocked_side(text: &str) -> Result<u32, String> {
    match super::block_side(text)? {
        0 => Err(format!("'{text}': 8, 16, 32, 64 or 128")),
        n => Ok(n),
    }
}

#[derive(serde::Serialize)]
struct BlockTable {
    volume: String,
    dims: [usize; 3],
    block_size: usize,
    blocks: usize,
    original_bytes: u64,
    lossless_3n_bytes: u64,
    budget_bytes: u64,
    at_budget_3n_bytes: u64,
    lossless_2n_bytes_one_stack: u64,
    rms_error: f64,
    per_level: Vec<usize>,
    empty: usize,
    planner_ms: f64,
}

pub fn run(args: BlockArgs) -> Result<(), Error> {
    let map: Vec<&std::path::Path> = args.map.iter().map(|p| p.as_path()).collect();
    super::check_outputs(&map, &[])?;
    let volume = args.volume.load(args.volume.required("block")?, None)?;
    let budget = match args.budget {
        SizeOrShare::Bytes(b) => b,
        SizeOrShare::Percent(p) => (volume.bytes() as f64 * p / 100.0) as u64,
    };
    let (table, plan) = plan_table(&volume, &args, budget)?;
    if let Some(path) = &args.report {
        let json = serde_json::to_string_pretty(&table).expect("the table serialises") + "\n";
        super::write_text(path, &json)?;
    } else {
        print_table(&table, &volume);
    }
    if let Some(path) = &args.map {
        write_png(&figures::block_map(&volume, &plan), path)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Plans the blocks losslessly and at the budget; the table and the plan at the budget.
fn plan_table(volume: &Volume, args: &BlockArgs, budget: u64) -> Result<(BlockTable, Plan), Error> {
    let log2 = args.block_size.trailing_zeros();
    let started = std::time::Instant::now();
    let grid = BlockGrid::new(volume.dims(), log2);
    let errors = blocking::level_errors(volume, &grid);
    let empty = match &args.tf {
        Some(tf) => {
            let range = args.range.map_or(volume.value_range(), |[lo, hi]| (lo, hi));
            let tf = parse_tf_spec(tf, std::path::Path::new(""))
                .and_then(|spec| spec.resolve(range))
                .map_err(|e| Error::Scene(format!("--tf {e}")))?;
            blocking::empty_blocks(&blocking::block_ranges(volume, &grid), &tf, range)
        }
        None => vec![false; grid.len()],
    };
    let bpv = volume.data().bytes_per_voxel() as u64;
    let data_bytes = |b: blocking::BlockIndex, level: u32| {
        grid.extent(b, level).iter().product::<usize>() as u64 * bpv
    };
    let plan_at = |bytes| {
        blocking::plan(
            &grid,
            &errors,
            &empty,
            bytes,
            FixedCosts::default(),
            &data_bytes,
        )
    };
    let lossless = plan_at(u64::MAX).expect("an unlimited budget fits");
    let plan = plan_at(budget).map_err(|e| Error::BudgetTooSmall {
        budget,
        minimum: e.minimum,
        detail: "blocks at their coarsest level".into(),
    })?;
    let table = BlockTable {
        volume: volume.label().to_string(),
        dims: volume.dims(),
        block_size: grid.side(),
        blocks: grid.len(),
        original_bytes: volume.bytes(),
        lossless_3n_bytes: lossless.block_bytes,
        budget_bytes: budget,
        at_budget_3n_bytes: plan.block_bytes,
        lossless_2n_bytes_one_stack: blocking::lossless_2n_bytes(volume, &grid),
        rms_error: plan.rms_error(),
        per_level: plan.per_level.clone(),
        empty: plan.empty,
        planner_ms: started.elapsed().as_secs_f64() * 1e3,
    };
    Ok((table, plan))
}

fn print_table(table: &BlockTable, volume: &Volume) {
    let original = table.original_bytes;
    let mb = |b: u64| b as f64 / (1u64 << 20) as f64;
    let share = |b: u64| 100.0 * b as f64 / original as f64;
    let [x, y, z] = table.dims;
    println!(
        "{} ({x}×{y}×{z}), blocks of {}³: {} ({} empty)",
        table.volume, table.block_size, table.blocks, table.empty
    );
    println!(
        "  original                  {:>9.2} MiB  100.0 %",
        mb(original)
    );
    println!(
        "  2^3N lossless             {:>9.2} MiB  {:>5.1} %",
        mb(table.lossless_3n_bytes),
        share(table.lossless_3n_bytes)
    );
    println!(
        "  2^3N at budget {:>9.2} MiB {:>9.2} MiB  {:>5.1} %",
        mb(table.budget_bytes),
        mb(table.at_budget_3n_bytes),
        share(table.at_budget_3n_bytes)
    );
    println!(
        "  2^2N lossless (one stack) {:>9.2} MiB  {:>5.1} %",
        mb(table.lossless_2n_bytes_one_stack),
        share(table.lossless_2n_bytes_one_stack)
    );
    println!(
        "  RMS error at budget       {:.4} (data units; range {:?})",
        table.rms_error,
        volume.value_range()
    );
    println!(
        "  blocks per level (0 = 1 voxel … {} = full): {:?}",
        table.block_size.trailing_zeros(),
        table.per_level
    );
    println!(
        "  planner: {:.0} ms (eq. 10 for every block and level, then the greedy plan)",
        table.planner_ms
    );
}
