//! DICOM data sets without the Part 10 header (no 128-byte preamble, no `DICM` code, no File
//! Meta Information), as older exports and some archives write them: recognised by a data
//! element at byte 0, read as implicit VR little endian (PS3.5 §10's default transfer syntax)
//! once their lengths are checked, and given a File Meta table so that the reader treats them as
//! any file. Pure CPU.

use dicom_encoding::TransferSyntaxIndex;
use dicom_object::meta::FileMetaTableBuilder;
use dicom_object::{DefaultDicomObject, InMemDicomObject};
use std::io::{BufReader, Read};
use std::path::Path;

const IMPLICIT_VR_LITTLE_ENDIAN: &str = "1.2.840.10008.1.2";
/// What a file's meta table says of a data set that names no SOP class: Secondary Capture.
const SECONDARY_CAPTURE: &str = "1.2.840.10008.5.1.4.1.1.7";

/// What a legacy file is, said before what it lacks.
pub const WITHOUT_HEADER: &str = "a DICOM data set without the Part 10 header (no preamble, DICM code or File Meta Information; read as implicit VR little endian)";

/// What the file lacks, said where it is not a DICOM file at all.
pub const NOT_DICOM: &str = "no DICM code at byte 128 (no Part 10 header), and no data element at byte 0 (not a legacy data set either)";

/// Whether `path` starts like a data set written without the Part 10 header: an element of
/// group 0008 (where a data set's first attributes are, once group 0002 is left out) with an
/// implicit VR's 4-byte length.
pub fn looks_legacy(path: &Path) -> bool {
    let mut head = [0u8; 8];
    let read = std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut head));
    read.is_ok() && head[..2] == [0x08, 0x00] && !head[4..6].iter().all(u8::is_ascii_uppercase)
}

/// The legacy data set in `path`, as a file object with a meta table made for it.
pub fn open(path: &Path) -> Result<DefaultDicomObject, String> {
    super::lengths::check_legacy(path)?;
    let syntax = dicom_transfer_syntax_registry::TransferSyntaxRegistry
        .get(IMPLICIT_VR_LITTLE_ENDIAN)
        .expect("implicit VR little endian is registered");
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let object =
        InMemDicomObject::read_dataset_with_ts(BufReader::new(file), syntax).map_err(|e| {
            format!("no Part 10 header, and not readable as implicit VR little endian: {e}")
        })?;
    let meta = FileMetaTableBuilder::new()
        .media_storage_sop_class_uid(SECONDARY_CAPTURE)
        .media_storage_sop_instance_uid("2.25.0")
        .transfer_syntax(IMPLICIT_VR_LITTLE_ENDIAN);
    object
        .with_meta(meta)
        .map_err(|e| format!("no Part 10 header, and its data set's UIDs are unreadable: {e}"))
}
