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
    volslice::fuzzing::remove_scratch();
    println!("{replayed} fuzz inputs replayed");
    assert!(
        replayed >= 11,
        "the seed corpus is missing: {replayed} inputs"
    );
}

/// Every fuzz target of fuzz/Cargo.toml has an entry here and a seed corpus, so that the replay
/// reaches each reader the fuzzer does.
#[test]
fn every_fuzz_target_has_an_entry_and_a_seed_corpus() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let targets: Vec<&str> = manifest
        .split("[[bin]]")
        .skip(1)
        .filter_map(|bin| bin.lines().find_map(|l| l.strip_prefix("name = ")))
        .map(|name| name.trim_matches('"'))
        .collect();
    for reader in ["nifti", "dicom", "tiff", "ome_zarr", "nrrd", "metaimage"] {
        assert!(
            targets.contains(&reader),
            "no fuzz target {reader}: {targets:?}"
        );
    }
    for target in targets {
        assert!(
            volslice::fuzzing::target(target).is_some(),
            "fuzz target {target} has no entry in volslice::fuzzing::target"
        );
        let seeds = std::fs::read_dir(root.join("corpus").join(target))
            .map(|d| d.count())
            .unwrap_or(0);
        assert!(seeds > 0, "fuzz/corpus/{target} holds no seed");
    }
}
