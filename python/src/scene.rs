//! `_Scene`: the scene contract (docs/scene-format.md) as a Python object, read from and written
//! to the same JSON the viewer saves, and the keyword arguments of `render` laid over it as the
//! command line's flags are over a scene file.

use crate::errors::volslice_error;
use pyo3::prelude::*;
use std::path::Path;
use volslice::scene::{parse_tf_spec, CameraSpec, Scene, SceneEdits};
use volslice::volume::OrientationMode;

#[pyclass(frozen, name = "_Scene", module = "volslice._volslice")]
#[derive(Clone)]
pub struct PyScene {
    pub scene: Scene,
}

/// A camera as `render` takes it: (eye, target, up, vertical field of view in degrees).
pub type CameraKeywords = ([f64; 3], [f64; 3], [f64; 3], f64);

/// What `render`'s keywords set; `None` keeps the scene's field.
#[derive(Default, FromPyObject)]
#[pyo3(from_item_all)]
pub struct Overrides {
    pub tf: Option<String>,
    /// (eye, target, up, vertical field of view in degrees).
    pub camera: Option<CameraKeywords>,
    /// (width, height).
    pub size: Option<[u32; 2]>,
    pub mode: Option<String>,
    pub blend: Option<String>,
    pub classification: Option<String>,
    pub step: Option<f64>,
    pub range: Option<[f64; 2]>,
    pub clip_box: Option<[f64; 6]>,
    pub clip_plane: Option<[f64; 4]>,
    pub shading: Option<bool>,
    pub light: Option<[f64; 3]>,
    pub background: Option<[f64; 3]>,
}

/// A clap value enum by its command-line name (`image`, `pre-integrated`, `max`).
fn value<T: clap::ValueEnum>(py: Python<'_>, what: &str, text: &str) -> PyResult<T> {
    T::from_str(text, true).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value().map(|p| format!("{:?}", p.get_name())))
            .collect();
        volslice_error(py, format!("{what}={text:?}: one of {}", names.join(", ")))
    })
}

/// `value` of a keyword that may be absent.
fn parsed<T: clap::ValueEnum>(
    py: Python<'_>,
    what: &str,
    text: &Option<String>,
) -> PyResult<Option<T>> {
    text.as_deref().map(|t| value(py, what, t)).transpose()
}

impl PyScene {
    /// The scene with `overrides` laid over it, checked as a whole (`SceneEdits`, as the
    /// command line's flags are laid over a scene file).
    pub fn overridden(&self, py: Python<'_>, o: Overrides) -> PyResult<Scene> {
        let tf = match &o.tf {
            Some(tf) => Some(
                parse_tf_spec(tf, Path::new(""))
                    .map_err(|e| volslice_error(py, format!("tf={e}")))?,
            ),
            None => None,
        };
        let edits = SceneEdits {
            tf,
            range: o.range,
            crop: o
                .clip_box
                .map(|[x0, y0, z0, x1, y1, z1]| [[x0, y0, z0], [x1, y1, z1]]),
            plane: o.clip_plane,
            camera: o.camera.map(|(eye, target, up, fov_y_deg)| CameraSpec {
                eye,
                target,
                up,
                fov_y_deg,
            }),
            image: o.size,
            background: o.background,
            step_voxels: o.step,
            mode: parsed(py, "mode", &o.mode)?,
            classification: parsed(py, "classification", &o.classification)?,
            blend: parsed(py, "blend", &o.blend)?,
            inter: None,
            shading: o.shading,
            light: o.light,
        };
        let mut scene = self.scene.clone();
        edits.apply(&mut scene).map_err(|e| volslice_error(py, e))?;
        Ok(scene)
    }
}

#[pymethods]
impl PyScene {
    /// The default scene (the command line's defaults).
    #[new]
    fn new() -> PyScene {
        PyScene {
            scene: Scene::default(),
        }
    }

    /// A scene file; relative paths in it (its volume, a TF file) are taken from its folder.
    #[staticmethod]
    fn from_file(py: Python<'_>, path: &str) -> PyResult<PyScene> {
        let scene = Scene::from_file(Path::new(path)).map_err(|e| volslice_error(py, e))?;
        Ok(PyScene { scene })
    }

    /// A scene from JSON text; relative paths in it are taken from `base`.
    #[staticmethod]
    fn from_text(py: Python<'_>, text: &str, base: &str) -> PyResult<PyScene> {
        let scene = Scene::from_json(text, Path::new(base)).map_err(|e| volslice_error(py, e))?;
        Ok(PyScene { scene })
    }

    /// The scene as the JSON the viewer saves.
    fn to_json(&self) -> String {
        self.scene.to_json()
    }

    /// The volume the scene names, if it names one.
    #[getter]
    fn volume(&self) -> Option<String> {
        self.scene.volume.clone()
    }

    /// What the scene picks of its file: (series, time, level, channel) and orientation.
    #[getter]
    fn selection(
        &self,
    ) -> (
        Option<String>,
        Option<usize>,
        Option<usize>,
        Option<usize>,
        &'static str,
    ) {
        let s = &self.scene.selection;
        let orientation = match self.scene.orientation {
            OrientationMode::Ras => "ras",
            OrientationMode::Data => "data",
        };
        (s.series.clone(), s.frame, s.level, s.channel, orientation)
    }

    /// The device-memory budget the scene asks for, in bytes.
    #[getter]
    fn budget(&self) -> Option<u64> {
        self.scene.budget
    }
}
