//! `volslice tf-export`: a TF (a preset, inline points or another tool's file) written as a
//! ParaView colour-map preset over data values, so that it opens in ParaView.

use super::{pair, VolumeArgs};
use clap::Args;
use std::path::{Path, PathBuf};
use volslice::scene::parse_tf_spec;
use volslice::Error;

#[derive(Args)]
pub struct TfExportArgs {
    /// The volume whose value range the TF's [0, 1] spans (or give --range).
    #[command(flatten)]
    volume: VolumeArgs,
    #[arg(long, help = super::tf_help())]
    tf: String,
    /// Data values LO,HI that v = 0 and v = 1 stand for (default: the volume's min..max).
    #[arg(long, value_parser = pair, allow_hyphen_values = true)]
    range: Option<[f64; 2]>,
    /// The ParaView preset to write (.json).
    #[arg(short, long)]
    output: PathBuf,
}

pub fn run(args: TfExportArgs) -> Result<(), Error> {
    volslice::output::check_target(&args.output)?;
    let range = match (args.range, &args.volume.volume) {
        (Some([lo, hi]), _) => (lo, hi),
        (None, Some(spec)) => args.volume.load(spec, None)?.value_range(),
        (None, None) => {
            return Err(Error::Usage(
                "tf-export needs the data values the TF spans: a VOLUME or --range LO,HI".into(),
            ))
        }
    };
    volslice::scene::check_range(range.0, range.1)
        .map_err(|e| Error::Scene(format!("range {e}")))?;
    let tf = parse_tf_spec(&args.tf, Path::new(""))
        .and_then(|spec| spec.resolve(range))
        .map_err(|e| Error::Scene(format!("--tf {e}")))?;
    let name = Path::new(&args.tf)
        .file_stem()
        .map_or("volslice".into(), |s| s.to_string_lossy().into_owned());
    super::write_text(
        &args.output,
        &volslice::tf_file::to_paraview(&tf, range, &name),
    )?;
    note!(
        "wrote {} ({} points over {}..{})",
        args.output.display(),
        tf.points().len(),
        range.0,
        range.1
    );
    Ok(())
}
