//! How voxels are stored on the device (the texel encoding of each data type) and which
//! render-target format blends at 16 bits or more.

use crate::error::Error;
use crate::source::{Kind, VolumeSource};
use crate::vk::{Format, FormatFeatureFlags, Gpu, GpuError};

/// How voxels are stored on the device and turned back into data values:
/// value = texel · scale + offset.
#[derive(Clone, Copy, Debug)]
pub(super) struct Encoding {
    pub(super) format: Format,
    pub(super) bytes_per_voxel: usize,
    pub(super) scale: f64,
    pub(super) offset: f64,
    /// f32 data on a device that cannot filter R32_SFLOAT: quantised to R16_UNORM over [min, max].
    pub(super) quantise: Option<(f64, f64)>,
    /// Channels drawn together are the components of one texel (layout A): 1, 2 or 4.
    pub(super) components: usize,
}

impl Encoding {
    /// Writes one value (in the data's units) in the device's encoding.
    pub(super) fn write(&self, value: f32, out: &mut [u8]) {
        self.write_component(0, value, out)
    }

    /// Writes channel `c`'s value into its component of the texel `out`.
    pub(super) fn write_component(&self, c: usize, value: f32, out: &mut [u8]) {
        let size = self.bytes_per_voxel / self.components;
        let out = &mut out[c * size..(c + 1) * size];
        match size {
            1 => out[0] = value.round().clamp(0.0, 255.0) as u8,
            4 => out.copy_from_slice(&value.to_ne_bytes()),
            _ => {
                let unorm = match self.quantise {
                    Some((lo, hi)) => {
                        ((value as f64 - lo) / (hi - lo).max(f64::MIN_POSITIVE)).clamp(0.0, 1.0)
                            * 65535.0
                    }
                    None => value as f64 - self.offset,
                };
                out.copy_from_slice(&(unorm.round().clamp(0.0, 65535.0) as u16).to_ne_bytes());
            }
        }
    }

    /// The same encoding with `channels` (2 to 4) in the components of one texel: two
    /// components for two, four for three or four (three-component formats are seldom
    /// sampled with filtering).
    fn with_channels(self, channels: usize) -> Encoding {
        if channels <= 1 {
            return self;
        }
        let components = if channels == 2 { 2 } else { 4 };
        let format = match (self.format, components) {
            (Format::R8_UNORM, 2) => Format::R8G8_UNORM,
            (Format::R8_UNORM, _) => Format::R8G8B8A8_UNORM,
            (Format::R16_UNORM, 2) => Format::R16G16_UNORM,
            (Format::R16_UNORM, _) => Format::R16G16B16A16_UNORM,
            (_, 2) => Format::R32G32_SFLOAT,
            _ => Format::R32G32B32A32_SFLOAT,
        };
        Encoding {
            format,
            bytes_per_voxel: self.bytes_per_voxel * components,
            components,
            ..self
        }
    }
}

/// The encoding of `volume`'s texels: its channels packed as components, or with `separate`
/// (layout B) one channel a texel.
pub(super) fn choose_encoding(
    gpu: &Gpu,
    volume: &dyn VolumeSource,
    separate: bool,
) -> Result<Encoding, Error> {
    let filterable = |format| {
        gpu.format_supports(
            format,
            FormatFeatureFlags::SAMPLED_IMAGE
                | FormatFeatureFlags::SAMPLED_IMAGE_FILTER_LINEAR
                | FormatFeatureFlags::TRANSFER_DST,
        )
    };
    let encoding = match volume.kind() {
        Kind::U8 => Encoding {
            format: Format::R8_UNORM,
            bytes_per_voxel: 1,
            scale: 255.0,
            offset: 0.0,
            quantise: None,
            components: 1,
        },
        Kind::U16 => Encoding {
            format: Format::R16_UNORM,
            bytes_per_voxel: 2,
            scale: 65535.0,
            offset: 0.0,
            quantise: None,
            components: 1,
        },
        // Shifted by 2^15 into R16_UNORM: exact, and linear filtering commutes with the shift.
        Kind::I16 => Encoding {
            format: Format::R16_UNORM,
            bytes_per_voxel: 2,
            scale: 65535.0,
            offset: -32768.0,
            quantise: None,
            components: 1,
        },
        Kind::F32 if filterable(Format::R32_SFLOAT) => Encoding {
            format: Format::R32_SFLOAT,
            bytes_per_voxel: 4,
            scale: 1.0,
            offset: 0.0,
            quantise: None,
            components: 1,
        },
        Kind::F32 => {
            let (lo, hi) = volume.value_range();
            let span = (hi - lo).max(f64::MIN_POSITIVE);
            log::warn!("R32_SFLOAT cannot be filtered on this device: float voxels are quantised to 16 bits over {lo}..{hi}");
            Encoding {
                format: Format::R16_UNORM,
                bytes_per_voxel: 2,
                scale: span,
                offset: lo,
                quantise: Some((lo, hi)),
                components: 1,
            }
        }
    };
    let encoding = match separate {
        true => encoding,
        false => encoding.with_channels(volume.channel_count()),
    };
    if !filterable(encoding.format) {
        return Err(GpuError::Unsupported(format!(
            "{:?} cannot be sampled with linear filtering on {}",
            encoding.format,
            gpu.info().name
        ))
        .into());
    }
    Ok(encoding)
}

/// Render-target formats in order of preference: all blendable, at least 16 bits a channel.
pub(super) const TARGET_FORMATS: [(Format, usize); 3] = [
    (Format::R32G32B32A32_SFLOAT, 16),
    (Format::R16G16B16A16_UNORM, 8),
    (Format::R16G16B16A16_SFLOAT, 8),
];

pub(super) fn target_bytes_per_pixel(format: Format) -> usize {
    TARGET_FORMATS
        .iter()
        .find(|(f, _)| *f == format)
        .map_or(16, |(_, b)| *b)
}

pub(super) fn choose_target_format(gpu: &Gpu) -> Result<(Format, usize), Error> {
    TARGET_FORMATS
        .into_iter()
        .find(|&(format, _)| {
            gpu.format_supports(
                format,
                FormatFeatureFlags::COLOR_ATTACHMENT
                    | FormatFeatureFlags::COLOR_ATTACHMENT_BLEND
                    | FormatFeatureFlags::TRANSFER_SRC,
            )
        })
        .ok_or_else(|| {
            GpuError::Unsupported("no blendable 16- or 32-bit RGBA render-target format".into())
                .into()
        })
}
