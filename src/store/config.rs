//! Where and how the daemon writes offsets: the `[output]` table of the daemon's config file
//! (`config/nao-camcal.toml`), every key with a default. The daemon's config holds one and
//! checks its values (`daemon/config/validate.rs`); [`super::write_calibration`] takes it.

use serde::Deserialize;
use std::path::PathBuf;

/// Offsets file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OutputFormat {
    /// Our TOML (`store/offsets_toml.rs`, docs/conventions.md#units).
    #[default]
    Toml,
    /// B-Human's `cameraCalibration.cfg` (`store/bhuman.rs`).
    Bhuman,
    /// HULKs' per-head parameters `head.<head id>.json` (`store/hulks.rs`).
    Hulks,
    /// NaoTH's `CameraMatrixOffset.cfg` (`store/naoth.rs`).
    Naoth,
}

impl OutputFormat {
    /// The name in the config file and the history.
    pub fn name(self) -> &'static str {
        match self {
            OutputFormat::Toml => "toml",
            OutputFormat::Bhuman => "bhuman",
            OutputFormat::Hulks => "hulks",
            OutputFormat::Naoth => "naoth",
        }
    }
}

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// The offsets file.
    pub path: PathBuf,
    /// `"toml"`, `"bhuman"`, `"hulks"` or `"naoth"`.
    pub format: OutputFormat,
    /// Keep the previous file as `<path>.bak`.
    pub backup: bool,
    /// Append-only history, one line per calibration; default `<path>.history`.
    pub history: Option<PathBuf>,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            path: PathBuf::from("/home/nao/.config/nao-camcal/offsets.toml"),
            format: OutputFormat::Toml,
            backup: true,
            history: None,
        }
    }
}
