//! The frames in flight: how many may be (the oldest waited for before a new one begins), and
//! each one's figures completed from its submissions' queries once the timeline says they are
//! done.

use super::renderer::InFlight;
use super::{FrameStats, SliceRenderer};
use crate::error::Error;

impl SliceRenderer {
    /// Waits until at most `keep` frames are in flight and returns the figures of every frame
    /// seen complete, oldest first.
    pub(super) fn finished_frames(&mut self, keep: usize) -> Result<Vec<FrameStats>, Error> {
        let mut done = Vec::new();
        while let Some(oldest) = self.in_flight.front() {
            let last = oldest.submissions.last().copied().unwrap_or(0);
            let complete = self.gpu.completed()? >= last;
            if !complete && self.in_flight.len() <= keep {
                break;
            }
            if !complete {
                self.gpu.wait_for(last)?;
            }
            let frame = self.in_flight.pop_front().expect("checked");
            done.push(self.complete(frame)?);
        }
        Ok(done)
    }

    /// Waits for every frame in flight; their figures, oldest first.
    pub fn finish(&mut self) -> Result<Vec<FrameStats>, Error> {
        self.finished_frames(0)
    }

    /// A frame's figures once its submissions are complete: their device time and counts
    /// summed, and the wall time until it was seen complete.
    fn complete(&mut self, frame: InFlight) -> Result<FrameStats, Error> {
        let mut timing = crate::vk::FrameTiming::default();
        for &value in &frame.submissions {
            if let Some(t) = self.frame.timing(value)? {
                timing = timing.plus(t);
            }
        }
        Ok(FrameStats {
            gpu_ms: timing.gpu_ms,
            fragments: timing.fragments,
            fragments_shaded: timing.samples_passed,
            wall_ms: frame.started.elapsed().as_secs_f64() * 1e3,
            ..frame.stats
        })
    }
}
