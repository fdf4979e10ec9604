//! Keeps the layering of ARCHITECTURE.md: the CPU modules never import Vulkan, the renderer,
//! or winit, and only `vk` holds `unsafe`.

use std::path::Path;

#[path = "architecture/imports.rs"]
mod imports;

const CPU_MODULES: [&str; 24] = [
    "src/draw",
    "src/untrusted.rs",
    "src/source",
    "src/occlusion.rs",
    "src/output.rs",
    "src/config.rs",
    "src/classify.rs",
    "src/schedule.rs",
    "src/voxel_frame.rs",
    "src/bench_rows.rs",
    "src/peers.rs",
    "src/gradient.rs",
    "src/blocking",
    "src/volume",
    "src/transfer.rs",
    "src/camera.rs",
    "src/scene",
    "src/tf_file.rs",
    "src/slicing.rs",
    "src/reference.rs",
    "src/residency.rs",
    "src/metrics.rs",
    "src/plot.rs",
    "src/units.rs",
];
const FORBIDDEN_IN_CPU: [&str; 12] = [
    "ash::",
    "gpu_allocator",
    "winit",
    "crate::vk",
    "crate::render",
    // bench, viewer and bench's GPU sweep sit above the GPU layers.
    "crate::bench::",
    "crate::viewer",
    "crate::bench;",
    "crate::sort_last",
    "unsafe",
    // The crate's error sits above vk and wraps its errors; CPU modules return their own.
    "crate::error",
    "crate::Error",
];

fn rust_files(path: &Path, out: &mut Vec<std::path::PathBuf>) {
    if path.is_dir() {
        for entry in std::fs::read_dir(path).unwrap() {
            rust_files(&entry.unwrap().path(), out);
        }
    } else if path.extension().is_some_and(|e| e == "rs") {
        out.push(path.to_path_buf());
    }
}

#[test]
fn cpu_modules_do_not_touch_vulkan() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for module in CPU_MODULES {
        rust_files(&root.join(module), &mut files);
    }
    assert!(files.len() >= 17, "module list out of date: {files:?}");
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        for word in FORBIDDEN_IN_CPU {
            assert!(!text.contains(word), "{} mentions `{word}`", file.display());
        }
        assert!(
            text.starts_with("//!"),
            "{} does not open with a //! line",
            file.display()
        );
    }
}

#[test]
fn unsafe_lives_only_in_vk() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        let in_vk = file.components().any(|c| c.as_os_str() == "vk");
        if !in_vk {
            assert!(
                !text.contains("unsafe {") && !text.contains("unsafe fn"),
                "{} has unsafe outside vk/",
                file.display()
            );
        } else {
            // Every unsafe block carries a SAFETY comment within the three lines above it.
            let lines: Vec<&str> = text.lines().collect();
            for (i, line) in lines.iter().enumerate() {
                if line.contains("unsafe {") && !line.trim_start().starts_with("//") {
                    let window = &lines[i.saturating_sub(3)..=i];
                    assert!(
                        window.iter().any(|l| l.contains("SAFETY")),
                        "{}:{}: unsafe without a SAFETY line",
                        file.display(),
                        i + 1
                    );
                }
            }
        }
        assert!(
            text.starts_with("//!"),
            "{} does not open with a //! line",
            file.display()
        );
    }
}

/// Fail-safes on the shape of the code: no source file over 1,000 lines, no function over 120,
/// and no `too_many_arguments` allowance (a function that needs that many inputs takes a struct
/// of them). Cohesion, not these numbers, decides where a file is cut; they only catch a file
/// or function that has grown past any reading.
#[test]
fn files_and_functions_stay_small() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    let mut problems = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let name = file.strip_prefix(root).unwrap().display().to_string();
        let lines: Vec<&str> = text.lines().collect();
        if lines.len() > 1000 {
            problems.push(format!("{name}: {} lines", lines.len()));
        }
        if text.contains("too_many_arguments") {
            problems.push(format!("{name}: allows too_many_arguments"));
        }
        for (start, length, function) in function_lengths(&lines) {
            if length > 120 {
                problems.push(format!(
                    "{name}:{}: fn {function} is {length} lines",
                    start + 1
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Each function with a body: (first line, lines from its signature to its closing brace,
/// name). A body ends at the first `}` alone on a line at the signature's indentation, which
/// is how rustfmt lays every function out.
fn function_lengths(lines: &[&str]) -> Vec<(usize, usize, String)> {
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let indent = line.len() - line.trim_start().len();
        let mut words = line.split_whitespace().peekable();
        while let Some(&w) = words.peek() {
            if w == "pub" || w.starts_with("pub(") || w == "const" || w == "unsafe" || w == "async"
            {
                words.next();
            } else {
                break;
            }
        }
        if words.next() != Some("fn") || line.trim_end().ends_with(';') {
            continue;
        }
        let name: String = words
            .next()
            .unwrap_or("")
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let close = format!("{}}}", " ".repeat(indent));
        if let Some(end) = (i + 1..lines.len()).find(|&j| lines[j].trim_end() == close) {
            out.push((i, end - i + 1, name));
        }
    }
    out
}

#[test]
fn the_function_measure_counts_from_signature_to_brace() {
    let text = "fn a() {\n    x();\n}\n\n    pub(crate) fn b(\n        y: u8,\n    ) {\n        z();\n    }\nfn c();\n";
    let lines: Vec<&str> = text.lines().collect();
    let found = function_lengths(&lines);
    assert_eq!(
        found,
        vec![(0, 3, "a".to_string()), (4, 5, "b".to_string())]
    );
}

/// The CPU reference is written from the scene contract alone: it may read the voxels and the
/// parsed scene values, but none of the pieces the GPU path is built from, so that an error in
/// one of them cannot pass both sides of a comparison.
#[test]
fn the_reference_shares_no_code_with_the_gpu_path() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("src/reference.rs")).unwrap();
    for word in [
        "crate::gradient",
        "crate::camera",
        "crate::voxel_frame",
        "crate::blocking",
        "crate::slicing",
        "crate::classify",
        "crate::render",
        "corrected_alpha",
        "bake",
        ".eval(",
        ".basis(",
        ".ray_direction(",
        ".light(",
        ".shade(",
        ".min_spacing(",
    ] {
        assert!(!text.contains(word), "src/reference.rs uses `{word}`");
    }
}

/// No file of `src/` takes part in an import circle (A uses B and B, directly or not, uses A):
/// a circle is one idea split in two files, or two ideas in one.
#[test]
fn no_file_of_src_takes_part_in_an_import_circle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let graph = imports::graph(root);
    assert!(graph.len() > 100, "the graph holds {} files", graph.len());
    let edges: usize = graph.values().map(|t| t.len()).sum();
    assert!(edges > 300, "the graph holds only {edges} uses");
    let tangles = imports::tangles(&graph);
    assert!(
        tangles.is_empty(),
        "import circles between files of src/:\n{}",
        tangles
            .iter()
            .map(|(files, cycle)| format!("{} (all of {})", cycle.join(" -> "), files.join(", ")))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// The graph sees a circle through `crate::` and `super::` paths, `use` groups and re-exports,
/// and none where a façade re-exports its children, a test module uses its parent, or a path
/// is only text.
#[test]
fn the_import_graph_finds_circles_and_only_circles() {
    let sources = |files: &[(&str, &str)]| {
        files
            .iter()
            .map(|(p, t)| (p.to_string(), t.to_string()))
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let circle = sources(&[
        ("src/lib.rs", "//! x\npub mod a;\npub mod b;\npub mod c;\n"),
        ("src/a.rs", "//! x\nuse crate::{c::{Thing, Other}, b};\n"),
        (
            "src/b.rs",
            "//! x\nmod d;\nfn f() { crate::a::g(); d::h(); }\n",
        ),
        (
            "src/b/d.rs",
            "//! x\npub fn h() { super::super::c::Thing; }\n",
        ),
        ("src/c.rs", "//! x\npub struct Thing;\n"),
    ]);
    let graph = imports::graph_of(&circle);
    let found = imports::circles(&graph);
    assert!(
        graph["src/b.rs"].contains("src/b/d.rs"),
        "a child's path in code counts"
    );
    assert!(
        graph["src/b/d.rs"].contains("src/c.rs"),
        "super::super climbs two modules"
    );
    assert_eq!(
        found,
        vec![vec![
            "src/a.rs".to_string(),
            "src/b.rs".into(),
            "src/a.rs".into()
        ]]
    );
    let through_reexport = sources(&[
        ("src/lib.rs", "//! x\npub mod m;\n"),
        (
            "src/m/mod.rs",
            "//! x\nmod x;\nmod y;\npub use x::X;\npub use y::Y;\n",
        ),
        ("src/m/x.rs", "//! x\nuse super::Y;\npub struct X;\n"),
        ("src/m/y.rs", "//! x\npub struct Y(crate::m::X);\n"),
    ]);
    let found = imports::circles(&imports::graph_of(&through_reexport));
    assert_eq!(
        found.len(),
        1,
        "x and y use each other through the façade: {found:?}"
    );
    assert!(!found[0].contains(&"src/m/mod.rs".to_string()));
    let clean = sources(&[
        ("src/lib.rs", "//! x\npub mod m;\n"),
        ("src/m/mod.rs", "//! x\nmod x;\nmod y;\npub use x::X;\npub use y::*;\nfn f() {}\n#[cfg(test)]\nmod tests {\n    use super::*;\n    use crate::m::y::Y;\n}\n"),
        ("src/m/x.rs", "//! x\nuse super::y::Y;\npub struct X(Y);\nconst S: &str = \"crate::m::f\";\n// super::f()\n"),
        ("src/m/y.rs", "//! x\npub struct Y;\nimpl Y { fn new() -> Self { let _c = '\"'; Y } }\n"),
    ]);
    let graph = imports::graph_of(&clean);
    assert!(imports::circles(&graph).is_empty(), "{graph:?}");
    assert!(graph["src/m/x.rs"].contains("src/m/y.rs"));
    assert!(
        graph["src/m/mod.rs"].contains("src/m/y.rs"),
        "the test module's crate:: use counts"
    );
}
