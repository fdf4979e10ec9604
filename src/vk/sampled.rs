//! One descriptor set of combined image samplers (bindings 0..n, fragment stage) with its own
//! sampler, layout and pool: what the mark pass, the max/min resolve and the controls' painter
//! each sample their few images through.

use super::device::Gpu;
use super::error::GpuError;
use super::owned::Owned;
use ash::vk;
use std::sync::Arc;

/// The set and what it is made of.
pub(super) struct SampledSet {
    gpu: Arc<Gpu>,
    sampler: Owned<vk::Sampler>,
    layout: Owned<vk::DescriptorSetLayout>,
    /// Destroying the pool frees the set.
    _pool: Owned<vk::DescriptorPool>,
    pub(super) set: vk::DescriptorSet,
}

/// A clamp-to-edge sampler that filters with `filter`.
pub(super) fn sampler(gpu: &Arc<Gpu>, filter: vk::Filter) -> Result<Owned<vk::Sampler>, GpuError> {
    let info = vk::SamplerCreateInfo::default()
        .mag_filter(filter)
        .min_filter(filter)
        .mipmap_mode(vk::SamplerMipmapMode::NEAREST)
        .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
        .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
        .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE)
        .max_lod(0.0);
    // SAFETY: the device is alive; `info` is complete.
    let raw =
        unsafe { gpu.raw.create_sampler(&info, None) }.map_err(GpuError::vk("vkCreateSampler"))?;
    Ok(Owned::new(gpu, raw))
}

/// A set layout of `bindings`, each one descriptor seen by the fragment stage.
pub(super) fn set_layout(
    gpu: &Arc<Gpu>,
    bindings: &[(u32, vk::DescriptorType)],
) -> Result<Owned<vk::DescriptorSetLayout>, GpuError> {
    let bindings: Vec<_> = bindings
        .iter()
        .map(|&(binding, ty)| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(binding)
                .descriptor_type(ty)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT)
        })
        .collect();
    let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
    // SAFETY: `bindings` outlives the call.
    let raw = unsafe { gpu.raw.create_descriptor_set_layout(&info, None) }
        .map_err(GpuError::vk("vkCreateDescriptorSetLayout"))?;
    Ok(Owned::new(gpu, raw))
}

/// A pool of `sets` sets holding `sizes` descriptors, and the sets of `layout` from it.
pub(super) fn allocate_sets(
    gpu: &Arc<Gpu>,
    layout: vk::DescriptorSetLayout,
    sets: u32,
    sizes: &[vk::DescriptorPoolSize],
) -> Result<(Owned<vk::DescriptorPool>, Vec<vk::DescriptorSet>), GpuError> {
    let info = vk::DescriptorPoolCreateInfo::default()
        .max_sets(sets.max(1))
        .pool_sizes(sizes);
    // SAFETY: the device is alive; `info` borrows locals.
    let raw = unsafe { gpu.raw.create_descriptor_pool(&info, None) }
        .map_err(GpuError::vk("vkCreateDescriptorPool"))?;
    let pool = Owned::new(gpu, raw);
    if sets == 0 {
        return Ok((pool, Vec::new()));
    }
    let layouts = vec![layout; sets as usize];
    let alloc = vk::DescriptorSetAllocateInfo::default()
        .descriptor_pool(pool.raw())
        .set_layouts(&layouts);
    // SAFETY: the pool has room for exactly these sets of this layout.
    let sets = unsafe { gpu.raw.allocate_descriptor_sets(&alloc) }
        .map_err(GpuError::vk("vkAllocateDescriptorSets"))?;
    Ok((pool, sets))
}

impl SampledSet {
    /// A set of `bindings` combined image samplers that filter with `filter`, clamped to edge.
    pub(super) fn new(
        gpu: &Arc<Gpu>,
        bindings: u32,
        filter: vk::Filter,
    ) -> Result<SampledSet, GpuError> {
        let image = vk::DescriptorType::COMBINED_IMAGE_SAMPLER;
        let sampler = sampler(gpu, filter)?;
        let list: Vec<_> = (0..bindings).map(|b| (b, image)).collect();
        let layout = set_layout(gpu, &list)?;
        let sizes = [vk::DescriptorPoolSize {
            ty: image,
            descriptor_count: bindings,
        }];
        let (pool, sets) = allocate_sets(gpu, layout.raw(), 1, &sizes)?;
        Ok(SampledSet {
            gpu: gpu.clone(),
            sampler,
            layout,
            _pool: pool,
            set: sets[0],
        })
    }

    pub(super) fn layout(&self) -> vk::DescriptorSetLayout {
        self.layout.raw()
    }

    /// Points binding i at `views[i]`, sampled in SHADER_READ_ONLY layout. Called before the
    /// set is first bound, or for an image the device no longer reads (the controls' atlas is
    /// written only once its last frame is complete).
    pub(super) fn write(&self, views: &[vk::ImageView]) {
        let infos: Vec<[vk::DescriptorImageInfo; 1]> = views
            .iter()
            .map(|&view| {
                [vk::DescriptorImageInfo {
                    sampler: self.sampler.raw(),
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
        // SAFETY: the set, sampler and views are alive; no pending submission uses the set
        // (the caller's contract above).
        unsafe { self.gpu.raw.update_descriptor_sets(&writes, &[]) };
    }
}
