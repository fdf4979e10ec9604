//! A streamed store in the viewer: the renderer starts from every block's coarsest level and
//! each frame raises the most visible blocks towards the plan within a byte allowance that
//! adapts so that a step takes about 100 ms, so the window stays live while data arrives; a
//! line per step and the title say how far it is.
//! A script's `wait-streamed` waits for the plan, so that it sees what `render` draws.

use crate::error::Error;
use crate::render::SliceRenderer;
use crate::scene::View;
use crate::source::VolumeSource;

/// Texel bytes the first streaming step raises; later steps scale it so that a step takes
/// about `STEP_MS`, between `MIN_ALLOWANCE` and `MAX_ALLOWANCE`. The floor is the first step:
/// on lavapipe a step's time is mostly fixed (the frame drawn beside it shares the cores), and
/// smaller steps only make streaming take longer.
const FIRST_ALLOWANCE: u64 = 4 << 20;
const MIN_ALLOWANCE: u64 = FIRST_ALLOWANCE;
const MAX_ALLOWANCE: u64 = 64 << 20;
/// What a streaming step may add to a frame: the window stays live while blocks arrive.
const STEP_MS: f64 = 100.0;

/// The most often a step that waits on the store prints its line.
const WAITING_LINE_EVERY: std::time::Duration = std::time::Duration::from_secs(1);

/// The byte allowance of the next streaming step.
pub(super) struct Streaming {
    allowance: u64,
    /// When a step that raised nothing last printed its line.
    said_waiting: Option<std::time::Instant>,
}

impl Streaming {
    pub(super) fn new() -> Streaming {
        Streaming {
            allowance: FIRST_ALLOWANCE,
            said_waiting: None,
        }
    }

    /// One refinement step of `renderer` before its frame is drawn, if it is still raising
    /// blocks: then the note for the title (`None` once the plan is reached).
    pub(super) fn step(
        &mut self,
        renderer: &mut SliceRenderer,
        volume: &dyn VolumeSource,
        view: &View,
    ) -> Result<Option<Option<String>>, Error> {
        if !renderer.refining() {
            return Ok(None);
        }
        let started = std::time::Instant::now();
        let allowance = self.allowance;
        // Only blocks whose voxels have come: the frame never waits on the store.
        let step = renderer.refine_ready(volume, view, allowance)?;
        let ms = started.elapsed().as_secs_f64() * 1e3;
        if step.raised > 0 {
            let scale = (STEP_MS / ms.max(1.0)).clamp(0.5, 2.0);
            self.allowance =
                ((allowance as f64 * scale) as u64).clamp(MIN_ALLOWANCE, MAX_ALLOWANCE);
        }
        let done = step.planned - step.remaining;
        let mut line = format!(
            "streaming: {done} of {} blocks at their planned level ({} raised in {ms:.0} ms)",
            step.planned, step.raised,
        );
        if step.waiting > 0 {
            let what = volume
                .waiting_for()
                .unwrap_or_else(|| "reading them ahead".into());
            line += &format!("; waiting for {} blocks' voxels: {what}", step.waiting);
        }
        let quiet = step.raised == 0
            && self
                .said_waiting
                .is_some_and(|t| t.elapsed() < WAITING_LINE_EVERY);
        if !quiet {
            println!("viewer: {line}");
            if step.raised == 0 {
                self.said_waiting = Some(std::time::Instant::now());
            }
        }
        Ok(Some((step.remaining > 0).then_some(line)))
    }
}

/// What the frames drawn while a store streamed took (each one's step and frame together), or
/// `None` when nothing streamed.
pub fn streaming_line(ms: &[f64]) -> Option<String> {
    if ms.is_empty() {
        return None;
    }
    let mut sorted = ms.to_vec();
    sorted.sort_by(f64::total_cmp);
    let at = |q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize];
    Some(format!(
        "{} frames while streaming: median {:.1} ms, 90th percentile {:.1} ms, longest {:.1} ms (each its streaming step and its frame)",
        sorted.len(),
        at(0.5),
        at(0.9),
        at(1.0)
    ))
}
