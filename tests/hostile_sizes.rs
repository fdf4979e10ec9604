//! Small files that declare gigabytes: each reader must refuse them by the fields that declare
//! too much, or as truncated, within a second and without the allocation they ask for. Each
//! runs `volslice info` in a process limited to 1 GiB of address space (`ulimit -v`), where
//! reserving the declaration would abort it. The files' declarations (6–8 GiB) are under the
//! `--max-host-memory 64GiB` they are read with, so only the readers' own checks stand in the
//! way; streamed stores are opened under the default limit, which `ulimit -v` lowers to 768 MiB.

use flate2::write::GzEncoder;
use flate2::Compression;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const GIB6: (u32, u32, u32) = (2048, 2048, 1536);

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut encoder = GzEncoder::new(Vec::new(), Compression::default());
    encoder.write_all(bytes).unwrap();
    encoder.finish().unwrap()
}

fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), Compression::default());
    encoder.write_all(bytes).unwrap();
    encoder.finish().unwrap()
}

/// `volslice info FILE --max-host-memory 64GiB` under a 1 GiB address space: it must exit 1
/// (an error, not a signal) within a second, naming the file and saying `reason`.
fn assert_refused(file: &Path, reason: &str) {
    assert_refused_with(file, reason, &["--max-host-memory", "64GiB"]);
}

/// `assert_refused`, with `flags` after the file.
fn assert_refused_with(file: &Path, reason: &str, flags: &[&str]) {
    let started = Instant::now();
    let output = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1048576; exec \"$0\" info \"$@\"")
        .arg(env!("CARGO_BIN_EXE_volslice"))
        .arg(file)
        .args(flags)
        .output()
        .unwrap();
    let took = started.elapsed();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(
        output.status.code(),
        Some(1),
        "{}: {:?} (a signal means an abort): {stderr}",
        file.display(),
        output.status
    );
    let name = file.file_name().unwrap().to_string_lossy();
    assert!(
        stderr.contains(&*name),
        "{name}: the error does not name the file: {stderr}"
    );
    assert!(
        stderr.contains(reason),
        "{name}: expected `{reason}` in: {stderr}"
    );
    assert!(
        !stderr.contains("Custom {"),
        "{name}: a debug dump reached the user: {stderr}"
    );
    assert!(
        took < Duration::from_secs(1),
        "{name}: refused after {took:?}, not within a second"
    );
    assert!(
        std::fs::metadata(file).unwrap().len() < 16 << 10,
        "the hostile file must be small"
    );
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// NIfTI-1 and NIfTI-2 headers declaring 6 GiB of u8, gzip'd with a few voxels after them.
#[test]
fn nifti_gzip_frames_declaring_gigabytes_are_truncated_not_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let (x, y, z) = GIB6;
    let mut one = std::fs::read(fixture("nifti_pil.nii")).unwrap()[..352].to_vec();
    for (a, d) in [(0, 3), (1, x), (2, y), (3, z), (4, 1)] {
        one[40 + 2 * a..42 + 2 * a].copy_from_slice(&(d as i16).to_le_bytes());
    }
    // dims past i16 are stored as their low 16 bits: use sizes that fit (2048 does).
    one[70..72].copy_from_slice(&2i16.to_le_bytes());
    one[72..74].copy_from_slice(&8i16.to_le_bytes());
    one.extend_from_slice(&[0u8; 4096]);
    let path = write(dir.path(), "declares6gib.nii.gz", &gzip(&one));
    assert_refused(&path, "truncated");

    let two =
        flate2::read::GzDecoder::new(std::fs::File::open(fixture("nifti2_lip.nii.gz")).unwrap());
    let mut header = Vec::new();
    std::io::Read::read_to_end(&mut std::io::Read::take(two, 544), &mut header).unwrap();
    for (a, d) in [
        (0, 3i64),
        (1, x as i64),
        (2, y as i64),
        (3, z as i64),
        (4, 1),
    ] {
        header[16 + 8 * a..24 + 8 * a].copy_from_slice(&d.to_le_bytes());
    }
    header[12..14].copy_from_slice(&2i16.to_le_bytes());
    header[14..16].copy_from_slice(&8i16.to_le_bytes());
    header.extend_from_slice(&[0u8; 4096]);
    let path = write(dir.path(), "declares6gib2.nii.gz", &gzip(&header));
    assert_refused(&path, "truncated");
}

#[test]
fn compressed_nrrd_and_metaimage_declaring_gigabytes_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (x, y, z) = GIB6;
    let mut nrrd =
        format!("NRRD0004\ntype: uchar\ndimension: 3\nsizes: {x} {y} {z}\nencoding: gzip\n\n")
            .into_bytes();
    nrrd.extend(gzip(&[0u8; 4096]));
    let path = write(dir.path(), "declares6gib.nrrd", &nrrd);
    assert_refused(&path, "decodes to");

    let mut mha = format!(
        "ObjectType = Image\nNDims = 3\nDimSize = {x} {y} {z}\nElementType = MET_UCHAR\nCompressedData = True\nElementDataFile = LOCAL\n"
    )
    .into_bytes();
    mha.extend(zlib(&[0u8; 4096]));
    let path = write(dir.path(), "declares6gib.mha", &mha);
    assert_refused(&path, "decodes to");
}

/// A one-page TIFF of 65535 × 49152 u16 samples (6 GiB) whose one Deflate strip holds ten bytes.
#[test]
fn a_tiff_page_larger_than_its_strips_can_hold_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let entries: [(u16, u16, u32); 8] = [
        (256, 4, 65535),              // ImageWidth, LONG
        (257, 4, 49152),              // ImageLength
        (258, 3, 16),                 // BitsPerSample, SHORT
        (259, 3, 8),                  // Compression: Deflate
        (262, 3, 1),                  // PhotometricInterpretation: BlackIsZero
        (273, 4, 8 + 2 + 8 * 12 + 4), // StripOffsets: right after the IFD
        (278, 4, 49152),              // RowsPerStrip
        (279, 4, 10),                 // StripByteCounts
    ];
    let mut tiff = b"II*\0".to_vec();
    tiff.extend_from_slice(&8u32.to_le_bytes());
    tiff.extend_from_slice(&(entries.len() as u16).to_le_bytes());
    for (tag, kind, value) in entries {
        tiff.extend_from_slice(&tag.to_le_bytes());
        tiff.extend_from_slice(&kind.to_le_bytes());
        tiff.extend_from_slice(&1u32.to_le_bytes());
        match kind {
            3 => {
                tiff.extend_from_slice(&(value as u16).to_le_bytes());
                tiff.extend_from_slice(&[0, 0]);
            }
            _ => tiff.extend_from_slice(&value.to_le_bytes()),
        }
    }
    tiff.extend_from_slice(&0u32.to_le_bytes());
    tiff.extend_from_slice(&[0x78, 0x9c, 0, 0, 0, 0, 0, 0, 0, 0]);
    let path = write(dir.path(), "declares6gib.tif", &tiff);
    assert_refused(&path, "StripByteCounts hold 10 bytes");
}

/// A classic CT slice whose Rows and Columns say 65535 (8 GiB of u16) over 24 bytes of pixels.
#[test]
fn dicom_pixel_data_larger_than_the_file_is_refused_by_its_fields() {
    let dir = tempfile::tempdir().unwrap();
    let source = std::fs::read_dir(fixture("dicom/uneven"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "dcm"))
        .unwrap();
    let mut bytes = std::fs::read(source).unwrap();
    for element in [0x10u8, 0x11] {
        let tag = [0x28, 0x00, element, 0x00, b'U', b'S', 0x02, 0x00];
        let at = bytes
            .windows(tag.len())
            .position(|w| w == tag)
            .expect("Rows and Columns in explicit VR little endian");
        bytes[at + 8..at + 10].copy_from_slice(&65535u16.to_le_bytes());
    }
    let path = write(dir.path(), "declares8gib.dcm", &bytes);
    assert_refused(
        &path,
        "Rows × Columns × frames × BitsAllocated / 8 = 65535 × 65535",
    );
}

/// What the cargo-fuzz target `dicom` found (fuzz/artifacts/dicom): an OB element inside a
/// sequence declaring 2.5 GB, which dicom-parser 0.9 allocated before reading (an abort under
/// the limit), and a Pixel Data element declaring 4 GiB, which 0.10 reserved and zero-filled
/// (4.2 GB of RSS before its error), and a meta-group string. Every value length is now checked against what the file
/// holds before the crate reads it (volume/dicom/lengths.rs).
#[test]
fn a_dicom_element_declaring_gigabytes_is_refused() {
    assert_refused(
        &fixture("dicom_element_2_5gb.dcm"),
        "element (9898,9898) declares 2560137368 bytes, but the file has 200 left",
    );
    assert_refused(
        &fixture("dicom_pixel_data_4gib.dcm"),
        "element (7FE0,0010) declares 4294967049 bytes",
    );
    // A meta-group element of an unknown VR, which dicom-rs reads as UN (a 4-byte length):
    // 2 GB of RSS before its error.
    assert_refused(
        &fixture("dicom_meta_string_past_end.dcm"),
        "element (0002,0012) declares 2053582450 bytes, but the file has 535 left",
    );
    // The group length with VR US, which dicom-rs takes as UL, then an unknown VR: 3.4 GB.
    assert_refused(
        &fixture("dicom_meta_unknown_vr.dcm"),
        "element (0002,0002) declares 3519926735 bytes",
    );
    // An element of another group inside the meta group's length, which the crate reads as
    // meta (the fourth run's find).
    assert_refused(
        &fixture("dicom_meta_past_its_group.dcm"),
        "element (0002,0003) declares 4294967089 bytes",
    );
}

/// `volslice info FILE`'s error (exit 1), for the message tests.
fn info_error(file: &Path) -> String {
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_volslice"))
        .arg("info")
        .arg(file)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1), "{}", file.display());
    String::from_utf8(output.stderr).expect("the message is UTF-8")
}

/// The header's fields as the file stores them: a rank of 8 is 8 (not the byte-swapped 2048 a
/// guess at the byte order makes of it), a negative size is negative (not "truncated"), a
/// truncated gzip stream is "truncated" (not a debug dump), and a NUL byte in a header line is
/// escaped, never printed raw.
#[test]
fn messages_name_the_field_as_the_file_stores_it() {
    let dir = tempfile::tempdir().unwrap();
    let header = std::fs::read(fixture("nifti_pil.nii")).unwrap();
    let mut rank8 = header.clone();
    rank8[40..42].copy_from_slice(&8i16.to_le_bytes());
    let e = info_error(&write(dir.path(), "rank8.nii", &rank8));
    assert!(e.contains("dim[0] = 8: a rank in 1..=7"), "{e}");
    let mut negative = header.clone();
    negative[44..46].copy_from_slice(&(-3i16).to_le_bytes());
    let e = info_error(&write(dir.path(), "negative.nii", &negative));
    assert!(e.contains("dim[2] = -3: a size below 1"), "{e}");
    // Stored without compression, so that the cut falls in the voxels, past the header.
    let mut encoder = GzEncoder::new(Vec::new(), Compression::none());
    encoder.write_all(&header).unwrap();
    let whole = encoder.finish().unwrap();
    let e = info_error(&write(
        dir.path(),
        "cut.nii.gz",
        &whole[..whole.len() * 9 / 10],
    ));
    assert!(e.contains("truncated") || e.contains("cut short"), "{e}");
    assert!(
        !e.contains("Custom {") && !e.contains("kind:"),
        "a debug dump: {e}"
    );

    let nul = b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nen\0coding raw\x1b[2J\n\n\0\0\0\0\0\0\0\0";
    let e = info_error(&write(dir.path(), "nul.nrrd", nul));
    assert!(
        !e.contains('\0') && !e.contains('\x1b'),
        "raw control bytes: {e:?}"
    );
    assert!(e.contains("en\\u{0}coding"), "{e}");
}

/// An OME-Zarr store of one level, `shape` (z, y, x) in `chunk`-sided chunks of u8, with no
/// chunks written and no volslice statistics: metadata alone.
fn metadata_only_store(dir: &Path, name: &str, shape: [u64; 3], chunk: u64) -> PathBuf {
    let store = dir.join(name);
    std::fs::create_dir_all(store.join("0")).unwrap();
    let axes: Vec<_> = ["z", "y", "x"]
        .iter()
        .map(|a| serde_json::json!({"name": a, "type": "space"}))
        .collect();
    let group = serde_json::json!({
        "zarr_format": 3, "node_type": "group",
        "attributes": {"ome": {"version": "0.5", "multiscales": [{
            "axes": axes,
            "datasets": [{"path": "0", "coordinateTransformations": [
                {"type": "scale", "scale": [1.0, 1.0, 1.0]}]}]}]}}
    });
    let array = serde_json::json!({
        "zarr_format": 3, "node_type": "array", "shape": shape, "data_type": "uint8",
        "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": [chunk, chunk, chunk]}},
        "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
        "fill_value": 0,
        "codecs": [{"name": "bytes", "configuration": {"endian": "little"}}],
        "dimension_names": ["z", "y", "x"]
    });
    std::fs::write(store.join("zarr.json"), group.to_string()).unwrap();
    std::fs::write(store.join("0/zarr.json"), array.to_string()).unwrap();
    store
}

/// A store whose metadata claims 10000³ voxels, with neither chunks nor statistics: computing
/// its statistics would take 48 GiB. It is refused from its metadata, with the figure and the
/// flag, before a block is read; so is a chunk shape no host cache holds.
#[test]
fn a_streamed_store_whose_statistics_would_not_fit_is_refused_by_its_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let huge = metadata_only_store(dir.path(), "huge.ome.zarr", [10_000; 3], 32);
    for reason in [
        "statistics for 30664297 blocks of 32³ take 47.75 GiB",
        "the store has none for 32³ blocks",
        // 75 % of what `ulimit -v` leaves, and the cache a quarter of that.
        "host cache 192.00 MiB (--host-budget)",
        "over the host-memory limit 768.00 MiB (--max-host-memory)",
    ] {
        assert_refused_with(&huge, reason, &[]);
    }
    let chunky = metadata_only_store(dir.path(), "chunky.ome.zarr", [8192; 3], 4096);
    assert_refused_with(
        &chunky,
        "chunks of 4096×4096×4096 voxels take 64.00 GiB each",
        &[],
    );
    assert!(
        !dir.path().join("huge.ome.zarr.volslice").exists(),
        "statistics were started"
    );
}

/// A store without statistics that fits gets them computed (and kept beside it); one whose
/// statistics, slab and cache exceed `--max-host-memory` is refused naming each figure.
#[test]
fn statistics_are_computed_within_the_host_limit_or_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let store = metadata_only_store(dir.path(), "small.ome.zarr", [200; 3], 32);
    let info = |limit: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_volslice"))
            .args(["info", store.to_str().unwrap(), "--max-host-memory", limit])
            .output()
            .unwrap()
    };
    let refused = info("1MiB");
    let e = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{e}");
    assert!(
        e.contains("over the host-memory limit 1.00 MiB (--max-host-memory)"),
        "{e}"
    );
    assert!(e.contains("a slab of 1.26 MiB"), "{e}");
    let computed = info("64MiB");
    let e = String::from_utf8_lossy(&computed.stderr);
    assert!(computed.status.success(), "{e}");
    assert!(e.contains("computing them once"), "{e}");
    assert!(dir.path().join("small.ome.zarr.volslice").is_dir());
}
