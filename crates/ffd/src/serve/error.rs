//! Why the daemon does not start, or stops on its own.

use std::path::PathBuf;

use crate::record::RecordError;

/// What `ffd serve` reports when it cannot start or run (each message names the file, key,
/// service or thread).
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// A file it needs (the configuration, the hand) cannot be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The configuration is refused; the message names the key.
    #[error("{0}")]
    Config(String),
    /// `[planner] database` is refused.
    #[error("planner.database: {0}")]
    Database(#[from] crate::grasp_db::DatabaseError),
    /// The hand model is refused.
    #[error("hand: {0}")]
    Hand(#[from] ffkin::ModelError),
    /// The controller refuses its configuration.
    #[error("controller: {0}")]
    Controller(#[from] ffctl::ConfigError),
    /// A shared-memory service or port cannot be opened.
    #[error(transparent)]
    Ipc(#[from] ffipc::IpcError),
    /// The bus failed while the loop ran.
    #[error("bus: {0}")]
    Bus(ffipc::IpcError),
    /// The recording cannot be created or written.
    #[error(transparent)]
    Recording(#[from] RecordError),
    /// The live view's address cannot be bound (taken, not this host's).
    #[error("foxglove.listen = {addr:?}: cannot listen: {source}")]
    Listen {
        /// The address.
        addr: String,
        /// Why.
        source: std::io::Error,
    },
    /// A thread cannot be started.
    #[error("the {name} thread cannot start: {source}")]
    Spawn {
        /// Its name.
        name: &'static str,
        /// Why.
        source: std::io::Error,
    },
    /// A thread panicked.
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
}
