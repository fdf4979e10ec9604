//! Remote stores that misbehave (issue 33): a server that never answers, one that trickles, one
//! that resets or answers 503 before it answers, one that is down, and one whose finest chunks
//! are slow. Each is served by tests/fixtures/faulty_http.py over a small store; a dead or slow
//! server fails within its deadline with the flag that sets it and the URL, a passing fault is
//! retried (logged) and draws the local store's image, and the viewer's step over a slow store
//! returns at once with the view at coarser levels, saying what it waits for.

mod common;

use common::served::FaultyServer;
use common::{view_from, with_gpu};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use volslice::config::RenderConfig;
use volslice::render::SliceRenderer;
use volslice::source::store::{StoreOptions, StoreVolume};
use volslice::source::write::{write, Compression};
use volslice::source::VolumeSource;
use volslice::volume::synthetic;

/// A 40³ sphere stored in 16³ chunks (three levels) in `dir`.
fn served_store(dir: &Path) -> PathBuf {
    let source = sphere();
    let path = dir.join("served.ome.zarr");
    write(&source, &path, 16, Compression::Zstd, &mut |_, _| {}).unwrap();
    path
}

fn sphere() -> volslice::volume::Volume {
    synthetic::from_spec("sphere:40").unwrap()
}

struct Run {
    ok: bool,
    stderr: String,
    took: Duration,
}

/// `volslice render SPEC -o OUT --size 64x64 FLAGS…`.
fn render(spec: &str, out: &Path, flags: &[&str]) -> Run {
    let started = Instant::now();
    let run = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "render",
            spec,
            "-o",
            out.to_str().unwrap(),
            "--size",
            "64x64",
        ])
        .args(flags)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    Run {
        ok: run.status.success(),
        stderr: String::from_utf8_lossy(&run.stderr).into_owned(),
        took: started.elapsed(),
    }
}

#[test]
fn a_server_that_never_answers_fails_within_the_stall_timeout() {
    let dir = tempfile::tempdir().unwrap();
    served_store(dir.path());
    let Some(server) = FaultyServer::start(dir.path()) else {
        return;
    };
    let out = dir.path().join("out.png");
    let url = server.url("stall");
    // The defaults fail a dead server in under 30 s; a shorter stall timeout fails it sooner.
    for (flags, within) in [(&[][..], 30), (&["--http-stall-timeout", "1s"][..], 5)] {
        let run = render(&url, &out, flags);
        println!("{flags:?}: failed after {:.1?}", run.took);
        assert!(!run.ok, "{}", run.stderr);
        assert!(run.took < Duration::from_secs(within), "{:?}", run.took);
        assert!(
            run.stderr.contains(&url) && run.stderr.contains("--http-stall-timeout"),
            "{}",
            run.stderr
        );
    }
    assert!(!out.exists(), "an image was written");
}

#[test]
fn a_server_that_trickles_fails_within_the_request_timeout() {
    let dir = tempfile::tempdir().unwrap();
    served_store(dir.path());
    let Some(server) = FaultyServer::start(dir.path()) else {
        return;
    };
    let out = dir.path().join("out.png");
    // A byte every 0.5 s never stalls the read, but the GET is not whole within 2 s.
    let run = render(&server.url("trickle"), &out, &["--http-timeout", "2s"]);
    println!("failed after {:.1?}", run.took);
    assert!(!run.ok, "{}", run.stderr);
    assert!(run.took < Duration::from_secs(8), "{:?}", run.took);
    assert!(
        run.stderr
            .contains("not whole within 2.0 s (--http-timeout)"),
        "{}",
        run.stderr
    );
}

#[test]
fn resets_and_503s_are_retried_and_draw_the_local_image() {
    let dir = tempfile::tempdir().unwrap();
    let path = served_store(dir.path());
    let Some(server) = FaultyServer::start(dir.path()) else {
        return;
    };
    let local = dir.path().join("local.png");
    let reference = render(path.to_str().unwrap(), &local, &[]);
    assert!(reference.ok, "{}", reference.stderr);
    let reference = image::open(&local).unwrap().to_rgb8();
    assert!(volslice::metrics::coverage(&reference, [0, 0, 0]) > 0.05);
    // Every file fails once: reset before an answer, or a 503.
    for (mode, what) in [("reset", "reset"), ("flaky", "HTTP 503")] {
        let out = dir.path().join(format!("{mode}.png"));
        let run = render(&server.url(mode), &out, &[]);
        println!("{mode}: {:.1?}", run.took);
        assert!(run.ok, "{mode}: {}", run.stderr);
        let retried = run
            .stderr
            .lines()
            .filter(|l| l.contains(what) && l.contains("retry 1 of 3"))
            .count();
        assert!(
            retried >= 3,
            "{mode}: {retried} retries logged\n{}",
            run.stderr
        );
        let image = image::open(&out).unwrap().to_rgb8();
        assert!(
            image == reference,
            "{mode}: the retried store draws another image"
        );
    }
}

#[test]
fn a_server_that_is_down_fails_after_the_bounded_retries() {
    let dir = tempfile::tempdir().unwrap();
    served_store(dir.path());
    let Some(server) = FaultyServer::start(dir.path()) else {
        return;
    };
    let out = dir.path().join("out.png");
    let url = server.url("down");
    let run = render(&url, &out, &[]);
    println!("failed after {:.1?}", run.took);
    assert!(!run.ok, "{}", run.stderr);
    // 0.25 + 0.5 + 1 s of backoff.
    assert!(run.took < Duration::from_secs(10), "{:?}", run.took);
    assert!(
        run.stderr.contains("HTTP 503") && run.stderr.contains("(after 3 retries, --http-retries)"),
        "{}",
        run.stderr
    );
    for i in 1..=3 {
        assert!(
            run.stderr.contains(&format!("retry {i} of 3")),
            "{}",
            run.stderr
        );
    }
    assert!(!run.stderr.contains("retry 4"), "{}", run.stderr);
    let once = render(&url, &out, &["--http-retries", "1"]);
    assert!(
        once.stderr.contains("(after 1 retry, --http-retries)"),
        "{}",
        once.stderr
    );
    // Nothing listening: refused connections are retried too, then named.
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = closed.local_addr().unwrap().port();
    drop(closed);
    let refused = render(
        &format!("http://127.0.0.1:{port}/served.ome.zarr"),
        &out,
        &["--http-retries", "1"],
    );
    assert!(!refused.ok);
    assert!(
        refused.stderr.contains("retry 1 of 1"),
        "{}",
        refused.stderr
    );
    assert!(
        refused.stderr.contains(&format!("127.0.0.1:{port}")),
        "{}",
        refused.stderr
    );
    assert!(!out.exists(), "an image was written");
}

#[test]
fn the_viewers_step_over_a_slow_store_returns_at_once_and_refines_as_chunks_come() {
    let dir = tempfile::tempdir().unwrap();
    let path = served_store(dir.path());
    let Some(server) = FaultyServer::start(dir.path()) else {
        return;
    };
    let local = StoreVolume::open(path.to_str().unwrap(), &StoreOptions::default())
        .unwrap()
        .unwrap();
    // Each chunk of the finest level takes 1 s to come; the coarser ones come at once.
    let remote = StoreVolume::open(&server.url("slow-1"), &StoreOptions::default())
        .unwrap()
        .unwrap();
    let view = view_from(
        &sphere(),
        "ramp",
        [0.6, -0.7, 0.4],
        [0.0, 0.0, 1.0],
        64,
        1.0,
    );
    // 16³ blocks, whose statistics the store holds (others would be computed from the
    // finest chunks before the first image, as `render` would not choose).
    let whole = RenderConfig {
        units: volslice::config::Units::blocks(4),
        ..RenderConfig::default()
    };
    let config = RenderConfig {
        progressive: true,
        ..whole
    };
    let (reference, first, steps, last) = with_gpu(64 << 20, |gpu| {
        let mut whole = SliceRenderer::new(gpu, &local, &view, whole).unwrap();
        whole.render(&view).unwrap();
        let reference = whole.read_back(view.background).unwrap();
        drop(whole);
        let mut r = SliceRenderer::new(gpu, &remote, &view, config).unwrap();
        r.render(&view).unwrap();
        let first = r.read_back(view.background).unwrap();
        // The first step finds no finest chunk at hand: it raises nothing, asks for them and
        // returns without waiting for one.
        let started = Instant::now();
        let step = r.refine_ready(&remote, &view, 1 << 20).unwrap();
        let took = started.elapsed();
        let mut steps = vec![(step, took, None)];
        let deadline = Instant::now() + Duration::from_secs(60);
        while r.refining() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(100));
            let started = Instant::now();
            let step = r.refine_ready(&remote, &view, 1 << 20).unwrap();
            steps.push((step, started.elapsed(), remote.waiting_for()));
            r.render(&view).unwrap();
        }
        let last = r.read_back(view.background).unwrap();
        (reference, first, steps, last)
    });
    assert!(volslice::metrics::coverage(&reference, [0, 0, 0]) > 0.05);
    let (first_step, took, _) = &steps[0];
    println!(
        "first step {first_step:?} in {took:.1?}; {} steps",
        steps.len()
    );
    let raised: Vec<usize> = steps.iter().map(|s| s.0.raised).collect();
    println!("raised per step: {raised:?}");
    assert_eq!(first_step.raised, 0, "{first_step:?}");
    assert!(first_step.waiting > 0, "{first_step:?}");
    assert!(
        *took < Duration::from_millis(500),
        "the step waited {took:?}"
    );
    assert!(
        steps.iter().all(|s| s.1 < Duration::from_millis(500)),
        "a step waited"
    );
    // While the chunks are on their way the store says what it waits for.
    let said = steps.iter().find_map(|s| s.2.clone());
    let said = said.expect("the store never said what it waits for");
    assert!(
        said.contains("in flight") && said.contains("0/c/"),
        "{said}"
    );
    // Coarse at first, and the plan's image once every chunk has come.
    assert!(volslice::metrics::coverage(&first, [0, 0, 0]) > 0.05);
    assert!(first != reference, "the first image is already the finest");
    assert!(
        last == reference,
        "the refined image is not the local store's"
    );
}
