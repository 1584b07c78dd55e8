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

use super::CalibrationRecord;
use crate::geometry::{EulerZyx, Offset};

/// Largest correction angle read or written (deg): anything larger is no correction, and
/// B-Human reads its angles as `float`, where 1e308 is infinite.
pub const MAX_ANGLE_DEG: f64 = 180.0;

/// Why a file in B-Human's syntax was not read, or a calibration not written as one.
pub type BhumanError = super::TeamFileError;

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

    /// The file's text. Refuses a value that is not finite or beyond ±[`MAX_ANGLE_DEG`]:
    /// written, it would make the next read (ours and B-Human's) fail.
    pub fn to_cfg(&self) -> Result<String, BhumanError> {
        let entries = [
            ("cameraRotationCorrections.upper", &self.upper_deg[..]),
            ("cameraRotationCorrections.lower", &self.lower_deg[..]),
            ("bodyRotationCorrection", &self.body_deg[..]),
        ];
        for (record, values) in entries {
            for (key, value) in ["x", "y", "z"].iter().zip(values) {
                if !in_range(*value) {
                    return Err(BhumanError {
                        line: None,
                        problem: format!(
                            "{record}.{key} would be {value}deg: a B-Human file holds finite \
                             angles within ±{MAX_ANGLE_DEG}deg only"
                        ),
                    });
                }
            }
        }
        let [ux, uy, uz] = self.upper_deg.map(angle);
        let [lx, ly, lz] = self.lower_deg.map(angle);
        let [bx, by] = self.body_deg.map(angle);
        Ok(format!(
            "cameraRotationCorrections = {{\n  upper = {{x = {ux}; y = {uy}; z = {uz};}};\n  \
             lower = {{x = {lx}; y = {ly}; z = {lz};}};\n}};\n\
             bodyRotationCorrection = {{x = {bx}; y = {by};}};\n"
        ))
    }

    /// Reads a file in B-Human's syntax; angles may carry `deg` or `rad` (no unit: radians,
    /// as B-Human reads them). Comments (`//`, `/* */`) and other keys are allowed. An angle
    /// that is not finite or beyond ±[`MAX_ANGLE_DEG`] is refused with its line.
    pub fn parse(text: &str) -> Result<Self, BhumanError> {
        let root = syntax::parse(text)?;
        let angles = |path: &[&str], keys: &[&str]| -> Result<Vec<f64>, BhumanError> {
            let name = path.join(".");
            let missing = |what: String, like: &str| BhumanError {
                line: None,
                problem: format!("no {what}: add it, like {like}"),
            };
            let record = syntax::lookup(&root, path)
                .ok_or_else(|| missing(name.clone(), "x = 0deg; in braces"))?;
            keys.iter()
                .map(|k| {
                    let (value, line) = syntax::lookup(record, &[k])
                        .and_then(syntax::Value::literal)
                        .ok_or_else(|| missing(format!("{name}.{k}"), &format!("{k} = 0deg;")))?;
                    angle_deg(value).ok_or_else(|| {
                        BhumanError::at(
                            line,
                            format!(
                                "{name}.{k} = {}: expected a finite angle within \
                                 ±{MAX_ANGLE_DEG}deg, like 1.5deg",
                                shown(value)
                            ),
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

fn in_range(deg: f64) -> bool {
    deg.is_finite() && deg.abs() <= MAX_ANGLE_DEG
}

/// A token as an error shows it: at most 40 characters, control characters escaped (a
/// quoted string may hold a line break; the error is one line).
fn shown(token: &str) -> String {
    let (head, cut) = match token.char_indices().nth(40) {
        Some((cut, _)) => (&token[..cut], "…"),
        None => (token, ""),
    };
    format!("{}{cut}", head.escape_debug())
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
    // Checked after the conversion: 1e308rad is a finite number but no finite angle in deg.
    number
        .trim()
        .parse::<f64>()
        .ok()
        .map(|v| v * to_deg)
        .filter(|deg| in_range(*deg))
}

/// B-Human's config syntax: `name = value;` entries, values being `{ entries }` records,
/// `[a, b]` lists or single tokens.
mod syntax {
    use super::BhumanError;

    /// Deepest nesting of records and lists read; B-Human's files nest two deep, and the
    /// parser recurses once per level (a file of a million `{` must not overflow the stack).
    const MAX_DEPTH: usize = 32;

    /// One value.
    #[derive(Debug, Clone, PartialEq)]
    pub enum Value {
        /// A token (a number with its unit, a name, a quoted string) and its line.
        Literal(String, usize),
        /// `{ name = value; ... }`.
        Record(Vec<(String, Value)>),
        /// `[value, ...]`.
        List(Vec<Value>),
    }

    impl Value {
        pub fn literal(&self) -> Option<(&str, usize)> {
            match self {
                Value::Literal(s, line) => Some((s, *line)),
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
    pub fn parse(text: &str) -> Result<Value, BhumanError> {
        let (tokens, last_line) = tokens(text)?;
        let mut p = Parser {
            tokens,
            at: 0,
            last_line,
        };
        let entries = p.entries(None, 0)?;
        Ok(Value::Record(entries))
    }

    struct Token {
        text: String,
        line: usize,
    }

    struct Parser {
        tokens: Vec<Token>,
        at: usize,
        /// The file's last line, for errors at its end.
        last_line: usize,
    }

    impl Parser {
        fn peek(&self) -> Option<&str> {
            self.tokens.get(self.at).map(|t| t.text.as_str())
        }

        /// The line of the next token (or of the end).
        fn line(&self) -> usize {
            self.tokens.get(self.at).map_or(self.last_line, |t| t.line)
        }

        fn error(&self, problem: impl Into<String>) -> BhumanError {
            BhumanError::at(self.line(), problem)
        }

        fn next(&mut self) -> Result<(String, usize), BhumanError> {
            let t = self
                .tokens
                .get(self.at)
                .map(|t| (t.text.clone(), t.line))
                .ok_or_else(|| self.error("unexpected end of file"))?;
            self.at += 1;
            Ok(t)
        }

        fn expect(&mut self, want: &str) -> Result<(), BhumanError> {
            let line = self.line();
            match self.next()? {
                (t, _) if t == want => Ok(()),
                (t, _) => Err(BhumanError::at(
                    line,
                    format!("expected '{want}', found '{}'", super::shown(&t)),
                )),
            }
        }

        fn nested(&self, depth: usize) -> Result<usize, BhumanError> {
            if depth >= MAX_DEPTH {
                return Err(self.error(format!("nested more than {MAX_DEPTH} deep")));
            }
            Ok(depth + 1)
        }

        /// `name = value;` until `close` (or the end of the file).
        fn entries(
            &mut self,
            close: Option<&str>,
            depth: usize,
        ) -> Result<Vec<(String, Value)>, BhumanError> {
            let mut entries = Vec::new();
            loop {
                match (self.peek(), close) {
                    (None, None) => return Ok(entries),
                    (None, Some(c)) => {
                        return Err(self.error(format!("expected '{c}' before the end")))
                    }
                    (Some(t), Some(c)) if t == c => {
                        self.at += 1;
                        return Ok(entries);
                    }
                    _ => {}
                }
                let (name, line) = self.next()?;
                if !name.chars().all(|c| c.is_alphanumeric() || c == '_') {
                    return Err(BhumanError::at(
                        line,
                        format!("expected a name, found '{}'", super::shown(&name)),
                    ));
                }
                self.expect("=")?;
                let value = self.value(depth)?;
                self.expect(";")?;
                entries.push((name, value));
            }
        }

        fn value(&mut self, depth: usize) -> Result<Value, BhumanError> {
            let (token, line) = self.next()?;
            match token.as_str() {
                "{" => Ok(Value::Record(self.entries(Some("}"), self.nested(depth)?)?)),
                "[" => {
                    let depth = self.nested(depth)?;
                    let mut items = Vec::new();
                    if self.peek() == Some("]") {
                        self.at += 1;
                        return Ok(Value::List(items));
                    }
                    loop {
                        items.push(self.value(depth)?);
                        let line = self.line();
                        match self.next()?.0.as_str() {
                            "," if self.peek() == Some("]") => {
                                self.at += 1;
                                return Ok(Value::List(items));
                            }
                            "," => {}
                            "]" => return Ok(Value::List(items)),
                            t => {
                                return Err(BhumanError::at(
                                    line,
                                    format!("expected ',' or ']', found '{}'", super::shown(t)),
                                ))
                            }
                        }
                    }
                }
                t @ ("}" | "]" | "=" | ";" | ",") => Err(BhumanError::at(
                    line,
                    format!("expected a value, found '{t}'"),
                )),
                _ => Ok(Value::Literal(token, line)),
            }
        }
    }

    /// The tokens with their lines, and the line of the last token.
    fn tokens(text: &str) -> Result<(Vec<Token>, usize), BhumanError> {
        let mut out = Vec::new();
        let mut line = 1;
        let mut chars = text.chars().peekable();
        let mut push = |text: String, line: usize| out.push(Token { text, line });
        while let Some(c) = chars.next() {
            match c {
                '\n' => line += 1,
                c if c.is_whitespace() => {}
                '/' if chars.peek() == Some(&'/') => {
                    for c in chars.by_ref() {
                        if c == '\n' {
                            line += 1;
                            break;
                        }
                    }
                }
                '/' if chars.peek() == Some(&'*') => {
                    let start = line;
                    chars.next();
                    let mut last = ' ';
                    loop {
                        match chars.next() {
                            Some('/') if last == '*' => break,
                            Some(c) => {
                                line += usize::from(c == '\n');
                                last = c;
                            }
                            None => return Err(BhumanError::at(start, "unterminated /* comment")),
                        }
                    }
                }
                '{' | '}' | '[' | ']' | '=' | ';' | ',' => push(c.to_string(), line),
                '"' => {
                    let start = line;
                    let mut s = String::from('"');
                    loop {
                        match chars.next() {
                            Some('\\') => s.extend(chars.next()),
                            Some('"') => break,
                            Some(c) => s.push(c),
                            None => return Err(BhumanError::at(start, "unterminated string")),
                        }
                    }
                    line += s.matches('\n').count();
                    s.push('"');
                    push(s, start);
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
                    push(s, line);
                }
            }
        }
        // Errors at the end point at the last line that holds something.
        let last_line = out.last().map_or(1, |t| t.line);
        Ok((out, last_line))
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
        let text = c.to_cfg().unwrap();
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
        assert_eq!(
            e.to_string(),
            "no cameraRotationCorrections.upper.y: add it, like y = 0deg;"
        );
        let e = BhumanCalibration::parse("bodyRotationCorrection = {x = 0deg;\n y = 0deg;}")
            .unwrap_err();
        assert_eq!(e.to_string(), "line 2: unexpected end of file");
    }

    const GOOD: &str =
        "cameraRotationCorrections = {\n  upper = {x = 0deg; y = 0deg; z = 0deg;};\n  \
                        lower = {x = 1.25deg; y = -2.5deg; z = 0deg;};\n};\n\
                        bodyRotationCorrection = {x = 0deg; y = 0deg;};\n";

    /// Issue 22: `1e308rad` is finite but 1.7e310 degrees is not; it was read as infinity
    /// and written back as `infdeg`, which no later read accepted.
    #[test]
    fn angles_that_are_no_finite_correction_are_refused_with_their_line() {
        for (bad, shown) in [
            ("1e308rad", "1e308rad"),
            ("1e400deg", "1e400deg"),
            ("NaN", "NaN"),
            ("-inf", "-inf"),
            ("infdeg", "infdeg"),
            ("181deg", "181deg"),
            ("4rad", "4rad"),
        ] {
            let text = GOOD.replace("x = 1.25deg", &format!("x = {bad}"));
            let e = BhumanCalibration::parse(&text).unwrap_err();
            assert_eq!(e.line, Some(3), "{bad}: {e}");
            assert_eq!(
                e.to_string(),
                format!(
                    "line 3: cameraRotationCorrections.lower.x = {shown}: expected a finite \
                     angle within ±180deg, like 1.5deg"
                )
            );
        }
        assert!(BhumanCalibration::parse(&GOOD.replace("1.25deg", "-180deg")).is_ok());
    }

    #[test]
    fn a_calibration_that_is_no_finite_correction_is_not_written() {
        let good = BhumanCalibration::parse(GOOD).unwrap();
        for bad in [f64::NAN, f64::INFINITY, 1e308, -180.5] {
            let mut c = good;
            c.body_deg[1] = bad;
            let e = c.to_cfg().unwrap_err();
            assert!(
                e.problem.starts_with("bodyRotationCorrection.y would be "),
                "{e}"
            );
        }
        // The extremes that are allowed round-trip exactly.
        let mut c = good;
        c.upper_deg = [180.0, -180.0, 1e-7];
        let back = BhumanCalibration::parse(&c.to_cfg().unwrap()).unwrap();
        assert_eq!(back.upper_deg, [180.0, -180.0, 0.0]);
    }

    #[test]
    fn nesting_is_bounded_not_a_stack_overflow() {
        let deep = format!("a = {};", "{b = ".repeat(100_000));
        let e = BhumanCalibration::parse(&deep).unwrap_err();
        assert!(e.problem.contains("nested more than 32 deep"), "{e}");
        let deep = format!("a = {};", "[".repeat(100_000));
        assert!(BhumanCalibration::parse(&deep)
            .unwrap_err()
            .problem
            .contains("nested"));
    }
}
