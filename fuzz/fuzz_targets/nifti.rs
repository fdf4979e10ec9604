//! Fuzz target `nifti`: any input must give a value or an error, never a panic, a hang or a
//! giant allocation. The same entry is replayed over the corpus by tests/fuzz_corpus.rs.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    volslice::fuzzing::nifti(data);
});
