//! Prints the PSNR in dB of two PNGs of the same size (`inf` when identical); used by
//! scripts/golden.sh to compare a refactor's images with the old ones. `--max` prints the
//! largest difference of a component instead, in units of 8 bits (scripts/et_bench.sh).

use std::process::ExitCode;

fn main() -> ExitCode {
    let mut paths: Vec<String> = std::env::args().skip(1).collect();
    let max = paths.first().is_some_and(|p| p == "--max");
    if max {
        paths.remove(0);
    }
    let [a, b] = paths.as_slice() else {
        eprintln!("usage: psnr [--max] A.png B.png");
        return ExitCode::from(2);
    };
    let open = |path: &str| {
        image::open(path)
            .map(|i| i.to_rgb8())
            .map_err(|e| format!("{path}: {e}"))
    };
    match (open(a), open(b)) {
        (Ok(a), Ok(b)) if a.dimensions() == b.dimensions() && max => {
            println!("{}", volslice::metrics::max_abs_diff(&a, &b));
            ExitCode::SUCCESS
        }
        (Ok(a), Ok(b)) if a.dimensions() == b.dimensions() => {
            let db = volslice::metrics::psnr(&a, &b);
            println!(
                "{}",
                if db.is_infinite() {
                    "inf".to_string()
                } else {
                    format!("{db:.2}")
                }
            );
            ExitCode::SUCCESS
        }
        (Ok(_), Ok(_)) => {
            eprintln!("{a} and {b} differ in size");
            ExitCode::FAILURE
        }
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}
