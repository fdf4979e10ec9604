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

/// The file meta group after the `DICM` code: explicit VR little endian, whatever the data set's
/// syntax, its (0002,0000) saying how many bytes follow. dicom-object reads every element in
/// those bytes (whatever its group) at its declared length, so each is checked here; the
/// crate's lazy reader starts after the group.
fn check_meta_group(file: &mut BufReader<std::fs::File>, length: u64) -> Result<(), String> {
    use std::io::Read;
    // The VRs with a 2-byte length (PS3.5 §7.1.2); every other one, an unknown one included
    // (which dicom-rs reads as UN), has two reserved bytes and a 4-byte length.
    const SHORT: [&[u8; 2]; 21] = [
        b"AE", b"AS", b"AT", b"CS", b"DA", b"DS", b"DT", b"FL", b"FD", b"IS", b"LO", b"LT", b"PN",
        b"SH", b"SL", b"SS", b"ST", b"TM", b"UI", b"UL", b"US",
    ];
    let mut first = [0u8; 16];
    if file.read_exact(&mut first).is_err() || &first[..4] != b"DICM" {
        return Ok(());
    }
    // (0002,0000) with a 2-byte length of 4, then the group's length, whatever the VR says (as
    // dicom-rs reads it); without it the crate stops at once.
    if first[4..8] != [0x02, 0x00, 0x00, 0x00] || first[10..12] != [0x04, 0x00] {
        return Ok(());
    }
    let Ok(group_start) = file.stream_position() else {
        return Ok(());
    };
    let group_end =
        group_start + u32::from_le_bytes([first[12], first[13], first[14], first[15]]) as u64;
    loop {
        let Ok(position) = file.stream_position() else {
            return Ok(());
        };
        if position >= group_end {
            return Ok(());
        }
        let mut head = [0u8; 8];
        if file.read_exact(&mut head).is_err() {
            return Ok(());
        }
        let [g0, g1, e0, e1, v0, v1, l0, l1] = head;
        let (group, element) = (u16::from_le_bytes([g0, g1]), u16::from_le_bytes([e0, e1]));
        let long = !SHORT.contains(&&[v0, v1]);
        let declared = match long {
            true => {
                let mut four = [0u8; 4];
                if file.read_exact(&mut four).is_err() {
                    return Ok(());
                }
                u32::from_le_bytes(four) as u64
            }
            false => u16::from_le_bytes([l0, l1]) as u64,
        };
        let left = length.saturating_sub(position + if long { 12 } else { 8 });
        if declared > left {
            return Err(format!(
                "element ({group:04X},{element:04X}) declares {declared} bytes, but the file \
                 has {left} left after it"
            ));
        }
        if file.seek(SeekFrom::Current(declared as i64)).is_err() {
            return Ok(());
        }
    }
}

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
    let start = if preamble { 128 } else { 0 };
    if file.seek(SeekFrom::Start(start)).is_err() {
        return Ok(());
    }
    check_meta_group(&mut file, length)?;
    if file.seek(SeekFrom::Start(start)).is_err() {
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
    scan(file, syntax, length)
}

/// A legacy data set's lengths (no Part 10 header: implicit VR little endian from byte 0),
/// checked as `check` checks a file's.
pub fn check_legacy(path: &Path) -> Result<(), String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let length = file.metadata().map(|m| m.len()).unwrap_or(u64::MAX);
    let syntax = TransferSyntaxRegistry
        .get("1.2.840.10008.1.2")
        .expect("implicit VR little endian is registered");
    scan(BufReader::new(file), syntax, length)
}

/// Every value length of the data set `file` holds from where it stands, in `syntax`, against
/// the `length` bytes of the file: an error names the first that declares more than is left.
fn scan(
    file: BufReader<std::fs::File>,
    syntax: &dicom_encoding::TransferSyntax,
    length: u64,
) -> Result<(), String> {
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
        // Native pixel data is the last value the reader reads (`dicom::decode` opens the file
        // up to and including it): once its length fits, the scan is done, without reading
        // the pixels a second time.
        if tag == Some(dicom_dictionary_std::tags::PIXEL_DATA) {
            return Ok(());
        }
        if token.skip().is_err() {
            return Ok(());
        }
    }
    Ok(())
}
