//! Our offsets file, in the units of docs/conventions.md:
//! ```toml
//! calibrated_at = "2025-07-14T09:30:12Z"   # RFC 3339, UTC
//! source = "samples/penalty-area/scene.toml"
//! head_id = "..."  # only when known (the daemon reads them from the joint memory)
//! body_id = "..."
//! [offsets]        # T_world_camera_true = T_world_camera_nominal · T_offset
//! yaw_deg = 0.9
//! pitch_deg = -1.2
//! roll_deg = 0.3
//! translation_mm = [0.0, 0.0, 0.0]
//! [sigma]          # 1σ of each value above, same keys
//! yaw_deg = 0.02
//! pitch_deg = 0.01
//! roll_deg = 0.02
//! translation_mm = [0.0, 0.0, 0.0]
//! [quality]
//! reprojection_rms_px = 0.31
//! points = 48
//! views_used = 1
//! [placement]      # only with [fit] placement = "free"
//! correction_mm = [12.0, -3.0]
//! sigma_mm = [2.0, 2.0]
//! heading_deg = 4.2          # the robot's heading correction, turned left positive
//! sigma_heading_deg = 0.3
//! [body]           # only when the body correction was fitted
//! roll_deg = 0.2
//! pitch_deg = -0.4
//! sigma_roll_deg = 0.05
//! sigma_pitch_deg = 0.05
//! ```

use super::{rfc3339_utc, CalibrationRecord, StoreError};
use crate::calibration::BodyCorrection;
use crate::calibration::Calibration;
use crate::report::{OffsetJson, QualityJson};
use serde::Serialize;
use std::path::Path;
use std::time::SystemTime;

/// The offsets file's content.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OffsetsFile {
    /// When it was measured (RFC 3339, UTC).
    pub calibrated_at: String,
    /// What it was measured from: a scene file, or the daemon's camera.
    pub source: String,
    /// The robot's head id, when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub head_id: Option<String>,
    /// The robot's body id, when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body_id: Option<String>,
    /// The offset.
    pub offsets: OffsetJson,
    /// 1σ of each offset value.
    pub sigma: OffsetJson,
    /// Fit quality.
    pub quality: QualityJson,
    /// Placement correction, with placement free.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementRecord>,
    /// Body roll and pitch correction, when it was fitted.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body: Option<BodyCorrection>,
}

/// The fitted shift of the robot on the ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlacementRecord {
    /// (dx, dy) in the world (mm).
    pub correction_mm: [f64; 2],
    /// Their 1σ (mm).
    pub sigma_mm: [f64; 2],
    /// Heading correction about the vertical through the nominal ground point (deg).
    pub heading_deg: f64,
    /// Its 1σ (deg).
    pub sigma_heading_deg: f64,
}

impl PlacementRecord {
    /// The placement correction of a calibration, if it fitted one.
    pub fn of(calibration: &Calibration) -> Option<Self> {
        calibration.placement_mm.map(|correction_mm| Self {
            correction_mm,
            sigma_mm: calibration.placement_sigma_mm.unwrap_or([0.0; 2]),
            heading_deg: calibration.placement_heading_deg.unwrap_or(0.0),
            sigma_heading_deg: calibration.placement_heading_sigma_deg.unwrap_or(0.0),
        })
    }
}

impl OffsetsFile {
    /// The record of a calibration measured from `source` at `at`.
    pub fn new(calibration: &Calibration, source: &Path, at: SystemTime) -> Self {
        Self {
            calibrated_at: rfc3339_utc(at),
            source: source.display().to_string(),
            head_id: None,
            body_id: None,
            offsets: OffsetJson::of_offset(&calibration.offset),
            sigma: OffsetJson::of_sigma(&calibration.sigma),
            quality: QualityJson::of(&calibration.quality),
            placement: PlacementRecord::of(calibration),
            body: calibration.body,
        }
    }

    /// The file of a daemon's record.
    pub fn of_record(record: &CalibrationRecord) -> Self {
        Self {
            source: record.source.clone(),
            head_id: record.head_id.clone(),
            body_id: record.body_id.clone(),
            body: record.calibration.body,
            ..Self::new(&record.calibration, Path::new(""), record.at)
        }
    }

    /// The file's text.
    pub fn to_toml(&self) -> Result<String, StoreError> {
        let body = toml::to_string(self).map_err(|e| StoreError::Format(e.to_string()))?;
        Ok(format!(
            "# nao-camcal camera offsets: T_world_camera_true = T_world_camera_nominal · T_offset\n{body}"
        ))
    }
}
