//! The offset's 1σ from a fit's covariance, and the covariance had some parameters been
//! known (for the gate's what-if questions).

use super::fit::Layout;
use super::OffsetSigma;
use crate::geometry::EulerZyx;
use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector3};

/// The covariance of the other parameters had those at `known` been known: the Schur
/// complement C − C₍·k₎ C₍kk₎⁻¹ C₍k·₎. NaN throughout when C₍kk₎ cannot be inverted.
pub(super) fn conditional(cov: &DMatrix<f64>, known: &[usize]) -> DMatrix<f64> {
    let n = cov.nrows();
    let cross = DMatrix::from_fn(n, known.len(), |r, c| cov[(r, known[c])]);
    let block = DMatrix::from_fn(known.len(), known.len(), |r, c| cov[(known[r], known[c])]);
    match block.try_inverse() {
        Some(inv) => cov - &cross * inv * cross.transpose(),
        None => DMatrix::from_element(n, n, f64::NAN),
    }
}

/// 1σ of yaw, pitch, roll (through the Jacobian of the Euler angles) and translation.
pub(super) fn sigma(layout: &Layout, theta: &DVector<f64>, cov: &DMatrix<f64>) -> OffsetSigma {
    let euler = |w: &Vector3<f64>| {
        let e = EulerZyx::of(&UnitQuaternion::from_scaled_axis(*w));
        Vector3::new(e.yaw, e.pitch, e.roll)
    };
    let w0 = Vector3::new(theta[0], theta[1], theta[2]);
    let mut a = Matrix3::zeros();
    let h = 1e-7;
    for k in 0..3 {
        let mut wp = w0;
        let mut wm = w0;
        wp[k] += h;
        wm[k] -= h;
        a.set_column(k, &((euler(&wp) - euler(&wm)) / (2.0 * h)));
    }
    let c_rot = cov.fixed_view::<3, 3>(0, 0).into_owned();
    let c_e = a * c_rot * a.transpose();
    // A NaN variance (singular fit) must stay NaN so the gate refuses it; max() would make it 0.
    let deg = |v: f64| {
        if v.is_nan() {
            f64::NAN
        } else {
            v.max(0.0).sqrt().to_degrees()
        }
    };
    let translation_mm = if layout.translation {
        [cov[(3, 3)].sqrt(), cov[(4, 4)].sqrt(), cov[(5, 5)].sqrt()]
    } else {
        [0.0; 3]
    };
    OffsetSigma {
        yaw_deg: deg(c_e[(0, 0)]),
        pitch_deg: deg(c_e[(1, 1)]),
        roll_deg: deg(c_e[(2, 2)]),
        translation_mm,
    }
}
