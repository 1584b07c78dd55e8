//! LoLA's two messages (docs/nao-facts.md#lola): the sensor map LoLA sends every cycle and the
//! actuator map its client answers with. Both are MessagePack maps from a key to an array of
//! 32-bit floats (strings for `RobotConfig`, booleans for the actuators' `Sonar`), in the
//! orders of [`crate::robot::joints::JOINT_NAMES`] and [`crate::robot::joints::TOUCH_NAMES`].
//!
//! A message is decoded from a byte stream with [`take_message`], which tells a message that
//! is still arriving from one that is broken, so a reader never relies on LoLA's sensor
//! message being 896 bytes long. Array lengths are checked: a message with 24 joint
//! positions is refused, not padded.
//!
//! The actuator message is built only by [`HeadCommand::message`]: it can command stiffness
//! on the two head joints and nothing else, so no code path can stiffen a leg or an arm.

use serde::{Deserialize, Serialize};

/// Joints LoLA drives, in its order (head yaw 0, head pitch 1).
pub const JOINTS: usize = 25;
/// The head's two joints: HeadYaw and HeadPitch.
pub const HEAD_JOINTS: [usize; 2] = [0, 1];
/// LEDs of one eye: 8 segments, as 8 reds, then 8 greens, then 8 blues.
pub const EYE_VALUES: usize = 24;
/// LEDs of one ear: 10 blue segments.
pub const EAR_SEGMENTS: usize = 10;
/// The skull's 12 white LEDs.
pub const SKULL_LEDS: usize = 12;

/// One sensor message, every key LoLA sends (docs/nao-facts.md#lola).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorMessage {
    /// Joint angles (rad), LoLA joint order.
    #[serde(rename = "Position")]
    pub position: [f32; JOINTS],
    /// The stiffness each joint holds now (0 to 1).
    #[serde(rename = "Stiffness")]
    pub stiffness: [f32; JOINTS],
    /// Joint temperatures (°C).
    #[serde(rename = "Temperature")]
    pub temperature: [f32; JOINTS],
    /// Joint currents (A).
    #[serde(rename = "Current")]
    pub current: [f32; JOINTS],
    /// Joint status words (floats, as LoLA sends them).
    #[serde(rename = "Status")]
    pub status: [f32; JOINTS],
    /// Charge (0 to 1), status, current (A), temperature (°C).
    #[serde(rename = "Battery")]
    pub battery: [f32; 4],
    /// x, y, z (m/s²).
    #[serde(rename = "Accelerometer")]
    pub accelerometer: [f32; 3],
    /// x, y, z (rad/s).
    #[serde(rename = "Gyroscope")]
    pub gyroscope: [f32; 3],
    /// Torso roll (x) and pitch (y) from the IMU (rad).
    #[serde(rename = "Angles")]
    pub angles: [f32; 2],
    /// Left and right sonar (m).
    #[serde(rename = "Sonar")]
    pub sonar: [f32; 2],
    /// Foot pressure sensors (kg), left foot front-left, front-right, rear-left, rear-right,
    /// then the right foot's.
    #[serde(rename = "FSR")]
    pub fsr: [f32; 8],
    /// Touch sensors (0 or 1), LoLA touch order (chest button 0, head front 1).
    #[serde(rename = "Touch")]
    pub touch: [f32; 14],
    /// Body id, body version, full head id, head version.
    #[serde(rename = "RobotConfig")]
    pub robot_config: [String; 4],
}

impl SensorMessage {
    /// The body's id (`RobotConfig` 0).
    pub fn body_id(&self) -> &str {
        &self.robot_config[0]
    }

    /// The head's full id (`RobotConfig` 2).
    pub fn head_id(&self) -> &str {
        &self.robot_config[2]
    }

    /// MessagePack bytes of this message, keys by name (what LoLA sends; the simulated
    /// robot's server uses it).
    pub fn to_bytes(&self) -> Vec<u8> {
        rmp_serde::to_vec_named(self).expect("a sensor message always encodes")
    }
}

/// One actuator message, every key LoLA takes. Built only by [`HeadCommand::message`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActuatorMessage {
    /// Commanded joint angles (rad).
    #[serde(rename = "Position")]
    pub position: [f32; JOINTS],
    /// Commanded stiffness (0 to 1): non-zero on the head joints only.
    #[serde(rename = "Stiffness")]
    pub stiffness: [f32; JOINTS],
    /// Chest LED: red, green, blue (0 to 1).
    #[serde(rename = "Chest")]
    pub chest: [f32; 3],
    /// Left ear segments.
    #[serde(rename = "LEar")]
    pub l_ear: [f32; EAR_SEGMENTS],
    /// Right ear segments.
    #[serde(rename = "REar")]
    pub r_ear: [f32; EAR_SEGMENTS],
    /// Left eye: 8 reds, 8 greens, 8 blues.
    #[serde(rename = "LEye")]
    pub l_eye: [f32; EYE_VALUES],
    /// Right eye: 8 reds, 8 greens, 8 blues.
    #[serde(rename = "REye")]
    pub r_eye: [f32; EYE_VALUES],
    /// Left foot LED: red, green, blue.
    #[serde(rename = "LFoot")]
    pub l_foot: [f32; 3],
    /// Right foot LED: red, green, blue.
    #[serde(rename = "RFoot")]
    pub r_foot: [f32; 3],
    /// Skull LEDs.
    #[serde(rename = "Skull")]
    pub skull: [f32; SKULL_LEDS],
    /// Sonar on (left, right): off, we do not use it.
    #[serde(rename = "Sonar")]
    pub sonar: [bool; 2],
}

impl ActuatorMessage {
    /// MessagePack bytes, keys by name.
    pub fn to_bytes(&self) -> Vec<u8> {
        rmp_serde::to_vec_named(self).expect("an actuator message always encodes")
    }

    /// The stiffness commanded on the joints other than the head's, largest first found:
    /// `(joint index, stiffness)`, or `None` when all are 0 (what the safety tests check).
    pub fn body_stiffness(&self) -> Option<(usize, f32)> {
        self.stiffness
            .iter()
            .enumerate()
            .filter(|(i, _)| !HEAD_JOINTS.contains(i))
            .find(|(_, &s)| s != 0.0)
            .map(|(i, &s)| (i, s))
    }

    /// The larger of the two head joints' commanded stiffness.
    pub fn head_stiffness(&self) -> f32 {
        self.stiffness[0].max(self.stiffness[1])
    }
}

/// An RGB colour (0 to 1 each).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rgb(pub f32, pub f32, pub f32);

impl Rgb {
    /// All off.
    pub const OFF: Rgb = Rgb(0.0, 0.0, 0.0);
    /// The SPL's colour of the Calibration state (chest button purple).
    pub const PURPLE: Rgb = Rgb(1.0, 0.0, 1.0);
    /// Done.
    pub const GREEN: Rgb = Rgb(0.0, 1.0, 0.0);
    /// Refused or failed.
    pub const RED: Rgb = Rgb(1.0, 0.0, 0.0);
    /// Working.
    pub const BLUE: Rgb = Rgb(0.0, 0.0, 1.0);
}

/// What the LEDs show: the chest, both eyes and how many ear segments are lit (progress).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leds {
    /// The chest button's LED.
    pub chest: Rgb,
    /// Both eyes, every segment.
    pub eyes: Rgb,
    /// Ear segments lit on each ear (0 to 10).
    pub ear_segments: usize,
}

impl Leds {
    /// All off.
    pub const OFF: Leds = Leds {
        chest: Rgb::OFF,
        eyes: Rgb::OFF,
        ear_segments: 0,
    };
}

/// What the client commands in one cycle: where the head should be and how stiff, and the
/// LEDs. Every other joint gets stiffness 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadCommand {
    /// Head yaw and pitch (rad).
    pub head_rad: [f32; 2],
    /// Head stiffness (0 to 1), applied to both head joints.
    pub head_stiffness: f32,
    /// The LEDs.
    pub leds: Leds,
}

impl HeadCommand {
    /// The actuator message: `positions` (the measured ones) for the joints that stay limp, so
    /// that none is told to move, the head's own position and stiffness, the LEDs.
    pub fn message(&self, positions: &[f32; JOINTS]) -> ActuatorMessage {
        let mut position = *positions;
        let mut stiffness = [0.0; JOINTS];
        // A head angle that is no number is no place to hold the head at.
        let finite = self.head_rad.iter().all(|a| a.is_finite());
        let head_stiffness = if finite && self.head_stiffness.is_finite() {
            self.head_stiffness.clamp(0.0, 1.0)
        } else {
            0.0
        };
        for (k, &joint) in HEAD_JOINTS.iter().enumerate() {
            if finite {
                position[joint] = self.head_rad[k];
            }
            stiffness[joint] = head_stiffness;
        }
        let Rgb(r, g, b) = self.leds.eyes;
        let mut eye = [0.0; EYE_VALUES];
        eye[..8].fill(r);
        eye[8..16].fill(g);
        eye[16..].fill(b);
        let lit = self.leds.ear_segments.min(EAR_SEGMENTS);
        let mut ear = [0.0; EAR_SEGMENTS];
        ear[..lit].fill(1.0);
        let Rgb(cr, cg, cb) = self.leds.chest;
        ActuatorMessage {
            position,
            stiffness,
            chest: [cr, cg, cb],
            l_ear: ear,
            r_ear: ear,
            l_eye: eye,
            r_eye: eye,
            l_foot: [0.0; 3],
            r_foot: [0.0; 3],
            skull: [0.0; SKULL_LEDS],
            sonar: [false, false],
        }
    }
}

/// Why bytes are not a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct BadMessage(pub String);

/// Decodes the first whole message at the start of `buffer`: `Ok(Some((message, bytes
/// used)))`, `Ok(None)` while it is still arriving, or why it is no such message.
pub fn take_message<T: serde::de::DeserializeOwned>(
    buffer: &[u8],
) -> Result<Option<(T, usize)>, BadMessage> {
    let mut cursor = std::io::Cursor::new(buffer);
    let mut decoder = rmp_serde::Deserializer::new(&mut cursor);
    match T::deserialize(&mut decoder) {
        Ok(message) => Ok(Some((message, cursor.position() as usize))),
        Err(e) if incomplete(&e) => Ok(None),
        Err(e) => Err(BadMessage(e.to_string())),
    }
}

/// Whether decoding stopped only because the bytes ran out.
fn incomplete(e: &rmp_serde::decode::Error) -> bool {
    use rmp_serde::decode::Error;
    match e {
        Error::InvalidMarkerRead(io) | Error::InvalidDataRead(io) => {
            io.kind() == std::io::ErrorKind::UnexpectedEof
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn sensors() -> SensorMessage {
        let mut position = [0.0; JOINTS];
        position[0] = 0.25;
        position[10] = 2.0;
        let mut touch = [0.0; 14];
        touch[0] = 1.0;
        SensorMessage {
            position,
            stiffness: [0.0; JOINTS],
            temperature: [30.0; JOINTS],
            current: [0.0; JOINTS],
            status: [0.0; JOINTS],
            battery: [0.9, 0.0, -1.0, 30.0],
            accelerometer: [0.0, 0.0, -9.81],
            gyroscope: [0.0; 3],
            angles: [0.01, -0.02],
            sonar: [2.5, 2.5],
            fsr: [0.0; 8],
            touch,
            robot_config: [
                "P0000073A07S94700012".into(),
                "6.0.0".into(),
                "P0000074A04S8C700011".into(),
                "6.0.2".into(),
            ],
        }
    }

    #[test]
    fn a_sensor_message_round_trips_and_is_found_whole_only_when_complete() {
        let bytes = sensors().to_bytes();
        // Floats go as MessagePack float 32, as LoLA sends them.
        assert!(bytes.contains(&0xca));
        for cut in [0, 1, 17, bytes.len() - 1] {
            let part = take_message::<SensorMessage>(&bytes[..cut]).unwrap();
            assert!(part.is_none(), "cut at {cut}");
        }
        let mut two = bytes.clone();
        two.extend_from_slice(&bytes);
        let (message, used) = take_message::<SensorMessage>(&two).unwrap().unwrap();
        assert_eq!((message, used), (sensors(), bytes.len()));
        assert_eq!(sensors().head_id(), "P0000074A04S8C700011");
    }

    #[test]
    fn a_message_with_a_short_array_or_a_missing_key_is_refused_not_padded() {
        #[derive(Serialize)]
        struct Short {
            #[serde(rename = "Position")]
            position: Vec<f32>,
        }
        let bytes = rmp_serde::to_vec_named(&Short {
            position: vec![0.0; 24],
        })
        .unwrap();
        let err = take_message::<SensorMessage>(&bytes).unwrap_err();
        assert!(err.0.contains("25") || err.0.contains("length"), "{err}");
        let not_a_map = rmp_serde::to_vec(&42u8).unwrap();
        assert!(take_message::<SensorMessage>(&not_a_map).is_err());
    }

    #[test]
    fn a_head_command_stiffens_the_head_only_and_keeps_the_other_joints_where_they_are() {
        let measured = sensors().position;
        let command = HeadCommand {
            head_rad: [0.5, -0.1],
            head_stiffness: 0.3,
            leds: Leds {
                chest: Rgb::PURPLE,
                eyes: Rgb::BLUE,
                ear_segments: 4,
            },
        };
        let message = command.message(&measured);
        assert_eq!(message.body_stiffness(), None);
        assert_eq!(message.head_stiffness(), 0.3);
        assert_eq!(&message.position[2..], &measured[2..]);
        assert_eq!(&message.position[..2], &[0.5, -0.1]);
        assert_eq!(message.chest, [1.0, 0.0, 1.0]);
        assert_eq!(&message.l_eye[16..], &[1.0; 8]);
        assert_eq!(&message.l_eye[..16], &[0.0; 16]);
        assert_eq!(message.l_ear.iter().filter(|&&v| v == 1.0).count(), 4);
        let wild = HeadCommand {
            head_stiffness: f32::NAN,
            ..command
        };
        assert_eq!(wild.message(&measured).head_stiffness(), 0.0);
        let over = HeadCommand {
            head_stiffness: 7.0,
            ..command
        };
        assert_eq!(over.message(&measured).head_stiffness(), 1.0);
        let bytes = message.to_bytes();
        let (back, _) = take_message::<ActuatorMessage>(&bytes).unwrap().unwrap();
        assert_eq!(back, message);
    }
}
