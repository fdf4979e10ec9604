//! Re-planning a built renderer: a new budget (a lower one applied once what no longer fits is
//! freed) or a new TF (re-baked, re-classified, re-planned), uploading only the blocks whose
//! texels change.

use super::images::{vertex_buffer_desc, FixedImages, VERTEX_BYTES};
use super::plan::PlanRequest;
use super::renderer::SliceRenderer;
use super::upload;
use crate::blocking::Analysis;
use crate::error::Error;
use crate::scene::View;
use crate::source::VolumeSource;
use crate::vk::Ring;

impl SliceRenderer {
    /// Sets the GPU's budget and re-plans under it, uploading only the blocks whose texels
    /// change. A larger budget applies at once; a smaller one once the blocks it has no room
    /// for are freed, before anything new is allocated, so no allocation ever passes it.
    /// Returns how many blocks (or tile images) were uploaded.
    pub fn set_budget(
        &mut self,
        volume: &dyn VolumeSource,
        view: &View,
        budget: u64,
    ) -> Result<usize, Error> {
        let current = self.gpu.memory_stats().budget;
        if budget >= current {
            self.gpu.set_budget(budget);
        } else {
            self.pending_budget = Some(budget);
        }
        let result = self.set_transfer_function(volume, view);
        // Still pending only if the re-plan failed before it freed anything: the budget stays.
        self.pending_budget = None;
        result
    }

    /// The budget the next plan is made for.
    fn planning_budget(&self) -> u64 {
        self.pending_budget
            .unwrap_or(self.gpu.memory_stats().budget)
    }

    pub(super) fn apply_pending_budget(&mut self) -> Result<(), Error> {
        if let Some(budget) = self.pending_budget.take() {
            if !self.gpu.set_budget(budget) {
                let held = self.gpu.memory_stats().held;
                return Err(Error::BudgetTooSmall {
                    budget,
                    minimum: held,
                    detail: "what stays resident after the re-plan".into(),
                });
            }
        }
        Ok(())
    }

    /// Re-bakes the LUT from `view.tf`, classifies the blocks under it and re-plans (blocks
    /// empty under the new TF are dropped, their bytes go to the others), and uploads only the
    /// blocks whose texels changed. Returns how many blocks were uploaded.
    pub fn set_transfer_function(
        &mut self,
        volume: &dyn VolumeSource,
        view: &View,
    ) -> Result<usize, Error> {
        // A staged time point was classified under the old TF.
        self.staged = None;
        upload::upload_lut(&self.gpu, &mut self.frame, &self.lut, view)?;
        let budget = self.planning_budget();
        let images = self.fixed_images();
        if let Some(t) = self.tiles.as_mut() {
            t.plan(
                &self.gpu,
                view,
                &self.layout.encoding,
                &images,
                self.layout.draw.config.max_geometry_bytes,
                budget,
            )?;
            return self.make_resident(volume);
        }
        let analysis = std::mem::replace(&mut self.analysis, Analysis::none());
        self.classes = self.classify_at(self.time, &analysis, view);
        self.analysis = analysis;
        let request = PlanRequest {
            gpu: &self.gpu,
            layout: &self.layout,
            analysis: &self.analysis,
            empty: &self.classes.empty,
            view,
            images: &images,
        };
        self.plan = request.plan(self.plan.grid.clone(), &mut self.image_costs, budget)?;
        // Layout B: a channel hidden frees its images, one shown again is uploaded, and the
        // pipeline fetches the shown ones alone.
        self.scalars = self.layout.scalar_roles(view);
        self.respecialise(view)?;
        // A re-plan is made resident whole: progressive residency is for the first plan.
        self.planned = None;
        self.resize_vertices(view)?;
        self.make_resident(volume)
    }

    /// Layout B: a new slice pipeline where the channels shown changed (the old one goes to
    /// the deletion queue; `make_resident` then makes the sets against the new one).
    fn respecialise(&mut self, view: &View) -> Result<(), Error> {
        let channels = self.layout.channel_reads(view);
        if channels == self.pipeline.channels() {
            return Ok(());
        }
        let target = self.projection.as_ref().map_or(&self.target, |p| &p.image);
        let depth = self.early.as_ref().map(|e| &e.depth);
        self.pipeline = self.layout.slice_pipeline(
            &self.gpu,
            (target, depth),
            self.pipeline.shader(),
            channels,
        )?;
        Ok(())
    }

    /// Makes the vertex ring as large as the new plan counted. The old one goes to the
    /// deletion queue: if the budget has no room for both, making the new one waits for the
    /// frames in flight to let go of the old.
    pub(super) fn resize_vertices(&mut self, view: &View) -> Result<(), Error> {
        let capacity = crate::draw::vertex_capacity(
            &self.plan.grid,
            &self.classes.empty,
            &self.layout.draw,
            view.step_voxels * self.layout.draw.voxels.min_spacing(),
        );
        if capacity * VERTEX_BYTES != self.vertices.capacity() {
            let placeholder = Ring::new(&self.gpu, vertex_buffer_desc(1))?;
            drop(std::mem::replace(&mut self.vertices, placeholder));
            self.vertices = Ring::new(&self.gpu, vertex_buffer_desc(capacity))?;
        }
        Ok(())
    }

    /// The fixed images of the built renderer, as the plan counts them.
    pub(super) fn fixed_images(&self) -> FixedImages {
        FixedImages {
            target: self.target.desc().clone(),
            lut: self.lut.desc().clone(),
            depth: self.early.as_ref().map(|e| e.depth.desc().clone()),
            projection: self.projection.as_ref().map(|p| p.image.desc().clone()),
            mask_readback: self.early.as_ref().is_some_and(|e| e.readback.is_some()),
        }
    }
}
