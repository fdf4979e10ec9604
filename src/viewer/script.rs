//! The script's pacing: what a scripted session waits for (a presented frame of a size, a file)
//! and the step that runs its actions between frames.

use super::actions::{self, Awaited};
use super::app::{App, Flow};
use crate::error::Error;

impl App {
    /// Whether what the script waits for has happened; an error once it has not for
    /// `EVENT_TIMEOUT`.
    pub(super) fn awaited_arrived(&mut self) -> Result<bool, Error> {
        let Some((awaited, since)) = &self.awaiting else {
            return Ok(true);
        };
        let arrived = match awaited {
            Awaited::Size(w, h) => self.presented_size == Some((*w, *h)),
            Awaited::File(path) => path.exists(),
            Awaited::Streamed => !self.streaming(),
        };
        if arrived {
            self.awaiting = None;
            return Ok(true);
        }
        if since.elapsed() > actions::EVENT_TIMEOUT && !matches!(awaited, Awaited::Streamed) {
            return Err(Error::Scene(format!(
                "script: waited {} s for {awaited}, which never came (the last frame was {:?})",
                actions::EVENT_TIMEOUT.as_secs(),
                self.presented_size
            )));
        }
        Ok(false)
    }

    /// Runs script actions until one needs frames or an event to pass; returns false to quit.
    pub(super) fn step_script(&mut self) -> Result<bool, Error> {
        if !self.awaited_arrived()? {
            return Ok(true);
        }
        if let Some((left, dx, dy)) = self.scripted_drag {
            self.orbit(dx, dy);
            self.scripted_drag = (left > 1).then_some((left - 1, dx, dy));
            return Ok(true);
        }
        if self.waiting > 0 {
            self.waiting -= 1;
            return Ok(true);
        }
        while let Some(action) = self.script.pop_front() {
            match self.apply(action)? {
                Flow::Go => {}
                Flow::Frames => return Ok(true),
                Flow::Quit => return Ok(false),
            }
        }
        Ok(true)
    }
}
