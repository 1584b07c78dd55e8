//! Raw scene → [`Scene`]: every value checked for range and finiteness, with the line it
//! sits on. The views are checked in `views.rs`.

use super::images::one_line;
use super::raw::{RawCamera, RawGate, RawPlacement, RawScene};
use super::{PoseSource, Scene, SceneError, SceneProblem, SceneView};
use crate::calibration::{FitOptions, Freedom, GateOptions, PlacementPrior};
use crate::field::FieldDimensions;
use crate::geometry::Intrinsics;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// Largest accepted image side (px).
const MAX_IMAGE_SIDE_PX: i64 = 16_384;

pub(super) fn scene(text: &str, file: &Path) -> Result<Scene, SceneError> {
    let ctx = Ctx { text, file };
    let raw: RawScene = toml::from_str(text).map_err(|e| ctx.toml_error(&e))?;
    let intrinsics = ctx.camera(&raw.camera)?;
    let field = ctx.field(&raw.field)?;
    let fit = ctx.fit(&raw)?;
    let gate = match &raw.gate {
        Some(g) => ctx.gate(g)?,
        None => GateOptions::default(),
    };
    if raw.view.is_empty() {
        return Err(ctx.error(None, SceneProblem::NoViews));
    }
    if raw.view.len() > crate::calibration::MAX_VIEWS {
        let problem = SceneProblem::TooManyViews {
            count: raw.view.len(),
            max: crate::calibration::MAX_VIEWS,
        };
        return Err(ctx.error(None, problem));
    }
    let base = file.parent().unwrap_or(Path::new(""));
    let views: Vec<SceneView> = raw
        .view
        .iter()
        .enumerate()
        .map(|(i, v)| ctx.view(i + 1, v, &intrinsics, base))
        .collect::<Result<_, _>>()?;
    let fit = with_posture_default(fit, &raw, &views);
    Ok(Scene {
        file: file.to_path_buf(),
        intrinsics,
        field,
        fit,
        gate,
        views,
    })
}

/// A view from the kinematics without leg joints stands at the ready height only by
/// assumption: unless `[placement] sigma_height_mm` says otherwise (0: exactly), the height
/// is fitted within [`PlacementPrior::UNKNOWN_POSTURE_MM`].
fn with_posture_default(mut fit: FitOptions, raw: &RawScene, views: &[SceneView]) -> FitOptions {
    let stated = raw
        .placement
        .as_ref()
        .is_some_and(|p| p.sigma_height_mm.is_some());
    let legless = views
        .iter()
        .any(|v| matches!(v.source, PoseSource::Kinematics { legs: None, .. }));
    if !stated && legless {
        fit.prior.height_mm = Some(PlacementPrior::UNKNOWN_POSTURE_MM);
    }
    fit
}

pub(super) struct Ctx<'a> {
    pub text: &'a str,
    pub file: &'a Path,
}

/// serde's words for TOML's: keys, not fields; numbers, not f64.
fn plain_words(message: &str) -> String {
    message
        .replace("unknown field", "unknown key")
        .replace("missing field", "missing key")
        .replace("expected f64", "expected a number")
        .replace("expected i64", "expected an integer")
}

/// A number as TOML writes it.
pub(super) fn show(x: f64) -> String {
    if x.is_nan() {
        "nan".to_string()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.to_string()
    } else {
        x.to_string()
    }
}

impl Ctx<'_> {
    pub(super) fn line_of(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        self.text.as_bytes()[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }

    pub(super) fn error(&self, span: Option<Range<usize>>, problem: SceneProblem) -> SceneError {
        SceneError {
            file: self.file.to_path_buf(),
            line: span.map(|s| self.line_of(s.start)),
            problem,
        }
    }

    /// The `[table]` header of a line: the line itself or the nearest one above.
    fn table_above(&self, line: usize) -> String {
        let lines: Vec<&str> = self.text.lines().collect();
        let header = |l: &str| {
            let t = l.trim_start();
            t.starts_with('[').then(|| {
                // Up to the closing brackets, as many as opened ("[[view]]"); all ASCII, so
                // byte counts stay on character boundaries whatever follows.
                let open = t.bytes().take_while(|&b| b == b'[').count();
                let close = t.find(']').unwrap_or(t.len());
                let brackets = t[close..].bytes().take(open).take_while(|&b| b == b']');
                t[..close + brackets.count()].to_string()
            })
        };
        if line == 0 || line > lines.len() {
            return String::new();
        }
        lines[..line]
            .iter()
            .rev()
            .find_map(|l| header(l))
            .map(|h| h + " ")
            .unwrap_or_default()
    }

    fn toml_error(&self, e: &toml::de::Error) -> SceneError {
        // A span over the whole document (a missing top-level table) points at no line.
        let line = e
            .span()
            .filter(|s| !(s.start == 0 && (s.end == 0 || s.end >= self.text.len())))
            .map(|s| self.line_of(s.start));
        SceneError {
            file: self.file.to_path_buf(),
            line,
            problem: SceneProblem::Toml {
                table: line.map(|l| self.table_above(l)).unwrap_or_default(),
                message: plain_words(&one_line(e.message())),
            },
        }
    }

    pub(super) fn invalid(
        &self,
        span: Range<usize>,
        key: &str,
        value: String,
        expected: &str,
    ) -> SceneError {
        self.error(
            Some(span),
            SceneProblem::Invalid {
                key: key.to_string(),
                value,
                expected: expected.to_string(),
            },
        )
    }

    /// A finite number for which `valid` holds.
    pub(super) fn number(
        &self,
        key: &str,
        v: &Spanned<f64>,
        valid: impl Fn(f64) -> bool,
        expected: &str,
    ) -> Result<f64, SceneError> {
        let x = *v.get_ref();
        if x.is_finite() && valid(x) {
            Ok(x)
        } else {
            Err(self.invalid(v.span(), key, show(x), expected))
        }
    }

    pub(super) fn finite(
        &self,
        key: &str,
        v: &Spanned<f64>,
        expected: &str,
    ) -> Result<f64, SceneError> {
        self.number(key, v, |_| true, expected)
    }

    /// `[fit]` with `[placement]`'s sigmas: a stated position or heading uncertainty fits
    /// that part (with the stated σ as its prior), so `[fit]` may not hold it fixed.
    fn fit(&self, raw: &RawScene) -> Result<FitOptions, SceneError> {
        let f = raw.fit.as_ref();
        let prior = match &raw.placement {
            Some(p) => self.placement_prior(p)?,
            None => PlacementPrior::NONE,
        };
        // A part `[fit]` holds fixed may not have its uncertainty stated.
        const STATED: &str =
            "\"free\" or no key, since [placement] states its uncertainty (or remove that)";
        let stated = |asked: Option<Freedom>, sigma: Option<f64>, key: &str| match (asked, sigma) {
            (Some(Freedom::Fixed), Some(_)) => Err(self.error(
                None,
                SceneProblem::Invalid {
                    key: format!("[fit] {key}"),
                    value: "\"fixed\"".to_string(),
                    expected: STATED.to_string(),
                },
            )),
            (asked, Some(_)) => Ok(asked.unwrap_or(Freedom::Free)),
            (asked, None) => Ok(asked.unwrap_or_default()),
        };
        let asked_heading = f.and_then(|f| f.heading);
        let fit = FitOptions {
            translation: f.and_then(|f| f.translation).unwrap_or_default(),
            placement: stated(f.and_then(|f| f.placement), prior.position_mm, "placement")?,
            heading: stated(asked_heading, prior.heading_deg, "heading")?,
            body: stated(f.and_then(|f| f.body), prior.tilt_deg, "body")?,
            prior,
        };
        if fit.heading == Freedom::Free && fit.placement != Freedom::Free {
            // Name what asked for the heading: `[fit]`, or only the stated uncertainty.
            let (key, value, expected) = match asked_heading {
                Some(_) => (
                    "[fit] heading",
                    "\"free\"".to_string(),
                    "\"fixed\", or placement = \"free\" too (the heading turns the robot's placement)",
                ),
                None => (
                    "[placement] sigma_heading_deg",
                    show(prior.heading_deg.unwrap_or(0.0)),
                    "no key, or the position fitted too: sigma_mm, or [fit] placement = \"free\" (the heading turns the robot's placement)",
                ),
            };
            return Err(self.error(
                None,
                SceneProblem::Invalid {
                    key: key.to_string(),
                    value,
                    expected: expected.to_string(),
                },
            ));
        }
        Ok(fit)
    }

    /// `[placement]`: each sigma positive and within what a placement can be off by.
    fn placement_prior(&self, p: &RawPlacement) -> Result<PlacementPrior, SceneError> {
        let sigma = |key: &str, v: &Option<Spanned<f64>>, max: f64, unit: &str| {
            v.as_ref()
                .map(|v| {
                    self.number(
                        &format!("[placement] {key}"),
                        v,
                        |x| x > 0.0 && x <= max,
                        &format!("a 1σ above 0 and at most {max} {unit}"),
                    )
                })
                .transpose()
        };
        // The height alone may be stated exact (0): its default is not.
        let height = p
            .sigma_height_mm
            .as_ref()
            .map(|v| {
                self.number(
                    "[placement] sigma_height_mm",
                    v,
                    |x| (0.0..=300.0).contains(&x),
                    "a 1σ from 0 (exactly as the leg joints or the ready stance say) to 300 mm",
                )
            })
            .transpose()?
            .filter(|h| *h > 0.0);
        Ok(PlacementPrior {
            position_mm: sigma("sigma_mm", &p.sigma_mm, 1000.0, "mm")?,
            heading_deg: sigma("sigma_heading_deg", &p.sigma_heading_deg, 30.0, "deg")?,
            height_mm: height,
            tilt_deg: sigma("sigma_tilt_deg", &p.sigma_tilt_deg, 10.0, "deg")?,
        })
    }

    fn camera(&self, c: &RawCamera) -> Result<Intrinsics, SceneError> {
        let side = |key: &str, v: &Spanned<i64>, what: &str| {
            let n = *v.get_ref();
            if (1..=MAX_IMAGE_SIDE_PX).contains(&n) {
                Ok(n as u32)
            } else {
                Err(self.invalid(v.span(), key, n.to_string(), what))
            }
        };
        let width = side(
            "[camera] width",
            &c.width,
            &format!("an image width from 1 to {MAX_IMAGE_SIDE_PX} px"),
        )?;
        let height = side(
            "[camera] height",
            &c.height,
            &format!("an image height from 1 to {MAX_IMAGE_SIDE_PX} px"),
        )?;
        let focal = "a focal length > 0 px";
        let fx = self.number("[camera] fx", &c.fx, |x| x > 0.0, focal)?;
        let fy = self.number("[camera] fy", &c.fy, |x| x > 0.0, focal)?;
        let (w, h) = (width as f64, height as f64);
        let cx = self.number(
            "[camera] cx",
            &c.cx,
            |x| (0.0..=w).contains(&x),
            &format!("a principal point inside the image, 0 to {w} px"),
        )?;
        let cy = self.number(
            "[camera] cy",
            &c.cy,
            |y| (0.0..=h).contains(&y),
            &format!("a principal point inside the image, 0 to {h} px"),
        )?;
        let mut distortion = [0.0; 5];
        if let Some(d) = &c.distortion {
            if d.get_ref().len() != 5 {
                let value = format!("[{} numbers]", d.get_ref().len());
                let expected = "5 numbers: OpenCV k1, k2, p1, p2, k3";
                return Err(self.invalid(d.span(), "[camera] distortion", value, expected));
            }
            for (i, k) in d.get_ref().iter().enumerate() {
                let key = format!("[camera] distortion[{i}]");
                distortion[i] = self.finite(&key, k, "a finite coefficient")?;
            }
        }
        Ok(Intrinsics {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion,
        })
    }

    fn field(
        &self,
        raw: &BTreeMap<String, Spanned<toml::Value>>,
    ) -> Result<FieldDimensions, SceneError> {
        let presets = "a preset name: \"spl2020\" or \"spl2019\"";
        let to_table = |d: FieldDimensions| match toml::Value::try_from(d) {
            Ok(toml::Value::Table(t)) => Ok(t),
            other => Err(self.error(
                None,
                SceneProblem::Field {
                    reason: format!("cannot tabulate the dimensions: {other:?}"),
                },
            )),
        };
        let known: Vec<String> = match FieldDimensions::preset("spl2020") {
            Ok(d) => to_table(d)?.keys().cloned().collect(),
            Err(e) => {
                return Err(self.error(
                    None,
                    SceneProblem::Field {
                        reason: e.to_string(),
                    },
                ))
            }
        };
        let mut table = match raw.get("preset") {
            None => toml::Table::new(),
            Some(v) => {
                let name = v.get_ref().as_str().ok_or_else(|| {
                    self.invalid(v.span(), "[field] preset", v.get_ref().to_string(), presets)
                })?;
                let dims = FieldDimensions::preset(name).map_err(|_| {
                    self.invalid(v.span(), "[field] preset", format!("\"{name}\""), presets)
                })?;
                to_table(dims)?
            }
        };
        for (key, v) in raw.iter().filter(|(k, _)| k.as_str() != "preset") {
            if !known.contains(key) {
                let message = format!(
                    "unknown key `{key}`, expected `preset` or a dimension: {}",
                    known.join(", ")
                );
                let table = "[field] ".to_string();
                return Err(self.error(Some(v.span()), SceneProblem::Toml { table, message }));
            }
            let name = format!("[field] {key}");
            let max = FieldDimensions::max_mm(key);
            let expected = &format!("a length from 0 to {max} mm");
            let x = match v.get_ref() {
                toml::Value::Float(x) => *x,
                toml::Value::Integer(i) => *i as f64,
                other => return Err(self.invalid(v.span(), &name, other.to_string(), expected)),
            };
            let spanned = Spanned::new(v.span(), x);
            let x = self.number(&name, &spanned, |x| (0.0..=max).contains(&x), expected)?;
            table.insert(key.clone(), toml::Value::Float(x));
        }
        if let Some(key) = known.iter().find(|k| !table.contains_key(*k)) {
            return Err(self.error(None, SceneProblem::FieldMissing { key: key.clone() }));
        }
        let dims: FieldDimensions = toml::Value::Table(table).try_into().map_err(|e| {
            self.error(
                None,
                SceneProblem::Field {
                    reason: one_line(&e.to_string()),
                },
            )
        })?;
        self.boxes_fit(&dims, raw)?;
        dims.check().map_err(|reason| {
            let reason = reason.strip_prefix("field ").unwrap_or(&reason).to_string();
            self.error(None, SceneProblem::Field { reason })
        })?;
        Ok(dims)
    }

    /// The boxes fit inside the field, named with the numbers (before the model's own check).
    fn boxes_fit(
        &self,
        d: &FieldDimensions,
        raw: &BTreeMap<String, Spanned<toml::Value>>,
    ) -> Result<(), SceneError> {
        let half = format!("less than half of length_mm = {}", show(d.length_mm));
        let width = format!("at most width_mm = {}", show(d.width_mm));
        let checks = [
            (
                "penalty_area_length_mm",
                d.penalty_area_length_mm,
                d.length_mm / 2.0,
                &half,
            ),
            (
                "goal_area_length_mm",
                d.goal_area_length_mm,
                d.length_mm / 2.0,
                &half,
            ),
            (
                "penalty_area_width_mm",
                d.penalty_area_width_mm,
                d.width_mm,
                &width,
            ),
            (
                "goal_area_width_mm",
                d.goal_area_width_mm,
                d.width_mm,
                &width,
            ),
        ];
        for (key, size, bound, limit) in checks {
            // A length must stay short of the half line; a width may reach the touch lines.
            let too_big = if key.contains("length") {
                size >= bound
            } else {
                size > bound
            };
            if too_big {
                let value = raw
                    .get(key)
                    .map(|v| v.get_ref().to_string())
                    .unwrap_or_else(|| format!("{} (from the preset)", show(size)));
                let problem = SceneProblem::Invalid {
                    key: format!("[field] {key}"),
                    value,
                    expected: format!("{limit} (the box must fit inside the field)"),
                };
                return Err(self.error(raw.get(key).map(|v| v.span()), problem));
            }
        }
        Ok(())
    }

    fn gate(&self, g: &RawGate) -> Result<GateOptions, SceneError> {
        let mut gate = GateOptions::default();
        let positive = |key: &str, v: &Option<Spanned<f64>>, slot: &mut f64| {
            if let Some(v) = v {
                *slot = self.number(&format!("[gate] {key}"), v, |x| x > 0.0, "a bound > 0")?;
            }
            Ok::<_, SceneError>(())
        };
        positive("max_rms_px", &g.max_rms_px, &mut gate.max_rms_px)?;
        positive(
            "max_rotation_deg",
            &g.max_rotation_deg,
            &mut gate.max_rotation_deg,
        )?;
        positive(
            "max_translation_mm",
            &g.max_translation_mm,
            &mut gate.max_translation_mm,
        )?;
        positive(
            "max_sigma_rotation_deg",
            &g.max_sigma_rotation_deg,
            &mut gate.max_sigma_rotation_deg,
        )?;
        positive(
            "max_sigma_translation_mm",
            &g.max_sigma_translation_mm,
            &mut gate.max_sigma_translation_mm,
        )?;
        if let Some(v) = &g.min_points_per_direction {
            let n = *v.get_ref();
            if n < 1 {
                let key = "[gate] min_points_per_direction";
                return Err(self.invalid(v.span(), key, n.to_string(), "a count >= 1"));
            }
            gate.min_points_per_direction = n as usize;
        }
        if let Some(v) = &g.min_model_support {
            let share = *v.get_ref();
            if !(0.0..=1.0).contains(&share) {
                let key = "[gate] min_model_support";
                return Err(self.invalid(v.span(), key, share.to_string(), "a share from 0 to 1"));
            }
            gate.min_model_support = share;
        }
        Ok(gate)
    }
}
