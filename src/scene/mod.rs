//! The scene contract: the JSON scene file, its defaults, and the resolved `View` that both the
//! Vulkan renderer and the CPU reference draw. Pure CPU.
//!
//! Every CLI flag overrides its field; paths in a scene file are relative to that file; unknown
//! fields are errors.

use crate::camera::Camera;
use crate::gradient::Shading;
use crate::slicing::Intermediate;
use crate::tf_file::{is_tf_file, DataTf};
pub use crate::transfer::ChannelView;
pub use edits::SceneEdits;

mod edits;
use crate::transfer::TransferFunction;
use crate::volume::{OrientationMode, Provenance, Selection};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What a scene needs of its volume to become a view: where the volume lies and what values
/// it holds. (`source` implements it for every `VolumeSource`.)
pub trait Bounds {
    /// The volume's box in world units, centred on the origin.
    fn extent(&self) -> [f64; 3];
    /// The data's [min, max].
    fn value_range(&self) -> (f64, f64);
    /// Each channel's [min, max] where the volume holds several (drawn together); empty for
    /// one channel.
    fn channel_ranges(&self) -> Vec<(f64, f64)> {
        Vec::new()
    }
}

/// The most channels drawn together (one RGBA block image holds them).
pub const MAX_CHANNELS: usize = 4;

/// One channel of a multi-channel scene as written; every field optional.
#[derive(Clone, Debug, Deserialize, Serialize, Default, PartialEq)]
#[serde(deny_unknown_fields)]
struct ChannelFile {
    #[serde(skip_serializing_if = "Option::is_none")]
    tf: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    range: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    colour: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    visible: Option<bool>,
}

/// One channel as a scene asks for it: what it leaves out takes the scene's TF, the channel's
/// own data range, the default colour of its place (`default_channel_colour`) and visible.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ChannelSpec {
    pub tf: Option<TransferFunction>,
    pub range: Option<[f64; 2]>,
    pub colour: Option<[f64; 3]>,
    pub visible: Option<bool>,
}

/// napari's defaults: magenta and green for two channels, else cyan, yellow, magenta, red.
pub fn default_channel_colour(channel: usize, count: usize) -> [f64; 3] {
    const TWO: [[f64; 3]; 2] = [[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]];
    const MORE: [[f64; 3]; 4] = [
        [0.0, 1.0, 1.0],
        [1.0, 1.0, 0.0],
        [1.0, 0.0, 1.0],
        [1.0, 0.0, 0.0],
    ];
    match count {
        2 => TWO[channel % 2],
        _ => MORE[channel % 4],
    }
}

/// Which proxy geometry draws the volume.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default, clap::ValueEnum)]
pub enum Mode {
    /// Image-aligned planes through 3D images.
    #[default]
    #[serde(rename = "image-aligned")]
    #[value(name = "image", alias = "image-aligned")]
    ImageAligned,
    /// Three stacks of 2D slices, the one most facing the viewer drawn.
    #[serde(rename = "object-aligned")]
    #[value(name = "object", alias = "object-aligned")]
    ObjectAligned,
}

impl Mode {
    /// The short name the CLI and the bench tables use.
    pub fn label(self) -> &'static str {
        match self {
            Mode::ImageAligned => "image",
            Mode::ObjectAligned => "object",
        }
    }
}

/// How the TF classifies what the ray passes between two planes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default, clap::ValueEnum)]
pub enum TfClassification {
    /// Post-classification: each plane's interpolated value through the TF, weighted by the
    /// spacing (eq. 4).
    #[default]
    #[serde(rename = "post")]
    #[value(name = "post")]
    Post,
    /// Pre-integrated (Engel, Kraus & Ertl 2001): each segment between two planes, its value
    /// taken as linear from the front sample to the back one, through a table of the TF's
    /// integral over every (front, back) pair.
    #[serde(rename = "pre-integrated")]
    #[value(name = "pre-integrated", alias = "pre")]
    PreIntegrated,
}

/// How the samples along a ray make its pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Blend {
    /// Emission and absorption: the TF's colours composited along the ray (eq. 6–7).
    #[default]
    Composite,
    /// Maximum-intensity projection: the TF's (rgb, a) at the largest value along the ray
    /// inside the box and the clip, over the background: a·rgb + (1 − a)·background.
    Max,
    /// Minimum-intensity projection: the same at the smallest value.
    Min,
}

impl Blend {
    pub fn label(self) -> &'static str {
        match self {
            Blend::Composite => "composite",
            Blend::Max => "max",
            Blend::Min => "min",
        }
    }

    /// Whether the pixel is one value's TF (max or min) rather than a composite.
    pub fn projects(self) -> bool {
        self != Blend::Composite
    }
}

impl TfClassification {
    pub fn label(self) -> &'static str {
        match self {
            TfClassification::Post => "post",
            TfClassification::PreIntegrated => "pre-integrated",
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    pub eye: [f64; 3],
    #[serde(default)]
    pub target: [f64; 3],
    #[serde(default = "default_up")]
    pub up: [f64; 3],
    #[serde(default = "default_fov")]
    pub fov_y_deg: f64,
}

fn default_up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn default_fov() -> f64 {
    30.0
}

/// The scene file as written; every field is optional.
#[derive(Clone, Debug, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(skip_serializing_if = "Option::is_none")]
    volume: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    spacing: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    range: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// A preset name or {"points": [[v, r, g, b, a], …]}; read by `resolve_tf`, which says
    /// what is wrong (serde's untagged enums cannot).
    tf: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    camera: Option<CameraSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    image: Option<[u32; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    background: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    step_voxels: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mode: Option<Mode>,
    #[serde(skip_serializing_if = "Option::is_none")]
    classification: Option<TfClassification>,
    #[serde(skip_serializing_if = "Option::is_none")]
    blend: Option<Blend>,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// "auto" or a count 0..=15.
    inter: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    shading: Option<Shading>,
    #[serde(skip_serializing_if = "Option::is_none")]
    budget: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    orientation: Option<OrientationMode>,
    #[serde(skip_serializing_if = "Option::is_none")]
    clip: Option<Clip>,
    /// A time point (a 4D NIfTI's frame, an OME-Zarr's t), a DICOM series, an OME-Zarr level.
    /// Written as "time"; "frame", its name before, is read too.
    #[serde(
        rename = "time",
        alias = "frame",
        skip_serializing_if = "Option::is_none"
    )]
    frame: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    series: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    level: Option<usize>,
    /// The channel of a multi-channel file (an OME-Zarr `c` axis, a MetaImage's channels).
    #[serde(skip_serializing_if = "Option::is_none")]
    channel: Option<usize>,
    /// Every channel drawn together, one entry each (`[]`: each with its defaults).
    #[serde(skip_serializing_if = "Option::is_none")]
    channels: Option<Vec<ChannelFile>>,
}

/// What of the volume is drawn: the points inside an axis-aligned box, in world units of the
/// scene contract (the volume's box is centred on the origin).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Clip {
    /// [[x0, y0, z0], [x1, y1, z1]], each x0 < x1.
    #[serde(rename = "box", default, skip_serializing_if = "Option::is_none")]
    pub crop: Option<[[f64; 3]; 2]>,
    /// [nx, ny, nz, d]: the points p with n·p ≥ d are kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plane: Option<[f64; 4]>,
}

/// A scene with its defaults filled in; the volume is still named, not loaded. It serialises
/// as the scene file that reads back to it.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(into = "SceneFile")]
pub struct Scene {
    pub volume: Option<String>,
    pub spacing: Option<[f64; 3]>,
    pub range: Option<[f64; 2]>,
    pub tf: TransferFunction,
    /// A TF read from a ParaView or Slicer file (its path and its points in data values):
    /// mapped through the range when the scene is resolved, and `tf` ignored.
    pub tf_file: Option<(String, DataTf)>,
    pub camera: Option<CameraSpec>,
    pub image: [u32; 2],
    pub background: [f64; 3],
    pub step_voxels: f64,
    pub mode: Mode,
    pub classification: TfClassification,
    pub blend: Blend,
    /// Intermediate slices between stored slices (object-aligned mode).
    pub inter: Intermediate,
    /// Gradient shading (§5.2, eq. 13); `None` draws unshaded.
    pub shading: Option<Shading>,
    pub budget: Option<u64>,
    /// Whether a file that states where the patient is is shown in RAS or as stored.
    pub orientation: OrientationMode,
    pub clip: Option<Clip>,
    /// Which volume of a file holding several (`--frame`, `--series`, `--level`).
    pub selection: Selection,
    /// Every channel of the file drawn together (`--channel all`): one entry per channel, or
    /// none for each channel's defaults. `None` reads one channel.
    pub channels: Option<Vec<ChannelSpec>>,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            volume: None,
            spacing: None,
            range: None,
            tf: TransferFunction::preset("ramp").expect("ramp is a preset"),
            tf_file: None,
            camera: None,
            image: [512, 512],
            background: [0.0; 3],
            step_voxels: 1.0,
            mode: Mode::ImageAligned,
            classification: TfClassification::Post,
            blend: Blend::Composite,
            inter: Intermediate::Auto,
            shading: None,
            budget: None,
            orientation: OrientationMode::Ras,
            clip: None,
            selection: Selection::default(),
            channels: None,
        }
    }
}

impl From<Scene> for SceneFile {
    fn from(scene: Scene) -> SceneFile {
        SceneFile {
            volume: scene.volume,
            spacing: scene.spacing,
            range: scene.range,
            tf: Some(match &scene.tf_file {
                Some((path, _)) => serde_json::json!(path),
                None => serde_json::json!({ "points": scene.tf.points() }),
            }),
            camera: scene.camera,
            image: Some(scene.image),
            background: Some(scene.background),
            step_voxels: Some(scene.step_voxels),
            mode: Some(scene.mode),
            classification: Some(scene.classification),
            blend: Some(scene.blend),
            inter: Some(match scene.inter {
                Intermediate::Auto => serde_json::json!("auto"),
                Intermediate::Fixed(n) => serde_json::json!(n),
            }),
            shading: scene.shading,
            budget: scene.budget.map(exact_bytes),
            orientation: Some(scene.orientation),
            clip: scene.clip,
            frame: scene.selection.frame,
            series: scene.selection.series,
            level: scene.selection.level,
            channel: scene.selection.channel,
            channels: scene.channels.map(|list| {
                list.into_iter()
                    .map(|c| ChannelFile {
                        tf: c.tf.map(|tf| serde_json::json!({ "points": tf.points() })),
                        range: c.range,
                        colour: c.colour,
                        visible: c.visible,
                    })
                    .collect()
            }),
        }
    }
}

/// Bytes in the largest binary unit that holds them exactly (`parse_bytes` reads it back).
fn exact_bytes(bytes: u64) -> String {
    for (unit, shift) in [("GiB", 30), ("MiB", 20), ("KiB", 10)] {
        if bytes > 0 && bytes.is_multiple_of(1 << shift) {
            return format!("{}{unit}", bytes >> shift);
        }
    }
    format!("{bytes}B")
}

/// Everything a renderer needs besides the volume, resolved for one volume.
#[derive(Clone, Debug)]
pub struct View {
    pub camera: Camera,
    /// The value range [lo, hi] that maps to v ∈ [0, 1].
    pub range: (f64, f64),
    pub tf: TransferFunction,
    pub background: [f64; 3],
    pub step_voxels: f64,
    pub inter: Intermediate,
    /// Shading constants; the renderer is made shaded or not from `enabled`, and the light and
    /// constants may change every frame.
    pub shading: Shading,
    /// Composite, or the TF of the largest (smallest) value along the ray.
    pub blend: Blend,
    /// The crop box (world units): only points inside it are drawn. Fixed when a renderer is
    /// made or its TF set.
    pub clip_box: Option<(DVec3, DVec3)>,
    /// The clip plane (n, d) with |n| = 1: only points with n·p ≥ d are drawn. May change
    /// every frame.
    pub clip_plane: Option<[f64; 4]>,
    /// Several channels drawn together (then `range` is the union of their data ranges, the
    /// domain the device's LUT rows cover, and `tf` is unused); empty for one channel.
    pub channels: Vec<ChannelView>,
}

/// Checks a value range: finite ends, hi > lo, and a span the device's f32 arithmetic holds.
pub fn check_range(lo: f64, hi: f64) -> Result<(), String> {
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(format!("[{lo}, {hi}] must have finite ends and hi > lo"));
    }
    if !((hi - lo) < f32::MAX as f64 && (hi - lo) as f32 > 0.0) {
        return Err(format!(
            "[{lo}, {hi}] spans {:e}, outside what f32 holds (give a narrower range)",
            hi - lo
        ));
    }
    Ok(())
}

/// `v` as a vector if every component is finite, else an error naming `field`.
fn finite_vector(field: &str, v: [f64; 3]) -> Result<DVec3, String> {
    let vector = DVec3::from(v);
    if vector.is_finite() {
        Ok(vector)
    } else {
        Err(format!("{field} {v:?} must be finite"))
    }
}

/// `v` normalised, if it is finite and long enough to give a direction.
fn direction(field: &str, v: [f64; 3]) -> Result<DVec3, String> {
    let vector = finite_vector(field, v)?;
    let length = vector.length();
    if !(length >= 1e-9 && length.is_finite()) {
        return Err(format!(
            "{field} {v:?} has length {length:e}: it must give a direction (length at least 1e-9)"
        ));
    }
    Ok(vector / length)
}

pub fn parse_tf(text: &str) -> Result<TransferFunction, String> {
    if let Some(tf) = TransferFunction::preset(text) {
        return Ok(tf);
    }
    let spec: serde_json::Value = serde_json::from_str(text).map_err(|_| {
        format!(
            "'{}' is neither a preset ({}) nor {{\"points\": [[v,r,g,b,a], …]}}",
            crate::volume::input::quote(text),
            TransferFunction::PRESETS.join(", ")
        )
    })?;
    resolve_tf(spec)
}

/// A TF as given: a preset, inline points, or a file of another tool's.
#[derive(Clone, Debug, PartialEq)]
pub enum TfSpec {
    Normalised(TransferFunction),
    /// A ParaView (`.json`) or Slicer (`.vp`) file: its path and points in data values.
    File(String, DataTf),
}

/// Parses `--tf` or a scene's `"tf"` string: a file (`.json`, `.vp`, relative to `base`),
/// else a preset or inline points.
pub fn parse_tf_spec(text: &str, base: &Path) -> Result<TfSpec, String> {
    if !is_tf_file(text) {
        return parse_tf(text).map(TfSpec::Normalised);
    }
    let path = base.join(text);
    let tf = crate::tf_file::read(&path)?;
    Ok(TfSpec::File(path.display().to_string(), tf))
}

impl TfSpec {
    /// The normalised TF over `range` (data values map to v = (x − lo)/(hi − lo)).
    pub fn resolve(&self, range: (f64, f64)) -> Result<TransferFunction, String> {
        match self {
            TfSpec::Normalised(tf) => Ok(tf.clone()),
            TfSpec::File(_, data) => data.normalised(range),
        }
    }
}

/// A TF from its JSON: a preset's name or {"points": [[v, r, g, b, a], …]}, with an error that
/// says which part is wrong.
fn resolve_tf(spec: serde_json::Value) -> Result<TransferFunction, String> {
    use serde_json::Value;
    let presets = TransferFunction::PRESETS.join(", ");
    let points = match &spec {
        Value::String(name) => {
            return TransferFunction::preset(name)
                .ok_or_else(|| format!("unknown TF preset '{name}' (one of {presets})"))
        }
        Value::Object(map) if map.len() == 1 && map.contains_key("points") => &map["points"],
        _ => {
            return Err(format!(
                "tf must be a preset ({presets}) or {{\"points\": [[v, r, g, b, a], …]}}"
            ))
        }
    };
    let Value::Array(points) = points else {
        return Err("tf points must be an array of [v, r, g, b, a]".into());
    };
    let mut parsed = Vec::with_capacity(points.len());
    for (i, point) in points.iter().enumerate() {
        let numbers: Option<Vec<f64>> = point
            .as_array()
            .map(|p| p.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
            .unwrap_or(None);
        match numbers.as_deref() {
            Some(&[v, r, g, b, a]) => parsed.push([v, r, g, b, a]),
            Some(other) => {
                return Err(format!(
                    "tf points[{i}] has {} numbers: [v, r, g, b, a] expected",
                    other.len()
                ))
            }
            None => return Err(format!("tf points[{i}] must be 5 numbers [v, r, g, b, a]")),
        }
    }
    TransferFunction::new(parsed)
}

/// `inter` from its JSON: "auto" or a whole count 0..=15.
fn resolve_inter(spec: &serde_json::Value) -> Result<Intermediate, String> {
    let text = match spec {
        serde_json::Value::String(word) => word.clone(),
        serde_json::Value::Number(n) if n.as_u64().is_some() => n.to_string(),
        other => return Err(format!("inter {other}: \"auto\" or a count 0..=15")),
    };
    Intermediate::parse(&text).map_err(|e| format!("inter {e}"))
}

impl Scene {
    /// Sets the TF as given.
    pub fn set_tf(&mut self, spec: TfSpec) {
        match spec {
            TfSpec::Normalised(tf) => {
                self.tf = tf;
                self.tf_file = None;
            }
            TfSpec::File(path, data) => self.tf_file = Some((path, data)),
        }
    }

    /// The scene that redraws `view` of the volume named `volume` (as loaded: the orientation
    /// and selection its `provenance` states are kept) in `mode` with `classification` (what
    /// the viewer saves beside a screenshot).
    pub fn from_view(
        view: &View,
        (volume, provenance): (String, Option<&Provenance>),
        mode: Mode,
        classification: TfClassification,
    ) -> Scene {
        let kept = provenance
            .and_then(|p| p.orientation.as_ref())
            .is_some_and(|note| !note.applied);
        let c = &view.camera;
        Scene {
            volume: Some(volume),
            spacing: None,
            range: Some([view.range.0, view.range.1]),
            tf: view.tf.clone(),
            tf_file: None,
            camera: Some(CameraSpec {
                eye: c.eye.to_array(),
                target: c.target.to_array(),
                up: c.up.to_array(),
                fov_y_deg: c.fov_y_deg,
            }),
            image: [c.width, c.height],
            background: view.background,
            step_voxels: view.step_voxels,
            mode,
            classification,
            blend: view.blend,
            inter: view.inter,
            shading: view.shading.enabled.then_some(view.shading),
            budget: None,
            orientation: match kept {
                true => OrientationMode::Data,
                false => OrientationMode::Ras,
            },
            clip: (view.clip_box.is_some() || view.clip_plane.is_some()).then(|| Clip {
                crop: view.clip_box.map(|(lo, hi)| [lo.to_array(), hi.to_array()]),
                plane: view.clip_plane,
            }),
            // One time point of several is named, even the one read by default.
            selection: provenance.map_or_else(Selection::default, |p| Selection {
                frame: match p.frames {
                    Some((t, n)) if n > 1 => Some(t),
                    _ => p.selection.frame,
                },
                // Several channels drawn together are listed in "channels", not selected.
                channel: match view.channels.is_empty() {
                    true => p.selection.channel,
                    false => None,
                },
                ..p.selection.clone()
            }),
            channels: (!view.channels.is_empty()).then(|| {
                view.channels
                    .iter()
                    .map(|c| ChannelSpec {
                        tf: Some(c.tf.clone()),
                        range: Some([c.range.0, c.range.1]),
                        colour: Some(c.colour),
                        visible: Some(c.visible),
                    })
                    .collect()
            }),
        }
    }

    /// The scene as a scene file.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a scene serialises")
    }

    /// Reads a scene file; the error names the file.
    pub fn from_file(path: &Path) -> Result<Scene, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Scene::from_json(&text, path.parent().unwrap_or(Path::new(".")))
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses scene JSON; relative volume paths resolve against `base`.
    pub fn from_json(text: &str, base: &Path) -> Result<Scene, String> {
        let file: SceneFile = serde_json::from_str(text).map_err(|e| e.to_string())?;
        let mut scene = Scene::default();
        if let Some(volume) = file.volume {
            let resolved = if volume.starts_with("synthetic:") || Path::new(&volume).is_absolute() {
                volume
            } else {
                base.join(volume).display().to_string()
            };
            scene.volume = Some(resolved);
        }
        scene.spacing = file.spacing;
        scene.range = file.range;
        scene.orientation = file.orientation.unwrap_or_default();
        scene.clip = file.clip;
        scene.selection = Selection {
            frame: file.frame,
            series: file.series,
            level: file.level,
            channel: file.channel,
        };
        if let Some(list) = file.channels {
            if list.len() > MAX_CHANNELS {
                return Err(format!(
                    "channels lists {}: at most {MAX_CHANNELS} are drawn together",
                    list.len()
                ));
            }
            if file.channel.is_some() {
                return Err(
                    "\"channel\" reads one channel and \"channels\" draws them all: give one"
                        .into(),
                );
            }
            let mut specs = Vec::with_capacity(list.len());
            for (i, c) in list.into_iter().enumerate() {
                specs.push(ChannelSpec {
                    tf: c
                        .tf
                        .map(resolve_tf)
                        .transpose()
                        .map_err(|e| format!("channels[{i}].tf: {e}"))?,
                    range: c.range,
                    colour: c.colour,
                    visible: c.visible,
                });
            }
            scene.channels = Some(specs);
        }
        if let Some(tf) = file.tf {
            match tf {
                serde_json::Value::String(name) if is_tf_file(&name) => {
                    scene.set_tf(parse_tf_spec(&name, base)?)
                }
                other => scene.tf = resolve_tf(other)?,
            }
        }
        scene.camera = file.camera;
        if let Some(image) = file.image {
            scene.image = image;
        }
        if let Some(bg) = file.background {
            scene.background = bg;
        }
        if let Some(step) = file.step_voxels {
            scene.step_voxels = step;
        }
        if let Some(mode) = file.mode {
            scene.mode = mode;
        }
        if let Some(classification) = file.classification {
            scene.classification = classification;
        }
        if let Some(blend) = file.blend {
            scene.blend = blend;
        }
        if let Some(shading) = file.shading {
            if !(shading.shininess >= 0.0
                && [shading.ambient, shading.diffuse, shading.specular]
                    .iter()
                    .all(|c| c.is_finite() && *c >= 0.0))
            {
                return Err("shading: ambient, diffuse, specular and shininess must be ≥ 0".into());
            }
            scene.shading = Some(shading);
        }
        if let Some(inter) = &file.inter {
            scene.inter = resolve_inter(inter)?;
        }
        if let Some(budget) = file.budget {
            scene.budget = Some(crate::units::parse_bytes(&budget)?);
        }
        scene.validate()?;
        Ok(scene)
    }

    /// Checks what serde cannot: positive sizes, finite numbers, a non-empty range.
    pub fn validate(&self) -> Result<(), String> {
        let [w, h] = self.image;
        if w == 0 || h == 0 || w > 16384 || h > 16384 {
            return Err(format!("image {w}×{h}: each side must be 1..=16384"));
        }
        if !(self.step_voxels.is_finite() && self.step_voxels >= 0.01) {
            return Err(format!(
                "step_voxels {} must be at least 0.01",
                self.step_voxels
            ));
        }
        if let Some(plane) = self.clip.and_then(|c| c.plane) {
            let length = DVec3::new(plane[0], plane[1], plane[2]).length();
            if !(plane.iter().all(|c| c.is_finite()) && length > 1e-12) {
                return Err(format!(
                    "clip plane {plane:?}: a finite, non-zero normal and a finite offset"
                ));
            }
        }
        if let Some([lo, hi]) = self.clip.and_then(|c| c.crop) {
            if (0..3).any(|a| !(lo[a].is_finite() && hi[a].is_finite() && lo[a] < hi[a])) {
                return Err(format!(
                    "clip box {lo:?}..{hi:?}: finite corners, each lower than the upper on every axis"
                ));
            }
        }
        if let Some([lo, hi]) = self.range {
            check_range(lo, hi).map_err(|e| format!("range {e}"))?;
        }
        if let Some(c) = &self.camera {
            let eye = finite_vector("camera eye", c.eye)?;
            let target = finite_vector("camera target", c.target)?;
            let up = direction("camera up", c.up)?;
            if (eye - target).length() < 1e-9 * eye.length().max(target.length()).max(1.0) {
                return Err(format!(
                    "camera eye {:?} and target {:?} must differ",
                    c.eye, c.target
                ));
            }
            if up.cross((target - eye).normalize()).length() < 1e-9 {
                return Err(format!(
                    "camera up {:?} must not be parallel to the view direction",
                    c.up
                ));
            }
            if !(c.fov_y_deg > 0.1 && c.fov_y_deg < 179.0) {
                return Err(format!("fov_y_deg {} must be in (0.1, 179)", c.fov_y_deg));
            }
        }
        if let Some(light) = self.shading.and_then(|s| s.light_dir) {
            direction("shading light_dir", light)?;
        }
        if self.background.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err("background components must be in [0, 1]".into());
        }
        for (i, c) in self.channels.iter().flatten().enumerate() {
            if let Some([lo, hi]) = c.range {
                check_range(lo, hi).map_err(|e| format!("channels[{i}].range {e}"))?;
            }
            if c.colour
                .is_some_and(|rgb| rgb.iter().any(|x| !(0.0..=1.0).contains(x)))
            {
                return Err(format!("channels[{i}].colour components must be in [0, 1]"));
            }
        }
        Ok(())
    }

    /// Checks the scene's channel list against a volume of `count` channels drawn together
    /// (`file` names it): one entry each, or none.
    pub fn check_channels(&self, count: usize, file: &str) -> Result<(), String> {
        match &self.channels {
            Some(list) if !list.is_empty() && list.len() != count => Err(format!(
                "the scene lists {} channels, and {file} holds {count}: give one entry per channel, or none",
                list.len()
            )),
            _ => Ok(()),
        }
    }

    /// Resolves the camera, range and TF against a loaded volume.
    pub fn view(&self, volume: &(impl Bounds + ?Sized)) -> View {
        let [w, h] = self.image;
        let camera = match &self.camera {
            Some(c) => Camera {
                eye: c.eye.into(),
                target: c.target.into(),
                up: c.up.into(),
                fov_y_deg: c.fov_y_deg,
                width: w,
                height: h,
                shift_px: [0.0; 2],
            },
            None => Camera::framing(volume.extent(), w, h),
        };
        let widened = |(lo, hi): (f64, f64)| (lo, if hi > lo { hi } else { lo + 1.0 });
        let range = match self.range {
            Some([lo, hi]) => (lo, hi),
            None => widened(volume.value_range()),
        };
        let data_ranges = volume.channel_ranges();
        let channels: Vec<ChannelView> = match data_ranges.len() {
            0 | 1 => Vec::new(),
            count => data_ranges
                .iter()
                .enumerate()
                .map(|(c, &data)| {
                    let spec = self
                        .channels
                        .as_ref()
                        .and_then(|list| list.get(c))
                        .cloned()
                        .unwrap_or_default();
                    ChannelView {
                        tf: spec.tf.unwrap_or_else(|| self.tf.clone()),
                        range: match spec.range.or(self.range) {
                            Some([lo, hi]) => (lo, hi),
                            None => widened(data),
                        },
                        colour: spec.colour.unwrap_or(default_channel_colour(c, count)),
                        visible: spec.visible.unwrap_or(true),
                    }
                })
                .collect(),
        };
        // Several channels: the device's LUT rows cover the union of their data ranges.
        let range = match channels.is_empty() {
            true => range,
            false => widened(volume.value_range()),
        };
        let mut view = View {
            channels,
            camera,
            range,
            tf: match &self.tf_file {
                // `validate` keeps a scene's range non-empty, and the data's is widened above.
                Some((_, data)) => data.normalised(range).expect("a non-empty range"),
                None => self.tf.clone(),
            },
            background: self.background,
            step_voxels: self.step_voxels,
            inter: self.inter,
            clip_box: self
                .clip
                .and_then(|c| c.crop)
                .map(|[lo, hi]| (DVec3::from(lo), DVec3::from(hi))),
            clip_plane: self.clip.and_then(|c| c.plane).map(|[x, y, z, d]| {
                let length = DVec3::new(x, y, z).length();
                [x / length, y / length, z / length, d / length]
            }),
            shading: self.shading.unwrap_or(Shading {
                enabled: false,
                ..Shading::default()
            }),
            blend: self.blend,
        };
        // One channel listed for a volume of one: its TF, range, colour and visibility are the
        // plain view's, so that it draws exactly as the volume alone.
        if let Some([spec]) = self
            .channels
            .as_deref()
            .filter(|_| view.channels.is_empty())
        {
            if let Some([lo, hi]) = spec.range {
                view.range = (lo, hi);
            }
            let tf = spec.tf.clone().unwrap_or(view.tf);
            view.tf = match (spec.colour, spec.visible) {
                (None, None | Some(true)) => tf,
                (colour, visible) => tf.tinted(colour.unwrap_or([1.0; 3]), visible.unwrap_or(true)),
            };
        }
        view
    }
}

#[cfg(test)]
mod tests;
