//! Stores over HTTP as object storage serves them (issue 39): a sharded store (`convert
//! --shard`) read a chunk at a time by Range requests, one chunk costing its own bytes and its
//! shard's index, not the shard; sizes by HEAD; a server that ignores Range still read right;
//! and the sharded store over HTTP drawing the file store's image. Served by
//! tests/fixtures/faulty_http.py, which counts the body bytes it sends.

mod common;

use common::served::FaultyServer;
use std::path::{Path, PathBuf};
use std::process::Command;
use volslice::blocking::BlockGrid;
use volslice::source::http::{HttpOptions, HttpStore};
use volslice::source::store::{StoreOptions, StoreVolume};
use volslice::source::write::{write_with_sizes, Compression, Output};
use volslice::source::VolumeSource;
use volslice::volume::synthetic;
use zarrs::storage::byte_range::ByteRange;
use zarrs::storage::{ReadableStorageTraits, StoreKey};

/// `synthetic` written in chunks of `chunk` and shards of `shard` into `dir/NAME`.
fn sharded_store(dir: &Path, name: &str, synthetic: &str, chunk: usize, shard: usize) -> PathBuf {
    let source = synthetic::from_spec(synthetic).unwrap();
    let path = dir.join(name);
    let output = Output {
        shard: Some(shard),
        ..Output::new(&path)
    };
    write_with_sizes(
        &source,
        output,
        (chunk, &[chunk]),
        Compression::Zstd,
        &mut |_, _| {},
    )
    .unwrap();
    path
}

/// Each inner chunk's (offset, bytes) in a shard file, read from its index at the end as the
/// Zarr v3 sharding codec lays it out (little-endian u64 pairs, then a CRC32C), `None` where
/// the chunk is absent; and the index's size in bytes.
fn shard_index(file: &Path, inner: usize) -> (Vec<Option<(u64, u64)>>, u64) {
    let bytes = std::fs::read(file).unwrap();
    let index_len = 16 * inner + 4;
    let index = &bytes[bytes.len() - index_len..];
    let entries = (0..inner)
        .map(|i| {
            let word = |k: usize| u64::from_le_bytes(index[k..k + 8].try_into().unwrap());
            let (offset, length) = (word(16 * i), word(16 * i + 8));
            (offset != u64::MAX).then_some((offset, length))
        })
        .collect();
    (entries, index_len as u64)
}

#[test]
fn one_chunk_of_a_sharded_store_costs_the_chunk_and_its_shards_index() {
    let dir = tempfile::tempdir().unwrap();
    // 64³ in 16³ chunks, one shard of 4³ chunks at level 0.
    sharded_store(dir.path(), "served.ome.zarr", "sphere:64", 16, 64);
    let Some(server) = FaultyServer::start(dir.path()) else {
        return;
    };
    let options = StoreOptions::default();
    let store = StoreVolume::open(&server.url("ok"), &options)
        .unwrap()
        .expect("a store");
    let opened = server.bytes_sent();
    println!("opening the store took {opened} bytes");
    // Block [1, 1, 1] of side 16 at level 0 with its apron: the chunks it covers and no others.
    let grid = BlockGrid::new(store.dims(), 4);
    store.block_voxels(&grid, [1, 1, 1], 0, false).unwrap();
    let sent = server.bytes_sent();
    let shard = dir.path().join("served.ome.zarr/0/c/0/0/0");
    let (entries, index_len) = shard_index(&shard, 64);
    let covered: u64 = (1..=2)
        .flat_map(|z| (1..=2).flat_map(move |y| (1..=2).map(move |x| x + 4 * (y + 4 * z))))
        .map(|i| entries[i].map_or(0, |(_, n)| n))
        .sum();
    let shard_bytes = std::fs::metadata(&shard).unwrap().len();
    println!("one block: {sent} bytes sent; its chunks {covered} + index {index_len}; the shard {shard_bytes}");
    assert!(covered > 0, "the sphere's middle chunks are all absent");
    assert_eq!(
        sent,
        covered + index_len,
        "one block's chunks cost other bytes"
    );
    assert!(sent * 4 < shard_bytes, "a block cost most of its shard");
    // A second block of the same shard reads its chunks only: the index is kept.
    store.block_voxels(&grid, [2, 2, 2], 0, false).unwrap();
    let second: u64 = (2..=3)
        .flat_map(|z| (2..=3).flat_map(move |y| (2..=3).map(move |x| x + 4 * (y + 4 * z))))
        .map(|i| entries[i].map_or(0, |(_, n)| n))
        .sum();
    let already: u64 = [(2, 2, 2)]
        .iter()
        .map(|&(x, y, z)| entries[x + 4 * (y + 4 * z)].map_or(0, |(_, n)| n))
        .sum();
    // Chunk (2, 2, 2) was read by the first block and is in the host cache.
    assert_eq!(server.bytes_sent(), second - already);
}

#[test]
fn ranges_and_sizes_are_asked_for_and_a_server_that_ignores_ranges_is_still_read_right() {
    let dir = tempfile::tempdir().unwrap();
    let path = sharded_store(dir.path(), "served.ome.zarr", "sphere:64", 16, 64);
    let Some(server) = FaultyServer::start(dir.path()) else {
        return;
    };
    let key = StoreKey::new("0/c/0/0/0").unwrap();
    let file = std::fs::read(path.join("0/c/0/0/0")).unwrap();
    let n = file.len();
    let ranges = [
        (ByteRange::FromStart(10, Some(100)), &file[10..110]),
        (ByteRange::FromStart(n as u64 - 7, None), &file[n - 7..]),
        (ByteRange::Suffix(1028), &file[n - 1028..]),
        (ByteRange::FromStart(5, Some(0)), &file[5..5]),
    ];
    for (mode, sent) in [("ok", 100 + 7 + 1028), ("norange", 3 * n)] {
        let store = HttpStore::new(&server.url(mode), &HttpOptions::default()).unwrap();
        for (range, expected) in ranges {
            let got = store.get_partial(&key, range).unwrap().unwrap();
            assert_eq!(&got[..], expected, "{mode}: {range:?}");
        }
        assert_eq!(server.bytes_sent(), sent as u64, "{mode}: bytes sent");
        assert_eq!(store.size_key(&key).unwrap(), Some(n as u64), "{mode}");
        let absent = StoreKey::new("0/c/9/9/9").unwrap();
        assert_eq!(store.size_key(&absent).unwrap(), None, "{mode}");
        assert!(store.get_partial(&absent, ranges[0].0).unwrap().is_none());
        assert_eq!(server.bytes_sent(), 0, "{mode}: a HEAD sent a body");
    }
    // Past the end: the server's 416 is an error that says so, not an absent value.
    let store = HttpStore::new(&server.url("ok"), &HttpOptions::default()).unwrap();
    let past = ByteRange::FromStart(n as u64 + 10, Some(4));
    let error = store.get_partial(&key, past).unwrap_err().to_string();
    assert!(
        error.contains("416") && error.contains("0/c/0/0/0"),
        "{error}"
    );
}

/// `volslice render SPEC -o OUT --size 96x96 FLAGS…`: the image, or the error.
fn render(spec: &str, out: &Path, flags: &[&str]) -> Result<image::RgbImage, String> {
    let run = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "render",
            spec,
            "-o",
            out.to_str().unwrap(),
            "--size",
            "96x96",
        ])
        .args(flags)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    match run.status.success() {
        true => Ok(image::open(out).unwrap().to_rgb8()),
        false => Err(String::from_utf8_lossy(&run.stderr).into_owned()),
    }
}

#[test]
fn a_sharded_store_over_http_draws_the_file_stores_image() {
    let dir = tempfile::tempdir().unwrap();
    let path = sharded_store(dir.path(), "served.ome.zarr", "sphere:48", 8, 32);
    let Some(server) = FaultyServer::start(dir.path()) else {
        return;
    };
    let local = render(path.to_str().unwrap(), &dir.path().join("local.png"), &[]).unwrap();
    assert!(
        volslice::metrics::coverage(&local, [0, 0, 0]) > 0.05,
        "blank"
    );
    let remote = render(&server.url("ok"), &dir.path().join("remote.png"), &[]).unwrap();
    assert!(remote == local, "the store over HTTP draws another image");
    // And under a budget that puts blocks at coarser levels, read from their own shards.
    let flags = ["--budget", "700KiB", "--block-size", "8"];
    let local = render(path.to_str().unwrap(), &dir.path().join("l.png"), &flags).unwrap();
    let remote = render(&server.url("ok"), &dir.path().join("r.png"), &flags).unwrap();
    assert!(
        volslice::metrics::coverage(&local, [0, 0, 0]) > 0.05,
        "blank"
    );
    assert!(
        remote == local,
        "under a budget the store over HTTP draws another image"
    );
}

#[test]
fn a_shard_side_that_cannot_hold_whole_chunks_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (shard, reason) in [
        (
            "12",
            "shard 12: a power of two over the chunk side 16, up to 512",
        ),
        ("16", "shard 16: a power of two over the chunk side 16"),
        ("1024", "up to 512"),
    ] {
        let out = dir.path().join(format!("s{shard}.ome.zarr"));
        let run = Command::new(env!("CARGO_BIN_EXE_volslice"))
            .args(["convert", "synthetic:sphere:32", out.to_str().unwrap()])
            .args(["--chunk", "16", "--shard", shard])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(
            !run.status.success() && stderr.contains(reason),
            "{shard}: {stderr}"
        );
        assert!(!out.exists(), "{shard}: a store was left");
    }
}

/// A private CA and a certificate for 127.0.0.1 signed by it, made by openssl in `dir`: (the
/// CA's certificate, the server's certificate, its key). `None` where there is no openssl.
fn private_ca(dir: &Path) -> Option<(PathBuf, PathBuf, PathBuf)> {
    let [ca, ca_key, cert, key, csr, ext] = [
        "ca.pem",
        "ca.key",
        "server.pem",
        "server.key",
        "server.csr",
        "ext.cnf",
    ]
    .map(|f| dir.join(f));
    std::fs::write(
        &ext,
        "subjectAltName=IP:127.0.0.1\nbasicConstraints=CA:FALSE\nextendedKeyUsage=serverAuth\n",
    )
    .unwrap();
    let ec = [
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-nodes",
    ];
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let steps: [Vec<String>; 3] = [
        ["req", "-x509"]
            .iter()
            .chain(&ec)
            .map(|a| a.to_string())
            .chain(
                [
                    "-keyout",
                    &s(&ca_key),
                    "-out",
                    &s(&ca),
                    "-days",
                    "2",
                    "-subj",
                    "/CN=volslice test CA",
                    "-addext",
                    "basicConstraints=critical,CA:TRUE",
                    "-addext",
                    "keyUsage=critical,keyCertSign",
                ]
                .map(String::from),
            )
            .collect(),
        ["req"]
            .iter()
            .chain(&ec)
            .map(|a| a.to_string())
            .chain(
                [
                    "-keyout",
                    &s(&key),
                    "-out",
                    &s(&csr),
                    "-subj",
                    "/CN=127.0.0.1",
                ]
                .map(String::from),
            )
            .collect(),
        [
            "x509",
            "-req",
            "-in",
            &s(&csr),
            "-CA",
            &s(&ca),
            "-CAkey",
            &s(&ca_key),
            "-CAcreateserial",
            "-out",
            &s(&cert),
            "-days",
            "2",
            "-extfile",
            &s(&ext),
        ]
        .map(String::from)
        .to_vec(),
    ];
    for args in steps {
        let Ok(run) = Command::new("openssl").args(&args).output() else {
            eprintln!("skipped: no openssl to make a certificate");
            return None;
        };
        assert!(
            run.status.success(),
            "openssl {args:?}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    Some((ca, cert, key))
}

#[test]
fn a_sharded_store_over_https_draws_the_file_stores_image_with_its_private_ca() {
    let dir = tempfile::tempdir().unwrap();
    let path = sharded_store(dir.path(), "served.ome.zarr", "sphere:48", 8, 32);
    let Some((ca, cert, key)) = private_ca(dir.path()) else {
        return;
    };
    let Some(server) = FaultyServer::start_tls(dir.path(), &cert, &key) else {
        return;
    };
    let url = server.url("ok");
    assert!(url.starts_with("https://"));
    let local = render(path.to_str().unwrap(), &dir.path().join("local.png"), &[]).unwrap();
    assert!(
        volslice::metrics::coverage(&local, [0, 0, 0]) > 0.05,
        "blank"
    );
    let ca_flag = ["--ca-cert", ca.to_str().unwrap()];
    let remote = render(&url, &dir.path().join("remote.png"), &ca_flag).unwrap();
    assert!(remote == local, "the store over HTTPS draws another image");
    // Without the CA the certificate is not trusted, and the error says what would trust it.
    let error = render(&url, &dir.path().join("untrusted.png"), &[]).unwrap_err();
    println!("{error}");
    assert!(
        error.contains(&url) && error.contains("certificate") && error.contains("--ca-cert"),
        "{error}"
    );
    // A CA file that holds no certificate is refused by its name.
    let error = render(
        &url,
        &dir.path().join("bad.png"),
        &["--ca-cert", key.to_str().unwrap()],
    )
    .unwrap_err();
    println!("{error}");
    assert!(
        error.contains("server.key") && error.contains("no PEM certificate"),
        "{error}"
    );
    assert!(!dir.path().join("untrusted.png").exists() && !dir.path().join("bad.png").exists());
}
