//! Whether the head may be taken over: only while the robot sits still, from the joint angles
//! and the IMU of the last second. A standing robot whose framework is stopped stands limp
//! and could topple when its head swings; a lying one sees no field lines; a moving one is
//! being handled by someone.

use crate::daemon::session::{span, JointHistory};
use crate::robot::joints::JointSample;
use std::time::Duration;

/// How long the robot must have been still.
pub const STILL_FOR: Duration = Duration::from_secs(1);
/// Largest spread of any leg joint or IMU angle over [`STILL_FOR`] that is still (deg).
pub const STILL_SPREAD_DEG: f64 = 2.0;
/// Both knees bent at least this much is sitting (deg); a NAO standing ready bends them 50°,
/// sitting about 120°.
pub const SITTING_KNEE_DEG: f64 = 80.0;
/// A torso tilted beyond this (roll or pitch, deg) is lying, not sitting.
pub const LYING_TILT_DEG: f64 = 50.0;

/// LoLA indices of the leg joints (hip yaw-pitch to both ankles) and the knees.
const LEG_JOINTS: std::ops::RangeInclusive<usize> = 7..=17;
const KNEES: [usize; 2] = [10, 15];

/// `Ok` when the robot sits still now; otherwise what it does, and what to do.
pub fn check_sitting_still(history: &JointHistory) -> Result<(), String> {
    let Some(latest) = history.latest() else {
        return Err("no joint sample from LoLA yet".into());
    };
    check_sitting(latest)?;
    check_still(history, latest)
}

/// `Ok` when the sample is of a sitting robot (knees bent, torso upright); checked again at
/// every step of the tour, so a robot picked up or toppling stops the head.
pub fn check_sitting(latest: &JointSample) -> Result<(), String> {
    let Some([roll, pitch]) = latest
        .imu_angles_rad
        .map(|a| a.map(|v| f64::from(v).to_degrees()))
    else {
        return Err("LoLA sent no IMU angles".into());
    };
    if roll.abs() > LYING_TILT_DEG || pitch.abs() > LYING_TILT_DEG {
        return Err(format!(
            "the robot lies (torso roll {roll:+.0}°, pitch {pitch:+.0}°): sit it on its spot facing the field"
        ));
    }
    let knees = KNEES.map(|k| f64::from(latest.positions_rad[k]).to_degrees());
    if knees.iter().any(|&k| k < SITTING_KNEE_DEG) {
        return Err(format!(
            "the robot does not sit (knees bent {:.0}° and {:.0}°, sitting bends them over {SITTING_KNEE_DEG:.0}°): sit it down, knees up, first; the head is moved only while the robot sits",
            knees[0], knees[1]
        ));
    }
    Ok(())
}

/// `Ok` when no leg joint or IMU angle moved over the last [`STILL_FOR`].
fn check_still(history: &JointHistory, latest: &JointSample) -> Result<(), String> {
    let from = latest.timestamp.saturating_sub(STILL_FOR);
    let window: Vec<&JointSample> = history.since(from).collect();
    let covered = window
        .first()
        .is_some_and(|s| s.timestamp <= from + Duration::from_millis(100));
    if !covered {
        return Err(format!(
            "the robot has not been watched for {} s yet: try again in a moment",
            STILL_FOR.as_secs_f64()
        ));
    }
    let spread = |f: &dyn Fn(&JointSample) -> f64| span(window.iter().map(|s| f(s)));
    let imu = |k: usize| {
        move |s: &JointSample| {
            s.imu_angles_rad
                .map_or(0.0, |a| f64::from(a[k]).to_degrees())
        }
    };
    let mut moving = LEG_JOINTS
        .map(|j| {
            let name = crate::robot::joints::JOINT_NAMES[j];
            (
                name,
                spread(&|s: &JointSample| f64::from(s.positions_rad[j]).to_degrees()),
            )
        })
        .chain([
            ("torso roll", spread(&imu(0))),
            ("torso pitch", spread(&imu(1))),
        ]);
    if let Some((name, by)) = moving.find(|(_, by)| *by > STILL_SPREAD_DEG) {
        return Err(format!(
            "the robot is moving ({name} moved {by:.1}° in the last {} s): let it sit still",
            STILL_FOR.as_secs_f64()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sitting robot's sample at `t_ms` (knees 120°, torso upright).
    fn sitting(t_ms: u64) -> JointSample {
        let mut positions = [0.0f32; 25];
        for (k, deg) in [
            (9, -55.0f64),
            (10, 120.0),
            (11, -65.0),
            (14, -55.0),
            (15, 120.0),
            (16, -65.0),
        ] {
            positions[k] = deg.to_radians() as f32;
        }
        JointSample {
            timestamp: Duration::from_millis(t_ms),
            positions_rad: positions,
            imu_angles_rad: Some([0.0, 0.05]),
            touch: [0.0; 14],
            head_id: None,
            body_id: None,
        }
    }

    fn history(samples: impl IntoIterator<Item = JointSample>) -> JointHistory {
        let mut h = JointHistory::new(Duration::from_secs(3));
        for s in samples {
            h.push(s);
        }
        h
    }

    fn over_two_seconds(f: impl Fn(u64, &mut JointSample)) -> JointHistory {
        history((0..167).map(|k| {
            let t = 1000 + 12 * k;
            let mut s = sitting(t);
            f(t, &mut s);
            s
        }))
    }

    #[test]
    fn a_robot_sitting_still_may_be_taken_over() {
        assert_eq!(check_sitting_still(&over_two_seconds(|_, _| {})), Ok(()));
    }

    #[test]
    fn standing_lying_moving_and_unwatched_robots_are_refused_with_the_reason() {
        let standing = over_two_seconds(|_, s| {
            s.positions_rad[10] = 50f64.to_radians() as f32;
            s.positions_rad[15] = 50f64.to_radians() as f32;
        });
        let why = check_sitting_still(&standing).unwrap_err();
        assert!(
            why.contains("the robot does not sit (knees bent 50° and 50°"),
            "{why}"
        );
        let lying = over_two_seconds(|_, s| s.imu_angles_rad = Some([0.0, -1.5]));
        assert!(check_sitting_still(&lying)
            .unwrap_err()
            .contains("the robot lies"));
        let rocking = over_two_seconds(|t, s| {
            s.imu_angles_rad = Some([(t as f32 / 300.0).sin() * 0.05, 0.05]);
        });
        let why = check_sitting_still(&rocking).unwrap_err();
        assert!(why.contains("torso roll moved"), "{why}");
        let knee = over_two_seconds(|t, s| s.positions_rad[15] += (t as f32 / 2500.0) * 0.2);
        assert!(check_sitting_still(&knee)
            .unwrap_err()
            .contains("r_knee_pitch moved"));
        let short = history((0..20).map(|k| sitting(1000 + 12 * k)));
        assert!(check_sitting_still(&short)
            .unwrap_err()
            .contains("not been watched"));
        assert!(check_sitting_still(&history([])).is_err());
    }
}
