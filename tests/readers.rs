//! Volume readers: NRRD (attached/detached, raw/gzip, either endianness, spacings or space
//! directions, every listed type) and raw, their errors, and the shared scans' voxel hashes.

mod common;

use flate2::{write::GzEncoder, Compression};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use volslice::volume::{self, LoadOptions, ScalarType, VoxelData};

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

fn nrrd(header: &str, data: &[u8]) -> Vec<u8> {
    let mut bytes = format!("NRRD0004\n# written by the reader tests\n{header}\n").into_bytes();
    bytes.extend_from_slice(data);
    bytes
}

fn load(path: &Path) -> Result<volume::Volume, volume::VolumeError> {
    volume::load(path.to_str().unwrap(), &LoadOptions::default())
}

#[test]
fn attached_raw_u16_little_endian() {
    let dir = tempfile::tempdir().unwrap();
    let values: Vec<u16> = (0..24).map(|i| i * 1000).collect();
    let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let path = write(dir.path(), "a.nrrd", &nrrd("type: unsigned short\ndimension: 3\nsizes: 2 3 4\nspacings: 0.5 1 2\nendian: little\nencoding: raw\nkinds: domain domain domain\nlabel:=x\n", &data));
    let v = load(&path).unwrap();
    assert_eq!(v.dims(), [2, 3, 4]);
    assert_eq!(v.spacing(), [0.5, 1.0, 2.0]);
    assert_eq!(v.data(), &VoxelData::U16(values.into()));
    assert_eq!(v.source_type(), ScalarType::U16);
}

#[test]
fn gzip_big_endian_i16_with_space_directions() {
    let dir = tempfile::tempdir().unwrap();
    let values: Vec<i16> = (0..8).map(|i| i * 300 - 1024).collect();
    let data: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    let header = "type: short\ndimension: 3\nspace: RAS\nsizes: 2 2 2\nspace directions: (0.9,0,0) (0,0.9,0) (0,0,1.5)\nspace origin: (0,0,0)\nendian: big\nencoding: gzip\n";
    let path = write(dir.path(), "b.nrrd", &nrrd(header, &gzip(&data)));
    let v = load(&path).unwrap();
    assert_eq!(v.spacing(), [0.9, 0.9, 1.5]);
    assert_eq!(v.data(), &VoxelData::I16(values.into()));
}

#[test]
fn every_listed_type_is_read_and_wide_types_become_f32() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, Vec<u8>, VoxelData); 6] = [
        ("uchar", vec![1, 2], VoxelData::U8(vec![1, 2].into())),
        ("int8", vec![0xff, 3], VoxelData::I16(vec![-1, 3].into())),
        (
            "uint",
            [7u32, 9].iter().flat_map(|v| v.to_le_bytes()).collect(),
            VoxelData::F32(vec![7.0, 9.0].into()),
        ),
        (
            "int",
            [-7i32, 9].iter().flat_map(|v| v.to_le_bytes()).collect(),
            VoxelData::F32(vec![-7.0, 9.0].into()),
        ),
        (
            "float",
            [0.5f32, 2.0].iter().flat_map(|v| v.to_le_bytes()).collect(),
            VoxelData::F32(vec![0.5, 2.0].into()),
        ),
        (
            "double",
            [0.25f64, -2.0]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
            VoxelData::F32(vec![0.25, -2.0].into()),
        ),
    ];
    for (ty, data, expected) in cases {
        let header =
            format!("type: {ty}\ndimension: 3\nsizes: 2 1 1\nendian: little\nencoding: raw\n");
        let path = write(dir.path(), &format!("{ty}.nrrd"), &nrrd(&header, &data));
        assert_eq!(load(&path).unwrap().data(), &expected, "{ty}");
    }
}

#[test]
fn detached_header_reads_raw_and_gzip_data_files() {
    let dir = tempfile::tempdir().unwrap();
    let data: Vec<u8> = (0..27).collect();
    write(dir.path(), "vol.raw", &data);
    write(dir.path(), "vol.raw.gz", &gzip(&data));
    for (name, file, encoding) in [
        ("r.nhdr", "vol.raw", "raw"),
        ("g.nhdr", "vol.raw.gz", "gzip"),
    ] {
        let header = format!("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 3 3 3\nencoding: {encoding}\ndata file: {file}\n");
        let path = write(dir.path(), name, header.as_bytes());
        assert_eq!(
            load(&path).unwrap().data(),
            &VoxelData::U8(data.clone().into()),
            "{name}"
        );
    }
}

fn assert_error(result: Result<volume::Volume, volume::VolumeError>, names: &Path, reason: &str) {
    let err = result
        .err()
        .unwrap_or_else(|| panic!("{} should not load", names.display()));
    let text = err.to_string();
    assert!(
        text.contains(&names.display().to_string()),
        "error does not name the file: {text}"
    );
    assert!(
        text.contains(reason),
        "error does not say '{reason}': {text}"
    );
}

#[test]
fn bad_nrrd_files_are_named_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let head = "type: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n";
    let truncated = write(d, "truncated.nrrd", &nrrd(head, &[0u8; 63]));
    assert_error(load(&truncated), &truncated, "truncated");
    let longer = write(d, "longer.nrrd", &nrrd(head, &[0u8; 65]));
    assert_error(load(&longer), &longer, "more than");
    let gz_head = "type: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\n";
    let short_gz = write(d, "short.nrrd", &nrrd(gz_head, &gzip(&[0u8; 40])));
    assert_error(load(&short_gz), &short_gz, "truncated");
    let mut corrupt = gzip(&[7u8; 64]);
    let middle = corrupt.len() / 2;
    corrupt[middle..].iter_mut().for_each(|b| *b ^= 0x5a);
    let corrupt_gz = write(d, "corrupt.nrrd", &nrrd(gz_head, &corrupt));
    assert_error(load(&corrupt_gz), &corrupt_gz, "gzip");
    let unknown = write(
        d,
        "unknown.nrrd",
        &nrrd(
            "type: int64\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n",
            &[0u8; 8],
        ),
    );
    assert_error(load(&unknown), &unknown, "unsupported type 'int64'");
    let no_endian = write(
        d,
        "endian.nrrd",
        &nrrd(
            "type: short\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n",
            &[0u8; 2],
        ),
    );
    assert_error(load(&no_endian), &no_endian, "endian");
    let missing = write(d, "missing.nhdr", b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: nowhere.raw\n");
    assert_error(load(&missing), &missing, "nowhere.raw");
    let not_nrrd = write(d, "not.nrrd", b"P5\n2 2\n255\n");
    assert_error(load(&not_nrrd), &not_nrrd, "not an NRRD file");
    let huge = write(
        d,
        "huge.nrrd",
        &nrrd(
            "type: float\ndimension: 3\nsizes: 60000 60000 60000\nendian: little\nencoding: gzip\n",
            &gzip(&[0u8; 100]),
        ),
    );
    // 60000³ floats: refused by the host-memory limit before anything is read or allocated.
    assert_error(load(&huge), &huge, "over the host-memory limit");
    assert_error(
        load(&d.join("absent.nrrd")),
        &d.join("absent.nrrd"),
        "no such file",
    );
}

/// `line skip` and `byte skip` as teem reads them: lines, then bytes, of a raw data file are
/// skipped; -1 takes the data from the file's end; with gzip the bytes skipped are those of the
/// decompressed stream.
#[test]
fn line_skip_and_byte_skip_find_the_data() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data: Vec<u8> = (10..18).collect();
    let mut lines_then_junk = b"a text line\nanother\nJUNK!".to_vec();
    lines_then_junk.extend_from_slice(&data);
    write(d, "skips.raw", &lines_then_junk);
    let mut junk_gz = b"0123".to_vec();
    junk_gz.extend_from_slice(&data);
    write(d, "skips.raw.gz", &gzip(&junk_gz));
    let mut junk_front = b"whatever precedes".to_vec();
    junk_front.extend_from_slice(&data);
    write(d, "tail.raw", &junk_front);
    let head = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n";
    for (name, fields) in [
        (
            "lines.nhdr",
            "encoding: raw\ndata file: skips.raw\nline skip: 2\nbyte skip: 5\n",
        ),
        (
            "gz.nhdr",
            "encoding: gzip\ndata file: skips.raw.gz\nbyte skip: 4\n",
        ),
        (
            "tail.nhdr",
            "encoding: raw\ndata file: tail.raw\nbyte skip: -1\n",
        ),
    ] {
        let path = write(d, name, format!("{head}{fields}").as_bytes());
        assert_eq!(
            load(&path).unwrap().data(),
            &VoxelData::U8(data.clone().into()),
            "{name}"
        );
    }
    // A skipped line longer than the reader's buffer is counted whole: with -1 the data is
    // found from the file's end, past what the lines took.
    let mut long_line = vec![b'x'; 20_000];
    long_line.extend_from_slice(b"\nJUNK");
    long_line.extend_from_slice(&data);
    write(d, "long.raw", &long_line);
    let long = write(
        d,
        "long.nhdr",
        format!("{head}encoding: raw\ndata file: long.raw\nline skip: 1\nbyte skip: -1\n")
            .as_bytes(),
    );
    let long = load(&long).unwrap();
    assert_eq!(long.data(), &VoxelData::U8(data.clone().into()));
    // What `info` says the file is.
    assert_eq!(long.provenance().format, "NRRD");
    // Attached data: the skips count from the end of the header.
    let attached = write(
        d,
        "attached.nrrd",
        &nrrd(
            "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nline skip: 2\nbyte skip: 5\n",
            &lines_then_junk,
        ),
    );
    assert_eq!(
        load(&attached).unwrap().data(),
        &VoxelData::U8(data.clone().into())
    );

    // Errors in the data name the data file (and the header).
    let bad = |name: &str, fields: &str, data_file: &str, reason: &str| {
        let path = write(d, name, format!("{head}{fields}").as_bytes());
        assert_error(load(&path), &d.join(data_file), reason);
    };
    let raw = "encoding: raw\ndata file: skips.raw\n";
    let gz = "encoding: gzip\ndata file: skips.raw.gz\n";
    bad(
        "many.nhdr",
        &format!("{raw}line skip: 9\n"),
        "skips.raw",
        "fewer lines than 'line skip: 9'",
    );
    bad(
        "far.nhdr",
        &format!("{raw}byte skip: 40\n"),
        "skips.raw",
        "truncated",
    );
    bad(
        "gz-far.nhdr",
        &format!("{gz}byte skip: 40\n"),
        "skips.raw.gz",
        "fewer than 'byte skip: 40'",
    );
    bad(
        "gz-tail.nhdr",
        &format!("{gz}byte skip: -1\n"),
        "skips.raw.gz",
        "only raw data",
    );
}

/// Every header error names the file and the field.
#[test]
fn nrrd_header_errors_name_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let full = [
        "type: uint8",
        "dimension: 3",
        "sizes: 1 1 1",
        "encoding: raw",
    ];
    // (what replaces or joins the fields, the reason the error must give)
    let cases: [(&str, &[&str], &str); 14] = [
        ("colon", &["no colon here"], "has no 'field: value'"),
        ("endian", &["endian: middle"], "unknown endian 'middle'"),
        (
            "encoding",
            &["encoding: bzip2"],
            "unsupported encoding 'bzip2'",
        ),
        ("list", &["data file: LIST"], "multi-file"),
        // teem's other multi-file form: a format string, then min, max and step.
        (
            "numbered",
            &["data file: slice%03d.raw 1 10 1"],
            "multi-file",
        ),
        (
            "lineskip",
            &["line skip: two"],
            "'line skip: two' is not a number",
        ),
        (
            "byteskip",
            &["byte skip: 1.5"],
            "'byte skip: 1.5' is not a number",
        ),
        (
            "dimension",
            &["dimension: three"],
            "'dimension: three' is not a number",
        ),
        (
            "dim4",
            &["dimension: 4"],
            "whose first axis holds each voxel's components",
        ),
        ("sizes2", &["sizes: 1 1"], "'sizes' has 2 numbers"),
        ("sizesx", &["sizes: 1 x 1"], "sizes"),
        ("spacings", &["spacings: 1 1"], "2 spacings for 3 axes"),
        (
            "directions",
            &["space directions: (1,0,0) (0,1,0)"],
            "2 vectors",
        ),
        ("type", &["type: complex"], "'complex'"),
    ];
    for (name, extra, reason) in cases {
        let key = |line: &str| line.split(':').next().unwrap_or("").to_string();
        let replaced: Vec<String> = extra.iter().map(|l| key(l)).collect();
        let mut lines: Vec<String> = full
            .iter()
            .filter(|l| !replaced.contains(&key(l)))
            .map(|l| l.to_string())
            .collect();
        lines.extend(extra.iter().map(|l| l.to_string()));
        let path = write(
            d,
            &format!("{name}.nrrd"),
            &nrrd(&(lines.join("\n") + "\n"), &[0u8]),
        );
        assert_error(load(&path), &path, reason);
    }
    for (missing, reason) in [
        ("type", "no 'type:'"),
        ("dimension", "no 'dimension:'"),
        ("sizes", "no 'sizes:'"),
        ("encoding", "no 'encoding:'"),
    ] {
        let lines: Vec<&str> = full
            .iter()
            .copied()
            .filter(|l| !l.starts_with(missing))
            .collect();
        let path = write(
            d,
            &format!("no-{missing}.nrrd"),
            &nrrd(&(lines.join("\n") + "\n"), &[0u8]),
        );
        assert_error(load(&path), &path, reason);
    }
}

#[test]
fn raw_files_need_a_layout_that_matches_their_length() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "v.raw", &[0u8, 1, 0, 2, 0, 3, 0, 4]);
    let layout = LoadOptions {
        dims: Some([2, 2, 1]),
        scalar_type: Some(ScalarType::U16),
        spacing: Some([1.0, 2.0, 3.0]),
        big_endian: true,
        ..LoadOptions::default()
    };
    let v = volume::load(path.to_str().unwrap(), &layout).unwrap();
    assert_eq!(v.data(), &VoxelData::U16(vec![1, 2, 3, 4].into()));
    assert_eq!(v.spacing(), [1.0, 2.0, 3.0]);
    let short = LoadOptions {
        dims: Some([2, 2, 2]),
        ..layout.clone()
    };
    assert_error(
        volume::load(path.to_str().unwrap(), &short),
        &path,
        "truncated",
    );
    let long = LoadOptions {
        dims: Some([1, 1, 1]),
        ..layout.clone()
    };
    assert_error(
        volume::load(path.to_str().unwrap(), &long),
        &path,
        "larger than stated",
    );
    assert_error(
        volume::load(path.to_str().unwrap(), &LoadOptions::default()),
        &path,
        "--dims",
    );
}

/// Reads every scan in ../shared/data and compares dims, type, spacing and the SHA-256 of the
/// decoded voxels with manifest.json. Skips (and says so) where that folder is absent.
#[test]
fn shared_scans_match_their_manifest() {
    let Some(dir) = common::shared_data() else {
        eprintln!("skipped: ../shared/data is not present");
        return;
    };
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    for entry in manifest.as_array().unwrap() {
        let path = dir.join(entry["file"].as_str().unwrap());
        let v = load(&path).unwrap();
        let sizes: Vec<usize> = entry["sizes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(v.dims().to_vec(), sizes, "{}", path.display());
        let spacing: Vec<f64> = entry["spacing_mm"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_f64().unwrap())
            .collect();
        for (a, b) in v.spacing().iter().zip(&spacing) {
            assert!(
                (a - b).abs() < 1e-6,
                "{}: spacing {:?} vs {spacing:?}",
                path.display(),
                v.spacing()
            );
        }
        let digest = hex(&Sha256::digest(v.le_bytes()));
        assert_eq!(
            digest,
            entry["voxel_sha256"].as_str().unwrap(),
            "{}: voxel hash",
            path.display()
        );
        let stats = &entry["stats"];
        let (lo, hi) = v.value_range();
        assert!(
            (lo - stats["min"].as_f64().unwrap()).abs() < 1e-3
                && (hi - stats["max"].as_f64().unwrap()).abs() < 1e-3
        );
        eprintln!("{}: {:?} {} ok", path.display(), v.dims(), v.source_type());
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Issue 14's bad input: nothing hangs, nothing reads past what the header declares, nothing
/// allocates more than the host-memory limit allows, and every refusal names the file and why.
#[test]
fn hostile_files_are_refused_by_name_without_hanging_or_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let head = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n";
    // A FIFO as the data file: refused before it is opened (opening would block).
    let fifo = d.join("data.fifo");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let header = write(
        d,
        "fifo.nhdr",
        format!("{head}data file: data.fifo\n").as_bytes(),
    );
    assert_error(load(&header), &fifo, "is a FIFO, not a regular file");
    let raw = LoadOptions {
        dims: Some([4, 4, 4]),
        scalar_type: Some(ScalarType::U8),
        ..LoadOptions::default()
    };
    assert_error(
        volume::load(fifo.to_str().unwrap(), &raw),
        &fifo,
        "is a FIFO",
    );
    // /dev/zero, named or through a link: never read.
    for (name, target) in [
        ("zero.nhdr", "/dev/zero".to_string()),
        ("link.nhdr", "zero-link".into()),
    ] {
        if name == "link.nhdr" {
            std::os::unix::fs::symlink("/dev/zero", d.join("zero-link")).unwrap();
        }
        let header = write(d, name, format!("{head}data file: {target}\n").as_bytes());
        assert_error(load(&header), &header, "is a character device");
    }
    // A directory.
    std::fs::create_dir(d.join("folder.nrrd")).unwrap();
    assert_error(
        load(&d.join("folder.nrrd")),
        &d.join("folder.nrrd"),
        "is a directory",
    );

    // A gzip bomb: 1 GiB of zeros declared and compressed into a megabyte; under a 256 MiB
    // limit it is refused from the header alone.
    let bomb_head = "type: uint8\ndimension: 3\nsizes: 1024 1024 1024\nencoding: gzip\n";
    let bomb = write(d, "bomb.nrrd", &nrrd(bomb_head, &gzip(&vec![0u8; 1 << 20])));
    let limited = LoadOptions {
        host: volume::HostLimits {
            max_bytes: 256 << 20,
        },
        ..LoadOptions::default()
    };
    assert_error(
        volume::load(bomb.to_str().unwrap(), &limited),
        &bomb,
        "over the host-memory limit 256.00 MiB",
    );
    // Within the limit, the stream ends early: truncated, and read only as far as declared.
    assert_error(load(&bomb), &bomb, "truncated");

    // Latin-1 bytes in a comment are read; a giant line is quoted only in part.
    let latin = [
        b"NRRD0004\n# caf\xe9 \xff\n".to_vec(),
        b"type: uint8\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n\x07".to_vec(),
    ]
    .concat();
    let latin = write(d, "latin.nrrd", &latin);
    assert_eq!(load(&latin).unwrap().data(), &VoxelData::U8(vec![7].into()));
    let giant = [
        b"NRRD0004\n".to_vec(),
        vec![b'x'; 500_000],
        b"\n\n".to_vec(),
    ]
    .concat();
    let giant = write(d, "giant.nrrd", &giant);
    let text = load(&giant).unwrap_err().to_string();
    assert!(
        text.len() < 600 && text.contains("more characters"),
        "{} bytes",
        text.len()
    );
    let endless = write(
        d,
        "endless.nrrd",
        &[b"NRRD0004\n".to_vec(), vec![b'y'; 3 << 20]].concat(),
    );
    assert_error(load(&endless), &endless, "no blank line ends the header");
}

/// Spacing that cannot be rendered is refused with the field and the reason, not repaired.
#[test]
fn bad_spacings_and_space_directions_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        ("nan", "spacings: nan 1 1", "not finite"),
        ("inf", "spacings: 1 inf 1", "not finite"),
        ("negative", "spacings: 1 -2 1", "must be positive"),
        ("tiny", "spacings: 1e-300 1 1", "between 1e-12 and 1e12"),
        (
            "huge",
            "spacings: 1e300 1e300 1e300",
            "between 1e-12 and 1e12",
        ),
        (
            "collinear",
            "space directions: (1,0,0) (2,0,0) (0,0,1)",
            "span no volume",
        ),
        (
            "four",
            "space directions: (1,0,0,0) (0,1,0,0) (0,0,1,0)",
            "4 components",
        ),
        (
            "nan-vector",
            "space directions: (nan,0,0) (0,1,0) (0,0,1)",
            "finite, non-zero",
        ),
    ];
    for (name, field, reason) in cases {
        let path = write(
            d,
            &format!("{name}.nrrd"),
            &nrrd(
                &format!("type: uint8\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n{field}\n"),
                &[0u8],
            ),
        );
        assert_error(load(&path), &path, reason);
    }
}
