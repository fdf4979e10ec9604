//! Replays every fuzz input kept in the repository (fuzz/corpus/TARGET/, and any crash in
//! fuzz/artifacts/TARGET/) through the same entry the fuzz target calls, on stable, so that CI
//! guards every fix without nightly. Each input must return: no panic, within seconds.

use std::path::Path;
use std::time::{Duration, Instant};

#[test]
fn every_kept_fuzz_input_returns() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut replayed = 0;
    for kind in ["corpus", "artifacts"] {
        let Ok(targets) = std::fs::read_dir(root.join(kind)) else {
            continue;
        };
        for target in targets {
            let target = target.unwrap().path();
            let name = target.file_name().unwrap().to_string_lossy().into_owned();
            let run = volslice::fuzzing::target(&name)
                .unwrap_or_else(|| panic!("fuzz/{kind}/{name} names no fuzz target"));
            for input in std::fs::read_dir(&target).unwrap() {
                let input = input.unwrap().path();
                let bytes = std::fs::read(&input).unwrap();
                let start = Instant::now();
                run(&bytes);
                assert!(
                    start.elapsed() < Duration::from_secs(10),
                    "{} took {:?}",
                    input.display(),
                    start.elapsed()
                );
                replayed += 1;
            }
        }
    }
    println!("{replayed} fuzz inputs replayed");
    assert!(
        replayed >= 11,
        "the seed corpus is missing: {replayed} inputs"
    );
}
