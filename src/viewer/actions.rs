//! What a person or a script asks of the viewer: one `Action` type that the keys and the
//! `--script` lines both produce, so each control has one meaning and one implementation.
//! It reads winit's key type, so it lives with the viewer, not among the CPU modules.

use crate::config::Drawing;
use crate::error::Error;
use crate::scene::{parse_tf, parse_tf_spec, Blend, Mode, TfClassification, TfSpec};
use crate::slicing::Intermediate;
use crate::transfer::TransferFunction;
use crate::units::parse_bytes;
use clap::ValueEnum;
use glam::DVec3;
use std::path::{Path, PathBuf};
use winit::keyboard::{Key, NamedKey};

/// A pointer event a script sends instead of a mouse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pointer {
    /// To window pixel (x, y).
    At(f64, f64),
    /// To the TF editor's point of value v and opacity a (both 0..1).
    AtTf(f64, f64),
    /// To the crop box's handle on face `handles::FACES[i]` (x0 x1 y0 y1 z0 z1).
    AtCrop(usize),
    /// By (dx, dy) window pixels from where it is.
    By(f64, f64),
    Press,
    Release,
}

/// An event a script waits for.
#[derive(Clone, Debug)]
pub(super) enum Awaited {
    /// A frame of this size presented.
    Size(u32, u32),
    /// The file exists.
    File(PathBuf),
    /// A streamed store's blocks are at their planned levels (no timeout: each frame raises
    /// some, so it always comes).
    Streamed,
}

impl std::fmt::Display for Awaited {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Awaited::Size(w, h) => write!(f, "a frame of {w}×{h}"),
            Awaited::File(path) => write!(f, "the file {}", path.display()),
            Awaited::Streamed => f.write_str("the streamed plan"),
        }
    }
}

/// The drawing asked for: one by name, or (M) marched and sliced in turn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrawingChange {
    To(Drawing),
    Toggle,
}

/// On, off, or the other of the two.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Switch {
    On,
    Off,
    Toggle,
}

impl Switch {
    pub fn apply(self, now: bool) -> bool {
        match self {
            Switch::On => true,
            Switch::Off => false,
            Switch::Toggle => !now,
        }
    }
}

/// A step through a time series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeChange {
    To(usize),
    Next,
    Previous,
}

/// A new device-memory budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BudgetChange {
    To(u64),
    Halve,
    Double,
}

impl BudgetChange {
    pub fn from(self, current: u64) -> u64 {
        match self {
            BudgetChange::To(b) => b,
            BudgetChange::Halve => current / 2,
            BudgetChange::Double => current.saturating_mul(2),
        }
    }
}

/// One thing the viewer does.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Degrees about the camera's up axis, then about its right axis.
    Orbit(f64, f64),
    /// A left-button drag spread over N frames (DX, DY degrees in all), drawn as a drag is.
    Drag(u32, f64, f64),
    Zoom(f64),
    Mode(Mode),
    /// A drawing (the script's `drawing`, the panel), or marched and sliced in turn (M).
    Drawing(DrawingChange),
    Inter(Intermediate),
    /// The next of auto, 0, 1, 2, 3 intermediate slices (I).
    NextInter,
    Shading(Switch),
    /// The next TF preset (T).
    NextPreset,
    /// Block outlines (B).
    Outlines(Switch),
    Budget(BudgetChange),
    /// Asks the window for W × H pixels; a script goes on once a frame of that size has been
    /// presented (an error after `EVENT_TIMEOUT` if the window system never gives it).
    Resize(u32, u32),
    /// Back to the first view (R).
    ResetView,
    /// Let N frames be presented (scripts).
    Wait(u32),
    /// Saves the next presented frame (and its view as a scene file beside it).
    Screenshot(PathBuf),
    /// Prints what lies under window point (x, y), as the status line shows it under the
    /// cursor (scripts).
    Pick(f64, f64),
    /// A key pressed and released, exactly as from the keyboard (scripts).
    Key(String),
    /// Hold, drawing, until the file exists (scripts: another process's signal).
    AwaitFile(PathBuf),
    /// Script: wait until a streamed store's blocks are at their planned levels.
    AwaitStreamed,
    /// A change to what is drawn that has no key (scripts).
    Edit(Edit),
    /// Saves the next frame as the window shows it, controls included (`window-shot PATH`).
    WindowShot(PathBuf),
    /// The on-screen controls shown or hidden (H).
    Ui(Switch),
    /// The keys shown over the view or not (F1, ?).
    Help(Switch),
    /// A time series: the time point to show (`,` `.`, the slider, `time`).
    Time(TimeChange),
    /// A time series played or paused (space, `play`).
    Play(Switch),
    /// Frames a second while a series plays (the panel, `fps`).
    Fps(f64),
    /// A script's pointer event for the controls (`pointer X Y`, `pointer tf V A`, `press`,
    /// `release`).
    Pointer(Pointer),
    Quit,
}

/// What a script may change beyond the keys: the TF, the clipping, the classification, and the
/// scene saved.
#[derive(Clone, Debug, PartialEq)]
pub enum Edit {
    /// A preset or inline points, as `--tf`.
    Tf(TransferFunction),
    /// Another tool's TF file (ParaView `.json`, Slicer `.vp`), its points at data values.
    TfFile(TfSpec),
    /// The crop box, in world units: its least and greatest corners.
    ClipBox(DVec3, DVec3),
    /// The clip plane n·p ≥ d (n need not be unit length).
    ClipPlane([f64; 4]),
    /// Neither box nor plane.
    ClipOff,
    Classification(TfClassification),
    /// The value range (window/level): what maps to v = 0 and v = 1.
    Range(f64, f64),
    /// The distance between planes, in smallest voxel spacings.
    Step(f64),
    /// Early termination (and block culling) on or off.
    EarlyTermination(bool),
    /// Towards the light, in world space (need not be unit length).
    Light([f64; 3]),
    /// The TF written as a ParaView colour-map preset over the data values it spans.
    SaveTf(PathBuf),
    /// Composite, max or min (`blend`); `None` is the next of the three (X).
    Blend(Option<Blend>),
    /// The current view as a scene file (what a screenshot writes beside its PNG).
    SaveScene(PathBuf),
    /// One channel of several drawn together changed: shown or hidden, its TF, range or colour.
    Channel(usize, ChannelEdit),
}

/// How long a script waits for an event (a window size, a file) before it fails.
pub const EVENT_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(60);

/// The keys `key_action` maps, as `--help`, the start-up banner and F1 list them.
pub const CONTROLS: &str =
    "left-drag orbit · wheel or right-drag zoom · middle-drag pan · 1/2 object/image-aligned · \
M marched/sliced drawing · \
I intermediate slices (auto, 0, 1, 2, 3) · S shading · L + drag the light · T next TF preset · \
[ ] halve/double the budget · space play/pause a time series · , . the time point before/after · B block outlines · X composite/max/min · H the panel · R reset view · P screenshot · \
F1 or ? these keys · Esc/Q quit";

/// The key's action, if it has one. (L, held, is a modifier the viewer reads itself.)
pub fn key_action(key: &Key) -> Option<Action> {
    let c = match key {
        Key::Named(NamedKey::Escape) => return Some(Action::Quit),
        Key::Named(NamedKey::F1) => return Some(Action::Help(Switch::Toggle)),
        Key::Named(NamedKey::Space) => return Some(Action::Play(Switch::Toggle)),
        Key::Character(c) => c.to_lowercase(),
        _ => return None,
    };
    Some(match c.as_str() {
        "q" => Action::Quit,
        "1" => Action::Mode(Mode::ObjectAligned),
        "2" => Action::Mode(Mode::ImageAligned),
        "m" => Action::Drawing(DrawingChange::Toggle),
        "i" => Action::NextInter,
        "s" => Action::Shading(Switch::Toggle),
        "t" => Action::NextPreset,
        "[" => Action::Budget(BudgetChange::Halve),
        "]" => Action::Budget(BudgetChange::Double),
        "b" => Action::Outlines(Switch::Toggle),
        "r" => Action::ResetView,
        "p" => Action::Screenshot(PathBuf::from("volslice-screenshot.png")),
        "x" => Action::Edit(Edit::Blend(None)),
        "h" => Action::Ui(Switch::Toggle),
        "?" => Action::Help(Switch::Toggle),
        " " => Action::Play(Switch::Toggle),
        "," => Action::Time(TimeChange::Previous),
        "." => Action::Time(TimeChange::Next),
        _ => return None,
    })
}

/// Every script command: its usage and an example line, in the order `--script`'s help lists
/// them (the help and the unknown-command error are made from this table; a test parses every
/// example).
pub const SCRIPT_COMMANDS: [(&str, &str); 41] = [
    ("orbit DX DY", "orbit 30 -10"),
    ("zoom F", "zoom 1.5"),
    ("drag FRAMES DX DY", "drag 5 40 0"),
    ("mode object|image", "mode object"),
    ("drawing marched|single-pass|slices", "drawing slices"),
    ("inter auto|N", "inter 2"),
    ("shading on|off", "shading on"),
    ("outlines on|off", "outlines on"),
    ("preset", "preset"),
    ("reset", "reset"),
    ("budget SIZE", "budget 64MiB"),
    ("resize W H", "resize 640 480"),
    ("wait N", "wait 2"),
    ("wait-streamed", "wait-streamed"),
    ("await PATH", "await done.txt"),
    ("screenshot PATH", "screenshot shot.png"),
    ("window-shot PATH", "window-shot window.png"),
    ("pick X Y", "pick 120 80"),
    ("key C|Escape|Space", "key s"),
    ("tf PRESET|JSON", "tf viridis"),
    ("tf-file PATH", "tf-file preset.json"),
    (
        "clip-box X0 Y0 Z0 X1 Y1 Z1",
        "clip-box -10 -10 -10 10 10 10",
    ),
    ("clip-plane NX NY NZ D", "clip-plane 0 0 1 0"),
    ("clip off", "clip off"),
    (
        "classification post|pre-integrated",
        "classification pre-integrated",
    ),
    ("blend composite|max|min", "blend max"),
    (
        "channel C show|hide|tf PRESET|range LO HI|colour R G B",
        "channel 1 hide",
    ),
    ("time T|next|prev", "time 3"),
    ("play on|off", "play on"),
    ("fps F", "fps 10"),
    ("save-scene PATH", "save-scene view.json"),
    ("save-tf PATH", "save-tf tf.json"),
    ("ui on|off", "ui on"),
    ("help on|off", "help on"),
    ("pointer X Y", "pointer 100 120"),
    ("pointer tf V A", "pointer tf 0.5 0.2"),
    ("pointer by DX DY", "pointer by 10 0"),
    ("pointer crop x0|x1|y0|y1|z0|z1", "pointer crop x1"),
    ("press", "press"),
    ("release", "release"),
    ("quit", "quit"),
];

/// `--script`'s help: the usage of every command of `SCRIPT_COMMANDS`.
/// What a `channel C …` line changes of channel C.
#[derive(Clone, Debug, PartialEq)]
pub enum ChannelEdit {
    Visible(bool),
    Tf(TransferFunction),
    Range(f64, f64),
    Colour([f64; 3]),
}

pub fn script_help() -> String {
    let usages: Vec<&str> = SCRIPT_COMMANDS.iter().map(|c| c.0).collect();
    format!(
        "Drive the viewer from a file, one command a line (# starts a comment): {}",
        usages.join(", ")
    )
}

/// Parses a script, one action a line (`#` starts a comment); an unknown or malformed line is
/// an error naming the file and the line.
pub fn parse_script(text: &str, path: &Path) -> Result<Vec<Action>, Error> {
    let mut out = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        let base = path.parent().unwrap_or(Path::new("."));
        let action = script_action(&words, base).map_err(|why| {
            Error::Scene(format!(
                "{}:{}: '{line}': {why}",
                path.display(),
                number + 1
            ))
        })?;
        out.push(action);
    }
    Ok(out)
}

fn script_action(words: &[&str], base: &Path) -> Result<Action, String> {
    let number_at = |i: usize| {
        words
            .get(i)
            .and_then(|w| w.parse::<f64>().ok())
            .filter(|v| v.is_finite())
            .ok_or_else(|| "expected a finite number".to_string())
    };
    let size_at = |i: usize| match number_at(i)? {
        v if (1.0..=16384.0).contains(&v) && v.fract() == 0.0 => Ok(v as u32),
        v => Err(format!("size {v}: a whole number of pixels 1..=16384")),
    };
    let word = |i: usize| words.get(i).copied().unwrap_or("");
    let switch = |what: &str| match word(1) {
        "on" => Ok(Switch::On),
        "off" => Ok(Switch::Off),
        _ => Err(format!("{what} on|off")),
    };
    Ok(match words[0] {
        "orbit" => Action::Orbit(number_at(1)?, number_at(2)?),
        "zoom" => match number_at(1)? {
            f if f > 0.0 => Action::Zoom(f),
            f => return Err(format!("zoom {f}: a factor above 0")),
        },
        "drag" => Action::Drag(number_at(1)?.max(1.0) as u32, number_at(2)?, number_at(3)?),
        "mode" => match word(1) {
            "object" => Action::Mode(Mode::ObjectAligned),
            "image" => Action::Mode(Mode::ImageAligned),
            _ => return Err("mode object|image".into()),
        },
        "drawing" => match word(1) {
            "marched" => Action::Drawing(DrawingChange::To(Drawing::Marched)),
            "single-pass" => Action::Drawing(DrawingChange::To(Drawing::SinglePass)),
            "slices" => Action::Drawing(DrawingChange::To(Drawing::Slices)),
            _ => return Err("drawing marched|single-pass|slices".into()),
        },
        "inter" => Action::Inter(Intermediate::parse(word(1))?),
        "shading" => Action::Shading(switch("shading")?),
        "outlines" => Action::Outlines(switch("outlines")?),
        "preset" => Action::NextPreset,
        "reset" => Action::ResetView,
        "budget" => Action::Budget(BudgetChange::To(parse_bytes(word(1))?)),
        "resize" => Action::Resize(size_at(1)?, size_at(2)?),
        "wait" => Action::Wait(number_at(1)? as u32),
        "time" => Action::Time(match word(1) {
            "next" => TimeChange::Next,
            "prev" => TimeChange::Previous,
            w => TimeChange::To(
                w.parse()
                    .map_err(|_| format!("time '{w}': a time point (0, 1, …), next or prev"))?,
            ),
        }),
        "play" => Action::Play(switch("play")?),
        "fps" => match number_at(1)? {
            f if (0.1..=240.0).contains(&f) => Action::Fps(f),
            f => return Err(format!("fps {f}: frames a second in 0.1..=240")),
        },
        "screenshot" if !word(1).is_empty() => Action::Screenshot(PathBuf::from(word(1))),
        "screenshot" => return Err("screenshot PATH".into()),
        "pick" => Action::Pick(number_at(1)?, number_at(2)?),
        "key" if word(1).chars().count() == 1 => Action::Key(word(1).to_string()),
        "key" if matches!(word(1), "Escape" | "Space") => Action::Key(word(1).to_string()),
        "key" => return Err("key C (one character, Escape or Space)".into()),
        "await" if !word(1).is_empty() => Action::AwaitFile(PathBuf::from(word(1))),
        "wait-streamed" => Action::AwaitStreamed,
        "await" => return Err("await PATH".into()),
        "tf" | "tf-file" | "clip-box" | "clip-plane" | "clip" | "classification" | "blend"
        | "channel" | "save-scene" | "save-tf" => Action::Edit(edit_action(words, base)?),
        "ui" => Action::Ui(switch("ui")?),
        "help" => Action::Help(switch("help")?),
        "pointer" if word(1) == "tf" => {
            Action::Pointer(Pointer::AtTf(number_at(2)?, number_at(3)?))
        }
        "pointer" if word(1) == "by" => Action::Pointer(Pointer::By(number_at(2)?, number_at(3)?)),
        "pointer" if word(1) == "crop" => {
            let faces = ["x0", "x1", "y0", "y1", "z0", "z1"];
            match faces.iter().position(|f| *f == word(2)) {
                Some(face) => Action::Pointer(Pointer::AtCrop(face)),
                None => return Err("pointer crop x0|x1|y0|y1|z0|z1".into()),
            }
        }
        "pointer" => Action::Pointer(Pointer::At(number_at(1)?, number_at(2)?)),
        "press" => Action::Pointer(Pointer::Press),
        "window-shot" if !word(1).is_empty() => Action::WindowShot(PathBuf::from(word(1))),
        "window-shot" => return Err("window-shot PATH".into()),
        "release" => Action::Pointer(Pointer::Release),
        "quit" => Action::Quit,
        other => {
            let mut known: Vec<&str> = SCRIPT_COMMANDS
                .iter()
                .map(|c| c.0.split(' ').next().unwrap_or(""))
                .collect();
            known.dedup();
            return Err(format!(
                "unknown command '{other}' (the commands: {})",
                known.join(", ")
            ));
        }
    })
}

/// The script lines of `Edit`: `tf PRESET|JSON`, `tf-file PATH` (relative to the script's
/// folder), `clip-box X0 Y0 Z0 X1 Y1 Z1`, `clip-plane NX NY
/// NZ D`, `clip off`, `classification post|pre-integrated`, `blend composite|max|min`,
/// `save-scene PATH`.
fn edit_action(words: &[&str], base: &Path) -> Result<Edit, String> {
    let numbers = |n: usize| -> Result<Vec<f64>, String> {
        let values: Vec<f64> = words[1..]
            .iter()
            .filter_map(|w| w.parse::<f64>().ok())
            .filter(|v| v.is_finite())
            .collect();
        match values.len() == n && words.len() == n + 1 {
            true => Ok(values),
            false => Err(format!("{}: {n} finite numbers", words[0])),
        }
    };
    Ok(match words[0] {
        "tf" => Edit::Tf(parse_tf(&words[1..].join(" "))?),
        "tf-file" => match (
            words.len(),
            parse_tf_spec(words.get(1).unwrap_or(&""), base)?,
        ) {
            (2, spec @ TfSpec::File(..)) => Edit::TfFile(spec),
            _ => return Err("tf-file PATH (a ParaView .json or Slicer .vp file)".into()),
        },
        "clip-box" => {
            let v = numbers(6)?;
            let (lo, hi) = (DVec3::new(v[0], v[1], v[2]), DVec3::new(v[3], v[4], v[5]));
            if !lo.cmplt(hi).all() {
                return Err("clip-box: each of x0, y0, z0 below x1, y1, z1".into());
            }
            Edit::ClipBox(lo, hi)
        }
        "clip-plane" => {
            let v = numbers(4)?;
            if DVec3::new(v[0], v[1], v[2]).length() == 0.0 {
                return Err("clip-plane: a normal of non-zero length".into());
            }
            Edit::ClipPlane([v[0], v[1], v[2], v[3]])
        }
        "clip" if words.get(1) == Some(&"off") && words.len() == 2 => Edit::ClipOff,
        "clip" => return Err("clip off".into()),
        "classification" => match words.get(1).copied() {
            Some("post") => Edit::Classification(TfClassification::Post),
            Some("pre-integrated") => Edit::Classification(TfClassification::PreIntegrated),
            _ => return Err("classification post|pre-integrated".into()),
        },
        "channel" => {
            let usage = "channel C show|hide|tf PRESET|range LO HI|colour R G B";
            let channel = words
                .get(1)
                .and_then(|w| w.parse::<usize>().ok())
                .ok_or(usage)?;
            let rest: Vec<f64> = words[3.min(words.len())..]
                .iter()
                .filter_map(|w| w.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .collect();
            let edit = match (words.get(2).copied(), rest.len() + 3 == words.len()) {
                (Some("show"), _) if words.len() == 3 => ChannelEdit::Visible(true),
                (Some("hide"), _) if words.len() == 3 => ChannelEdit::Visible(false),
                (Some("tf"), _) if words.len() > 3 => {
                    ChannelEdit::Tf(parse_tf(&words[3..].join(" "))?)
                }
                (Some("range"), true) if rest.len() == 2 => ChannelEdit::Range(rest[0], rest[1]),
                (Some("colour"), true)
                    if rest.len() == 3 && rest.iter().all(|c| (0.0..=1.0).contains(c)) =>
                {
                    ChannelEdit::Colour([rest[0], rest[1], rest[2]])
                }
                _ => return Err(usage.into()),
            };
            Edit::Channel(channel, edit)
        }
        "blend" => match words.get(1).copied().map(|w| Blend::from_str(w, false)) {
            Some(Ok(blend)) if words.len() == 2 => Edit::Blend(Some(blend)),
            _ => return Err("blend composite|max|min".into()),
        },
        "save-tf" => match words.get(1) {
            Some(path) if words.len() == 2 => Edit::SaveTf(PathBuf::from(path)),
            _ => return Err("save-tf PATH".into()),
        },
        _ => match words.get(1) {
            Some(path) if words.len() == 2 => Edit::SaveScene(PathBuf::from(path)),
            _ => return Err("save-scene PATH".into()),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edits_parse_and_malformed_ones_say_what_they_take() {
        let s = parse_script(
            "tf ramp\ntf {\"points\": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 1]]}\nclip-box -1 -2 -3 1 2 3\nclip-plane 0 0 2 1\nclip off\nclassification pre-integrated\nblend min\nsave-scene s.json\n",
            Path::new("s.txt"),
        )
        .unwrap();
        assert_eq!(s.len(), 8);
        assert_eq!(s[6], Action::Edit(Edit::Blend(Some(Blend::Min))));
        assert_eq!(
            s[2],
            Action::Edit(Edit::ClipBox(
                DVec3::new(-1.0, -2.0, -3.0),
                DVec3::new(1.0, 2.0, 3.0)
            ))
        );
        assert_eq!(s[3], Action::Edit(Edit::ClipPlane([0.0, 0.0, 2.0, 1.0])));
        assert_eq!(s[4], Action::Edit(Edit::ClipOff));
        assert_eq!(
            s[5],
            Action::Edit(Edit::Classification(TfClassification::PreIntegrated))
        );
        let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/x.txt");
        let s = parse_script("tf-file paraview_preset.json\n", &fixtures).unwrap();
        assert!(
            matches!(&s[0], Action::Edit(Edit::TfFile(TfSpec::File(..)))),
            "{s:?}"
        );
        let e = parse_script("tf-file ramp\n", &fixtures)
            .unwrap_err()
            .to_string();
        assert!(e.contains("tf-file PATH"), "{e}");
        for (line, why) in [
            ("clip-box 1 2 3", "6 finite numbers"),
            ("blend mip", "composite|max|min"),
            ("blend max min", "composite|max|min"),
            ("clip-box 1 2 3 0 5 6", "below"),
            ("clip-plane 0 0 0 1", "non-zero"),
            ("clip on", "clip off"),
            ("classification pre", "post|pre-integrated"),
            ("tf nonsense", "neither a preset"),
            ("save-scene", "save-scene PATH"),
        ] {
            let e = parse_script(line, Path::new("s.txt"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("s.txt:1") && e.contains(why), "{line}: {e}");
        }
    }

    #[test]
    fn scripts_parse_and_bad_lines_are_named() {
        let s = parse_script("orbit 10 -5\n# a comment\nzoom 1.5\nmode object\ninter 2\nbudget 64MiB\nresize 320 200\nwait 3\nscreenshot a.png\ndrawing slices\nshading on\nquit\n", Path::new("s.txt")).unwrap();
        assert_eq!(s.len(), 11);
        assert_eq!(s[0], Action::Orbit(10.0, -5.0));
        assert_eq!(s[4], Action::Budget(BudgetChange::To(64 << 20)));
        assert_eq!(s[8], Action::Drawing(DrawingChange::To(Drawing::Slices)));
        let e = parse_script("orbit 1 2\nfly 3\n", Path::new("s.txt"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.txt:2") && e.contains("unknown command 'fly'"),
            "{e}"
        );
        assert!(parse_script("zoom x", Path::new("s.txt")).is_err());
        assert!(parse_script("screenshot", Path::new("s.txt")).is_err());
        assert!(parse_script("key ab", Path::new("s.txt")).is_err());
        for bad in [
            "orbit nan 0",
            "zoom nan",
            "zoom -2",
            "orbit inf 1",
            "resize 0 10",
            "resize 100000 10",
        ] {
            assert!(parse_script(bad, Path::new("s.txt")).is_err(), "{bad}");
        }
        assert_eq!(
            parse_script("key [\nawait /tmp/x\n", Path::new("s.txt")).unwrap(),
            vec![Action::Key("[".into()), Action::AwaitFile("/tmp/x".into())]
        );
    }

    #[test]
    fn keys_and_script_lines_name_the_same_actions() {
        let key = |c: &str| key_action(&Key::Character(c.into()));
        let line = |l: &str| parse_script(l, Path::new("s")).unwrap().remove(0);
        assert_eq!(key("1"), Some(line("mode object")));
        assert_eq!(key("S"), Some(Action::Shading(Switch::Toggle)));
        assert_eq!(key("["), Some(Action::Budget(BudgetChange::Halve)));
        assert_eq!(key("z"), None);
        assert_eq!(key("X"), Some(Action::Edit(Edit::Blend(None))));
        assert_eq!(
            key_action(&Key::Named(NamedKey::Escape)),
            Some(line("quit"))
        );
        assert_eq!(key("?"), Some(Action::Help(Switch::Toggle)));
        assert_eq!(
            key_action(&Key::Named(NamedKey::F1)),
            Some(Action::Help(Switch::Toggle))
        );
        assert_eq!(line("help on"), Action::Help(Switch::On));
        // Every command of the table parses from its example, whose first word is its own
        // (`tf-file` reads its file as the line is parsed: one is written for it).
        let dir = std::env::temp_dir().join(format!("volslice-script-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let preset = r#"[{"Name": "x", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]}]"#;
        std::fs::write(dir.join("preset.json"), preset).unwrap();
        for (usage, example) in SCRIPT_COMMANDS {
            let parsed = parse_script(example, &dir.join("script.txt"));
            assert!(
                parsed.is_ok(),
                "{example}: {:?}",
                parsed.err().map(|e| e.to_string())
            );
            assert_eq!(
                usage.split(' ').next(),
                example.split(' ').next(),
                "{usage}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
        // And the other way: every command word `script_action` matches is in the table (the
        // arms of its `match words[0]`, read from this file), so `--help` names them all.
        let source = include_str!("actions.rs");
        let body = &source[source.find("fn script_action").unwrap()..];
        let body = &body[body.find("Ok(match words[0] {").unwrap()..body.find("\n}\n").unwrap()];
        let words: Vec<&str> = SCRIPT_COMMANDS
            .iter()
            .map(|c| c.0.split(' ').next().unwrap())
            .collect();
        let mut arms = 0;
        for line in body.lines() {
            let arm = line.strip_prefix("        ").filter(|l| l.starts_with('"'));
            let Some(arm) = arm.or_else(|| line.strip_prefix("        | ")) else {
                continue;
            };
            let patterns = arm
                .split("=>")
                .next()
                .unwrap()
                .split(" if ")
                .next()
                .unwrap();
            for word in patterns.split('|').map(|w| w.trim().trim_matches('"')) {
                assert!(
                    words.contains(&word),
                    "'{word}' is parsed but not in SCRIPT_COMMANDS"
                );
                arms += 1;
            }
        }
        assert!(arms >= SCRIPT_COMMANDS.len() - 5, "only {arms} arms read");
        let unknown = parse_script("spin 3", Path::new("s"))
            .unwrap_err()
            .to_string();
        assert!(
            unknown.contains("orbit") && unknown.contains("window-shot"),
            "{unknown}"
        );
        assert_eq!(BudgetChange::Double.from(3), 6);
        assert!(Switch::Toggle.apply(false) && !Switch::Off.apply(true));
    }
}
