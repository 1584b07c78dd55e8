//! B-Human's `cameraCalibration.cfg`: the camera and body rotation corrections its kinematics
//! applies, in its own config syntax:
//! ```text
//! cameraRotationCorrections = {
//!   upper = {x = 0.35deg; y = -1.2deg; z = 0.9deg;};
//!   lower = {x = 0deg; y = -3deg; z = 0deg;};
//! };
//! bodyRotationCorrection = {x = 0deg; y = 0deg;};
//! ```
//! B-Human turns the nominal upper camera by `Ry(y) · Rx(x) · Rz(z)` in the camera frame
//! (x forward, y left, z up: ours), and the torso by `Ry(y) · Rx(x)` before the head chain.
//! Our offset's rotation `Rz(yaw) · Ry(pitch) · Rx(roll)` is therefore written as the Y-X-Z
//! angles of the same rotation (for small angles x ≈ roll, y ≈ pitch, z ≈ yaw). The
//! translation has no place in this file, nor have the 1σ (the history keeps both). We do not
//! measure the lower camera: its entry is kept from the file being replaced (zero without
//! one). docs/output-formats.md has the derivation and what follows for the body correction.

use super::record::CalibrationRecord;
use crate::geometry::{EulerZyx, Offset};

/// The three corrections of the file, in degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BhumanCalibration {
    /// Upper camera (x, y, z) = (roll, tilt, pan) correction (deg).
    pub upper_deg: [f64; 3],
    /// Lower camera (x, y, z) correction (deg).
    pub lower_deg: [f64; 3],
    /// Body (x, y) = (roll, tilt) correction (deg).
    pub body_deg: [f64; 2],
}

impl BhumanCalibration {
    /// The file for `record`, keeping the lower camera of the `existing` file.
    ///
    /// Without a fitted body correction the body entry is written as zero: the offset was
    /// measured against a torso without one, so keeping an old body correction would turn
    /// the camera twice.
    pub fn of_record(record: &CalibrationRecord, existing: Option<&BhumanCalibration>) -> Self {
        Self {
            upper_deg: upper_correction_deg(&record.calibration.offset),
            lower_deg: existing.map_or([0.0; 3], |e| e.lower_deg),
            body_deg: record
                .calibration
                .body
                .map_or([0.0; 2], |b| [b.roll_deg, b.pitch_deg]),
        }
    }

    /// The file's text.
    pub fn to_cfg(&self) -> String {
        let [ux, uy, uz] = self.upper_deg.map(angle);
        let [lx, ly, lz] = self.lower_deg.map(angle);
        let [bx, by] = self.body_deg.map(angle);
        format!(
            "cameraRotationCorrections = {{\n  upper = {{x = {ux}; y = {uy}; z = {uz};}};\n  \
             lower = {{x = {lx}; y = {ly}; z = {lz};}};\n}};\n\
             bodyRotationCorrection = {{x = {bx}; y = {by};}};\n"
        )
    }

    /// Reads a file in B-Human's syntax; angles may carry `deg` or `rad` (no unit: radians,
    /// as B-Human reads them). Comments (`//`, `/* */`) and other keys are allowed.
    pub fn parse(text: &str) -> Result<Self, String> {
        let root = syntax::parse(text)?;
        let angles = |path: &[&str], keys: &[&str]| -> Result<Vec<f64>, String> {
            let record =
                syntax::lookup(&root, path).ok_or_else(|| format!("no {}", path.join(".")))?;
            keys.iter()
                .map(|k| {
                    let value = syntax::lookup(record, &[k])
                        .and_then(syntax::Value::literal)
                        .ok_or_else(|| format!("no {}.{k}", path.join(".")))?;
                    angle_deg(value).ok_or_else(|| {
                        format!(
                            "{}.{k} = {value}: expected an angle like 1.5deg",
                            path.join(".")
                        )
                    })
                })
                .collect()
        };
        let upper = angles(&["cameraRotationCorrections", "upper"], &["x", "y", "z"])?;
        let lower = angles(&["cameraRotationCorrections", "lower"], &["x", "y", "z"])?;
        let body = angles(&["bodyRotationCorrection"], &["x", "y"])?;
        Ok(Self {
            upper_deg: [upper[0], upper[1], upper[2]],
            lower_deg: [lower[0], lower[1], lower[2]],
            body_deg: [body[0], body[1]],
        })
    }
}

/// B-Human's (x, y, z) upper-camera correction (deg) that turns the camera as `offset` does:
/// the Y-X-Z angles of `Rz(yaw) · Ry(pitch) · Rx(roll)`.
pub fn upper_correction_deg(offset: &Offset) -> [f64; 3] {
    let rotation = EulerZyx::from_degrees(offset.yaw_deg, offset.pitch_deg, offset.roll_deg)
        .rotation()
        .to_rotation_matrix();
    let m = rotation.matrix();
    // R = Ry(y) Rx(x) Rz(z): m12 = -sin x, m02 = sin y cos x, m22 = cos y cos x,
    // m10 = cos x sin z, m11 = cos x cos z.
    let x = (-m[(1, 2)]).clamp(-1.0, 1.0).asin();
    let y = m[(0, 2)].atan2(m[(2, 2)]);
    let z = m[(1, 0)].atan2(m[(1, 1)]);
    [x.to_degrees(), y.to_degrees(), z.to_degrees()]
}

/// `1.234567deg` to 1e-6° (far below any calibration's 1σ, and what B-Human's own files
/// show, so a kept entry keeps its digits), never `-0deg`.
fn angle(deg: f64) -> String {
    let rounded = (deg * 1e6).round() / 1e6 + 0.0;
    format!("{rounded}deg")
}

fn angle_deg(literal: &str) -> Option<f64> {
    let (number, to_deg) = if let Some(n) = literal.strip_suffix("deg") {
        (n, 1.0)
    } else if let Some(n) = literal.strip_suffix('°') {
        (n, 1.0)
    } else if let Some(n) = literal.strip_suffix("rad") {
        (n, 180.0 / std::f64::consts::PI)
    } else {
        (literal, 180.0 / std::f64::consts::PI)
    };
    number
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .map(|v| v * to_deg)
}

/// B-Human's config syntax: `name = value;` entries, values being `{ entries }` records,
/// `[a, b]` lists or single tokens.
mod syntax {
    /// One value.
    #[derive(Debug, Clone, PartialEq)]
    pub enum Value {
        /// A token: a number with its unit, a name, a quoted string.
        Literal(String),
        /// `{ name = value; ... }`.
        Record(Vec<(String, Value)>),
        /// `[value, ...]`.
        List(Vec<Value>),
    }

    impl Value {
        pub fn literal(&self) -> Option<&str> {
            match self {
                Value::Literal(s) => Some(s),
                _ => None,
            }
        }
    }

    /// The value at `path` through nested records.
    pub fn lookup<'v>(mut value: &'v Value, path: &[&str]) -> Option<&'v Value> {
        for name in path {
            let Value::Record(entries) = value else {
                return None;
            };
            value = &entries.iter().find(|(k, _)| k == name)?.1;
        }
        Some(value)
    }

    /// The whole file as one record.
    pub fn parse(text: &str) -> Result<Value, String> {
        let tokens = tokens(text)?;
        let mut p = Parser { tokens, at: 0 };
        let entries = p.entries(None)?;
        Ok(Value::Record(entries))
    }

    struct Parser {
        tokens: Vec<String>,
        at: usize,
    }

    impl Parser {
        fn peek(&self) -> Option<&str> {
            self.tokens.get(self.at).map(String::as_str)
        }

        fn next(&mut self) -> Result<String, String> {
            let t = self
                .tokens
                .get(self.at)
                .cloned()
                .ok_or("unexpected end of file")?;
            self.at += 1;
            Ok(t)
        }

        fn expect(&mut self, want: &str) -> Result<(), String> {
            match self.next()? {
                t if t == want => Ok(()),
                t => Err(format!("expected '{want}', found '{t}'")),
            }
        }

        /// `name = value;` until `close` (or the end of the file).
        fn entries(&mut self, close: Option<&str>) -> Result<Vec<(String, Value)>, String> {
            let mut entries = Vec::new();
            loop {
                match (self.peek(), close) {
                    (None, None) => return Ok(entries),
                    (None, Some(c)) => return Err(format!("expected '{c}' before the end")),
                    (Some(t), Some(c)) if t == c => {
                        self.at += 1;
                        return Ok(entries);
                    }
                    _ => {}
                }
                let name = self.next()?;
                if !name.chars().all(|c| c.is_alphanumeric() || c == '_') {
                    return Err(format!("expected a name, found '{name}'"));
                }
                self.expect("=")?;
                let value = self.value()?;
                self.expect(";")?;
                entries.push((name, value));
            }
        }

        fn value(&mut self) -> Result<Value, String> {
            match self.next()?.as_str() {
                "{" => Ok(Value::Record(self.entries(Some("}"))?)),
                "[" => {
                    let mut items = Vec::new();
                    if self.peek() == Some("]") {
                        self.at += 1;
                        return Ok(Value::List(items));
                    }
                    loop {
                        items.push(self.value()?);
                        match self.next()?.as_str() {
                            "," if self.peek() == Some("]") => {
                                self.at += 1;
                                return Ok(Value::List(items));
                            }
                            "," => {}
                            "]" => return Ok(Value::List(items)),
                            t => return Err(format!("expected ',' or ']', found '{t}'")),
                        }
                    }
                }
                t @ ("}" | "]" | "=" | ";" | ",") => Err(format!("expected a value, found '{t}'")),
                t => Ok(Value::Literal(t.to_string())),
            }
        }
    }

    fn tokens(text: &str) -> Result<Vec<String>, String> {
        let mut out = Vec::new();
        let mut chars = text.chars().peekable();
        while let Some(c) = chars.next() {
            match c {
                c if c.is_whitespace() => {}
                '/' if chars.peek() == Some(&'/') => {
                    for c in chars.by_ref() {
                        if c == '\n' {
                            break;
                        }
                    }
                }
                '/' if chars.peek() == Some(&'*') => {
                    chars.next();
                    let mut last = ' ';
                    loop {
                        match chars.next() {
                            Some('/') if last == '*' => break,
                            Some(c) => last = c,
                            None => return Err("unterminated /* comment".into()),
                        }
                    }
                }
                '{' | '}' | '[' | ']' | '=' | ';' | ',' => out.push(c.to_string()),
                '"' => {
                    let mut s = String::from('"');
                    loop {
                        match chars.next() {
                            Some('\\') => s.extend(chars.next()),
                            Some('"') => break,
                            Some(c) => s.push(c),
                            None => return Err("unterminated string".into()),
                        }
                    }
                    s.push('"');
                    out.push(s);
                }
                c => {
                    let mut s = String::from(c);
                    while let Some(&n) = chars.peek() {
                        if n.is_whitespace() || "{}[]=;,\"".contains(n) {
                            break;
                        }
                        s.push(n);
                        chars.next();
                    }
                    out.push(s);
                }
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol)
    }

    #[test]
    fn single_axis_offsets_map_to_the_matching_axis() {
        let o = |yaw_deg, pitch_deg, roll_deg| Offset {
            yaw_deg,
            pitch_deg,
            roll_deg,
            ..Offset::ZERO
        };
        assert!(close(
            upper_correction_deg(&o(0.0, 1.5, 0.0)),
            [0.0, 1.5, 0.0],
            1e-12
        ));
        assert!(close(
            upper_correction_deg(&o(0.0, 0.0, -0.7)),
            [-0.7, 0.0, 0.0],
            1e-12
        ));
        assert!(close(
            upper_correction_deg(&o(2.0, 0.0, 0.0)),
            [0.0, 0.0, 2.0],
            1e-12
        ));
    }

    #[test]
    fn the_y_x_z_angles_rebuild_the_offset_rotation() {
        use nalgebra::{UnitQuaternion, Vector3};
        let offset = Offset {
            yaw_deg: 3.0,
            pitch_deg: -4.0,
            roll_deg: 2.5,
            ..Offset::ZERO
        };
        let [x, y, z] = upper_correction_deg(&offset).map(f64::to_radians);
        let bhuman = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), y)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), x)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), z);
        let ours = EulerZyx::from_degrees(3.0, -4.0, 2.5).rotation();
        assert!(bhuman.angle_to(&ours) < 1e-12);
        // Not the naive copy: at these angles the orders differ measurably.
        assert!(!close(
            [x, y, z].map(f64::to_degrees),
            [2.5, -4.0, 3.0],
            1e-3
        ));
    }

    #[test]
    fn the_file_reads_back_and_accepts_bhuman_units_and_comments() {
        let c = BhumanCalibration {
            upper_deg: [0.25, -1.5, 0.0],
            lower_deg: [-0.0000001, -3.0, 0.125],
            body_deg: [0.5, -0.75],
        };
        let text = c.to_cfg();
        assert!(
            text.contains("lower = {x = 0deg; y = -3deg; z = 0.125deg;};"),
            "{text}"
        );
        let back = BhumanCalibration::parse(&text).unwrap();
        assert_eq!(back.upper_deg, c.upper_deg);
        assert_eq!(back.body_deg, c.body_deg);
        let theirs = "// shipped\ncameraRotationCorrections = {\n upper = {x = 0; y = -0.061rad; z = 0deg;};\n \
                      /* hand-tuned */ lower = {x = 0.6707deg; y = -3.08001deg; z = 0deg;};\n};\n\
                      bodyRotationCorrection = {x = 0deg; y = 0deg;};\nother = [1, 2,];\n";
        let parsed = BhumanCalibration::parse(theirs).unwrap();
        assert_eq!(parsed.lower_deg, [0.6707, -3.08001, 0.0]);
        assert!((parsed.upper_deg[1] - (-0.061f64).to_degrees()).abs() < 1e-12);
        let e = BhumanCalibration::parse("cameraRotationCorrections = {upper = {x = 1deg;};};")
            .unwrap_err();
        assert_eq!(e, "no cameraRotationCorrections.upper.y");
        let e =
            BhumanCalibration::parse("bodyRotationCorrection = {x = 0deg; y = 0deg;}").unwrap_err();
        assert_eq!(e, "unexpected end of file");
    }
}
