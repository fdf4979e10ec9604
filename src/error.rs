//! The one error type at the top of the crate; each layer's own errors convert into it.

use crate::config::InvalidConfig;
use crate::output::OutputError;
use crate::peers::PeerError;
use crate::units::format_bytes;
use crate::vk::GpuError;
use crate::volume::VolumeError;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Volume(#[from] VolumeError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error("{0}")]
    Scene(String),
    #[error("budget {} is below the minimum {} ({minimum} bytes) this scene needs: {detail}", format_bytes(*budget), format_bytes(*minimum))]
    BudgetTooSmall {
        budget: u64,
        minimum: u64,
        detail: String,
    },
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    Config(#[from] InvalidConfig),
    #[error(transparent)]
    Peer(#[from] PeerError),
    /// A command line that cannot run, found after parsing (a flag for another kind of file, a
    /// flag that needs another): the shell's 2, as clap's own usage errors.
    #[error("{0}")]
    Usage(String),
    /// Stopped by Ctrl-C (or SIGTERM, SIGHUP) after cleaning up: the shell's 130.
    #[error("{0}")]
    Interrupted(String),
}
