//! The windowed viewer: a winit 0.30 event loop, a swapchain, mouse and key controls, and a
//! script mode that drives it without a person (both through `actions::Action`). It draws with
//! the same `SliceRenderer` as the headless path and only presents its target; a change of
//! mode, shading, drawing or size rebuilds the renderer keeping its blocks, and a budget change
//! re-plans it. It has no rendering logic of its own.

mod actions;
mod app;
mod controls;
mod edits;
mod handles;
mod panel;
mod playback;
mod script;
mod series;
mod shown;
pub mod stream;
mod survive;
mod ui;
mod view_area;

pub use actions::{
    parse_script, script_help, Action, BudgetChange, Switch, CONTROLS, SCRIPT_COMMANDS,
};
pub use app::{run, Summary, ViewerConfig};
pub use series::{OpenTime, TimeSeries};
