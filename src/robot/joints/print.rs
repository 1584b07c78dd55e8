//! What `nao-camcal joints` prints: one JSON object, or one line for a person. Degrees and
//! milliseconds, as everywhere a person reads (docs/conventions.md#units).

use super::{JointSample, JOINT_NAMES, TOUCH_NAMES};
use serde_json::{json, Map, Value};
use std::time::Duration;

/// Degrees of a radian value, rounded to 0.01° so the output is not noise-long.
fn deg(rad: f32) -> f64 {
    (f64::from(rad).to_degrees() * 100.0).round() / 100.0
}

fn age_ms(age: Duration) -> f64 {
    (age.as_secs_f64() * 1e4).round() / 10.0
}

impl JointSample {
    /// Names of the pressed touch sensors, in LoLA order.
    pub fn pressed_names(&self) -> Vec<&'static str> {
        (0..TOUCH_NAMES.len())
            .filter(|&i| self.pressed(i))
            .map(|i| TOUCH_NAMES[i])
            .collect()
    }

    /// The sample as JSON: `backend`, `age_ms`, `timestamp_ns`, `head_yaw_deg`,
    /// `head_pitch_deg`, `imu` (`roll_deg`, `pitch_deg`, or null), `pressed` (names),
    /// `touch` (name → value), `joints_deg` (LoLA name → degrees), `head_id`, `body_id`.
    pub fn to_json(&self, backend: &str, age: Duration) -> Value {
        let joints: Map<String, Value> = JOINT_NAMES
            .iter()
            .zip(self.positions_rad)
            .map(|(name, rad)| (name.to_string(), json!(deg(rad))))
            .collect();
        let touch: Map<String, Value> = TOUCH_NAMES
            .iter()
            .zip(self.touch)
            .map(|(name, value)| (name.to_string(), json!(value)))
            .collect();
        json!({
            "backend": backend,
            "age_ms": age_ms(age),
            "timestamp_ns": u64::try_from(self.timestamp.as_nanos()).unwrap_or(u64::MAX),
            "head_yaw_deg": deg(self.positions_rad[0]),
            "head_pitch_deg": deg(self.positions_rad[1]),
            "imu": self.imu_angles_rad.map(|[roll, pitch]| json!({
                "roll_deg": deg(roll),
                "pitch_deg": deg(pitch),
            })),
            "pressed": self.pressed_names(),
            "touch": touch,
            "joints_deg": joints,
            "head_id": self.head_id,
            "body_id": self.body_id,
        })
    }

    /// One line for a person, e.g. `head yaw 12.30°, pitch -5.00°; IMU roll 0.40°, pitch
    /// 1.20°; pressed: chest_button; age 3.2 ms; backend nao-camcal; head P0000…`.
    pub fn summary(&self, backend: &str, age: Duration) -> String {
        let imu = match self.imu_angles_rad {
            Some([roll, pitch]) => format!("IMU roll {:.2}°, pitch {:.2}°", deg(roll), deg(pitch)),
            None => "IMU angles not published".to_string(),
        };
        let pressed = self.pressed_names();
        let pressed = if pressed.is_empty() {
            "none".to_string()
        } else {
            pressed.join(", ")
        };
        let mut line = format!(
            "head yaw {:.2}°, pitch {:.2}°; {imu}; pressed: {pressed}; age {:.1} ms; backend {backend}",
            deg(self.positions_rad[0]),
            deg(self.positions_rad[1]),
            age_ms(age),
        );
        if let Some(id) = &self.head_id {
            line.push_str(&format!("; head {id}"));
        }
        if let Some(id) = &self.body_id {
            line.push_str(&format!("; body {id}"));
        }
        line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> JointSample {
        let mut positions = [0.0f32; 25];
        positions[0] = 30f32.to_radians();
        positions[1] = -10f32.to_radians();
        positions[24] = 0.5;
        let mut touch = [0.0; 14];
        touch[0] = 1.0;
        touch[1] = 0.7;
        touch[3] = 0.2;
        JointSample {
            timestamp: Duration::from_millis(1500),
            positions_rad: positions,
            imu_angles_rad: Some([1f32.to_radians(), -2f32.to_radians()]),
            touch,
            head_id: Some("HEAD1".into()),
            body_id: None,
        }
    }

    #[test]
    fn json_reports_degrees_pressed_names_and_age() {
        let v = sample().to_json("bhuman-lbh", Duration::from_micros(3250));
        assert_eq!(v["backend"], "bhuman-lbh");
        assert_eq!(v["age_ms"], 3.3);
        assert_eq!(v["timestamp_ns"], 1_500_000_000u64);
        assert_eq!(v["head_yaw_deg"], 30.0);
        assert_eq!(v["head_pitch_deg"], -10.0);
        assert_eq!(v["imu"]["pitch_deg"], -2.0);
        assert_eq!(v["pressed"], json!(["chest_button", "head_front"]));
        assert_eq!(
            v["touch"]["head_rear"].as_f64().map(|x| x as f32),
            Some(0.2)
        );
        assert_eq!(v["joints_deg"]["r_hand"], 28.65);
        assert_eq!(v["head_id"], "HEAD1");
        assert!(v["body_id"].is_null());
        let mut no_imu = sample();
        no_imu.imu_angles_rad = None;
        assert!(no_imu.to_json("x", Duration::ZERO)["imu"].is_null());
    }

    #[test]
    fn summary_is_one_line_with_angles_touches_age_and_backend() {
        let line = sample().summary("naodevils", Duration::from_millis(7));
        assert_eq!(
            line,
            "head yaw 30.00°, pitch -10.00°; IMU roll 1.00°, pitch -2.00°; pressed: \
             chest_button, head_front; age 7.0 ms; backend naodevils; head HEAD1"
        );
        let mut idle = sample();
        idle.touch = [0.0; 14];
        idle.imu_angles_rad = None;
        let line = idle.summary("nao-camcal", Duration::ZERO);
        assert!(
            line.contains("IMU angles not published; pressed: none;"),
            "{line}"
        );
    }
}
