//! What the modules writing a team framework's own file share: the error that names the line
//! of an unreadable existing file, and the check that keeps every written angle readable.

/// Why a team framework's file was not read, or a calibration not written as one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{problem}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
pub struct TeamFileError {
    /// 1-based line of the problem, when it has one.
    pub line: Option<usize>,
    /// What was expected and found.
    pub problem: String,
}

impl TeamFileError {
    /// A problem on `line`.
    pub(super) fn at(line: usize, problem: impl Into<String>) -> Self {
        Self {
            line: Some(line),
            problem: problem.into(),
        }
    }

    /// A problem of the whole file, or of what would be written.
    pub(super) fn whole(problem: impl Into<String>) -> Self {
        Self {
            line: None,
            problem: problem.into(),
        }
    }
}

/// Refuses an angle that is not finite or beyond ±`limit`: written, it would make the next
/// read (ours and the framework's) fail, or turn the camera by nonsense.
pub(super) fn check_angle(
    name: &str,
    value: f64,
    limit: f64,
    unit: &str,
) -> Result<(), TeamFileError> {
    if value.is_finite() && value.abs() <= limit {
        Ok(())
    } else {
        Err(TeamFileError::whole(format!(
            "{name} would be {value}{unit}: the file holds finite angles within ±{limit}{unit} only"
        )))
    }
}

/// `value` as the shortest text that reads back to the same `f64`, never `-0`.
pub(super) fn number(value: f64) -> String {
    format!("{}", value + 0.0)
}
