//! Live changes that fail do not end the viewer: a budget below the scene's minimum, a TF, mode
//! or shading without room, a window size beyond the device's limits. The viewer says why (on
//! stderr and in the title), goes back to the state before the change and keeps drawing.

use super::app::App;
use crate::error::Error;

impl App {
    /// Runs `change`; if it fails, reports `what` was refused and why, restores the view, the
    /// configuration and the budget from before it, and makes the renderer again for them if
    /// the change may have left it half re-planned. Only a failure to recover is returned.
    pub(super) fn survive(
        &mut self,
        what: &str,
        change: impl FnOnce(&mut App) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let (options, view, home) = (self.options, self.view.clone(), self.home.clone());
        let (outlines, tf_index) = (self.outlines, self.tf_index);
        let budget = self.running.as_ref().map(|r| r.gpu.memory_stats().budget);
        let error = match change(self) {
            Ok(()) => return Ok(()),
            Err(error) => error,
        };
        let text = format!("{what} refused: {error}");
        eprintln!("viewer: {text}; going on as before");
        self.notice = Some(text);
        (self.options, self.view, self.home) = (options, view, home);
        (self.outlines, self.tf_index) = (outlines, tf_index);
        // A budget too small is refused by `set_budget` before anything changes; anything else
        // (a rebuild that failed took the renderer with it) may have freed or half re-planned
        // the renderer, so it is made again for the state before.
        let renderer_kept = self.running.as_ref().is_some_and(|r| r.renderer.is_some());
        if matches!(error, Error::BudgetTooSmall { .. }) && renderer_kept {
            return Ok(());
        }
        if let Some(running) = self.running.as_mut() {
            running.renderer = None;
            if let Some(budget) = budget {
                running.gpu.set_budget(budget);
            }
        }
        self.rebuild("recovery")
    }
}
