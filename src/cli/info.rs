//! `volslice info`: what a volume holds (format, frames, orientation, dims, type, spacing,
//! extent, range, bytes, histogram).

use super::VolumeArgs;
use clap::Args;
use volslice::units::format_bytes;
use volslice::Error;

#[derive(Args)]
pub struct InfoArgs {
    #[command(flatten)]
    volume: VolumeArgs,
    /// Also print the patient-identifying fields a DICOM file holds (name, ID, birth date).
    #[arg(long)]
    show_patient: bool,
}

pub fn run(args: InfoArgs) -> Result<(), Error> {
    let volume = args.volume.load(args.volume.required("info")?, None)?;
    let [x, y, z] = volume.dims();
    let [sx, sy, sz] = volume.spacing();
    let (lo, hi) = volume.value_range();
    println!("volume:   {}", volume.label());
    let provenance = volume.provenance();
    if !provenance.format.is_empty() {
        println!("format:   {}", provenance.format);
    }
    if let Some((frame, frames)) = provenance.frames {
        println!("frames:   {frames} (frame {frame} read; --frame T picks another)");
    }
    match &provenance.orientation {
        Some(note) => println!("orientation: {note}"),
        None if provenance.format.is_empty() => {}
        None => println!("orientation: none stated (the voxel order is shown as stored)"),
    }
    for (key, value) in &provenance.details {
        println!("note:     {key} {value}");
    }
    if args.show_patient {
        for (key, value) in &provenance.patient {
            println!("patient:  {key} {value}");
        }
    } else if !provenance.patient.is_empty() {
        println!(
            "patient:  {} fields withheld (--show-patient prints them)",
            provenance.patient.len()
        );
    }
    println!(
        "dims:     {x} × {y} × {z} ({} voxels)",
        volume.voxel_count()
    );
    println!(
        "type:     {} (held as {} bytes a voxel)",
        volume.source_type(),
        volume.data().bytes_per_voxel()
    );
    println!("spacing:  {sx} × {sy} × {sz}");
    let [ex, ey, ez] = volume.extent();
    println!("extent:   {ex} × {ey} × {ez}");
    println!("range:    {lo} .. {hi}");
    println!(
        "bytes:    {} ({} B)",
        format_bytes(volume.bytes()),
        volume.bytes()
    );
    let hist = volume.histogram(10);
    let bars: Vec<String> = hist.iter().map(|f| format!("{f:.3}")).collect();
    println!("histogram (10 bins, min..max): {}", bars.join(" "));
    Ok(())
}
