//! Playing a time series in the viewer: the step keys, the slider and a script's `time`, play
//! and pause at a rate, and the next time point staged on the device once it is read (where its
//! budget holds two, `render::series`); each step timed from being asked for to its first frame
//! presented.

use super::actions::{Switch, TimeChange};
use super::app::App;
use crate::error::Error;
use crate::render::{SliceRenderer, TimeShare};
use std::time::{Duration, Instant};

impl App {
    fn renderer_mut(&mut self) -> Option<&mut SliceRenderer> {
        self.running.as_mut().and_then(|r| r.renderer.as_mut())
    }

    /// Before a frame: collects what was read ahead and stages it on the device, and while
    /// playing, steps once the rate says so and the next time point is at hand.
    pub(super) fn play_step(&mut self) -> Result<(), Error> {
        let Some(playback) = self.playback.as_mut() else {
            return Ok(());
        };
        playback.collect()?;
        let prefetch = playback.series.prefetch;
        let (playing, shown_at, fps) = (playback.playing, playback.shown_at, playback.series.fps);
        let ready_time = playback
            .ready
            .as_ref()
            .map(|l| l.time)
            .filter(|&t| playback.offered != Some(t));
        if let (Some(time), true) = (ready_time, prefetch) {
            let playback = self.playback.as_mut().expect("checked");
            playback.offered = Some(time);
            let loaded = playback.ready.as_ref().expect("checked");
            let renderer = self.running.as_mut().and_then(|r| r.renderer.as_mut());
            if let Some(renderer) = renderer.filter(|r| r.staged_time() != Some(time)) {
                let analysis = loaded.analysis.clone();
                renderer.stage_time(time, &*loaded.volume, analysis, &self.view)?;
            }
        }
        let due = shown_at.is_none_or(|at| at.elapsed() >= Duration::from_secs_f64(1.0 / fps));
        if !playing || !due {
            return Ok(());
        }
        let playback = self.playback.as_ref().expect("checked");
        let next = playback.after(self.time());
        // Playing waits for a read-ahead to come rather than hold a frame.
        let coming = playback.reading.as_ref().is_some_and(|(t, _)| *t == next);
        if coming {
            return Ok(());
        }
        self.show_time(next)
    }

    /// The time point shown.
    pub(super) fn time(&self) -> usize {
        self.playback.as_ref().map_or(0, |p| p.shown)
    }

    /// A step, the slider, or a script's `time`: shows the time point it names.
    pub(super) fn change_time(&mut self, change: TimeChange) -> Result<(), Error> {
        let Some(playback) = self.playback.as_ref() else {
            self.notice = Some("not a time series: there is no time point to step to".into());
            return Ok(());
        };
        let count = playback.series.count;
        let now = self.time();
        let time = match change {
            TimeChange::To(t) if t < count => t,
            TimeChange::To(t) => {
                self.notice = Some(format!(
                    "time point {t}: the series holds {count} (0..={})",
                    count - 1
                ));
                return Ok(());
            }
            TimeChange::Next => (now + 1) % count,
            TimeChange::Previous => (now + count - 1) % count,
        };
        self.show_time(time)
    }

    /// Plays or pauses; pausing re-plans the shown time point under the whole budget.
    pub(super) fn set_playing(&mut self, switch: Switch) -> Result<(), Error> {
        let Some(playback) = self.playback.as_mut() else {
            self.notice = Some("not a time series: there is nothing to play".into());
            return Ok(());
        };
        let was = playback.playing;
        playback.playing = switch.apply(was);
        let (playing, prefetch) = (playback.playing, playback.series.prefetch);
        if was && !playing && prefetch {
            let view = self.view.clone();
            let volume = &*self.config.volume;
            if let Some(r) = self.running.as_mut().and_then(|r| r.renderer.as_mut()) {
                r.settle_time(volume, &view)?;
            }
        }
        Ok(())
    }

    /// Frames a second while playing.
    pub(super) fn set_fps(&mut self, fps: f64) {
        if let Some(playback) = self.playback.as_mut() {
            playback.series.fps = fps.clamp(0.1, 240.0);
        }
    }

    /// Shows time point `time` and starts reading the one after it.
    fn show_time(&mut self, time: usize) -> Result<(), Error> {
        let view = self.view.clone();
        let Some(grid) = self.renderer_mut().and_then(|r| r.analysis_grid()) else {
            self.notice =
                Some("2^{2N} tiles draw one volume: a time series plays in 2^{3N} blocks".into());
            return Ok(());
        };
        let playback = self.playback.as_mut().expect("a series");
        let asked = Instant::now();
        let loaded = playback.take(time, &grid)?;
        let share = match playback.playing && playback.series.prefetch {
            true => TimeShare::Half,
            false => TimeShare::Whole,
        };
        let renderer = self
            .running
            .as_mut()
            .and_then(|r| r.renderer.as_mut())
            .expect("checked");
        let shown = renderer.show_time(time, &*loaded.volume, loaded.analysis, &view, share)?;
        self.config.volume = loaded.volume;
        let playback = self.playback.as_mut().expect("a series");
        playback.asked = Some((asked, shown.staged));
        playback.shown = time;
        playback.shown_at = Some(Instant::now());
        let next = playback.after(time);
        playback.read_ahead(next, Some(grid));
        Ok(())
    }

    /// After a frame is presented: the step it shows, timed from when it was asked for.
    pub(super) fn step_presented(&mut self, interval_ms: Option<f64>) {
        let Some(playback) = self.playback.as_mut() else {
            return;
        };
        if let (true, Some(ms)) = (playback.playing, interval_ms) {
            playback.playing_interval_ms.push(ms);
        }
        if let Some((asked, staged)) = playback.asked.take() {
            let ms = asked.elapsed().as_secs_f64() * 1e3;
            match staged {
                true => playback.staged_ms.push(ms),
                false => playback.unstaged_ms.push(ms),
            }
        }
    }

    /// A renderer made anew (at the start, or after a failed change) holds the shown time
    /// point; at the start, the next one is read ahead.
    pub(super) fn start_series(&mut self) {
        let Some(playback) = self.playback.as_mut() else {
            return;
        };
        let Some(renderer) = self.running.as_mut().and_then(|r| r.renderer.as_mut()) else {
            return;
        };
        renderer.holds_time(playback.shown);
        if playback.shown_at.is_none() {
            let grid = renderer.analysis_grid();
            let next = playback.after(playback.shown);
            playback.read_ahead(next, grid);
        }
    }
}
