//! Removal of the iceoryx2 resources (shared memory, files) that crashed
//! processes left behind.

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeCleanupFailure, NodeState};
use iceoryx2::prelude::{CallbackProgression, ipc};

use crate::error::CleanupError;

/// What [`remove_stale_resources`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StaleCleanup {
    /// Dead nodes whose resources this call removed.
    pub removed: usize,
    /// Dead nodes whose resources could not be removed (another user's, or
    /// of another iceoryx2 version).
    pub failed: usize,
    /// Why the first of those failed.
    pub first_failure: Option<NodeCleanupFailure>,
}

/// Removes the resources of every dead iceoryx2 node in the global
/// configuration (a daemon or a tool that was killed): its ports leave the
/// services, so that a new daemon can become publisher and server again.
/// The daemon calls it at start-up.
///
/// Nodes that another process is cleaning up at the same time, or already
/// has, are not counted.
///
/// # Errors
/// The nodes could not be listed.
pub fn remove_stale_resources() -> Result<StaleCleanup, CleanupError> {
    remove_stale_resources_with_config(crate::ports::global_config())
}

/// As [`remove_stale_resources`], in the given iceoryx2 configuration.
///
/// # Errors
/// As [`remove_stale_resources`].
pub fn remove_stale_resources_with_config(config: &Config) -> Result<StaleCleanup, CleanupError> {
    let mut report = StaleCleanup::default();
    Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => report.removed += 1,
                Err(
                    NodeCleanupFailure::ResourcesAlreadyCleanedUp
                    | NodeCleanupFailure::AnotherInstanceIsCleaningUpTheNode,
                ) => {}
                Err(e) => {
                    report.failed += 1;
                    report.first_failure.get_or_insert(e);
                }
            }
        }
        CallbackProgression::Continue
    })?;
    Ok(report)
}
