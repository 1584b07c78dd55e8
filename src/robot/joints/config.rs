//! The joint memory's settings: the `[joints]` table of the daemon's config file
//! (`config/nao-camcal.toml`), every key with a default. The daemon's config holds one and
//! checks its values (`daemon/config/validate.rs`); [`super::open`] takes it.

use serde::Deserialize;
use std::path::PathBuf;

/// LoLA's socket on NAO OS 2.8.
pub const DEFAULT_LOLA_SOCKET: &str = "/tmp/robocup";

/// Which shared-memory layout joints are read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum JointBackendKind {
    /// Our own layout (`docs/shm-abi.md`, `include/nao_camcal_shm.h`).
    #[default]
    NaoCamcal,
    /// B-Human's libbhuman `/bhuman_mem` (LBHData).
    BhumanLbh,
    /// Nao Devils' `/ndevils_mem` (NDData).
    Naodevils,
    /// LoLA itself (`lola_socket`), with the team framework stopped: nao-camcal is LoLA's
    /// client and moves the head through the poses itself (`robot::lola`).
    Lola,
}

/// `[joints]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointsConfig {
    /// `"nao-camcal"`, `"bhuman-lbh"`, `"naodevils"` or `"lola"`.
    pub source: JointBackendKind,
    /// Shared-memory object name; default the backend's own (`/nao_camcal`, `/bhuman_mem`,
    /// `/ndevils_mem`).
    pub shm_name: Option<String>,
    /// A sample older than this is stale and refused (ms).
    pub max_age_ms: u64,
    /// LoLA's socket, for `source = "lola"`.
    pub lola_socket: PathBuf,
}

impl Default for JointsConfig {
    fn default() -> Self {
        Self {
            source: JointBackendKind::NaoCamcal,
            shm_name: None,
            max_age_ms: 100,
            lola_socket: PathBuf::from(DEFAULT_LOLA_SOCKET),
        }
    }
}
