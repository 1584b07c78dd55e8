//! The simulated NAO's two neck motors as LoLA drives them: stiff enough, each joint follows
//! its commanded angle with a first-order lag and a top speed; limp, it stays where it is
//! (the gears' friction holds a NAO's head). The joints stop at the V6's limits, and an
//! optional block stops the yaw earlier (a cable, a hand), for a client that must notice a
//! pose it cannot reach. The encoders read the true angle with a little noise.

use super::rng::Rng;

/// The lag's time constant (s).
pub const HEAD_TAU_S: f64 = 0.080;
/// The top speed of each joint (deg/s).
pub const HEAD_MAX_SPEED_DEG_S: f64 = 120.0;
/// Below this commanded stiffness the motors do not move the head.
pub const HEAD_MIN_STIFFNESS: f32 = 0.1;
/// HeadYaw's range: ±119.5° (deg).
pub const HEAD_YAW_LIMIT_DEG: f64 = 119.5;
/// HeadPitch's range (deg): -38.5° (up) to 29.5° (down).
pub const HEAD_PITCH_LIMITS_DEG: [f64; 2] = [-38.5, 29.5];
/// The encoders' reading: the true angle ± this, uniformly (deg).
pub const ENCODER_NOISE_DEG: f64 = 0.05;

/// The head's true joint angles and what stops them.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadMotor {
    true_deg: [f64; 2],
    stuck_yaw_deg: Option<f64>,
}

impl HeadMotor {
    /// A head at `start_deg` (yaw, pitch), put within its range; `stuck_yaw_deg` blocks the
    /// yaw beyond that magnitude.
    pub fn new(start_deg: [f64; 2], stuck_yaw_deg: Option<f64>) -> Self {
        let mut motor = Self {
            true_deg: [0.0; 2],
            stuck_yaw_deg: stuck_yaw_deg.map(f64::abs),
        };
        motor.true_deg = [motor.within(0, start_deg[0]), motor.within(1, start_deg[1])];
        motor
    }

    /// Where the head truly is (yaw, pitch in deg).
    pub fn true_deg(&self) -> [f64; 2] {
        self.true_deg
    }

    /// `dt_s` seconds of the motors driving toward `commanded_deg` at `stiffness` (the larger
    /// of the two head joints', which LoLA's clients command alike). A commanded angle that
    /// is not a number leaves its joint where it is.
    pub fn step(&mut self, commanded_deg: [f64; 2], stiffness: f32, dt_s: f64) {
        // Written so that a NaN stiffness leaves the head limp too.
        let stiff = stiffness >= HEAD_MIN_STIFFNESS;
        if !stiff || dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let follow = 1.0 - (-dt_s / HEAD_TAU_S).exp();
        let top = HEAD_MAX_SPEED_DEG_S * dt_s;
        for (joint, &target) in commanded_deg.iter().enumerate() {
            if !target.is_finite() {
                continue;
            }
            let target = self.within(joint, target);
            let now = self.true_deg[joint];
            let moved = now + ((target - now) * follow).clamp(-top, top);
            self.true_deg[joint] = self.within(joint, moved);
        }
    }

    /// What the encoders read now (rad, yaw then pitch).
    pub fn reading_rad(&self, rng: &mut Rng) -> [f32; 2] {
        self.true_deg.map(|deg| {
            let noisy = deg + rng.uniform(-ENCODER_NOISE_DEG, ENCODER_NOISE_DEG);
            noisy.to_radians() as f32
        })
    }

    /// An angle of joint 0 (yaw) or 1 (pitch) put within what the joint can reach.
    fn within(&self, joint: usize, deg: f64) -> f64 {
        if joint == 0 {
            let limit = self
                .stuck_yaw_deg
                .map_or(HEAD_YAW_LIMIT_DEG, |s| s.min(HEAD_YAW_LIMIT_DEG));
            deg.clamp(-limit, limit)
        } else {
            deg.clamp(HEAD_PITCH_LIMITS_DEG[0], HEAD_PITCH_LIMITS_DEG[1])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `seconds` of 12 ms steps toward `target`.
    fn drive(motor: &mut HeadMotor, target: [f64; 2], stiffness: f32, seconds: f64) {
        let steps = (seconds / 0.012).round() as usize;
        for _ in 0..steps {
            motor.step(target, stiffness, 0.012);
        }
    }

    #[test]
    fn a_large_move_runs_at_top_speed_then_settles_with_the_lag() {
        let mut m = HeadMotor::new([0.0, 0.0], None);
        drive(&mut m, [60.0, 0.0], 0.5, 0.12);
        // 120°/s for 0.12 s: 14.4° (the lag alone would ask 600°/s at first).
        assert!((m.true_deg()[0] - 14.4).abs() < 0.01, "{:?}", m.true_deg());
        drive(&mut m, [60.0, 0.0], 0.5, 1.0);
        assert!((m.true_deg()[0] - 60.0).abs() < 0.01, "{:?}", m.true_deg());
        // A small step is the lag alone: 63 % of it after one time constant.
        let mut m = HeadMotor::new([0.0, 0.0], None);
        drive(&mut m, [0.0, 2.0], 0.5, 0.084);
        let p = m.true_deg()[1];
        assert!(p > 1.2 && p < 1.4, "{p}");
    }

    fn near(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3
    }

    #[test]
    fn a_limp_head_stays_and_the_limits_and_the_block_hold() {
        let mut m = HeadMotor::new([10.0, 5.0], None);
        drive(&mut m, [-30.0, -20.0], 0.09, 1.0);
        drive(&mut m, [-30.0, -20.0], f32::NAN, 1.0);
        assert_eq!(m.true_deg(), [10.0, 5.0]);
        drive(&mut m, [170.0, 80.0], 1.0, 3.0);
        assert!(near(m.true_deg(), [119.5, 29.5]), "{:?}", m.true_deg());
        drive(&mut m, [-170.0, -80.0], 1.0, 3.0);
        assert!(near(m.true_deg(), [-119.5, -38.5]), "{:?}", m.true_deg());
        assert!(m.true_deg()[0] >= -119.5 && m.true_deg()[1] >= -38.5);
        let mut stuck = HeadMotor::new([0.0, 0.0], Some(25.0));
        drive(&mut stuck, [40.0, 0.0], 1.0, 1.0);
        assert!(
            near(stuck.true_deg(), [25.0, 0.0]),
            "{:?}",
            stuck.true_deg()
        );
        drive(&mut stuck, [-40.0, f64::NAN], 1.0, 1.5);
        assert!(
            near(stuck.true_deg(), [-25.0, 0.0]),
            "{:?}",
            stuck.true_deg()
        );
    }

    #[test]
    fn the_encoders_read_within_their_noise() {
        let m = HeadMotor::new([20.0, -10.0], None);
        let mut rng = Rng::new(1);
        for _ in 0..200 {
            let [y, p] = m.reading_rad(&mut rng);
            assert!((f64::from(y).to_degrees() - 20.0).abs() <= ENCODER_NOISE_DEG + 1e-4);
            assert!((f64::from(p).to_degrees() + 10.0).abs() <= ENCODER_NOISE_DEG + 1e-4);
        }
    }
}
