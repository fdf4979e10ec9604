//! A streamed store in the viewer: the renderer starts from every block's coarsest level and
//! each frame raises the most visible blocks towards the plan within a per-frame byte allowance,
//! so the window stays live while data arrives; a line per step and the title say how far it is.
//! A script's `wait-streamed` waits for the plan, so that it sees what `render` draws.

use crate::error::Error;
use crate::render::SliceRenderer;

/// Texel bytes the viewer raises per frame while a store streams.
const FRAME_ALLOWANCE: u64 = 16 << 20;

impl super::App {
    /// One refinement step before the frame is drawn; the title's note says the progress.
    pub(super) fn stream_step(&mut self) -> Result<(), Error> {
        let Some(renderer) = self.running.as_mut().and_then(|r| r.renderer.as_mut()) else {
            return Ok(());
        };
        if !renderer.refining() {
            return Ok(());
        }
        let started = std::time::Instant::now();
        let step =
            SliceRenderer::refine(renderer, &*self.config.volume, &self.view, FRAME_ALLOWANCE)?;
        let done = step.planned - step.remaining;
        let line = format!(
            "streaming: {done} of {} blocks at their planned level ({} raised in {:.0} ms)",
            step.planned,
            step.raised,
            started.elapsed().as_secs_f64() * 1e3
        );
        println!("viewer: {line}");
        self.notice = (step.remaining > 0).then_some(line);
        Ok(())
    }

    /// Whether the renderer is still raising blocks (a script's next action waits).
    pub(super) fn streaming(&self) -> bool {
        self.running
            .as_ref()
            .and_then(|r| r.renderer.as_ref())
            .is_some_and(SliceRenderer::refining)
    }
}
