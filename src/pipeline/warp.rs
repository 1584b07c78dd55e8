//! Stage a (thesis §4, first step of the inner pipeline): the bird's-eye view. The frame is
//! resampled onto the field plane as the nominal pose sees it, so that far and near lines
//! get similar widths and field lines meet almost at right angles. The map goes through the
//! full camera model, so lens distortion is taken out in the same step as the homography.

use crate::cv::{gray_from_mat, mat_from_gray};
use crate::geometry::{CameraView, Pixel};
use image::GrayImage;
use nalgebra::{Point2, Vector2};
use opencv::core::{Mat, Scalar, BORDER_CONSTANT};

/// How the bird's-eye view is laid out.
#[derive(Debug, Clone, Copy)]
pub struct BirdsEyeParams {
    /// Ground size of one bird's-eye pixel (mm).
    pub mm_per_px: f64,
    /// Ground farther from the camera than this is left out (mm).
    pub max_distance_mm: f64,
    /// Longest side of the bird's-eye image (px); the scale grows to keep within it.
    pub max_side_px: u32,
    /// Ground outside this world rectangle `[x_min, x_max, y_min, y_max]` is left out (mm):
    /// the carpet with a margin, so walls and floor beyond it cost nothing.
    pub ground_limit: Option<[f64; 4]>,
}

impl Default for BirdsEyeParams {
    fn default() -> Self {
        Self {
            mm_per_px: 10.0,
            max_distance_mm: 7000.0,
            max_side_px: 720,
            ground_limit: None,
        }
    }
}

impl BirdsEyeParams {
    /// The nearest ground point inside [`Self::ground_limit`].
    fn clip(&self, g: Point2<f64>) -> Point2<f64> {
        match self.ground_limit {
            Some([x0, x1, y0, y1]) => Point2::new(g.x.clamp(x0, x1), g.y.clamp(y0, y1)),
            None => g,
        }
    }
}

/// The frame resampled onto the field plane under a pose.
#[derive(Debug, Clone)]
pub struct BirdsEye {
    /// Resampled brightness.
    pub image: GrayImage,
    /// 255 where the bird's-eye pixel sees the frame, 0 elsewhere.
    pub valid: GrayImage,
    /// Ground size of one pixel (mm).
    pub mm_per_px: f64,
    /// The camera pose the view was made with.
    pub view: CameraView,
    /// Ground point (world, mm) of pixel (0, 0).
    origin: Point2<f64>,
    /// Ground direction of the +x pixel axis (the camera's right).
    e_u: Vector2<f64>,
    /// Ground direction of the +y pixel axis (toward the camera).
    e_v: Vector2<f64>,
}

/// Why no bird's-eye view can be made.
#[derive(Debug, thiserror::Error)]
pub enum WarpError {
    /// The pose sees too little ground.
    #[error("the nominal pose sees no field ground within {max_distance_mm} mm (camera looking at the sky?)")]
    NoGround {
        /// The distance limit used.
        max_distance_mm: f64,
    },
    /// OpenCV refused.
    #[error("bird's-eye warp failed in OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// Spacing of the nodes at which the warp map is projected exactly (bird's-eye px); the
/// map is interpolated between them, far below a frame pixel's error.
const MAP_NODE_STEP_PX: usize = 4;

/// Frame pixels sampled per side when looking for the ground the frame sees.
const REGION_SAMPLES: usize = 24;

impl BirdsEye {
    /// Ground point (world, mm) of a bird's-eye pixel.
    pub fn ground_of(&self, px: &Point2<f64>) -> Point2<f64> {
        self.origin + (self.e_u * px.x + self.e_v * px.y) * self.mm_per_px
    }

    /// Bird's-eye pixel of a ground point.
    pub fn px_of(&self, g: &Point2<f64>) -> Point2<f64> {
        let d = (g - self.origin) / self.mm_per_px;
        Point2::new(d.dot(&self.e_u), d.dot(&self.e_v))
    }

    /// The frame pixel a bird's-eye pixel was taken from.
    pub fn frame_pixel_of(&self, px: &Point2<f64>) -> Option<Pixel> {
        let g = self.ground_of(px);
        self.view
            .project(&crate::geometry::Point::new(g.x, g.y, 0.0))
    }

    /// Width and height (px).
    pub fn size(&self) -> (u32, u32) {
        self.image.dimensions()
    }
}

/// Resamples `frame` onto the ground as `view` sees it.
pub fn warp_to_birds_eye(
    frame: &GrayImage,
    view: &CameraView,
    params: &BirdsEyeParams,
) -> Result<BirdsEye, WarpError> {
    // 1. Axes: +x to the camera's right, +y back toward the camera, both on the ground.
    let forward = view.world_from_camera.inner.rotation * nalgebra::Vector3::x();
    let f = Vector2::new(forward.x, forward.y);
    let f = if f.norm() > 1e-6 {
        f.normalize()
    } else {
        Vector2::x()
    };
    let e_u = Vector2::new(f.y, -f.x);
    let e_v = -f;
    // 2. Region: the ground seen by a grid of frame pixels, out to the distance limit.
    let c = view.centre();
    let c = Point2::new(c.x(), c.y());
    let (w, h) = (view.intrinsics.width as f64, view.intrinsics.height as f64);
    let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for i in 0..=REGION_SAMPLES {
        for j in 0..=REGION_SAMPLES {
            let px = Pixel::new(
                (w - 1.0) * i as f64 / REGION_SAMPLES as f64,
                (h - 1.0) * j as f64 / REGION_SAMPLES as f64,
            );
            let g = view.ground_point(&px, params.max_distance_mm).or_else(|| {
                // Rays beyond the limit still bound the region at the limit.
                let ray = view.ray_world(&px);
                (ray.z < 0.0).then(|| {
                    let d = Vector2::new(ray.x, ray.y).normalize();
                    c + d * params.max_distance_mm
                })
            });
            if let Some(g) = g.map(|g| params.clip(g)) {
                let d = g - c;
                let (u, v) = (d.dot(&e_u), d.dot(&e_v));
                u0 = u0.min(u);
                u1 = u1.max(u);
                v0 = v0.min(v);
                v1 = v1.max(v);
            }
        }
    }
    if u0 >= u1 || v0 >= v1 {
        return Err(WarpError::NoGround {
            max_distance_mm: params.max_distance_mm,
        });
    }
    let side_mm = (u1 - u0).max(v1 - v0);
    let mm_per_px = params.mm_per_px.max(side_mm / params.max_side_px as f64);
    let (bw, bh) = (
        ((u1 - u0) / mm_per_px).ceil() as i32 + 1,
        ((v1 - v0) / mm_per_px).ceil() as i32 + 1,
    );
    let origin = c + e_u * u0 + e_v * v0;
    // 3. The map: each bird's-eye pixel's ground point projected into the frame. The
    // projection is smooth, so it is computed on a grid of nodes and interpolated between.
    // Pixels that see no frame read frame pixel (0, 0) and are blacked out after the remap:
    // OpenCV's constant border costs a slow path per such pixel.
    let (bwu, bhu) = (bw as usize, bh as usize);
    let (nx, ny) = (
        bwu.div_ceil(MAP_NODE_STEP_PX) + 1,
        bhu.div_ceil(MAP_NODE_STEP_PX) + 1,
    );
    let nodes: Vec<Option<Pixel>> = (0..ny)
        .flat_map(|j| (0..nx).map(move |i| (i, j)))
        .map(|(i, j)| {
            let (x, y) = ((i * MAP_NODE_STEP_PX) as f64, (j * MAP_NODE_STEP_PX) as f64);
            let g = origin + (e_u * x + e_v * y) * mm_per_px;
            view.project(&crate::geometry::Point::new(g.x, g.y, 0.0))
        })
        .collect();
    let step = MAP_NODE_STEP_PX as f64;
    let (max_x, max_y) = (
        view.intrinsics.width as f64 - 1.0,
        view.intrinsics.height as f64 - 1.0,
    );
    // The map and the resampling of a band of rows: the image and its valid mask.
    let band = |rows: std::ops::Range<usize>| -> Result<(Vec<u8>, Vec<u8>), WarpError> {
        let len = rows.len() * bwu;
        let (mut map_x, mut map_y, mut valid) =
            (vec![0.0f32; len], vec![0.0f32; len], vec![0u8; len]);
        for y in rows.clone() {
            let (j, fy) = (y / MAP_NODE_STEP_PX, (y % MAP_NODE_STEP_PX) as f64 / step);
            let (top_nodes, bottom_nodes) = (&nodes[j * nx..(j + 1) * nx], &nodes[(j + 1) * nx..]);
            let row = (y - rows.start) * bwu;
            let along_v = e_v * y as f64;
            let inside = row_span(
                origin + along_v * mm_per_px,
                e_u * mm_per_px,
                c,
                params,
                bwu,
            );
            // One node cell at a time: its four nodes serve up to MAP_NODE_STEP_PX pixels.
            for i in 0..bwu.div_ceil(MAP_NODE_STEP_PX) {
                let (Some(a), Some(b), Some(d), Some(e)) = (
                    top_nodes[i],
                    top_nodes[i + 1],
                    bottom_nodes[i],
                    bottom_nodes[i + 1],
                ) else {
                    continue;
                };
                let x0 = i * MAP_NODE_STEP_PX;
                for x in x0.max(inside.0)..(x0 + MAP_NODE_STEP_PX).min(bwu).min(inside.1) {
                    // A pixel off the span's ends by two or more lies a pixel inside the limits.
                    let sure = x >= inside.0 + 3 && x + 4 <= inside.1;
                    if !sure {
                        let g = origin + (e_u * x as f64 + along_v) * mm_per_px;
                        if (g - c).norm() > params.max_distance_mm || params.clip(g) != g {
                            continue;
                        }
                    }
                    let fx = (x - x0) as f64 / step;
                    let top = a.coords * (1.0 - fx) + b.coords * fx;
                    let bottom = d.coords * (1.0 - fx) + e.coords * fx;
                    let p = top * (1.0 - fy) + bottom * fy;
                    if p.x >= 0.0 && p.y >= 0.0 && p.x <= max_x && p.y <= max_y {
                        map_x[row + x] = p.x as f32;
                        map_y[row + x] = p.y as f32;
                        valid[row + x] = 255;
                    }
                }
            }
        }
        if len == 0 {
            return Ok((Vec::new(), valid));
        }
        // 4. Resample.
        let src = mat_from_gray(frame)?;
        let mut dst = Mat::default();
        let band_rows = rows.len() as i32;
        opencv::imgproc::remap(
            &src,
            &mut dst,
            &Mat::new_rows_cols_with_data(band_rows, bw, &map_x)?,
            &Mat::new_rows_cols_with_data(band_rows, bw, &map_y)?,
            opencv::imgproc::INTER_LINEAR,
            BORDER_CONSTANT,
            Scalar::all(0.0),
        )?;
        let mut image = gray_from_mat(&dst)?.into_raw();
        for (p, v) in image.iter_mut().zip(&valid) {
            if *v == 0 {
                *p = 0;
            }
        }
        Ok((image, valid))
    };
    // Two bands of rows, side by side when a core is spare.
    let mid = bhu.div_ceil(2);
    let bands = crate::pipeline::parallel::map(2, |k| band(if k == 0 { 0..mid } else { mid..bhu }));
    let (mut image, mut valid) = (Vec::with_capacity(bwu * bhu), Vec::with_capacity(bwu * bhu));
    for b in bands {
        let (i, v) = b?;
        image.extend(i);
        valid.extend(v);
    }
    let image = GrayImage::from_raw(bw as u32, bh as u32, image).expect("size matches");
    let valid = GrayImage::from_raw(bw as u32, bh as u32, valid).expect("size matches");
    Ok(BirdsEye {
        image,
        valid,
        mm_per_px,
        view: *view,
        origin,
        e_u,
        e_v,
    })
}

/// The pixels `x` of one bird's-eye row (ground `start + x · step`) within the distance limit
/// and the ground limit, widened by a pixel each side for rounding: `x` in `[lo, hi)`.
fn row_span(
    start: Point2<f64>,
    step: Vector2<f64>,
    c: Point2<f64>,
    params: &BirdsEyeParams,
    width: usize,
) -> (usize, usize) {
    // |start + x·step - c|² ≤ r²: a quadratic in x.
    let d = start - c;
    let (qa, qb, qc) = (
        step.norm_squared(),
        2.0 * d.dot(&step),
        d.norm_squared() - params.max_distance_mm.powi(2),
    );
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 || qa <= 0.0 {
        return (0, 0);
    }
    let root = disc.sqrt();
    let (mut lo, mut hi) = ((-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa));
    // Each side of the ground limit is a half-line in x.
    if let Some([x0, x1, y0, y1]) = params.ground_limit {
        for (p, s, min, max) in [(start.x, step.x, x0, x1), (start.y, step.y, y0, y1)] {
            if s.abs() < 1e-12 {
                if p < min || p > max {
                    return (0, 0);
                }
                continue;
            }
            let (a, b) = ((min - p) / s, (max - p) / s);
            lo = lo.max(a.min(b));
            hi = hi.min(a.max(b));
        }
    }
    if hi < lo {
        return (0, 0);
    }
    let lo = (lo.floor() - 1.0).max(0.0) as usize;
    let hi = ((hi.ceil() + 2.0).max(0.0) as usize).min(width);
    (lo.min(width), hi)
}

/// The bird's-eye picture for the debug folder (thesis figure 5.1b).
pub fn draw_birds_eye(b: &BirdsEye) -> image::RgbImage {
    crate::debug::to_rgb(&b.image)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{FieldDimensions, FieldModel};
    use crate::geometry::{Intrinsics, PoseRecord};
    use crate::sim::{render_field, Materials};

    /// A painted corner must land where the field says, in bird's-eye pixels.
    #[test]
    fn paint_lands_at_its_field_position() {
        let model = FieldModel::new(FieldDimensions::preset("spl2020").unwrap());
        let pose = PoseRecord {
            x_mm: -2600.0,
            y_mm: 600.0,
            z_mm: 480.0,
            yaw_deg: 160.0,
            pitch_deg: 18.0,
            roll_deg: 0.0,
        };
        let view = CameraView::new(Intrinsics::nao_v6_upper(640, 480), pose.to_isometry());
        let frame = render_field(&model, &view, &Materials::default());
        let b = warp_to_birds_eye(&frame, &view, &BirdsEyeParams::default()).unwrap();
        // The own goal area's front line (x = -3900) is paint; 200 mm beside it is not.
        let on = b.px_of(&Point2::new(-3900.0, 1000.0));
        let off = b.px_of(&Point2::new(-3700.0, 1000.0));
        let at = |p: Point2<f64>| b.image.get_pixel(p.x.round() as u32, p.y.round() as u32).0[0];
        assert!(at(on) > 150, "paint at {on:?} reads {}", at(on));
        assert!(at(off) < 120, "carpet at {off:?} reads {}", at(off));
        let back = b.ground_of(&on);
        assert!((back - Point2::new(-3900.0, 1000.0)).norm() < 1e-6);
    }

    /// The row spans that skip the per-pixel limit test must neither let a pixel beyond the
    /// limits in nor leave out one well inside them that sees the frame.
    #[test]
    fn valid_pixels_are_those_within_the_limits() {
        let model = FieldModel::new(FieldDimensions::preset("spl2020").unwrap());
        let pose = PoseRecord {
            x_mm: -2600.0,
            y_mm: 600.0,
            z_mm: 480.0,
            yaw_deg: 150.0,
            pitch_deg: 14.0,
            roll_deg: 2.0,
        };
        let view = CameraView::new(Intrinsics::nao_v6_upper(640, 480), pose.to_isometry());
        let frame = render_field(&model, &view, &Materials::default());
        let params = BirdsEyeParams {
            ground_limit: Some([-5200.0, 0.0, -3700.0, 3700.0]),
            max_distance_mm: 5000.0,
            ..BirdsEyeParams::default()
        };
        let b = warp_to_birds_eye(&frame, &view, &params).unwrap();
        let c = view.centre();
        let c = Point2::new(c.x(), c.y());
        let (w, h) = b.size();
        let (mut inside, mut checked) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                let g = b.ground_of(&Point2::new(x as f64, y as f64));
                let distance = (g - c).norm();
                let within = distance <= 5000.0 && params.clip(g) == g;
                let valid = b.valid.get_pixel(x, y).0[0] > 0;
                assert!(
                    within || !valid,
                    "pixel ({x}, {y}) beyond the limits is valid"
                );
                let deep = distance < 4970.0
                    && params.clip(g) == g
                    && g.x < -30.0
                    && g.x > -5170.0
                    && g.y.abs() < 3670.0;
                let seen = view
                    .project(&crate::geometry::Point::new(g.x, g.y, 0.0))
                    .is_some_and(|p| view.intrinsics.contains(&p, 3.0));
                if deep && seen {
                    checked += 1;
                    inside += valid as usize;
                }
            }
        }
        assert!(checked > 1000, "only {checked} pixels checked");
        assert_eq!(inside, checked, "pixels well inside the limits left out");
    }
}
