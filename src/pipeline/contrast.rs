//! Stage i, check: does the fitted model lie on painted lines?
//!
//! The fine stage takes any rising edge followed by a falling one near a model sample as the
//! stripe. In a dark, noisy frame such pairs are found almost anywhere (a harsh hall, seed
//! 20009: 97 % of the samples at a pose 3.3° off, 98 % at the true pose), and a shadow's edge
//! beside a line makes them line up, so support and RMS cannot tell a line from no line.
//! The brightness *at the fitted projection*, averaged over a line's samples, can: one pose
//! places all of a line's samples, so the noise that picked each sample's own stripe
//! averages out, and a painted line shows as a stripe brighter than the carpet on both
//! sides. The carpet is read beyond the last window the fine stage searched, where that
//! choice of samples did not look.

use super::measure::{local_geometry, neighbour_spacing_px, Feature, FrameSampler, StripePoint};
use crate::field::FieldModel;
use crate::geometry::CameraView;

/// Where the stripe and the carpet beside it are read, at 640 px width (scaled with it).
#[derive(Debug, Clone, Copy)]
pub struct ContrastParams {
    /// The stripe is read across this share of its projected width, about its centre.
    pub interior_share: f64,
    /// The carpet is read from this far beyond the stripe's projected edge (px): past the
    /// fine stage's last search window and the edges' blur.
    pub gap_px: f64,
    /// ... over this width (px).
    pub band_px: f64,
}

impl Default for ContrastParams {
    fn default() -> Self {
        Self {
            interior_share: 0.5,
            gap_px: 5.0,
            band_px: 2.0,
        }
    }
}

/// How much brighter one feature's stripe is than the carpet on each side, over its samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StripeContrast {
    /// The painted shape.
    pub feature: Feature,
    /// Samples read.
    pub samples: usize,
    /// Mean stripe-minus-carpet brightness on the side against the image normal and on the
    /// side along it (grey levels).
    pub mean: [f64; 2],
    /// Standard error of each mean (grey levels).
    pub standard_error: [f64; 2],
}

impl StripeContrast {
    /// The brighter side's mean contrast, less `k` standard errors (−∞ from fewer than three
    /// samples). Only one side must be carpet: beyond a far line may lie a goal's net, a
    /// board or a robot.
    pub fn brighter_side(&self, k: f64) -> f64 {
        if self.samples < 3 {
            return f64::NEG_INFINITY;
        }
        (0..2)
            .map(|s| self.mean[s] - k * self.standard_error[s])
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// The stripe contrast of each feature at `points` (its fitted samples), seen from `view`.
/// Samples too near the border or a neighbouring line to read the carpet are left out.
pub fn stripe_contrast<'a>(
    frame: &FrameSampler,
    model: &FieldModel,
    view: &CameraView,
    points: impl IntoIterator<Item = &'a StripePoint>,
    params: &ContrastParams,
) -> Vec<StripeContrast> {
    let scale = view.intrinsics.resolution_scale();
    let (gap, band) = (params.gap_px * scale, params.band_px * scale);
    let width_mm = model.dimensions.line_width_mm;
    // Per feature: samples, and per side the sum and the sum of squares of the contrast.
    let mut sums: Vec<(Feature, usize, [f64; 2], [f64; 2])> = Vec::new();
    for p in points {
        let Some(local) = local_geometry(view, p.ground, p.direction, width_mm) else {
            continue;
        };
        let reach = local.width_px / 2.0 + gap + band;
        let spacing = neighbour_spacing_px(model, view, p.feature, p.ground, &local);
        if spacing - local.width_px / 2.0 <= reach
            || !view
                .intrinsics
                .contains(&(local.pixel + local.normal * reach), 1.0)
            || !view
                .intrinsics
                .contains(&(local.pixel - local.normal * reach), 1.0)
        {
            continue;
        }
        let read = |u: f64| {
            let q = local.pixel + local.normal * u;
            frame.at(q.x, q.y)
        };
        let half = params.interior_share * local.width_px / 2.0;
        let stripe = (read(-half) + read(0.0) + read(half)) / 3.0;
        let start = local.width_px / 2.0 + gap;
        let carpet = |side: f64| {
            (0..3)
                .map(|k| read(side * (start + band * k as f64 / 2.0)))
                .sum::<f64>()
                / 3.0
        };
        let contrast = [stripe - carpet(-1.0), stripe - carpet(1.0)];
        let at = match sums.iter().position(|s| s.0 == p.feature) {
            Some(at) => at,
            None => {
                sums.push((p.feature, 0, [0.0; 2], [0.0; 2]));
                sums.len() - 1
            }
        };
        let (_, n, sum, squares) = &mut sums[at];
        *n += 1;
        for ((c, s), q) in contrast.iter().zip(sum.iter_mut()).zip(squares.iter_mut()) {
            *s += c;
            *q += c * c;
        }
    }
    sums.into_iter()
        .map(|(feature, n, sum, squares)| {
            let nf = n as f64;
            let mean = sum.map(|s| s / nf);
            let standard_error = [0, 1].map(|side| {
                let var = (squares[side] / nf - mean[side] * mean[side]).max(0.0) * nf
                    / (nf - 1.0).max(1.0);
                (var / nf).sqrt()
            });
            StripeContrast {
                feature,
                samples: n,
                mean,
                standard_error,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::FieldDimensions;
    use crate::geometry::{Intrinsics, Isometry, PoseRecord};
    use crate::pipeline::measure::{measure_stripes, model_points, MeasureParams};
    use crate::sim::{render_field, Materials};

    /// At the true pose every line in view is a stripe well brighter than the carpet; from a
    /// camera 300 mm off along both field axes the same model lies on carpet, and no line is
    /// seen (rendered truth).
    #[test]
    fn lines_are_bright_stripes_where_the_true_pose_draws_them_and_not_beside() {
        let model = FieldModel::new(FieldDimensions::preset("spl2020").unwrap());
        let intrinsics = Intrinsics::nao_v6_upper(640, 480);
        // 1.5 m before the own penalty mark, looking at the goal area.
        let pose = PoseRecord {
            x_mm: -1700.0,
            y_mm: 300.0,
            z_mm: 505.0,
            yaw_deg: 180.0,
            pitch_deg: 18.0,
            roll_deg: 0.0,
        }
        .to_isometry();
        let truth = CameraView::new(intrinsics, pose);
        let frame = render_field(&model, &truth, &Materials::default());
        let sampler = FrameSampler::new(&frame);
        let read = |view: &CameraView, points: &[StripePoint]| {
            stripe_contrast(&sampler, &model, view, points, &ContrastParams::default())
        };
        let at_truth = read(
            &truth,
            &measure_stripes(&sampler, &model, &truth, &MeasureParams::default()),
        );
        let lines = at_truth
            .iter()
            .filter(|c| matches!(c.feature, Feature::Line(_)) && c.samples >= 20)
            .count();
        assert!(lines >= 3, "lines in view: {at_truth:?}");
        for c in at_truth.iter().filter(|c| c.samples >= 20) {
            assert!(c.brighter_side(3.0) > 40.0, "{c:?}");
        }

        let moved = CameraView::new(intrinsics, Isometry::translation(300.0, 300.0, 0.0) * pose);
        let off = read(
            &moved,
            &model_points(&model, &moved, &MeasureParams::default()),
        );
        assert!(
            off.iter().filter(|c| c.samples >= 20).count() >= 3,
            "lines read: {off:?}"
        );
        for c in off.iter().filter(|c| c.samples >= 20) {
            assert!(c.brighter_side(3.0) < 8.0, "{c:?}");
        }
    }
}
