//! `_Renderer`: one device and its ledger across renders. A render keeps its `SliceRenderer`
//! (the volume's blocks resident) for the next call on the same volume drawn the same way,
//! re-planning where only the TF, range or crop box changed, as the viewer does; the GIL is
//! released while the device works.

use crate::errors::{to_python, volslice_error};
use crate::scene::{Overrides, PyScene};
use crate::volume::{Held, PyVolume};
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray3};
use pyo3::prelude::*;
use std::sync::{Arc, Mutex};
use volslice::config::{Drawing, RenderConfig, Units, DEFAULT_BLOCK_LOG2};
use volslice::render::report::ResidencyReport;
use volslice::render::SliceRenderer;
use volslice::scene::View;
use volslice::vk::{Gpu, GpuDesc};
use volslice::Error;

/// What a renderer keeps from one render to the next.
struct Kept {
    volume_id: u64,
    held: Arc<Held>,
    /// What a new `SliceRenderer` is needed for when it changes.
    config: RenderConfig,
    image: [u32; 2],
    shaded: bool,
    /// The view it was last classified and planned for.
    planned: View,
    renderer: SliceRenderer,
}

enum State {
    Open {
        gpu: Arc<Gpu>,
        kept: Option<Box<Kept>>,
    },
    /// Closed: the report made as it closed.
    Closed { report: String },
}

#[pyclass(frozen, name = "_Renderer", module = "volslice._volslice")]
pub struct PyRenderer {
    state: Mutex<State>,
}

/// The image a render returns: (height, width, 3 or 4) bytes.
type Pixels = (Vec<u8>, [usize; 3]);

impl PyRenderer {
    /// Draws `view` of `held`, keeping or replacing the renderer kept from the last call.
    fn draw(
        &self,
        volume_id: u64,
        held: Arc<Held>,
        view: View,
        config: RenderConfig,
        alpha: bool,
    ) -> Result<Pixels, Error> {
        let mut state = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let State::Open { gpu, kept } = &mut *state else {
            return Err(Error::Usage("this Renderer is closed".into()));
        };
        let same = kept.as_ref().is_some_and(|k| {
            (k.volume_id, k.config, k.image, k.shaded)
                == (
                    volume_id,
                    config,
                    [view.camera.width, view.camera.height],
                    view.shading.enabled,
                )
        });
        if !same {
            // The one before goes first, so that two never share the budget.
            *kept = None;
            let renderer = SliceRenderer::new(gpu, held.source(), &view, config)?;
            *kept = Some(Box::new(Kept {
                volume_id,
                held: held.clone(),
                config,
                image: [view.camera.width, view.camera.height],
                shaded: view.shading.enabled,
                planned: view.clone(),
                renderer,
            }));
        }
        let k = kept.as_mut().expect("kept above");
        let p = &k.planned;
        if (&view.tf, view.range, view.clip_box, &view.channels)
            != (&p.tf, p.range, p.clip_box, &p.channels)
        {
            k.renderer.set_transfer_function(held.source(), &view)?;
            k.planned = view.clone();
        }
        k.renderer.render(&view)?;
        let [w, h] = [view.camera.width, view.camera.height].map(|s| s as usize);
        Ok(match alpha {
            true => (k.renderer.read_back_rgba()?.into_raw(), [h, w, 4]),
            false => (k.renderer.read_back(view.background)?.into_raw(), [h, w, 3]),
        })
    }

    fn report_now(&self) -> String {
        let state = self.state.lock().unwrap_or_else(|p| p.into_inner());
        match &*state {
            State::Open { gpu, kept } => ResidencyReport::of_render(
                gpu,
                kept.as_ref().map(|k| &k.renderer),
                kept.as_ref().map(|k| k.held.source()),
                None,
            )
            .to_json(),
            State::Closed { report } => report.clone(),
        }
    }

    /// Frees everything and closes the device; the ledger must then hold nothing.
    fn close_now(&self) -> Result<(), Error> {
        let mut state = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let State::Open { gpu, kept } = &mut *state else {
            return Ok(());
        };
        *kept = None;
        let report = ResidencyReport::of_render(gpu, None, None, None);
        let held = report.held;
        *state = State::Closed {
            report: report.to_json(),
        };
        match held {
            0 => Ok(()),
            bytes => Err(Error::Scene(format!(
                "the ledger still holds {bytes} bytes after every resource was freed"
            ))),
        }
    }
}

/// A budget in bytes: an int, or text such as "256MiB"; `None` for "auto".
fn budget_bytes(py: Python<'_>, budget: &Bound<'_, PyAny>) -> PyResult<Option<u64>> {
    if let Ok(bytes) = budget.extract::<u64>() {
        return Ok(Some(bytes));
    }
    let text: String = budget.extract().map_err(|_| {
        volslice_error(
            py,
            "budget: a number of bytes or text such as \"256MiB\" or \"auto\"",
        )
    })?;
    match text.trim() {
        "auto" => Ok(None),
        t => volslice::units::parse_bytes(t)
            .map(Some)
            .map_err(|e| volslice_error(py, format!("budget={text:?}: {e}"))),
    }
}

/// Opens a device under `budget` (for `None`, the figure the device gives).
fn open_gpu(budget: Option<u64>, device: Option<String>) -> Result<Arc<Gpu>, Error> {
    match budget {
        Some(bytes) => Ok(Gpu::new(&GpuDesc::new(bytes, device))?),
        None => {
            let gpu = Gpu::new(&GpuDesc::new(u64::MAX / 2, device))?;
            let (bytes, _why) = gpu.auto_budget();
            match gpu.set_budget(bytes) {
                true => Ok(gpu),
                false => Err(Error::Scene(format!(
                    "budget auto: {bytes} bytes is less than the device already holds"
                ))),
            }
        }
    }
}

#[pymethods]
impl PyRenderer {
    #[new]
    #[pyo3(signature = (budget, device=None))]
    fn new(
        py: Python<'_>,
        budget: &Bound<'_, PyAny>,
        device: Option<String>,
    ) -> PyResult<PyRenderer> {
        let bytes = budget_bytes(py, budget)?;
        let gpu = py
            .detach(|| open_gpu(bytes, device))
            .map_err(|e| to_python(py, e))?;
        Ok(PyRenderer {
            state: Mutex::new(State::Open { gpu, kept: None }),
        })
    }

    /// Renders `volume` as `scene` with `overrides` laid over it; `azimuth` turns the camera
    /// that many degrees about its up axis (as frame k of `render --orbit`).
    #[pyo3(signature = (volume, scene, overrides, drawing=None, alpha=false, azimuth=0.0))]
    #[allow(clippy::too_many_arguments)] // Python's keywords, one argument each
    fn render<'py>(
        &self,
        py: Python<'py>,
        volume: &PyVolume,
        scene: &PyScene,
        overrides: Overrides,
        drawing: Option<&str>,
        alpha: bool,
        azimuth: f64,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let scene = scene.overridden(py, overrides)?;
        let drawing: Option<Drawing> = match drawing {
            Some(d) => Some(
                <Drawing as clap::ValueEnum>::from_str(d, true).map_err(|_| {
                    volslice_error(
                        py,
                        format!("drawing={d:?}: \"marched\", \"single-pass\" or \"slices\""),
                    )
                })?,
            ),
            None => None,
        };
        if !azimuth.is_finite() {
            return Err(volslice_error(
                py,
                format!("azimuth={azimuth}: a finite angle in degrees"),
            ));
        }
        let held = volume.held.clone();
        let source = held.source();
        scene
            .check_channels(source.channel_count(), source.label())
            .map_err(|e| volslice_error(py, e))?;
        let units = source
            .preferred_block_size()
            .map_or(Units::blocks(DEFAULT_BLOCK_LOG2), |side| {
                Units::blocks(side.trailing_zeros())
            });
        let config = RenderConfig::for_scene(&scene, units, drawing, source.streamed());
        let mut view = scene.view(source);
        if azimuth != 0.0 {
            let up = view.camera.basis().up;
            view.camera = view.camera.orbited(up, azimuth);
        }
        let id = volume.id;
        let (pixels, shape) = py
            .detach(|| self.draw(id, held, view, config, alpha))
            .map_err(|e| to_python(py, e))?;
        let array =
            Array3::from_shape_vec(shape, pixels).map_err(|e| volslice_error(py, e.to_string()))?;
        Ok(array.into_pyarray(py))
    }

    /// The residency report as JSON: the ledger, gpu-allocator's figures, the kept plan.
    fn report(&self, py: Python<'_>) -> String {
        py.detach(|| self.report_now())
    }

    /// Frees the kept renderer and closes the device.
    fn close(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| self.close_now()).map_err(|e| to_python(py, e))
    }

    #[getter]
    fn closed(&self) -> bool {
        matches!(
            *self.state.lock().unwrap_or_else(|p| p.into_inner()),
            State::Closed { .. }
        )
    }
}
