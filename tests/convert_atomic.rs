//! `volslice convert` never leaves a partial store at its target: killed at random points (by
//! SIGINT, which it cleans up after, and by SIGKILL, which it cannot see), the target is absent
//! or byte-for-byte the store an uninterrupted convert writes, and the next convert to it works.
//! Also `--force`, a convert refused while another writes the same target, and what a reader
//! says of the partial store a killed convert leaves.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Takes about a second here in release: long enough to be cut at many points.
const INPUT: &str = "synthetic:marschner-lobb:256";

fn convert(args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_volslice"));
    command.arg("convert").args(args);
    command
}

fn run(args: &[&str]) -> Output {
    convert(args).output().expect("the binary runs")
}

fn volslice(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn spawn(input: &str, target: &Path) -> Child {
    convert(&[input, target.to_str().unwrap()])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("the binary runs")
}

/// Every file under `dir` and its bytes, by relative path.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, into: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, into);
            } else {
                let bytes = std::fs::read(&path).unwrap();
                into.insert(path.strip_prefix(root).unwrap().to_path_buf(), bytes);
            }
        }
    }
    let mut files = BTreeMap::new();
    walk(dir, dir, &mut files);
    files
}

fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A seed from the clock, printed, so that a failing run can be repeated (VOLSLICE_TEST_SEED).
fn seed() -> u64 {
    let seed = std::env::var("VOLSLICE_TEST_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .subsec_nanos() as u64
        });
    eprintln!("VOLSLICE_TEST_SEED={seed}");
    seed
}

/// xorshift64*: a uniform fraction in [0, 1).
fn fraction(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
}

fn partial(target: &Path) -> PathBuf {
    let name = target.file_name().unwrap().to_string_lossy();
    target.with_file_name(format!(".{name}.volslice-partial"))
}

#[test]
fn a_convert_killed_at_random_points_leaves_the_target_absent_or_whole() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("reference.ome.zarr");
    let started = Instant::now();
    let out = run(&[INPUT, reference.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let took = started.elapsed();
    let whole = tree(&reference);
    assert!(
        whole.len() > 100,
        "the reference store has {} files",
        whole.len()
    );
    let mut state = seed() | 1;
    let mut outcomes = BTreeMap::<&str, usize>::new();
    for (i, signal) in ["INT", "KILL"].iter().cycle().take(12).enumerate() {
        let work = tempfile::tempdir().unwrap();
        let target = work.path().join("cut.ome.zarr");
        // Anywhere from the start to the reference's own time.
        let delay = took.mul_f64(fraction(&mut state));
        let child = spawn(INPUT, &target);
        std::thread::sleep(delay);
        let sent = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        let output = child.wait_with_output().unwrap();
        let said = String::from_utf8_lossy(&output.stderr).into_owned();
        let at = format!("kill -{signal} after {delay:?} (run {i}): {said}");
        let finished = output.status.success();
        assert!(sent.success() || finished, "{at}");
        if target.exists() {
            assert!(tree(&target) == whole, "the target is not whole: {at}");
            outcomes.insert("whole", outcomes.get("whole").unwrap_or(&0) + 1);
        } else {
            outcomes.insert("absent", outcomes.get("absent").unwrap_or(&0) + 1);
            assert!(!finished, "a convert that succeeded left no store: {at}");
        }
        let left = names(work.path());
        match *signal {
            // Ctrl-C is seen: what was written is removed, and the exit is the shell's 130.
            "INT" => {
                let partials = left.iter().filter(|n| n.ends_with("partial")).count();
                assert!(left.len() <= 1 && partials == 0, "{left:?} {at}");
                // Before the handler is set, the signal's default ends the process (no code).
                match output.status.code() {
                    Some(130) => assert!(said.contains("interrupted"), "{at}"),
                    code => assert!(finished || code.is_none(), "{code:?} {at}"),
                }
            }
            // A kill is not seen: at most a partial store beside the target, never at it.
            _ => {
                if partial(&target).exists() {
                    outcomes.insert(
                        "partial left",
                        outcomes.get("partial left").unwrap_or(&0) + 1,
                    );
                    let info = volslice(&["info", target.to_str().unwrap()]);
                    let e = stderr(&info);
                    assert!(!info.status.success());
                    assert!(e.contains("interrupted") && e.contains("rm -r"), "{e}");
                }
            }
        }
        // The next convert to the same target works, whatever was left.
        if !finished {
            let again = run(&[INPUT, target.to_str().unwrap()]);
            let e = stderr(&again);
            assert!(again.status.success(), "{e} after {at}");
            assert!(tree(&target) == whole, "{at}");
            assert_eq!(names(work.path()), ["cut.ome.zarr"], "{at}");
        }
    }
    eprintln!("outcomes: {outcomes:?}");
}

#[test]
fn a_killed_convert_is_named_refused_while_running_and_cleared_after() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("big.ome.zarr");
    let slow = "synthetic:marschner-lobb:512";
    let mut first = spawn(slow, &target);
    let marker = partial(&target).join("volslice-convert.lock");
    let waited = Instant::now();
    while !marker.exists() {
        assert!(
            waited.elapsed() < Duration::from_secs(20),
            "no partial store appeared"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // A second convert to the same target while the first writes: refused by the first's pid.
    let second = run(&[INPUT, target.to_str().unwrap()]);
    let e = stderr(&second);
    assert!(!second.status.success());
    assert!(e.contains(&format!("pid {}", first.id())), "{e}");
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(!target.exists());
    // What a reader says of the target and of the partial store itself.
    let e = stderr(&volslice(&["info", target.to_str().unwrap()]));
    assert!(
        e.contains(".big.ome.zarr.volslice-partial") && e.contains("convert again"),
        "{e}"
    );
    let e = stderr(&volslice(&["info", partial(&target).to_str().unwrap()]));
    assert!(
        e.contains("partial store left by a `volslice convert`"),
        "{e}"
    );
    // The next convert removes it, saying so, and writes the store.
    let third = run(&[INPUT, target.to_str().unwrap()]);
    let e = stderr(&third);
    assert!(third.status.success(), "{e}");
    assert!(
        e.contains("removed") && e.contains("volslice-partial"),
        "{e}"
    );
    assert_eq!(names(dir.path()), ["big.ome.zarr"]);
    let info = volslice(&["info", target.to_str().unwrap()]);
    assert!(info.status.success(), "{}", stderr(&info));
}

#[test]
fn force_replaces_a_store_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("a.ome.zarr");
    let target_arg = target.to_str().unwrap();
    assert!(run(&["synthetic:sphere:64", target_arg]).status.success());
    let sphere = tree(&target);
    // Statistics a reader computed beside the old store (for 16³ blocks, which it lacks).
    let image = dir.path().join("x.png");
    let image_arg = image.to_str().unwrap();
    let render = volslice(&["render", target_arg, "--block-size", "16", "-o", image_arg]);
    assert!(render.status.success(), "{}", stderr(&render));
    std::fs::remove_file(&image).unwrap();
    let sidecar = dir.path().join("a.ome.zarr.volslice");
    assert!(sidecar.is_dir(), "{:?}", names(dir.path()));
    let refused = run(&["synthetic:marschner-lobb:64", target_arg]);
    assert!(!refused.status.success());
    assert!(stderr(&refused).contains("--force"), "{}", stderr(&refused));
    assert!(
        tree(&target) == sphere,
        "a refused convert touched the store"
    );
    let forced = run(&["synthetic:marschner-lobb:64", target_arg, "--force"]);
    assert!(forced.status.success(), "{}", stderr(&forced));
    assert!(tree(&target) != sphere);
    assert_eq!(
        names(dir.path()),
        ["a.ome.zarr"],
        "the old statistics stayed"
    );
    // The same as writing it anew.
    let fresh = dir.path().join("fresh.ome.zarr");
    assert!(
        run(&["synthetic:marschner-lobb:64", fresh.to_str().unwrap()])
            .status
            .success()
    );
    assert!(tree(&target) == tree(&fresh));
    // A folder that is not a store is never replaced.
    let mine = dir.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "keep").unwrap();
    let refused = run(&["synthetic:sphere:64", mine.to_str().unwrap(), "--force"]);
    assert!(
        stderr(&refused).contains("not a Zarr store"),
        "{}",
        stderr(&refused)
    );
    assert_eq!(names(&mine), ["notes.txt"]);
}
