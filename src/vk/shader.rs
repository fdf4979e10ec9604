//! The SPIR-V that build.rs compiled from shaders-glsl/, and the shader modules made from it.

use super::device::Gpu;
use super::error::GpuError;
use super::owned::Owned;
use ash::vk;
use std::sync::Arc;

/// The SPIR-V build.rs compiled from shaders-glsl/ (one `&[u8]` constant per file).
pub(super) mod spirv {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}

/// One compiled shader: its SPIR-V and the file it came from (for names and errors).
#[derive(Clone, Copy, Debug)]
pub(super) struct Shader {
    pub code: &'static [u8],
    pub name: &'static str,
    /// The value of specialisation constant 0 (an `int`), where the shader declares one.
    pub constant: Option<i32>,
}

impl Shader {
    pub(super) const fn new(code: &'static [u8], name: &'static str) -> Shader {
        Shader {
            code,
            name,
            constant: None,
        }
    }

    /// The same shader with its specialisation constant 0 set to `value`.
    pub(super) const fn with_constant(self, value: i32) -> Shader {
        Shader {
            constant: Some(value),
            ..self
        }
    }

    /// The shader module, named after its file.
    pub(super) fn module(&self, gpu: &Arc<Gpu>) -> Result<Owned<vk::ShaderModule>, GpuError> {
        let words = ash::util::read_spv(&mut std::io::Cursor::new(self.code)).map_err(|e| {
            GpuError::Unsupported(format!("shader {} is not SPIR-V: {e}", self.name))
        })?;
        let info = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: `words` is valid SPIR-V from build.rs and outlives the call.
        let module = unsafe { gpu.raw.create_shader_module(&info, None) }
            .map_err(GpuError::vk("vkCreateShaderModule"))?;
        gpu.name_object(module, self.name);
        Ok(Owned::new(gpu, module))
    }
}
