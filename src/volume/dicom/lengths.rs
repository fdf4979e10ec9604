//! Every value length a DICOM file declares, checked against the bytes the file has left before
//! dicom-rs reads it: the crate reserves (and zero-fills) an element's declared length before it
//! reads the value, so a file of a few KB declaring a 4 GiB element would cost 4 GiB. The scan
//! reads element headers with the crate's lazy reader and skips every value. Pure CPU.

use dicom_encoding::TransferSyntaxIndex;
use dicom_parser::dataset::lazy_read::LazyDataSetReader;
use dicom_parser::dataset::LazyDataToken;
use dicom_parser::StatefulDecode;
use dicom_transfer_syntax_registry::TransferSyntaxRegistry;
use std::io::{BufReader, Seek, SeekFrom};
use std::path::Path;

/// Checks that no value in `path` declares more bytes than the file holds after it. A file the
/// scan cannot follow (no `DICM` code, a transfer syntax it cannot read) is left to the reader,
/// which says what is wrong with it.
pub fn check(path: &Path) -> Result<(), String> {
    let Ok(file) = std::fs::File::open(path) else {
        return Ok(());
    };
    let length = file.metadata().map(|m| m.len()).unwrap_or(u64::MAX);
    let mut file = BufReader::new(file);
    // The 128-byte preamble, when the magic code follows it.
    let mut magic = [0u8; 132];
    let preamble =
        std::io::Read::read_exact(&mut file, &mut magic).is_ok() && &magic[128..] == b"DICM";
    if file
        .seek(SeekFrom::Start(if preamble { 128 } else { 0 }))
        .is_err()
    {
        return Ok(());
    }
    let Ok(meta) = dicom_object::meta::FileMetaTable::from_reader(&mut file) else {
        return Ok(());
    };
    let Some(syntax) = TransferSyntaxRegistry.get(meta.transfer_syntax()) else {
        return Ok(());
    };
    // A deflated data set (Deflated Explicit VR Little Endian, JPIP Referenced Deflate) is
    // stored compressed: its lengths are the inflated stream's, left to the reader.
    if ["1.2.840.10008.1.2.1.99", "1.2.840.10008.1.2.4.95"].contains(&syntax.uid()) {
        return Ok(());
    }
    let Ok(mut reader) = LazyDataSetReader::new_with_ts(file, syntax) else {
        return Ok(());
    };
    while let Some(token) = reader.advance() {
        let Ok(token) = token else {
            return Ok(());
        };
        let (tag, declared, position) = match &token {
            LazyDataToken::LazyValue { header, decoder } => {
                (Some(header.tag), header.len.get(), decoder.position())
            }
            LazyDataToken::LazyItemValue { len, decoder } => (None, Some(*len), decoder.position()),
            _ => (None, None, 0),
        };
        if let Some(declared) = declared {
            // The decoder counts from the start of the file.
            let left = length.saturating_sub(position);
            if declared as u64 > left {
                let what = match tag {
                    Some(t) => format!("element ({:04X},{:04X})", t.group(), t.element()),
                    None => "a pixel data fragment".to_string(),
                };
                return Err(format!(
                    "{what} declares {declared} bytes, but the file has {left} left after it"
                ));
            }
        }
        if token.skip().is_err() {
            return Ok(());
        }
    }
    Ok(())
}
