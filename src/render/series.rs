//! Time series on the device: a time point's blocks made resident in place of the shown one's,
//! or staged beside them ahead of time (the double buffer) under what the budget leaves, and
//! each (TF, time point)'s classification kept for when that time point comes again.
//!
//! The budget rule: while a series plays, the shown time point plans under half of what the
//! fixed images leave of the budget (`TimeShare::Half`), so that the next one can be staged in
//! the other half; paused, it plans under the whole (`TimeShare::Whole`). A budget whose half
//! cannot hold the coarsest plan stages nothing: each step frees the shown blocks first and
//! uploads the next time point in their place, under the whole budget. Neither ever passes it.

use super::blocks::{retain_planned, ResidentBlock, StagedTime};
use super::plan::{held_by_controls, PlanRequest};
use super::renderer::SliceRenderer;
use super::upload::upload_blocks;
use crate::blocking::{Analysis, BlockGrid, Plan};
use crate::classify::Classification;
use crate::error::Error;
use crate::scene::View;
use crate::source::VolumeSource;

/// How much of the budget the shown time point plans under.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeShare {
    /// All of it: paused, or where half cannot hold a plan.
    Whole,
    /// Half of what the fixed images leave, so that the next time point can be staged beside.
    Half,
}

/// What showing a time point did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TimeShown {
    pub time: usize,
    /// Its blocks had been staged, so showing it uploaded nothing.
    pub staged: bool,
    /// Blocks uploaded to show it.
    pub uploaded: usize,
}

impl SliceRenderer {
    /// The time point shown (0 for a volume that is not a series).
    pub fn time(&self) -> usize {
        self.time
    }

    /// Says which time point of a series the volume this renderer was made from holds (a new
    /// renderer holds 0), so that what it classifies is cached under that time point.
    pub fn holds_time(&mut self, time: usize) {
        self.time = time;
    }

    /// The time point whose blocks are staged, if any.
    pub fn staged_time(&self) -> Option<usize> {
        self.staged.as_ref().map(|s| s.time)
    }

    /// Classifications taken from the cache instead of being computed.
    pub fn classification_hits(&self) -> u64 {
        self.class_cache.hits
    }

    /// The grid and decimation a time point's analysis is made for (`VolumeSource::analysis`),
    /// so that a thread of the caller's can make it while a frame is drawn; `None` for 2^{2N}
    /// tiles, which are analysed from the whole volume as they are made.
    pub fn analysis_grid(&self) -> Option<(BlockGrid, bool)> {
        if self.tiles.is_some() {
            return None;
        }
        let units = self.layout.draw.config.units;
        Some((
            self.plan.grid.clone(),
            units.log2().is_some() && units.decimate(),
        ))
    }

    /// `analysis` at `time` classified under `view`: from the cache where this time point was
    /// classified under the same TF, range, crop box, channels and configuration.
    pub(super) fn classify_at(
        &mut self,
        time: usize,
        analysis: &Analysis,
        view: &View,
    ) -> Classification {
        let key = (
            time,
            format!(
                "{:?}",
                (
                    &self.layout.draw.config,
                    &self.plan.grid,
                    &view.tf,
                    view.range,
                    view.clip_box,
                    &view.channels
                )
            ),
        );
        if let Some(classes) = self.class_cache.get(&key) {
            return classes;
        }
        let classes = self.layout.classify(&self.plan.grid, analysis, view);
        self.class_cache.put(key, &classes);
        classes
    }

    /// Shows time point `time` of a series, read as `volume` and analysed as `analysis` (for
    /// `analysis_grid`): the staged blocks if it was staged (nothing is uploaded), else a plan
    /// under `share` of the budget made resident in place of the shown blocks, which are freed
    /// first. The LUT, the view and everything else stay.
    pub fn show_time(
        &mut self,
        time: usize,
        volume: &dyn VolumeSource,
        analysis: Analysis,
        view: &View,
        share: TimeShare,
    ) -> Result<TimeShown, Error> {
        if self.tiles.is_some() {
            return Err(Error::Scene(
                "2^{2N} tiles (--blocking 2n) are made from one whole volume: a time series plays in 2^{3N} blocks".into(),
            ));
        }
        if let Some(staged) = self.staged.take_if(|s| s.time == time) {
            // The shown blocks go to the deletion queue before the ring is remade.
            self.blocks = staged.blocks;
            self.plan = staged.plan;
            self.analysis = staged.analysis;
            self.classes = staged.classes;
            self.planned = None;
            self.time = time;
            self.resize_vertices(view)?;
            self.make_block_sets()?;
            return Ok(TimeShown {
                time,
                staged: true,
                uploaded: 0,
            });
        }
        self.staged = None;
        let classes = self.classify_at(time, &analysis, view);
        let plan = match share {
            TimeShare::Half => {
                match self.plan_time(&analysis, &classes, view, self.half_budget()) {
                    Ok(plan) => plan,
                    Err(Error::BudgetTooSmall { .. }) => {
                        self.plan_time(&analysis, &classes, view, self.gpu.memory_stats().budget)?
                    }
                    Err(e) => return Err(e),
                }
            }
            TimeShare::Whole => {
                self.plan_time(&analysis, &classes, view, self.gpu.memory_stats().budget)?
            }
        };
        // Every texel changes: the shown blocks go before the new ones are made.
        self.blocks.clear();
        self.plan = plan;
        self.analysis = analysis;
        self.classes = classes;
        self.planned = None;
        self.time = time;
        self.resize_vertices(view)?;
        let uploaded = self.make_resident(volume)?;
        Ok(TimeShown {
            time,
            staged: false,
            uploaded,
        })
    }

    /// Uploads time point `time` beside the shown one, planned under what the budget leaves
    /// (at most half of what the fixed images leave, so that two time points alternate), for
    /// `show_time` to show without an upload. Returns false, staging nothing, where what is
    /// left cannot hold its coarsest plan or the renderer draws 2^{2N} tiles.
    pub fn stage_time(
        &mut self,
        time: usize,
        volume: &dyn VolumeSource,
        analysis: Analysis,
        view: &View,
    ) -> Result<bool, Error> {
        // The single pass's atlas holds one time point: the next is made resident when shown.
        if self.tiles.is_some() || self.single.is_some() {
            return Ok(false);
        }
        if self.staged_time() == Some(time) {
            return Ok(true);
        }
        self.staged = None;
        let classes = self.classify_at(time, &analysis, view);
        let stats = self.gpu.memory_stats();
        // Upload staging is transient and counted in the fixed costs: it is kept free.
        let transient = self
            .plan
            .fixed
            .items
            .iter()
            .filter(|(name, _)| name.starts_with("staging"))
            .map(|(_, b)| b)
            .sum::<u64>();
        let left = stats.budget.saturating_sub(stats.held + transient);
        let half = self
            .half_budget()
            .saturating_sub(self.plan.fixed.total() + held_by_controls(&self.gpu));
        let room = left.min(half);
        // The plan counts the fixed images and the controls again: they are added back.
        let counted = self.plan.fixed.total() + held_by_controls(&self.gpu);
        let mut plan = match self.plan_time(&analysis, &classes, view, room + counted) {
            Ok(plan) => plan,
            Err(Error::BudgetTooSmall { .. }) => return Ok(false),
            Err(e) => return Err(e),
        };
        // Its fixed costs may count less than the shown plan's (a smaller vertex ring): its
        // blocks still get no more than the room.
        if plan.block_bytes > room {
            let over = plan.block_bytes - room;
            plan = match self.plan_time(&analysis, &classes, view, room + counted - over) {
                Ok(plan) if plan.block_bytes <= room => plan,
                Ok(_) | Err(Error::BudgetTooSmall { .. }) => return Ok(false),
                Err(e) => return Err(e),
            };
        }
        let mut none = Vec::new();
        let wanted = retain_planned(&mut none, &plan, self.wanted_images());
        let mut blocks = Vec::with_capacity(wanted.len());
        for (id, level, signature) in wanted {
            blocks.push(self.create_block(id, level, signature)?);
        }
        let uploads: Vec<(&ResidentBlock, usize)> = blocks.iter().map(|b| (b, 0)).collect();
        self.uploaded_bytes += upload_blocks(
            &self.gpu,
            &mut self.frame,
            (&uploads, super::upload::UploadInto::BlockImages),
            volume,
            &plan,
            &self.layout,
        )?;
        self.staged = Some(StagedTime {
            time,
            plan,
            analysis,
            classes,
            blocks,
        });
        Ok(true)
    }

    /// Paused: the shown time point re-planned under the whole budget (only the blocks whose
    /// level changes are uploaded), the staged one freed first. Returns the blocks uploaded.
    pub fn settle_time(&mut self, volume: &dyn VolumeSource, view: &View) -> Result<usize, Error> {
        self.staged = None;
        self.set_transfer_function(volume, view)
    }

    /// The budget the shown time point plans under while a series plays: the fixed images,
    /// the controls and half of what they leave.
    fn half_budget(&self) -> u64 {
        let budget = self.gpu.memory_stats().budget;
        let counted = self.plan.fixed.total() + held_by_controls(&self.gpu);
        counted + budget.saturating_sub(counted) / 2
    }

    fn plan_time(
        &mut self,
        analysis: &Analysis,
        classes: &Classification,
        view: &View,
        budget: u64,
    ) -> Result<Plan, Error> {
        let images = self.fixed_images();
        let request = PlanRequest {
            gpu: &self.gpu,
            layout: &self.layout,
            analysis,
            empty: &classes.empty,
            view,
            images: &images,
        };
        request.plan(self.plan.grid.clone(), &mut self.image_costs, budget)
    }
}
