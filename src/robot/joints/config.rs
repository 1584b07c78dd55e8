//! The joint memory's settings: the `[joints]` table of the daemon's config file
//! (`config/nao-camcal.toml`), every key with a default. The daemon's config holds one and
//! checks its values (`daemon/config/validate.rs`); [`super::open`] takes it.

use serde::Deserialize;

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
}

/// `[joints]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointsConfig {
    /// `"nao-camcal"`, `"bhuman-lbh"` or `"naodevils"`.
    pub source: JointBackendKind,
    /// Shared-memory object name; default the backend's own (`/nao_camcal`, `/bhuman_mem`,
    /// `/ndevils_mem`).
    pub shm_name: Option<String>,
    /// A sample older than this is stale and refused (ms).
    pub max_age_ms: u64,
}

impl Default for JointsConfig {
    fn default() -> Self {
        Self {
            source: JointBackendKind::NaoCamcal,
            shm_name: None,
            max_age_ms: 100,
        }
    }
}
