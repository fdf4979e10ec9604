//! One descriptor set of combined image samplers (bindings 0..n, fragment stage) with its own
//! sampler, layout and pool: what the mark pass, the max/min resolve and the controls' painter
//! each sample their few images through.

use super::device::Gpu;
use super::GpuError;
use ash::vk;
use std::sync::Arc;

/// The set and what it is made of; dropping it destroys them (its users drop their pipelines
/// first, and no pending submission uses the set).
pub(super) struct SampledSet {
    gpu: Arc<Gpu>,
    sampler: vk::Sampler,
    pub(super) layout: vk::DescriptorSetLayout,
    pool: vk::DescriptorPool,
    pub(super) set: vk::DescriptorSet,
}

impl SampledSet {
    /// A set of `bindings` combined image samplers that filter with `filter`, clamped to edge.
    pub(super) fn new(
        gpu: &Arc<Gpu>,
        bindings: u32,
        filter: vk::Filter,
    ) -> Result<SampledSet, GpuError> {
        let raw = &gpu.raw;
        let mut this = SampledSet {
            gpu: gpu.clone(),
            sampler: vk::Sampler::null(),
            layout: vk::DescriptorSetLayout::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
        };
        // Drop destroys whatever a step made if a later one fails.
        let sampler_info = vk::SamplerCreateInfo::default()
            .mag_filter(filter)
            .min_filter(filter)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE);
        // SAFETY: the device is alive.
        this.sampler = unsafe { raw.create_sampler(&sampler_info, None) }
            .map_err(GpuError::vk("vkCreateSampler"))?;
        let layout_bindings: Vec<_> = (0..bindings)
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::FRAGMENT)
            })
            .collect();
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&layout_bindings);
        // SAFETY: `layout_bindings` outlives the call.
        this.layout = unsafe { raw.create_descriptor_set_layout(&info, None) }
            .map_err(GpuError::vk("vkCreateDescriptorSetLayout"))?;
        let sizes = [vk::DescriptorPoolSize {
            ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
            descriptor_count: bindings,
        }];
        let pool_info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(1)
            .pool_sizes(&sizes);
        // SAFETY: the device is alive.
        this.pool = unsafe { raw.create_descriptor_pool(&pool_info, None) }
            .map_err(GpuError::vk("vkCreateDescriptorPool"))?;
        let layouts = [this.layout];
        let alloc = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(this.pool)
            .set_layouts(&layouts);
        // SAFETY: the pool has room for this one set.
        this.set = unsafe { raw.allocate_descriptor_sets(&alloc) }
            .map_err(GpuError::vk("vkAllocateDescriptorSets"))?[0];
        Ok(this)
    }

    /// Points binding i at `views[i]`, sampled in SHADER_READ_ONLY layout.
    pub(super) fn write(&self, views: &[vk::ImageView]) {
        let infos: Vec<[vk::DescriptorImageInfo; 1]> = views
            .iter()
            .map(|&view| {
                [vk::DescriptorImageInfo {
                    sampler: self.sampler,
                    image_view: view,
                    image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                }]
            })
            .collect();
        let writes: Vec<_> = infos
            .iter()
            .enumerate()
            .map(|(b, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(self.set)
                    .dst_binding(b as u32)
                    .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                    .image_info(info)
            })
            .collect();
        // SAFETY: the set, sampler and views are alive; callers write only between waited-for
        // submissions.
        unsafe { self.gpu.raw.update_descriptor_sets(&writes, &[]) };
    }
}

impl Drop for SampledSet {
    fn drop(&mut self) {
        let raw = &self.gpu.raw;
        // Each object was made from this device and is destroyed once; null handles are
        // ignored.
        // SAFETY: see above; destroying the pool frees its set.
        unsafe { raw.destroy_descriptor_pool(self.pool, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_descriptor_set_layout(self.layout, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_sampler(self.sampler, None) };
    }
}
