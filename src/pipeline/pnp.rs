//! Stage g, second half (thesis §4.3.2): the camera pose from the correspondences with
//! OpenCV's solvePnPRansac, started from the matching's pose.

use super::corners::Correspondence;
use crate::geometry::{cv_from_camera, Camera, CameraView, Isometry, World};
use nalgebra::{UnitQuaternion, Vector3};
use opencv::core::{Mat, Point2f, Point3f, Vector};
use opencv::prelude::*;

/// RANSAC settings of the PnP.
#[derive(Debug, Clone, Copy)]
pub struct PnpParams {
    /// Reprojection distance for an inlier (px, at 640 px width).
    pub inlier_px: f64,
    /// RANSAC iterations.
    pub iterations: i32,
    /// Fewest correspondences for a solve.
    pub min_points: usize,
}

impl Default for PnpParams {
    fn default() -> Self {
        Self {
            inlier_px: 4.0,
            iterations: 200,
            min_points: 6,
        }
    }
}

/// A PnP pose with its support.
#[derive(Debug, Clone, Copy)]
pub struct PnpPose {
    /// The solved camera pose.
    pub pose: Isometry<World, Camera>,
    /// Correspondences within the inlier distance.
    pub inliers: usize,
    /// RMS reprojection error of the inliers (px).
    pub rms_px: f64,
}

/// Why no PnP pose was solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PnpError {
    /// Not enough points.
    #[error("only {found} line corners found, {required} needed for PnP")]
    TooFewPoints {
        /// Points given.
        found: usize,
        /// Points needed.
        required: usize,
    },
    /// OpenCV found no consistent pose.
    #[error("PnP found no pose consistent with the line corners")]
    NoConsensus,
    /// OpenCV failed.
    #[error("PnP failed in OpenCV: {0}")]
    OpenCv(String),
}

/// Solves the camera pose from correspondences, starting at `guess`.
pub fn solve_pnp(
    points: &[Correspondence],
    view_guess: &CameraView,
    params: &PnpParams,
) -> Result<PnpPose, PnpError> {
    if points.len() < params.min_points {
        return Err(PnpError::TooFewPoints {
            found: points.len(),
            required: params.min_points,
        });
    }
    solve(points, view_guess, params).map_err(|e| PnpError::OpenCv(e.to_string()))?
}

fn solve(
    points: &[Correspondence],
    guess: &CameraView,
    params: &PnpParams,
) -> opencv::Result<Result<PnpPose, PnpError>> {
    let object: Vector<Point3f> = points
        .iter()
        .map(|p| Point3f::new(p.world.x as f32, p.world.y as f32, 0.0))
        .collect();
    let image: Vector<Point2f> = points
        .iter()
        .map(|p| Point2f::new(p.pixel.x as f32, p.pixel.y as f32))
        .collect();
    let k = guess.intrinsics.matrix();
    let k_rows = [
        [k[(0, 0)], k[(0, 1)], k[(0, 2)]],
        [k[(1, 0)], k[(1, 1)], k[(1, 2)]],
        [k[(2, 0)], k[(2, 1)], k[(2, 2)]],
    ];
    let camera = Mat::from_slice_2d(&k_rows)?;
    let dist = Mat::from_slice(&guess.intrinsics.distortion)?.try_clone()?;
    // The guess: cv_from_world as a Rodrigues vector and a translation.
    let cv_from_world = cv_from_camera() * guess.world_from_camera.inverse();
    let r = cv_from_world.inner.rotation.scaled_axis();
    let t = cv_from_world.inner.translation.vector;
    let mut rvec = Mat::from_slice(&[r.x, r.y, r.z])?.try_clone()?;
    let mut tvec = Mat::from_slice(&[t.x, t.y, t.z])?.try_clone()?;
    let mut inliers = Mat::default();
    let scale = guess.intrinsics.resolution_scale();
    let ok = opencv::calib3d::solve_pnp_ransac(
        &object,
        &image,
        &camera,
        &dist,
        &mut rvec,
        &mut tvec,
        true,
        params.iterations,
        (params.inlier_px * scale) as f32,
        0.99,
        &mut inliers,
        opencv::calib3d::SOLVEPNP_ITERATIVE,
    )?;
    let count = inliers.rows().max(0) as usize;
    if !ok || count < params.min_points.min(points.len()) {
        return Ok(Err(PnpError::NoConsensus));
    }
    let rv = read3(&rvec)?;
    let tv = read3(&tvec)?;
    let rotation = UnitQuaternion::from_scaled_axis(rv);
    let cv_from_world: Isometry<crate::geometry::CameraCv, World> =
        Isometry::from_parts(tv, rotation);
    let pose = (cv_from_camera().inverse() * cv_from_world).inverse();
    let view = CameraView::new(guess.intrinsics, pose);
    let mut sum = 0.0;
    let mut n = 0usize;
    for p in points {
        if let Some(q) = view.project(&crate::geometry::Point::new(p.world.x, p.world.y, 0.0)) {
            let e = (q - p.pixel).norm();
            if e <= params.inlier_px * scale {
                sum += e * e;
                n += 1;
            }
        }
    }
    Ok(Ok(PnpPose {
        pose,
        inliers: count,
        rms_px: if n > 0 {
            (sum / n as f64).sqrt()
        } else {
            f64::INFINITY
        },
    }))
}

/// Three doubles from a 3×1 or 1×3 Mat.
fn read3(m: &Mat) -> opencv::Result<Vector3<f64>> {
    let d = m.data_typed::<f64>()?;
    Ok(Vector3::new(d[0], d[1], d[2]))
}
