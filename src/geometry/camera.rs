//! Pinhole intrinsics with OpenCV's five distortion coefficients, and a camera placed in the
//! world. Our camera frame (x forward) is turned into OpenCV's (z forward) by one function,
//! [`cv_from_camera`], used everywhere projection happens.

use super::frames::{Camera, CameraCv, Isometry, Point, World};
use nalgebra::{Matrix3, Point2, Rotation3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A pixel position: x right, y down, origin at the top-left pixel's centre.
pub type Pixel = Point2<f64>;

/// The rotation from our camera frame to OpenCV's: x_cv = -y, y_cv = -z, z_cv = x.
pub fn cv_from_camera() -> Isometry<CameraCv, Camera> {
    let m = Matrix3::new(0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0);
    Isometry::rotation(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(m),
    ))
}

/// Intrinsics of one camera at one resolution, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// OpenCV k1, k2, p1, p2, k3.
    #[serde(default)]
    pub distortion: [f64; 5],
}

/// The frame width (px) that pixel tuning is stated at: bounds, windows and spacings in
/// pixels are for a 640 px wide frame and grow with the width, so the same field detail gets
/// the same tolerance at 1280 px.
pub const REFERENCE_WIDTH_PX: f64 = 640.0;

/// How many pixels of a frame `width_px` wide span one pixel of the reference width.
pub fn resolution_scale(width_px: u32) -> f64 {
    width_px as f64 / REFERENCE_WIDTH_PX
}

impl Intrinsics {
    /// How many of this camera's pixels span one pixel of the reference width.
    pub fn resolution_scale(&self) -> f64 {
        resolution_scale(self.width)
    }

    /// The NAO V6 upper camera at 640×480 (B-Human/HULKs empirical 54.7° × 42.5° field of
    /// view, docs/nao-facts.md#intrinsics), scaled to `width`×`height`.
    pub fn nao_v6_upper(width: u32, height: u32) -> Self {
        let s = resolution_scale(width);
        Self {
            width,
            height,
            fx: 618.7 * s,
            fy: 617.2 * s,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
            distortion: [0.0; 5],
        }
    }

    /// The same camera at a different resolution (the NAO sensor bins 1280×960 to 640×480).
    pub fn scaled(&self, width: u32, height: u32) -> Self {
        let s = width as f64 / self.width as f64;
        Self {
            width,
            height,
            fx: self.fx * s,
            fy: self.fy * s,
            cx: (self.cx + 0.5) * s - 0.5,
            cy: (self.cy + 0.5) * s - 0.5,
            distortion: self.distortion,
        }
    }

    /// The 3×3 camera matrix K.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Whether any distortion coefficient is set.
    #[inline]
    pub fn has_distortion(&self) -> bool {
        self.distortion.iter().any(|&k| k != 0.0)
    }

    /// Applies OpenCV's distortion model to a normalised image point (x/z, y/z).
    #[inline]
    pub fn distort(&self, n: Vector2<f64>) -> Vector2<f64> {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Inverts [`Self::distort_within_range`] by fixed-point iteration (converges for NAO-like
    /// lenses).
    pub fn undistort(&self, d: Vector2<f64>) -> Vector2<f64> {
        if !self.has_distortion() {
            return d;
        }
        let mut n = d;
        for _ in 0..30 {
            let err = self.distort_within_range(n) - d;
            if err.norm() < 1e-12 {
                break;
            }
            n -= err;
        }
        n
    }

    /// Projects a point in OpenCV's camera frame to a pixel; `None` behind the camera.
    pub fn project_cv(&self, p: &Vector3<f64>) -> Option<Pixel> {
        if p.z <= 1e-9 {
            return None;
        }
        let d = self.distort_within_range(Vector2::new(p.x / p.z, p.y / p.z));
        Some(Pixel::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy))
    }

    /// Square of the normalised radius beyond which the distortion polynomial is not trusted:
    /// [`LENS_RANGE`] times the radius of the image corner farthest from the principal point.
    fn lens_range_squared(&self) -> f64 {
        let rx = self.cx.max(self.width as f64 - self.cx) / self.fx;
        let ry = self.cy.max(self.height as f64 - self.cy) / self.fy;
        LENS_RANGE * LENS_RANGE * (rx * rx + ry * ry)
    }

    /// [`Self::distort`] inside the lens range ([`LENS_RANGE`]); beyond it the distortion at the range
    /// is carried outward along the same ray. The polynomial, fitted to the image, folds back
    /// far outside it: a point 70° off the axis would land inside the frame (a field-corner
    /// view put the centre circle, far to the camera's side, on the carpet in front of it).
    /// Carried outward, such a point lands far outside the frame, where it belongs.
    #[inline]
    pub fn distort_within_range(&self, n: Vector2<f64>) -> Vector2<f64> {
        if !self.has_distortion() {
            return n;
        }
        let (r2, range2) = (n.norm_squared(), self.lens_range_squared());
        if r2 <= range2 {
            self.distort(n)
        } else {
            let shrink = (range2 / r2).sqrt();
            self.distort(n * shrink) / shrink
        }
    }

    /// The viewing ray of a pixel in OpenCV's camera frame, with z = 1.
    pub fn ray_cv(&self, pixel: &Pixel) -> Vector3<f64> {
        let d = Vector2::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy);
        let n = self.undistort(d);
        Vector3::new(n.x, n.y, 1.0)
    }

    /// Whether a pixel lies inside the image, `margin` px away from the border.
    pub fn contains(&self, p: &Pixel, margin: f64) -> bool {
        p.x >= margin
            && p.y >= margin
            && p.x <= self.width as f64 - 1.0 - margin
            && p.y <= self.height as f64 - 1.0 - margin
    }
}

/// How far beyond the image corners (as a multiple of their radius from the principal point,
/// in normalised coordinates) the distortion polynomial is applied as it is: well past the
/// frame, and short of where NAO lens polynomials fold back (about twice the corner radius).
pub const LENS_RANGE: f64 = 1.5;

/// A camera with intrinsics standing at a pose in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    /// Intrinsics of the frames.
    pub intrinsics: Intrinsics,
    /// Where the camera stands: maps camera coordinates to world coordinates.
    pub world_from_camera: Isometry<World, Camera>,
    cv_from_world: Isometry<CameraCv, World>,
    /// `cv_from_world` as a rotation matrix and translation: a projection is then nine
    /// multiplications, not a quaternion turn (projections are most of the fine fit's work).
    cv_rotation: Matrix3<f64>,
    cv_translation: Vector3<f64>,
}

impl CameraView {
    /// A camera at `world_from_camera`.
    pub fn new(intrinsics: Intrinsics, world_from_camera: Isometry<World, Camera>) -> Self {
        let cv_from_world = cv_from_camera() * world_from_camera.inverse();
        Self {
            intrinsics,
            world_from_camera,
            cv_from_world,
            cv_rotation: cv_from_world
                .inner
                .rotation
                .to_rotation_matrix()
                .into_inner(),
            cv_translation: cv_from_world.inner.translation.vector,
        }
    }

    /// Projects a world point to a pixel; `None` behind the camera.
    pub fn project(&self, p: &Point<World>) -> Option<Pixel> {
        self.intrinsics.project_cv(&self.to_cv(p))
    }

    /// The point in OpenCV's camera frame (for depth tests).
    pub fn to_cv(&self, p: &Point<World>) -> Vector3<f64> {
        self.cv_rotation * p.inner.coords + self.cv_translation
    }

    /// The world-frame direction of the ray through a pixel (not normalised).
    pub fn ray_world(&self, pixel: &Pixel) -> Vector3<f64> {
        let ray_cv = self.intrinsics.ray_cv(pixel);
        self.cv_from_world.inner.rotation.inverse() * ray_cv
    }

    /// The homography from the ground plane (x, y, 1) in the world to undistorted normalised
    /// image coordinates (x/z, y/z, 1) in OpenCV's frame: H = [r1 r2 t] of `cv_from_world`.
    /// Lens distortion acts after it, so it cancels between two poses of the same camera.
    pub fn ground_homography(&self) -> Matrix3<f64> {
        let m = self.cv_from_world.inner.to_homogeneous();
        Matrix3::new(
            m[(0, 0)],
            m[(0, 1)],
            m[(0, 3)],
            m[(1, 0)],
            m[(1, 1)],
            m[(1, 3)],
            m[(2, 0)],
            m[(2, 1)],
            m[(2, 3)],
        )
    }

    /// The optical centre in the world.
    pub fn centre(&self) -> Point<World> {
        self.world_from_camera.origin()
    }

    /// Where the ray through a pixel meets the ground (z = 0), if it does in front of the
    /// camera and closer than `max_distance_mm`.
    pub fn ground_point(&self, pixel: &Pixel, max_distance_mm: f64) -> Option<Point2<f64>> {
        let ray = self.ray_world(pixel);
        let c = self.centre().inner;
        if ray.z >= -1e-9 {
            return None;
        }
        let t = -c.z / ray.z;
        let g = c.coords + ray * t;
        let horizontal = ((g.x - c.x).powi(2) + (g.y - c.y).powi(2)).sqrt();
        (horizontal <= max_distance_mm).then_some(Point2::new(g.x, g.y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::EulerZyx;

    fn view(distortion: [f64; 5]) -> CameraView {
        let intrinsics = Intrinsics {
            distortion,
            ..Intrinsics::nao_v6_upper(640, 480)
        };
        let rotation = EulerZyx::from_degrees(180.0, 20.0, 1.0).rotation();
        CameraView::new(
            intrinsics,
            Isometry::from_parts(Vector3::new(-1500.0, 100.0, 480.0), rotation),
        )
    }

    #[test]
    fn optical_axis_projects_to_the_principal_point() {
        let v = view([0.0; 5]);
        let ahead = v.world_from_camera * Point::<Camera>::new(2000.0, 0.0, 0.0);
        let px = v.project(&ahead).unwrap();
        assert!((px - Pixel::new(320.0, 240.0)).norm() < 1e-9);
        // Left in our frame is left in the image (smaller x); up is up (smaller y).
        let left = v.world_from_camera * Point::<Camera>::new(2000.0, 100.0, 100.0);
        let px = v.project(&left).unwrap();
        assert!(px.x < 320.0 && px.y < 240.0, "{px:?}");
    }

    #[test]
    fn ground_point_inverts_projection_with_distortion() {
        let v = view([-0.08, 0.03, 0.001, -0.0005, 0.0]);
        for &(x, y) in &[(-3000.0, 200.0), (-2000.0, -900.0), (-4200.0, 1500.0)] {
            let p = Point::<World>::new(x, y, 0.0);
            let px = v.project(&p).unwrap();
            let g = v.ground_point(&px, 1e9).unwrap();
            assert!((g - Point2::new(x, y)).norm() < 1e-6, "{x},{y} -> {g:?}");
        }
    }

    #[test]
    fn points_far_off_the_axis_do_not_fold_into_the_frame() {
        // A lens from the suite whose polynomial folds back about 65° off the axis.
        let v = view([0.0056, -0.0109, -0.0004, -0.0005, 0.0]);
        let c = v.intrinsics;
        let off_axis = |deg: f64| {
            let a = deg.to_radians();
            v.world_from_camera * Point::<Camera>::new(3000.0 * a.cos(), 3000.0 * a.sin(), 0.0)
        };
        // 72° to the left: the bare polynomial puts it near the image centre.
        let n = Vector2::new(-(72f64.to_radians().tan()), 0.0);
        let folded = c.distort(n);
        assert!(c.contains(
            &Pixel::new(c.fx * folded.x + c.cx, c.fy * folded.y + c.cy),
            0.0
        ));
        let far = v.project(&off_axis(72.0)).unwrap();
        assert!(far.x < -1000.0, "{far:?}");
        // Projections keep their order outward across the range, and the frame is untouched.
        let xs: Vec<f64> = (20..89)
            .map(|d| v.project(&off_axis(d as f64)).unwrap().x)
            .collect();
        assert!(xs.windows(2).all(|w| w[1] < w[0]), "{xs:?}");
        for corner in [Pixel::new(0.0, 0.0), Pixel::new(639.0, 479.0)] {
            let ray = c.ray_cv(&corner);
            let back = c.project_cv(&ray).unwrap();
            assert!((back - corner).norm() < 1e-6, "{corner:?} -> {back:?}");
        }
    }
}
