//! How the head is driven, cycle by cycle: stiffness ramped up before the head moves and
//! down before it is let go, the commanded position moved toward the goal at a bounded speed
//! with a bounded acceleration (no jerk a hand or a gear would feel). A pure state machine over
//! the cycle's time step, so it is tested without a robot.

/// A head held again while soft is taken over where it is when the command is this far
/// from it (deg).
const RESEED_DEG: f64 = 2.0;

/// What the head should do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// Stiffness 0: the head is the user's.
    Limp,
    /// Go to and hold (yaw, pitch) in degrees.
    Hold([f64; 2]),
}

/// The head's drive settings (`[standalone]` in the daemon's config).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadDrive {
    /// Stiffness while the head is held (0 to 1): low, so a hand can overrule it.
    pub stiffness: f32,
    /// Time to ramp the stiffness from 0 to `stiffness`, and back.
    pub ramp_s: f64,
    /// Top head speed (deg/s).
    pub speed_deg_s: f64,
}

impl HeadDrive {
    /// The acceleration limit: top speed reached in a quarter second.
    fn acceleration(&self) -> f64 {
        4.0 * self.speed_deg_s
    }
}

/// The commanded head: position, speed and stiffness, as last sent.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeadMotion {
    /// Commanded (yaw, pitch) (deg).
    pub commanded_deg: [f64; 2],
    /// Commanded speed of each joint (deg/s).
    velocity_deg_s: [f64; 2],
    /// Commanded stiffness.
    pub stiffness: f32,
}

impl HeadMotion {
    /// One cycle of `dt` seconds toward `goal`, the head measured at `measured_deg`.
    pub fn step(&mut self, goal: Goal, measured_deg: [f64; 2], dt: f64, drive: &HeadDrive) {
        let rate = (f64::from(drive.stiffness) / drive.ramp_s.max(1e-3) * dt) as f32;
        match goal {
            Goal::Limp => {
                self.stiffness = (self.stiffness - rate).max(0.0);
                self.velocity_deg_s = [0.0; 2];
                if self.stiffness == 0.0 {
                    // Limp: the head is wherever the user leaves it; the next hold starts there.
                    self.commanded_deg = measured_deg;
                }
            }
            Goal::Hold(target) => {
                let apart =
                    (0..2).any(|k| (self.commanded_deg[k] - measured_deg[k]).abs() > RESEED_DEG);
                if self.stiffness < 0.5 * drive.stiffness && (self.stiffness == 0.0 || apart) {
                    // Take over where the head is, so it does not jump: from limp, or held
                    // again while still soft after it sagged or was pushed away.
                    self.commanded_deg = measured_deg;
                    self.velocity_deg_s = [0.0; 2];
                }
                self.stiffness = (self.stiffness + rate).min(drive.stiffness);
                // Move only once the head is held firmly enough to follow.
                if self.stiffness >= 0.5 * drive.stiffness {
                    for (axis, &to) in target.iter().enumerate() {
                        self.move_axis(axis, to, dt, drive);
                    }
                }
            }
        }
    }

    /// Moves one joint toward `target`: accelerate, cruise, brake in time to stop there.
    fn move_axis(&mut self, axis: usize, target: f64, dt: f64, drive: &HeadDrive) {
        let a = drive.acceleration();
        let left = target - self.commanded_deg[axis];
        let v = self.velocity_deg_s[axis];
        // The fastest speed from which the head still stops at the target.
        let braking = (2.0 * a * left.abs()).sqrt();
        let wanted = left.signum() * drive.speed_deg_s.min(braking);
        // Along the braking curve the deceleration is `a` by construction; elsewhere the
        // change of speed is bounded by it.
        let v = if wanted * v > 0.0 && wanted.abs() < v.abs() {
            wanted
        } else {
            v + (wanted - v).clamp(-a * dt, a * dt)
        };
        let step = v * dt;
        if step.abs() >= left.abs() || left.abs() < 1e-6 {
            self.commanded_deg[axis] = target;
            self.velocity_deg_s[axis] = 0.0;
        } else {
            self.commanded_deg[axis] += step;
            self.velocity_deg_s[axis] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DRIVE: HeadDrive = HeadDrive {
        stiffness: 0.3,
        ramp_s: 0.4,
        speed_deg_s: 60.0,
    };
    const DT: f64 = 0.012;

    #[test]
    fn the_head_is_stiffened_first_then_moved_smoothly_to_the_goal_and_held() {
        let mut m = HeadMotion::default();
        let start = [5.0, 3.0];
        m.step(Goal::Hold([40.0, 20.0]), start, DT, &DRIVE);
        // Taken over where it is, not moved while still soft.
        assert_eq!(m.commanded_deg, start);
        assert!(m.stiffness > 0.0 && m.stiffness < 0.3);
        let mut last = m.commanded_deg;
        let mut top_speed: f64 = 0.0;
        let mut top_change: f64 = 0.0;
        let mut last_speed = 0.0;
        for _ in 0..400 {
            m.step(Goal::Hold([40.0, 20.0]), m.commanded_deg, DT, &DRIVE);
            let speed = (m.commanded_deg[0] - last[0]) / DT;
            top_speed = top_speed.max(speed.abs());
            top_change = top_change.max((speed - last_speed).abs() / DT);
            last_speed = speed;
            last = m.commanded_deg;
        }
        assert_eq!(m.commanded_deg, [40.0, 20.0]);
        assert_eq!(m.stiffness, 0.3);
        assert!(top_speed <= 60.0 + 1e-9, "{top_speed}");
        // Bounded by the acceleration (240°/s²), twice that at the last cycle's stop.
        assert!(top_change <= 480.0 + 1e-6, "{top_change}");
    }

    #[test]
    fn held_again_while_soft_and_away_from_the_command_the_head_does_not_jump() {
        // Half way down a release, the head sagged 15° from where it was commanded.
        let mut m = HeadMotion {
            commanded_deg: [0.0, 0.0],
            velocity_deg_s: [0.0; 2],
            stiffness: 0.12,
        };
        m.step(Goal::Hold([0.0, 0.0]), [0.0, 15.0], DT, &DRIVE);
        assert_eq!(m.commanded_deg, [0.0, 15.0]);
    }

    #[test]
    fn letting_go_ramps_the_stiffness_to_zero_and_keeps_the_position() {
        let mut m = HeadMotion {
            commanded_deg: [10.0, 10.0],
            velocity_deg_s: [0.0; 2],
            stiffness: 0.3,
        };
        let mut cycles = 0;
        while m.stiffness > 0.0 {
            m.step(Goal::Limp, [10.0, 10.0], DT, &DRIVE);
            cycles += 1;
            assert!(cycles < 100);
        }
        // 0.4 s of ramp at 12 ms a cycle.
        assert!((33..=35).contains(&cycles), "{cycles}");
        m.step(Goal::Limp, [12.0, 8.0], DT, &DRIVE);
        assert_eq!(m.commanded_deg, [12.0, 8.0]);
    }
}
