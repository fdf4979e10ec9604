//! Prints, as a Markdown table, what the device charges (vkGetImageMemoryRequirements) for one
//! block's 3D image of side 2^N + 1 (a block and its shared border) at each channel count:
//! packed (RG8 for two channels, RGBA8 for three or four) against separate (one R8 image a
//! channel). The layouts of issue 35 are chosen by this and scripts/channels_bench.sh.
//!   cargo run --release --example image_bytes

use std::process::ExitCode;
use volslice::residency::Category;
use volslice::vk::{Format, Gpu, GpuDesc, ImageDesc};

fn main() -> ExitCode {
    let gpu = match Gpu::new(&GpuDesc::new(1 << 30, None)) {
        Ok(gpu) => gpu,
        Err(e) => {
            eprintln!("image_bytes: no device: {e}");
            return ExitCode::FAILURE;
        }
    };
    let bytes = |format, side: u32| {
        gpu.image_bytes(&ImageDesc::new_3d(
            format,
            [side; 3],
            Category::Volume,
            "probe",
        ))
    };
    println!("device: {}", gpu.info().name);
    println!("| block side (image side) | texels | R8 | 2 packed (RG8) | 2 separate | 3 packed (RGBA8) | 3 separate |");
    println!("|---|---|---|---|---|---|---|");
    for side in [8u32, 16, 32, 64] {
        let s = side + 1;
        let row = (|| -> Result<_, volslice::vk::GpuError> {
            Ok((
                bytes(Format::R8_UNORM, s)?,
                bytes(Format::R8G8_UNORM, s)?,
                bytes(Format::R8G8B8A8_UNORM, s)?,
            ))
        })();
        match row {
            Ok((one, two, four)) => println!(
                "| {side} ({s}) | {} | {one} | {two} | {} | {four} | {} |",
                s * s * s,
                2 * one,
                3 * one
            ),
            Err(e) => {
                eprintln!("image_bytes: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    ExitCode::SUCCESS
}
