//! The spellings of the command line before issue 34, kept for one release: each is rewritten
//! to its new form before clap parses, with a warning naming the new one.

use std::ffi::OsString;

/// `args` (the program name first) with every old spelling rewritten, and the warnings to give
/// once logging is set up.
pub fn modernise(args: Vec<OsString>) -> (Vec<OsString>, Vec<String>) {
    let mut warnings = Vec::new();
    let mut out: Vec<OsString> = Vec::with_capacity(args.len());
    let command = args
        .iter()
        .skip(1)
        .filter_map(|a| a.to_str())
        .find(|a| !a.starts_with('-'))
        .unwrap_or_default()
        .to_string();
    let mut i = 0;
    while i < args.len() {
        let arg = args[i].to_str().unwrap_or_default();
        let next = args.get(i + 1).and_then(|a| a.to_str());
        let mut said = |old: &str, new: &str| {
            warnings.push(format!(
                "`{old}` is now `{new}`; the old spelling goes in the next release"
            ))
        };
        match (arg, next) {
            ("--shading", Some(value @ ("on" | "off"))) => {
                let new = if value == "on" {
                    "--shading"
                } else {
                    "--no-shading"
                };
                said(&format!("--shading {value}"), new);
                out.push(new.into());
                i += 2;
                continue;
            }
            ("--shading=on", _) | ("--shading=off", _) => {
                let new = if arg.ends_with("on") {
                    "--shading"
                } else {
                    "--no-shading"
                };
                said(arg, new);
                out.push(new.into());
            }
            ("--size", Some(side)) if command == "bench" && side.parse::<u32>().is_ok() => {
                said(
                    &format!("bench --size {side}"),
                    &format!("--size {side}x{side}"),
                );
                out.push("--size".into());
                out.push(format!("{side}x{side}").into());
                i += 2;
                continue;
            }
            ("--json", Some(_)) if command == "bench" => {
                said("bench --json FILE", "--report FILE");
                out.push("--report".into());
            }
            ("--json", _) if command == "block" => {
                said("block --json", "--report - (or --report FILE)");
                out.push("--report".into());
                out.push("-".into());
            }
            _ => out.push(args[i].clone()),
        }
        i += 1;
    }
    (out, warnings)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(args: &[&str]) -> (Vec<String>, usize) {
        let args = std::iter::once("volslice").chain(args.iter().copied());
        let (out, warnings) = modernise(args.map(OsString::from).collect());
        let out = out
            .into_iter()
            .skip(1)
            .map(|a| a.into_string().unwrap())
            .collect();
        (out, warnings.len())
    }

    #[test]
    fn old_spellings_become_new_ones_with_a_warning_each() {
        assert_eq!(
            run(&["render", "x.nrrd", "--shading", "off", "--shading=on"]),
            (
                ["render", "x.nrrd", "--no-shading", "--shading"]
                    .map(String::from)
                    .to_vec(),
                2
            )
        );
        assert_eq!(
            run(&["bench", "--size", "96", "--json", "r.json"]),
            (
                ["bench", "--size", "96x96", "--report", "r.json"]
                    .map(String::from)
                    .to_vec(),
                2
            )
        );
        assert_eq!(
            run(&["block", "v.nrrd", "--json"]),
            (
                ["block", "v.nrrd", "--report", "-"]
                    .map(String::from)
                    .to_vec(),
                1
            )
        );
        // New spellings, and the same words elsewhere, pass untouched.
        let new = [
            "render",
            "v.nrrd",
            "--shading",
            "--size",
            "64x64",
            "--report",
            "a.json",
        ];
        assert_eq!(run(&new), (new.map(String::from).to_vec(), 0));
        let view = ["view", "--size", "640x480"];
        assert_eq!(run(&view), (view.map(String::from).to_vec(), 0));
    }
}
