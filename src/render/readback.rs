//! The last frame read back from the device and composited over the background: at once, or
//! later (the copy submitted with the frames, waited for when the image is asked for).

use super::images::readback_desc;
use super::renderer::SliceRenderer;
use crate::error::Error;
use crate::vk::{Format, Gpu, GpuBuffer};
use image::{RgbImage, RgbaImage};
use std::sync::Arc;

impl SliceRenderer {
    /// Reads the last frame back and composites it over `background`: rgb = C + (1 − A)·bg.
    /// The readback buffer exists only during this call; it waits for the device.
    pub fn read_back(&mut self, background: [f64; 3]) -> Result<RgbImage, Error> {
        self.read_back_later()?.image(background)
    }

    /// Reads the last frame back as straight RGBA over a transparent background.
    pub fn read_back_rgba(&mut self) -> Result<RgbaImage, Error> {
        self.read_back_later()?.rgba()
    }

    /// Reads the last frame back as it is on the device: premultiplied RGBA, four f32 a pixel.
    pub fn read_back_premultiplied(&mut self) -> Result<Vec<f32>, Error> {
        self.read_back_later()?.premultiplied()
    }

    /// Submits a copy of the last frame (after every submission so far, before any later one)
    /// without waiting for it: the image comes with `PendingImage::image`. Each pending image
    /// holds its readback buffer in the ledger (category staging) until then.
    pub fn read_back_later(&mut self) -> Result<PendingImage, Error> {
        self.read_back_image(false)
    }

    /// Max and min: the projected values before the TF, as read back (single channel: the
    /// kept value w in red, 1 in alpha where the ray met the volume; min keeps 1 − v so that
    /// both keep the largest w). `None` for a composited frame.
    pub fn read_back_projection(&mut self) -> Result<Option<Vec<f32>>, Error> {
        match self.projection.is_some() {
            true => Ok(Some(self.read_back_image(true)?.premultiplied()?)),
            false => Ok(None),
        }
    }

    /// A copy of the target (or of the projection) submitted after every submission so far.
    fn read_back_image(&mut self, projection: bool) -> Result<PendingImage, Error> {
        let [width, height] = self.layout.draw.size;
        let bpp = self.layout.target_bytes_per_pixel;
        let buffer = self.gpu.create_buffer(readback_desc(width, height, bpp))?;
        self.frame.begin()?;
        match (&self.projection, projection) {
            (Some(p), true) => self.frame.copy_projected_to_buffer(&p.image, &buffer),
            _ => self.frame.copy_to_buffer(&self.target, &buffer),
        }
        let value = self.frame.submit()?;
        Ok(PendingImage {
            gpu: self.gpu.clone(),
            buffer,
            value,
            size: [width, height],
            bytes_per_pixel: bpp,
            format: self.target.desc().format,
        })
    }
}

/// A frame's image on its way back from the device: its copy submitted, not yet waited for.
pub struct PendingImage {
    gpu: Arc<Gpu>,
    buffer: GpuBuffer,
    /// The copy's submission.
    value: u64,
    size: [u32; 2],
    bytes_per_pixel: usize,
    format: Format,
}

impl PendingImage {
    /// Waits for the copy and composites the image over `background`: rgb = C + (1 − A)·bg.
    pub fn image(mut self, background: [f64; 3]) -> Result<RgbImage, Error> {
        let [width, height] = self.size;
        let mut out = RgbImage::new(width, height);
        let pixels: Vec<_> = out.pixels_mut().collect();
        self.each_texel(pixels, |pixel, texel| {
            pixel.0 = crate::composite::over_background(texel, background);
        })?;
        Ok(out)
    }

    /// Waits for the copy: the image over a transparent background, as straight (not
    /// premultiplied) RGBA, as PNG and image libraries expect: rgb = C / A where A > 0.
    pub fn rgba(mut self) -> Result<RgbaImage, Error> {
        let [width, height] = self.size;
        let mut out = RgbaImage::new(width, height);
        let pixels: Vec<_> = out.pixels_mut().collect();
        self.each_texel(pixels, |pixel, [r, g, b, a]| {
            let a = a.clamp(0.0, 1.0) as f64;
            let rgb = [r, g, b];
            let byte = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
            pixel.0 = match a > 0.0 {
                true => [
                    byte(rgb[0] as f64 / a),
                    byte(rgb[1] as f64 / a),
                    byte(rgb[2] as f64 / a),
                    byte(a),
                ],
                false => [0; 4],
            };
        })?;
        Ok(out)
    }

    /// Waits for the copy: the image as it is on the device, premultiplied RGBA over a
    /// transparent background, four f32 a pixel, rows top first (what sort-last compositing
    /// combines).
    pub fn premultiplied(mut self) -> Result<Vec<f32>, Error> {
        let [width, height] = self.size;
        let mut out = vec![0.0f32; 4 * width as usize * height as usize];
        let pixels: Vec<_> = out.chunks_exact_mut(4).collect();
        self.each_texel(pixels, |pixel, texel| pixel.copy_from_slice(&texel))?;
        Ok(out)
    }

    /// Waits for the copy, then hands each of `pixels` (in row order) its texel.
    fn each_texel<P>(
        &mut self,
        pixels: Vec<P>,
        mut paint: impl FnMut(P, [f32; 4]),
    ) -> Result<(), Error> {
        self.gpu.wait_for(self.value)?;
        let bpp = self.bytes_per_pixel;
        let format = self.format;
        let bytes = self.buffer.mapped_mut();
        for (i, pixel) in pixels.into_iter().enumerate() {
            paint(pixel, target_texel(format, &bytes[i * bpp..(i + 1) * bpp]));
        }
        Ok(())
    }
}

/// One texel of the render target as it was read back.
fn target_texel(format: Format, b: &[u8]) -> [f32; 4] {
    std::array::from_fn(|c| match format {
        Format::R32G32B32A32_SFLOAT => {
            f32::from_ne_bytes(b[c * 4..c * 4 + 4].try_into().expect("4 bytes"))
        }
        Format::R16G16B16A16_UNORM => u16::from_ne_bytes([b[c * 2], b[c * 2 + 1]]) as f32 / 65535.0,
        _ => half::f16::from_bits(u16::from_ne_bytes([b[c * 2], b[c * 2 + 1]])).to_f32(),
    })
}
