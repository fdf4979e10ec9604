//! `volslice._volslice`: the Python bindings' native module (PyO3). It adds no renderer of its
//! own: volumes, scenes and renders are volslice's, with the GIL released while they work. The
//! Python package `volslice` (python/volslice) wraps it in the documented API.

mod array;
mod errors;
mod renderer;
mod scene;
mod volume;

use pyo3::prelude::*;

/// Serious Vulkan validation messages so far in this process (with VOLSLICE_VALIDATION=1).
#[pyfunction]
fn validation_message_count() -> u64 {
    volslice::vk::validation_message_count()
}

/// An (H, W, 3 or 4) uint8 image as PNG bytes.
#[pyfunction]
fn encode_png(
    py: Python<'_>,
    pixels: &[u8],
    width: u32,
    height: u32,
    channels: u8,
) -> PyResult<Vec<u8>> {
    let colour = match channels {
        3 => image::ExtendedColorType::Rgb8,
        4 => image::ExtendedColorType::Rgba8,
        n => return Err(errors::volslice_error(py, format!("{n} channels: 3 or 4"))),
    };
    let mut png = Vec::new();
    let encoder = image::codecs::png::PngEncoder::new(&mut png);
    image::ImageEncoder::write_image(encoder, pixels, width, height, colour)
        .map_err(|e| errors::volslice_error(py, e.to_string()))?;
    Ok(png)
}

/// The TF presets' names.
#[pyfunction]
fn tf_presets() -> Vec<&'static str> {
    volslice::transfer::TransferFunction::PRESETS.to_vec()
}

#[pymodule]
fn _volslice(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<volume::PyVolume>()?;
    m.add_class::<scene::PyScene>()?;
    m.add_class::<renderer::PyRenderer>()?;
    m.add_function(wrap_pyfunction!(validation_message_count, m)?)?;
    m.add_function(wrap_pyfunction!(encode_png, m)?)?;
    m.add_function(wrap_pyfunction!(tf_presets, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
