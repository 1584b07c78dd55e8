//! What `calibrate` tells: the JSON of docs/conventions.md#json-output for
//! tools, and a short summary for a person at the field.
//!
//! Keys and their meaning are a contract: `offsets`, `sigma`, `quality`, `views` always;
//! `placement_mm` and `placement_sigma_mm` only with placement free (`placement_heading_deg`
//! and `placement_heading_sigma_deg`, the robot's heading correction, only with heading free),
//! `placement_height_mm` and `placement_height_sigma_mm` only with a stated height
//! uncertainty, `sigma_from_frames` (the offset's 1σ from the frames alone, the placement
//! as stated: what the gate judged) only with any placement uncertainty stated,
//! `body_deg` and
//! `body_sigma_deg` (`roll_deg`, `pitch_deg` of the torso correction) only with body free;
//! `{"error": ...}` on
//! failure. Per view, `failure` is added when a view was left out, and `reprojection_rms_px`
//! is `null` for a view that never got that far.

use crate::calibration::{
    Calibration, CalibrationError, FitOptions, Freedom, OffsetSigma, Quality, ViewReport,
};
use crate::geometry::{Offset, PoseRecord};
use serde::Serialize;
use std::fmt::Write as _;

/// An offset or its 1σ as the JSON writes it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OffsetJson {
    /// Yaw (deg).
    pub yaw_deg: f64,
    /// Pitch (deg).
    pub pitch_deg: f64,
    /// Roll (deg).
    pub roll_deg: f64,
    /// Translation in the nominal camera frame (mm).
    pub translation_mm: [f64; 3],
}

impl OffsetJson {
    /// The record of an offset.
    pub fn of_offset(o: &Offset) -> Self {
        Self {
            yaw_deg: o.yaw_deg,
            pitch_deg: o.pitch_deg,
            roll_deg: o.roll_deg,
            translation_mm: o.translation_mm,
        }
    }

    /// The record of an offset's 1σ.
    pub fn of_sigma(s: &OffsetSigma) -> Self {
        Self {
            yaw_deg: s.yaw_deg,
            pitch_deg: s.pitch_deg,
            roll_deg: s.roll_deg,
            translation_mm: s.translation_mm,
        }
    }
}

/// `quality` in the JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QualityJson {
    /// RMS of the final residuals (px).
    pub reprojection_rms_px: f64,
    /// Edge points in the final fit.
    pub points: usize,
    /// Views that contributed.
    pub views_used: usize,
}

impl QualityJson {
    /// The record of a quality.
    pub fn of(q: &Quality) -> Self {
        Self {
            reprojection_rms_px: q.reprojection_rms_px,
            points: q.points,
            views_used: q.views_used,
        }
    }
}

/// One entry of `views`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewJson {
    /// The image as the scene names it.
    pub image: String,
    /// Whether it contributed.
    pub used: bool,
    /// The nominal `world_from_camera` it used.
    pub nominal_pose: PoseRecord,
    /// Lines matched to the model.
    pub lines: usize,
    /// Edge points in the final fit.
    pub points: usize,
    /// RMS of its residuals (px); `null` if it never got that far.
    pub reprojection_rms_px: Option<f64>,
    /// Why it was left out.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// The kind of failure (`"no_coarse_pose"`, `"disagrees"`, …), beside the message.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure_reason: Option<&'static str>,
}

impl ViewJson {
    /// The record of a view report.
    pub fn of(v: &ViewReport) -> Self {
        Self {
            image: v.name.clone(),
            used: v.used,
            nominal_pose: v.nominal_pose,
            lines: v.lines,
            points: v.points,
            reprojection_rms_px: v.reprojection_rms_px,
            failure: v.failure.as_ref().map(|f| f.message.clone()),
            failure_reason: v.failure.as_ref().map(|f| f.kind.name()),
        }
    }
}

/// The success object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationJson {
    /// The offset.
    pub offsets: OffsetJson,
    /// Its 1σ.
    pub sigma: OffsetJson,
    /// Fit quality.
    pub quality: QualityJson,
    /// One entry per input view, in input order.
    pub views: Vec<ViewJson>,
    /// Ground-plane correction of the robot (mm), with placement free.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement_mm: Option<[f64; 2]>,
    /// Its 1σ (mm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement_sigma_mm: Option<[f64; 2]>,
    /// Heading correction of the robot (deg, positive turns it left), with heading free.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement_heading_deg: Option<f64>,
    /// Its 1σ (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement_heading_sigma_deg: Option<f64>,
    /// Height correction of the robot (mm, positive up), with a stated height uncertainty.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement_height_mm: Option<f64>,
    /// Its 1σ (mm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement_height_sigma_mm: Option<f64>,
    /// The offset's 1σ from the frames alone, the placement taken as stated (what the gate
    /// judged), when a placement uncertainty is stated and `sigma` holds it too.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_from_frames: Option<OffsetJson>,
    /// Torso roll and pitch correction (deg), with body free.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body_deg: Option<BodyJson>,
    /// Its 1σ (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body_sigma_deg: Option<BodyJson>,
}

/// A torso roll and pitch (deg).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BodyJson {
    /// Roll about the torso's x axis.
    pub roll_deg: f64,
    /// Pitch about the torso's y axis (positive leans forward).
    pub pitch_deg: f64,
}

impl CalibrationJson {
    /// The record of an accepted calibration.
    pub fn of(c: &Calibration) -> Self {
        Self {
            offsets: OffsetJson::of_offset(&c.offset),
            sigma: OffsetJson::of_sigma(&c.sigma),
            quality: QualityJson::of(&c.quality),
            views: c.views.iter().map(ViewJson::of).collect(),
            placement_mm: c.placement_mm,
            placement_sigma_mm: c.placement_sigma_mm.or(c.placement_mm.map(|_| [0.0; 2])),
            placement_heading_deg: c.placement_heading_deg,
            placement_heading_sigma_deg: c
                .placement_heading_sigma_deg
                .or(c.placement_heading_deg.map(|_| 0.0)),
            placement_height_mm: c.placement_height_mm.map(|[h, _]| h),
            placement_height_sigma_mm: c.placement_height_mm.map(|[_, s]| s),
            sigma_from_frames: (c.sigma_frames != c.sigma)
                .then(|| OffsetJson::of_sigma(&c.sigma_frames)),
            body_deg: c.body.map(|b| BodyJson {
                roll_deg: b.roll_deg,
                pitch_deg: b.pitch_deg,
            }),
            body_sigma_deg: c.body.map(|b| BodyJson {
                roll_deg: b.sigma_roll_deg,
                pitch_deg: b.sigma_pitch_deg,
            }),
        }
    }
}

/// The failure object: `error` always, `views` when the calibration got far enough to
/// report on them (a gate rejection).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorJson {
    /// The one-line message, as on stderr without the `error: ` prefix.
    pub error: String,
    /// The kind of refusal (`"uncertainty"`, `"rms"`, …), when the calibration refused an
    /// answer: for tools that act on why, without reading the message.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<&'static str>,
    /// Per-view reports, when there are any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub views: Option<Vec<ViewJson>>,
}

impl ErrorJson {
    /// A failure with only a message.
    pub fn message(error: impl Into<String>) -> Self {
        Self {
            error: error.into(),
            reason: None,
            views: None,
        }
    }

    /// A calibration failure, with the per-view reports it carries.
    pub fn of_calibration(message: impl Into<String>, e: &CalibrationError) -> Self {
        let (reason, views) = match e {
            CalibrationError::Gate { reason, views } => (
                Some(reason.kind.name()),
                Some(views.iter().map(ViewJson::of).collect()),
            ),
            _ => (None, None),
        };
        Self {
            error: message.into(),
            reason,
            views,
        }
    }
}

/// Serialises a report object on one line.
pub fn to_json_line<T: Serialize>(value: &T) -> String {
    // Our records hold only numbers, strings and arrays: serialising cannot fail. Fall back to
    // a valid error object all the same rather than panic.
    serde_json::to_string(value)
        .unwrap_or_else(|e| format!("{{\"error\":\"cannot format the report: {e}\"}}"))
}

/// A summary for a person: offsets with ±1σ, quality, and one line per view.
pub fn human_summary(c: &Calibration, fit: &FitOptions) -> String {
    let mut s = String::new();
    let o = &c.offset;
    let g = &c.sigma;
    let _ = writeln!(s, "camera offset (nominal → true camera):");
    let _ = writeln!(s, "  yaw    {:+8.3}° ± {:.3}°", o.yaw_deg, g.yaw_deg);
    let _ = writeln!(s, "  pitch  {:+8.3}° ± {:.3}°", o.pitch_deg, g.pitch_deg);
    let _ = writeln!(s, "  roll   {:+8.3}° ± {:.3}°", o.roll_deg, g.roll_deg);
    match fit.translation {
        Freedom::Fixed => {
            let _ = writeln!(s, "  translation fixed at the nominal camera position");
        }
        Freedom::Free => {
            let [x, y, z] = o.translation_mm;
            let [sx, sy, sz] = g.translation_mm;
            let _ = writeln!(
                s,
                "  translation x {x:+.1} ± {sx:.1} mm, y {y:+.1} ± {sy:.1} mm, z {z:+.1} ± {sz:.1} mm"
            );
        }
    }
    if let Some([dx, dy]) = c.placement_mm {
        let [sx, sy] = c.placement_sigma_mm.unwrap_or([0.0; 2]);
        let _ = writeln!(
            s,
            "  robot placement shift dx {dx:+.1} ± {sx:.1} mm, dy {dy:+.1} ± {sy:.1} mm"
        );
    }
    if let Some(h) = c.placement_heading_deg {
        let sh = c.placement_heading_sigma_deg.unwrap_or(0.0);
        let _ = writeln!(s, "  robot heading turn {h:+.2}° ± {sh:.2}°");
    }
    if let Some([h, sh]) = c.placement_height_mm {
        let _ = writeln!(s, "  robot height {h:+.1} ± {sh:.1} mm");
    }
    if c.sigma_frames != c.sigma {
        let f = &c.sigma_frames;
        let _ = writeln!(
            s,
            "  (± from the frames alone, the placement as stated: yaw {:.3}°, pitch {:.3}°, roll {:.3}°)",
            f.yaw_deg, f.pitch_deg, f.roll_deg
        );
    }
    if let Some(b) = &c.body {
        let _ = writeln!(
            s,
            "  body (torso) roll {:+.3} ± {:.3}°, pitch {:+.3} ± {:.3}°",
            b.roll_deg, b.sigma_roll_deg, b.pitch_deg, b.sigma_pitch_deg
        );
    }
    let q = &c.quality;
    let _ = writeln!(
        s,
        "quality: reprojection RMS {:.2} px over {} points, {} of {} views used",
        q.reprojection_rms_px,
        q.points,
        q.views_used,
        c.views.len()
    );
    for (i, v) in c.views.iter().enumerate() {
        let _ = writeln!(s, "  view {} {}", i + 1, view_line(v));
    }
    s
}

fn view_line(v: &ViewReport) -> String {
    let rms = v
        .reprojection_rms_px
        .map(|r| format!(", RMS {r:.2} px"))
        .unwrap_or_default();
    if v.used {
        format!(
            "{}: used, {} lines, {} points{rms}",
            v.name, v.lines, v.points
        )
    } else {
        let why = v
            .failure
            .as_ref()
            .map_or("no reason given", |f| f.message.as_str());
        format!("{}: not used ({why})", v.name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Offset;
    use serde_json::Value;

    fn sample(placement: bool) -> Calibration {
        let pose = PoseRecord {
            x_mm: -1500.0,
            y_mm: 0.0,
            z_mm: 480.0,
            yaw_deg: 180.0,
            pitch_deg: 20.0,
            roll_deg: 0.0,
        };
        Calibration {
            offset: Offset {
                yaw_deg: 0.9,
                pitch_deg: -1.2,
                roll_deg: 0.3,
                translation_mm: [0.0; 3],
            },
            sigma: OffsetSigma {
                yaw_deg: 0.02,
                pitch_deg: 0.01,
                roll_deg: 0.02,
                translation_mm: [0.0; 3],
            },
            placement_mm: placement.then_some([12.0, -3.0]),
            placement_sigma_mm: placement.then_some([2.0, 2.5]),
            placement_heading_deg: placement.then_some(4.5),
            placement_heading_sigma_deg: placement.then_some(0.25),
            placement_height_mm: None,
            sigma_frames: OffsetSigma {
                yaw_deg: 0.02,
                pitch_deg: 0.01,
                roll_deg: 0.02,
                translation_mm: [0.0; 3],
            },
            body: None,
            quality: Quality {
                reprojection_rms_px: 0.31,
                points: 48,
                views_used: 1,
            },
            views: vec![
                ViewReport {
                    name: "frame.png".into(),
                    nominal_pose: pose,
                    used: true,
                    lines: 9,
                    points: 48,
                    reprojection_rms_px: Some(0.31),
                    failure: None,
                },
                ViewReport {
                    name: "frame-2.png".into(),
                    nominal_pose: pose,
                    used: false,
                    lines: 1,
                    points: 0,
                    reprojection_rms_px: None,
                    failure: Some(crate::calibration::ViewFailure::new(
                        crate::calibration::ViewFailureKind::NoCoarsePose,
                        "too few lines: 1, need 2 directions",
                    )),
                },
            ],
        }
    }

    #[test]
    fn json_has_exactly_the_conventions_keys() {
        let v: Value =
            serde_json::from_str(&to_json_line(&CalibrationJson::of(&sample(false)))).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(keys, ["offsets", "quality", "sigma", "views"]);
        assert_eq!(v["offsets"]["pitch_deg"], -1.2);
        assert_eq!(
            v["offsets"]["translation_mm"],
            serde_json::json!([0.0, 0.0, 0.0])
        );
        assert_eq!(v["sigma"]["yaw_deg"], 0.02);
        assert_eq!(v["quality"]["points"], 48);
        assert_eq!(v["quality"]["views_used"], 1);
        let view = &v["views"][0];
        assert_eq!(view["image"], "frame.png");
        assert_eq!(view["used"], true);
        assert_eq!(view["nominal_pose"]["z_mm"], 480.0);
        assert_eq!(view["nominal_pose"]["pitch_deg"], 20.0);
        assert_eq!(
            (view["lines"].clone(), view["points"].clone()),
            (9.into(), 48.into())
        );
        assert!(view.get("failure").is_none());
        assert!(v["views"][1]["reprojection_rms_px"].is_null());
        assert!(v["views"][1]["failure"]
            .as_str()
            .unwrap()
            .contains("too few lines"));
        assert_eq!(v["views"][1]["failure_reason"], "no_coarse_pose");
        assert!(view.get("failure_reason").is_none());
    }

    #[test]
    fn placement_appears_only_when_fitted() {
        let v: Value =
            serde_json::from_str(&to_json_line(&CalibrationJson::of(&sample(true)))).unwrap();
        assert_eq!(v["placement_mm"], serde_json::json!([12.0, -3.0]));
        assert_eq!(v["placement_sigma_mm"], serde_json::json!([2.0, 2.5]));
        assert_eq!(v["placement_heading_deg"], 4.5);
        assert_eq!(v["placement_heading_sigma_deg"], 0.25);
    }

    #[test]
    fn errors_are_an_object_with_an_error_string() {
        let v: Value = serde_json::from_str(&to_json_line(&ErrorJson::message("boom"))).unwrap();
        assert_eq!(v, serde_json::json!({"error": "boom"}));
    }

    #[test]
    fn summary_shows_offsets_with_sigma_and_one_line_per_view() {
        let s = human_summary(&sample(false), &FitOptions::default());
        assert!(s.contains("pitch    -1.200° ± 0.010°"), "{s}");
        assert!(
            s.contains("reprojection RMS 0.31 px over 48 points, 1 of 2 views used"),
            "{s}"
        );
        assert!(
            s.contains("view 2 frame-2.png: not used (too few lines"),
            "{s}"
        );
    }
}
