//! Which reader a path goes to (by its name, or what a folder holds), and `load`: the file read
//! and brought to RAS where it states its orientation.

use super::data::{Selection, Volume, VolumeError};
use super::options::LoadOptions;
use super::{dicom, metaimage, nii, nrrd, ome_zarr, raw, reorient, synthetic, tiff_stack};

/// The file formats a path is read as, by its name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Dicom,
    Nrrd,
    Nifti,
    MetaImage,
    OmeZarr,
    Tiff,
    Raw,
}

impl Format {
    /// The format of `path` by its extension (`.nii.gz` as NIfTI); a directory is a TIFF
    /// series; anything else is raw.
    pub fn of(path: &std::path::Path) -> Format {
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_ascii_lowercase();
        let ends = |suffixes: &[&str]| suffixes.iter().any(|s| name.ends_with(s));
        if ends(&[".nrrd", ".nhdr"]) {
            Format::Nrrd
        } else if ends(&[".nii", ".nii.gz", ".hdr", ".hdr.gz"]) {
            Format::Nifti
        } else if ends(&[".mhd", ".mha"]) {
            Format::MetaImage
        } else if ome_zarr::is_store(path) {
            Format::OmeZarr
        } else if ends(&[".tif", ".tiff"]) {
            Format::Tiff
        } else if ends(&[".dcm", ".dicom", ".ima"]) {
            Format::Dicom
        } else if path.is_dir() {
            // A folder of TIFF slices, or else of DICOM files (which often have no extension).
            let tiff = std::fs::read_dir(path)
                .into_iter()
                .flatten()
                .flatten()
                .any(|e| {
                    let name = e.file_name().to_string_lossy().to_ascii_lowercase();
                    name.ends_with(".tif") || name.ends_with(".tiff")
                });
            if tiff {
                Format::Tiff
            } else {
                Format::Dicom
            }
        } else {
            Format::Raw
        }
    }
}

impl Format {
    /// Whether files of this format can hold time points (`--time` picks one).
    pub fn has_time_axis(self) -> bool {
        matches!(self, Format::Nifti | Format::OmeZarr | Format::Tiff)
    }

    /// Whether files of this format can hold channels (`--channel` picks one).
    pub fn has_channel_axis(self) -> bool {
        matches!(
            self,
            Format::OmeZarr | Format::MetaImage | Format::Nifti | Format::Nrrd | Format::Tiff
        )
    }
}

/// Whether `spec` is read as a raw file (no format of its own), which needs its layout.
pub fn is_raw(spec: &str) -> bool {
    !spec.starts_with("synthetic:") && Format::of(std::path::Path::new(spec)) == Format::Raw
}

/// Loads `synthetic:NAME:N`, a file in one of the formats above, or a raw file described by
/// `options`; a file that states its orientation is brought to RAS unless
/// `options.orientation` keeps the file's order.
pub fn load(spec: &str, options: &LoadOptions) -> Result<Volume, VolumeError> {
    if let Some(rest) = spec.strip_prefix("synthetic:") {
        return synthetic::from_spec(rest);
    }
    let path = std::path::Path::new(spec);
    if !path.exists() {
        return Err(VolumeError::new(spec, "no such file or folder"));
    }
    let format = Format::of(path);
    if options.series.is_some() && format != Format::Dicom {
        return Err(VolumeError::new(
            spec,
            "--series picks a DICOM series; this is not DICOM",
        ));
    }
    if options.frame.is_some() && !format.has_time_axis() {
        return Err(VolumeError::new(
            spec,
            "--time picks a volume of a 4D NIfTI file or a time point of an OME-Zarr or an ImageJ hyperstack; this file holds one",
        ));
    }
    if options.channel.is_some() && !format.has_channel_axis() {
        return Err(VolumeError::new(
            spec,
            "--channel picks a channel of an OME-Zarr store, a MetaImage, a 5D NIfTI or a vector NRRD; this file holds one",
        ));
    }
    if options.level.is_some() && format != Format::OmeZarr {
        return Err(VolumeError::new(
            spec,
            "--level picks a level of an OME-Zarr multiscale; this is not one",
        ));
    }
    let volume = match format {
        Format::Dicom => dicom::read(path, options)?,
        Format::Nrrd => nrrd::read(path, &options.host, options.channel)?,
        Format::Nifti => nii::read(path, options)?,
        Format::MetaImage => metaimage::read(path, &options.host, options.channel)?,
        Format::OmeZarr => ome_zarr::read(path, options)?,
        Format::Tiff => tiff_stack::read(path, options)?,
        Format::Raw => raw::read(path, options)?,
    };
    let mut provenance = volume.provenance().clone();
    provenance.selection = Selection {
        frame: options.frame,
        series: options.series.clone(),
        level: options.level,
        channel: options.channel,
    };
    let Some(directions) = provenance.directions else {
        return Ok(volume.with_provenance(provenance));
    };
    let (volume, note) = reorient::orient(volume, &directions, options.orientation)?;
    provenance.orientation = Some(note);
    Ok(volume.with_provenance(provenance))
}
