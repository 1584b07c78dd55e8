//! The offline scene file (docs/conventions.md#scene-file): camera intrinsics, the field,
//! what to fit, optional gate bounds and one or more views, each an image with its nominal
//! pose given directly or through the NAO V6 kinematics.
//!
//! Two steps, like every config here: [`raw`] mirrors the TOML with spans, [`Scene::parse`]
//! validates it into typed values, naming the file, the line and the expected form of the
//! first wrong value. [`Scene::load_input`] then reads the images (relative to the scene
//! file), turns them to luma and checks them, so that every input error arrives before any
//! calibration work.
//!
//! ```no_run
//! let scene = nao_camcal::scene::Scene::from_file("samples/penalty-area/scene.toml".as_ref())?;
//! let input = scene.load_input()?;
//! assert_eq!(input.views.len(), scene.views.len());
//! # Ok::<(), nao_camcal::scene::SceneError>(())
//! ```

mod error;
mod images;
mod raw;
mod validate;
mod views;

pub use error::{ImageProblem, SceneError, SceneProblem};
pub(crate) use images::one_line;
pub use images::{decode_image, load_image, load_luma, MAX_IMAGE_BYTES, MAX_IMAGE_SIDE};

use crate::calibration::{check_frame, CalibrationInput, FitOptions, GateOptions, ViewInput};
use crate::field::{FieldDimensions, FieldModel};
use crate::files::{read_text, ReadProblem};
use crate::geometry::{Intrinsics, PoseRecord};
use crate::kinematics::{BodyState, CameraName, LegJoints, Placement};
use std::path::{Path, PathBuf};

/// A validated scene: everything but the pixels.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene file, as given.
    pub file: PathBuf,
    /// Intrinsics of every frame.
    pub intrinsics: Intrinsics,
    /// The field's dimensions (a preset, possibly with overrides).
    pub field: FieldDimensions,
    /// What the calibration may change.
    pub fit: FitOptions,
    /// Gate bounds: the defaults with `[gate]` overrides.
    pub gate: GateOptions,
    /// The views, in file order.
    pub views: Vec<SceneView>,
}

/// One validated view.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneView {
    /// The image as the scene names it (relative to the scene file), also the view's name.
    pub image: String,
    /// Where the image is read from.
    pub image_path: PathBuf,
    /// Line of the `image` key in the scene file.
    pub line: usize,
    /// Nominal `world_from_camera`.
    pub nominal: PoseRecord,
    /// Where the nominal pose came from.
    pub source: PoseSource,
}

/// How a view gives its nominal pose.
#[derive(Debug, Clone, PartialEq)]
pub enum PoseSource {
    /// `[view.pose]`, directly.
    Pose,
    /// `[view.robot]` and `[view.joints]`, through the NAO V6 kinematics.
    Kinematics {
        /// Where the robot stands.
        placement: Placement,
        /// Torso tilt, head joints and hip height used.
        body: BodyState,
        /// Which camera.
        camera: CameraName,
        /// Leg joints, when the scene gives them (left, right).
        legs: Option<(LegJoints, LegJoints)>,
    },
}

/// Largest scene file read (bytes): twenty views with their joints take about 10 KB.
pub const MAX_SCENE_BYTES: u64 = 1 << 20;

impl Scene {
    /// Reads and validates a scene file.
    pub fn from_file(file: &Path) -> Result<Scene, SceneError> {
        let text = read_text(file, MAX_SCENE_BYTES).map_err(|problem| SceneError {
            file: file.to_path_buf(),
            line: None,
            problem: match problem {
                ReadProblem::NotFound { looked_in } => SceneProblem::NotFound { looked_in },
                other => SceneProblem::File(other),
            },
        })?;
        Self::parse(&text, file)
    }

    /// Validates scene text; `file` names it in errors and anchors relative image paths.
    pub fn parse(text: &str, file: &Path) -> Result<Scene, SceneError> {
        validate::scene(text, file)
    }

    /// Reads every view's image, checks it and builds the calibration's input.
    pub fn load_input(&self) -> Result<CalibrationInput, SceneError> {
        let mut views = Vec::with_capacity(self.views.len());
        for (i, view) in self.views.iter().enumerate() {
            let image_error = |problem| SceneError {
                file: self.file.clone(),
                line: Some(view.line),
                problem: SceneProblem::Image {
                    view: i + 1,
                    image: view.image.clone(),
                    problem,
                },
            };
            let frame = load_luma(&view.image_path, &self.intrinsics).map_err(image_error)?;
            check_frame(&frame).map_err(|p| image_error(ImageProblem::Frame(p)))?;
            // From the kinematics the pose is taken as they give it, not through its
            // Euler angles: the same robot and joints give the same input bit for bit
            // wherever they come from (a scene file, the renderer, the daemon's joints).
            let (nominal, torso) = match &view.source {
                PoseSource::Kinematics {
                    placement,
                    body,
                    camera,
                    ..
                } => (
                    crate::kinematics::world_from_camera(placement, body, *camera),
                    Some(crate::kinematics::TorsoSplit::of(placement, body, *camera)),
                ),
                PoseSource::Pose => (view.nominal.to_isometry(), None),
            };
            views.push(ViewInput {
                name: view.image.clone(),
                frame,
                nominal,
                torso,
            });
        }
        Ok(CalibrationInput {
            params: crate::calibration::CalibrationParams::default(),
            intrinsics: self.intrinsics,
            field: FieldModel::new(self.field),
            fit: self.fit,
            gate: self.gate,
            views,
        })
    }
}

#[cfg(test)]
mod tests;
