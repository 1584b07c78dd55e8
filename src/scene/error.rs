//! What can be wrong with a scene: one error type that names the file and, where the problem
//! sits at one place in it, the line; the problem itself carries the numbers.

use crate::calibration::{FrameProblem, PoseProblem};
use crate::files::{echo, echo_path, echo_words};
use std::fmt;
use std::path::PathBuf;

/// A scene that cannot be calibrated from, located in its file.
#[derive(Debug)]
pub struct SceneError {
    /// The scene file, as given.
    pub file: PathBuf,
    /// 1-based line in it, when the problem sits at one place.
    pub line: Option<usize>,
    /// What is wrong.
    pub problem: SceneProblem,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{line}: {}", echo_path(&self.file), self.problem),
            None => write!(f, "{}: {}", echo_path(&self.file), self.problem),
        }
    }
}

impl std::error::Error for SceneError {}

/// What is wrong with a scene. Views are numbered from 1 in the order of the file.
#[derive(Debug, thiserror::Error)]
pub enum SceneProblem {
    /// The scene file does not exist.
    #[error("scene file not found (looked in {})", echo_path(looked_in))]
    NotFound {
        /// The absolute path that was tried.
        looked_in: PathBuf,
    },
    /// The scene file is not a regular file, too large or unreadable.
    #[error("scene file {0}")]
    File(crate::files::ReadProblem),
    /// TOML syntax, a wrong type, a missing or unknown key.
    #[error("{}", echo_words(&format!("{table}{message}")))]
    Toml {
        /// The table header above the problem, like "[camera] ", or empty.
        table: String,
        /// The parser's message, on one line.
        message: String,
    },
    /// A value outside its valid range.
    #[error("{} = {}: expected {expected}", echo(key), echo(value))]
    Invalid {
        /// Where the value sits, like "[camera] fx".
        key: String,
        /// The value as read.
        value: String,
        /// What would be valid.
        expected: String,
    },
    /// `[field]` names no preset and lacks a dimension.
    #[error(
        "[field] has no {key}: give preset = \"spl2020\" or \"spl2019\" (dimensions may then \
         override it), or every dimension"
    )]
    FieldMissing {
        /// The missing dimension.
        key: String,
    },
    /// `[field]` dimensions that do not make a field.
    #[error("[field] {reason}")]
    Field {
        /// Why, with the numbers.
        reason: String,
    },
    /// The scene has no `[[view]]`.
    #[error("no [[view]]: expected at least one view with an image and a pose")]
    NoViews,
    /// More `[[view]]`s than a calibration takes.
    #[error(
        "{count} [[view]] entries, more than the {max} a calibration takes: keep the views at \
         distinct head poses (the daemon collects 10)"
    )]
    TooManyViews {
        /// Views in the file.
        count: usize,
        /// [`crate::calibration::MAX_VIEWS`].
        max: usize,
    },
    /// A view with both or neither pose form.
    #[error(
        "view {view}: {found}; expected either [view.pose] or [view.robot] with [view.joints]"
    )]
    PoseForm {
        /// The view's number.
        view: usize,
        /// What the view has instead.
        found: &'static str,
    },
    /// Some leg joints given but not the whole pitch chain.
    #[error(
        "view {view} [view.joints]: leg joints given without {missing}; expected the hip, knee \
         and ankle pitch of both legs (l_ and r_) or no leg joint at all"
    )]
    PartialLegs {
        /// The view's number.
        view: usize,
        /// The missing keys.
        missing: String,
    },
    /// A nominal pose that cannot show the field.
    #[error("view {view} nominal pose: {problem}")]
    Pose {
        /// The view's number.
        view: usize,
        /// Why.
        problem: PoseProblem,
    },
    /// A view's image cannot be used.
    #[error("view {view} image \"{}\": {problem}", echo(image))]
    Image {
        /// The view's number.
        view: usize,
        /// The image as the scene names it.
        image: String,
        /// Why.
        problem: ImageProblem,
    },
}

/// Why an image cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ImageProblem {
    /// Missing, not a regular file, too large or unreadable.
    #[error("file {0}")]
    File(crate::files::ReadProblem),
    /// Not a PNG or JPEG that decodes.
    #[error("not a readable PNG or JPEG image ({cause})")]
    Corrupt {
        /// The decoder's reason.
        cause: String,
    },
    /// A resolution other than `[camera]`'s.
    #[error(
        "image is {width}×{height} px, expected {expected_width}×{expected_height} px as \
         [camera] width and height say"
    )]
    WrongSize {
        /// Width of the file (px).
        width: u32,
        /// Height of the file (px).
        height: u32,
        /// `[camera] width`.
        expected_width: u32,
        /// `[camera] height`.
        expected_height: u32,
    },
    /// A JPEG that stops before its end-of-image marker: part of the frame is missing.
    #[error(
        "the JPEG stops before its end (no end-of-image marker): the file is cut off; copy it \
         again from the robot"
    )]
    Truncated,
    /// Larger than any frame, with no `[camera]` size to judge it by.
    #[error("image is {width}×{height} px, more than the {max} px a side a frame can be")]
    TooLarge {
        /// Width in the header (px).
        width: u32,
        /// Height in the header (px).
        height: u32,
        /// The cap (px).
        max: u32,
    },
    /// The content cannot be calibrated from.
    #[error("{0}")]
    Frame(FrameProblem),
}
