//! `volslice info`: what a volume holds (format, frames, orientation, dims, type, spacing,
//! extent, range, bytes, histogram).

use super::args::ChannelArg;
use super::{Opened, VolumeArgs};
use clap::Args;
use volslice::source::store::StoreVolume;
use volslice::source::{Shape, VolumeSource};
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
    let spec = args.volume.required("info")?;
    // What `open` read is described: a file is read once.
    let volume = match args.volume.open(spec, None)? {
        Opened::Store(store) => return describe_store(&store),
        Opened::Memory(volume) => volume,
        Opened::Channels(channels) => {
            for (c, channel) in channels.channels().iter().enumerate() {
                let (lo, hi) = channel.value_range();
                println!("channel {c}: values {lo} .. {hi}");
            }
            match channels.volumes() {
                Some(volumes) => Box::new(volumes[0].clone()),
                // Streamed channels: the store is described as its channel 0 is.
                None => {
                    let first = VolumeArgs {
                        channel: Some(ChannelArg::One(0)),
                        ..args.volume.clone()
                    };
                    match first.open(spec, None)? {
                        Opened::Store(store) => return describe_store(&store),
                        Opened::Memory(volume) => volume,
                        Opened::Channels(_) => {
                            return Err(volslice::volume::VolumeError::new(
                                spec,
                                "several channels opened where channel 0 was asked for",
                            )
                            .into())
                        }
                    }
                }
            }
        }
    };
    let [x, y, z] = volume.dims();
    let [sx, sy, sz] = volume.spacing();
    let (lo, hi) = volume.value_range();
    println!("volume:   {}", volume.label());
    let provenance = volume.provenance();
    if !provenance.format.is_empty() {
        println!("format:   {}", provenance.format);
    }
    if let Some((frame, frames)) = provenance.frames {
        println!("time:     {frames} time points (t = {frame} read; --time T picks another)");
    }
    if let Some((channel, channels)) = provenance.channels {
        println!("channels: {channels} (channel {channel} read; --channel C picks another)");
    }
    match &provenance.orientation {
        Some(note) => println!("orientation: {note}"),
        None if provenance.format.is_empty() => {}
        None => println!("orientation: none stated (the voxel order is shown as stored)"),
    }
    if let Some([r, a, s]) = volume.ras_mm([0.0; 3]) {
        println!("origin:   voxel (0, 0, 0) at RAS ({r:.3}, {a:.3}, {s:.3}) mm");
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
    match &provenance.value_unit {
        Some(unit) => println!("range:    {lo} .. {hi} {unit}"),
        None => println!("range:    {lo} .. {hi}"),
    }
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

/// A streamed store, from its metadata and statistics (and its coarsest level's histogram).
fn describe_store(store: &StoreVolume) -> Result<(), Error> {
    let [x, y, z] = store.dims();
    let [sx, sy, sz] = Shape::spacing(store);
    let (lo, hi) = VolumeSource::value_range(store);
    println!("volume:   {}", Shape::label(store));
    for (key, value) in store.describe() {
        println!("{:<9} {value}", format!("{key}:"));
    }
    println!("dims:     {x} × {y} × {z} ({} voxels)", x * y * z);
    println!("spacing:  {sx} × {sy} × {sz}");
    let [ex, ey, ez] = Shape::extent(store);
    println!("extent:   {ex} × {ey} × {ez}");
    println!("range:    {lo} .. {hi}");
    let bytes = (x * y * z * store.kind().bytes()) as u64;
    println!("bytes:    {} ({bytes} B) at level 0", format_bytes(bytes));
    let bars: Vec<String> = store
        .histogram(10)?
        .iter()
        .map(|f| format!("{f:.3}"))
        .collect();
    println!("histogram (10 bins, coarsest level): {}", bars.join(" "));
    if let Some(report) = store.cache_report() {
        println!(
            "read:     {} chunks, {}",
            report.chunks_read,
            format_bytes(report.bytes_read)
        );
    }
    Ok(())
}
