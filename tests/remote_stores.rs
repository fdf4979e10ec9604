//! Stores where users keep them (issue 39): a sharded store (`convert --shard`) read a chunk
//! at a time by Range requests over HTTP, one block costing its chunks and its shard's index,
//! not the shard; sizes by HEAD; a server that ignores Range still read right; the sharded store
//! over HTTP, over HTTPS with a private CA (`--ca-cert`) and from S3 (moto's server: keys from
//! the environment, a profile, or none for a public bucket) drawing the file store's image; a
//! dead S3 endpoint failing after the bounded retries. HTTP(S) is served by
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

/// The stored bytes of the chunks [r]³ of a shard of 4³ chunks, from its index's entries.
fn chunks_bytes(entries: &[Option<(u64, u64)>], r: std::ops::RangeInclusive<usize>) -> u64 {
    let mut sum = 0;
    for z in r.clone() {
        for y in r.clone() {
            for x in r.clone() {
                sum += entries[x + 4 * (y + 4 * z)].map_or(0, |(_, n)| n);
            }
        }
    }
    sum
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
    let covered: u64 = chunks_bytes(&entries, 1..=2);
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
    let second: u64 = chunks_bytes(&entries, 2..=3);
    let already = chunks_bytes(&entries, 2..=2);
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
    render_with_env(spec, out, flags, &[]).map(|(image, _)| image)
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

/// moto's S3 server (PyPI's `moto[server]`, which scripts/test.sh installs into target/pyenv)
/// on a free port, killed when dropped; `None` (and the test says it skipped) without it.
struct Moto {
    child: std::process::Child,
    port: u16,
}

impl Moto {
    fn start() -> Option<Moto> {
        let bin = std::env::var_os("VOLSLICE_MOTO_SERVER")
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                Path::new(env!("CARGO_MANIFEST_DIR")).join("target/pyenv/bin/moto_server")
            });
        if !bin.exists() {
            eprintln!(
                "skipped: no moto_server at {} (scripts/test.sh installs it)",
                bin.display()
            );
            return None;
        }
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let child = Command::new(&bin)
            .args(["-H", "127.0.0.1", "-p", &port.to_string()])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let moto = Moto { child, port };
        let started = std::time::Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                started.elapsed().as_secs() < 60,
                "moto_server did not start"
            );
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        Some(moto)
    }

    fn endpoint(&self) -> String {
        format!("http://127.0.0.1:{}", self.port)
    }

    /// Makes `bucket` and puts every file under `dir` in it under `prefix`, with the canned
    /// ACL `acl` ("private", or "public-read" for a public bucket).
    fn upload(&self, bucket: &str, prefix: &str, dir: &Path, acl: &str) {
        let base = format!("{}/{bucket}", self.endpoint());
        ureq::put(&base).set("x-amz-acl", acl).call().unwrap();
        let mut stack = vec![dir.to_path_buf()];
        while let Some(folder) = stack.pop() {
            for entry in std::fs::read_dir(&folder).unwrap() {
                let path = entry.unwrap().path();
                if path.is_dir() {
                    stack.push(path);
                    continue;
                }
                let key = path.strip_prefix(dir).unwrap().to_str().unwrap();
                ureq::put(&format!("{base}/{prefix}/{key}"))
                    .set("x-amz-acl", acl)
                    .send_bytes(&std::fs::read(&path).unwrap())
                    .unwrap();
            }
        }
    }
}

impl Drop for Moto {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `render` with `env` set (and no other AWS setting from outside), its image and the bytes
/// its report says were read from the store.
fn render_with_env(
    spec: &str,
    out: &Path,
    flags: &[&str],
    env: &[(&str, &str)],
) -> Result<(image::RgbImage, u64), String> {
    let report = out.with_extension("json");
    let mut command = Command::new(env!("CARGO_BIN_EXE_volslice"));
    command
        .args([
            "render",
            spec,
            "-o",
            out.to_str().unwrap(),
            "--size",
            "96x96",
        ])
        .args(["--report", report.to_str().unwrap()])
        .args(flags)
        .env("VOLSLICE_VALIDATION", "1");
    for (name, _) in std::env::vars() {
        if name.starts_with("AWS_") {
            command.env_remove(name);
        }
    }
    let run = command
        .env("HOME", out.parent().unwrap())
        .envs(env.iter().copied())
        .output()
        .unwrap();
    if !run.status.success() {
        return Err(String::from_utf8_lossy(&run.stderr).into_owned());
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let bytes = report["host_cache"]["bytes_read"].as_u64().unwrap();
    Ok((image::open(out).unwrap().to_rgb8(), bytes))
}

#[test]
fn a_sharded_store_in_s3_draws_the_file_stores_image_reading_the_same_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let path = sharded_store(dir.path(), "served.ome.zarr", "sphere:48", 8, 32);
    let Some(moto) = Moto::start() else {
        return;
    };
    moto.upload("scans", "lab/served.ome.zarr", &path, "private");
    moto.upload("open", "lab/served.ome.zarr", &path, "public-read");
    let Some(http) = FaultyServer::start(dir.path()) else {
        return;
    };
    let flags = ["--budget", "700KiB", "--block-size", "8"];
    let out = |name: &str| dir.path().join(name);
    let (local, local_bytes) =
        render_with_env(path.to_str().unwrap(), &out("local.png"), &flags, &[]).unwrap();
    assert!(
        volslice::metrics::coverage(&local, [0, 0, 0]) > 0.05,
        "blank"
    );
    let (over_http, http_bytes) =
        render_with_env(&http.url("ok"), &out("http.png"), &flags, &[]).unwrap();
    let endpoint = moto.endpoint();
    let s3 = |key: &'static str| {
        vec![
            ("AWS_ENDPOINT", endpoint.clone()),
            ("AWS_ALLOW_HTTP", "true".into()),
            ("AWS_REGION", "us-east-1".into()),
            ("AWS_ACCESS_KEY_ID", key.into()),
            ("AWS_SECRET_ACCESS_KEY", "testing".into()),
        ]
    };
    let url = "s3://scans/lab/served.ome.zarr";
    let with_keys = s3("testing");
    let env: Vec<(&str, &str)> = with_keys.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let (from_s3, s3_bytes) = render_with_env(url, &out("s3.png"), &flags, &env).unwrap();
    println!("bytes read: file {local_bytes}, http {http_bytes}, s3 {s3_bytes}");
    assert!(
        over_http == local && from_s3 == local,
        "a remote store draws another image"
    );
    // The file store reads the same ranges; what the prefetcher races for moves each count by
    // a few per cent from run to run. A store that read whole shards for its chunks would read
    // several times the file store's bytes.
    for (what, bytes) in [("http", http_bytes), ("s3", s3_bytes)] {
        assert!(
            bytes * 2 < local_bytes * 3,
            "{what}: {bytes} bytes read, the file store {local_bytes}"
        );
    }
    // No keys in the environment: a public bucket is read unsigned; a private one is refused
    // by the server, and the error names the store.
    let anonymous: Vec<(&str, &str)> = env[..3].to_vec();
    let public = "s3://open/lab/served.ome.zarr";
    let (unsigned, _) = render_with_env(public, &out("anon.png"), &flags, &anonymous).unwrap();
    assert!(unsigned == local, "the anonymous read draws another image");
    let error = render_with_env(url, &out("refused.png"), &flags, &anonymous).unwrap_err();
    assert!(error.contains(url) && error.contains("403"), "{error}");
    // A profile in ~/.aws/credentials (HOME is the test's folder) signs where the environment
    // names no keys: the private bucket reads again.
    std::fs::create_dir_all(dir.path().join(".aws")).unwrap();
    std::fs::write(
        dir.path().join(".aws/credentials"),
        "[lab]\naws_access_key_id = testing\naws_secret_access_key = testing\n",
    )
    .unwrap();
    let mut profiled = anonymous.clone();
    profiled.push(("AWS_PROFILE", "lab"));
    let (with_profile, _) = render_with_env(url, &out("profile.png"), &flags, &profiled).unwrap();
    assert!(
        with_profile == local,
        "the profile's read draws another image"
    );
    // A bucket that is not there is an error that names the store, not a blank image.
    let error =
        render_with_env("s3://absent/x.ome.zarr", &out("absent.png"), &flags, &env).unwrap_err();
    assert!(error.contains("s3://absent/x.ome.zarr"), "{error}");
    assert!(!out("absent.png").exists());
    // One block read in this process: its chunks' bytes and the shard's index, by range GETs.
    // (The renders above read what the prefetcher raced for, which varies run to run.)
    for (name, value) in &env {
        std::env::set_var(name, value);
    }
    let options = StoreOptions::default();
    let store = StoreVolume::open(url, &options).unwrap().expect("a store");
    let before = options.http.activity.snapshot().bytes;
    let grid = BlockGrid::new(store.dims(), 3);
    store.block_voxels(&grid, [1, 1, 1], 0, false).unwrap();
    let sent = options.http.activity.snapshot().bytes - before;
    let (entries, index_len) = shard_index(&path.join("0/c/0/0/0"), 64);
    let covered: u64 = chunks_bytes(&entries, 1..=2);
    println!("one block from S3: {sent} bytes; its chunks {covered} + index {index_len}");
    assert!(covered > 0);
    assert_eq!(
        sent,
        covered + index_len,
        "one block's chunks cost other bytes"
    );
}

#[test]
fn an_s3_endpoint_that_is_down_fails_after_the_bounded_retries_naming_the_store() {
    let dir = tempfile::tempdir().unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("http://127.0.0.1:{port}");
    let env = [
        ("AWS_ENDPOINT", endpoint.as_str()),
        ("AWS_ALLOW_HTTP", "true"),
        ("AWS_REGION", "us-east-1"),
    ];
    let started = std::time::Instant::now();
    let flags = ["--http-retries", "2", "--http-connect-timeout", "1s"];
    let url = "s3://down/x.ome.zarr";
    let error = render_with_env(url, &dir.path().join("down.png"), &flags, &env).unwrap_err();
    let took = started.elapsed();
    println!("failed after {took:.1?}: {error}");
    assert!(
        error.contains(url) && error.contains("after 2 retries"),
        "{error}"
    );
    assert!(took < std::time::Duration::from_secs(20), "{took:?}");
    assert!(!dir.path().join("down.png").exists());
}
