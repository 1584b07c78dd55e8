//! B-Human libbhuman's `/bhuman_mem` (LBHData, NAOqi era): a triple buffer of 138 sensor
//! floats per row, no timestamp. Offsets and every assumption: docs/shm-bhuman-lbh.md.
//!
//! libbhuman's own reader reserves a row by writing `readingSensors`; we are a second reader
//! and must not (it would release the framework's reservation), so we copy the row named by
//! `newestSensors` and accept it only if that index is unchanged afterwards and the copy was
//! shorter than `ABA_GUARD`: the writer only ever fills a row that is neither newest nor
//! reserved, so it cannot have touched ours unless it published twice meanwhile.

use super::camcal::open_map;
use super::change::{read_fresh, ChangeClock, Look};
use super::shm::{self, ShmMap, ABA_GUARD};
use super::{id_from_bytes, JointError, JointSample};
use std::sync::atomic::{fence, Ordering};
use std::time::{Duration, Instant};

pub(crate) const BACKEND: &str = "bhuman-lbh";
pub(crate) const DEFAULT_NAME: &str = "/bhuman_mem";

const OFF_NEWEST_SENSORS: usize = 4;
const OFF_BODY_ID: usize = 16;
const OFF_HEAD_ID: usize = 37;
const ID_BYTES: usize = 21;
const OFF_SENSORS: usize = 76;
const SENSOR_COUNT: usize = 138;
const ROW_BYTES: usize = SENSOR_COUNT * 4;
/// The bytes this reader touches: everything up to the end of `sensors[3][138]`.
const READ_END: usize = OFF_SENSORS + 3 * ROW_BYTES;
/// The whole LBHData of CodeRelease 2018 (docs/shm-bhuman-lbh.md), what libbhuman truncates
/// the object to: after the sensors, `actuators[3][139]` floats, `gameControlData[3]` (58
/// bytes each, 2-aligned), padding to 4, then `state`, `teamInfo[3]` and `bhumanStartTime`
/// (4 bytes each). The reader requires exactly this size: the same name held another layout
/// before (2017's object is 5160 bytes and reads as nonsense at these offsets).
pub(crate) const OBJECT_SIZE: usize =
    (READ_END + 3 * 139 * 4 + 3 * 58).next_multiple_of(4) + 4 + 3 * 4 + 4;
/// What the size error calls this layout.
const LAYOUT: &str =
    "B-Human CodeRelease 2018's LBHData (B-Human publishes none since CodeRelease 2019)";

/// Sensor index of each joint's position, in LoLA joint order. libbhuman keeps 4 values per
/// joint (position, current, temperature, temperature status) in its own joint order: head,
/// left arm with wrist and hand, right arm likewise, left leg, right leg.
const POSITION_INDEX: [usize; 25] = {
    // B-Human joint number of each LoLA joint.
    const BHUMAN_JOINT: [usize; 25] = [
        0, 1, // head yaw, pitch
        2, 3, 4, 5, 6, // l shoulder pitch, roll, elbow yaw, roll, wrist yaw
        14, 15, 16, 17, 18, 19, // l hip yaw pitch, roll, pitch, knee, ankle pitch, roll
        20, 21, 22, 23, 24, // r hip roll, pitch, knee, ankle pitch, roll
        8, 9, 10, 11, 12, // r shoulder pitch, roll, elbow yaw, roll, wrist yaw
        7, 13, // l hand, r hand
    ];
    let mut index = [0; 25];
    let mut i = 0;
    while i < 25 {
        index[i] = 4 * BHUMAN_JOINT[i];
        i += 1;
    }
    index
};

/// Sensor index of each LoLA touch value: 9 touch sensors from 100 (head front, middle,
/// rear, l hand back, left, right, r hand back, left, right), then 5 switches from 109
/// (l bumper left, right, r bumper left, right, chest button = 113).
const TOUCH_INDEX: [usize; 14] = [
    113, // chest button
    100, 101, 102, // head front, middle, rear
    109, 110, // l foot bumper left, right
    103, 104, 105, // l hand back, left, right
    111, 112, // r foot bumper left, right
    106, 107, 108, // r hand back, left, right
];

/// Inertial block from 114: gyro x, y, z, acc x, y, z, angle x (roll), y (pitch), z.
const ANGLE_X: usize = 120;
const ANGLE_Y: usize = 121;

/// Reads libbhuman's LBHData.
pub(crate) struct LbhReader {
    name: String,
    map: ShmMap,
    max_age: Duration,
    clock: ChangeClock,
}

impl LbhReader {
    /// Maps the object if it is exactly one LBHData.
    pub(crate) fn open(name: &str, max_age: Duration) -> Result<Self, JointError> {
        let map = open_map(BACKEND, name, OBJECT_SIZE, LAYOUT)?;
        Ok(Self {
            name: name.to_string(),
            map,
            max_age,
            clock: ChangeClock::default(),
        })
    }

    fn look(&self) -> Result<Look, JointError> {
        let mut row = [0u32; SENSOR_COUNT];
        let newest = shm::retry_consistent(|| {
            let start = Instant::now();
            let newest = self.map.load_u32(OFF_NEWEST_SENSORS, Ordering::Acquire);
            if newest > 2 {
                return Some(Err(newest));
            }
            self.map
                .copy_words(OFF_SENSORS + newest as usize * ROW_BYTES, &mut row);
            fence(Ordering::Acquire);
            let again = self.map.load_u32(OFF_NEWEST_SENSORS, Ordering::Relaxed);
            (again == newest && start.elapsed() < ABA_GUARD).then_some(Ok(newest))
        })
        .map_err(|attempts| JointError::Busy {
            backend: BACKEND,
            name: self.name.clone(),
            attempts,
        })?
        .map_err(|found| JointError::BadIndex {
            backend: BACKEND,
            name: self.name.clone(),
            what: "newestSensors",
            found,
        })?;
        let value = |index: usize| f32::from_bits(row[index]);
        let mut head = [0u8; ID_BYTES];
        let mut body = [0u8; ID_BYTES];
        self.map.copy_bytes(OFF_HEAD_ID, &mut head);
        self.map.copy_bytes(OFF_BODY_ID, &mut body);
        let sample = JointSample {
            timestamp: Duration::ZERO, // dated by the change clock
            positions_rad: POSITION_INDEX.map(value),
            imu_angles_rad: Some([value(ANGLE_X), value(ANGLE_Y)]),
            touch: TOUCH_INDEX.map(value),
            head_id: id_from_bytes(&head),
            body_id: id_from_bytes(&body),
        };
        let mut content = row.to_vec();
        content.push(newest);
        Ok((content, sample))
    }
}

impl super::LayoutReader for LbhReader {
    const BACKEND: &'static str = BACKEND;

    fn read_once(&mut self) -> Result<JointSample, JointError> {
        let mut clock = std::mem::take(&mut self.clock);
        let result = read_fresh(&mut clock, self.max_age, BACKEND, &self.name, || {
            self.look()
        });
        self.clock = clock;
        result
    }

    fn reopen(&self) -> Result<Self, JointError> {
        Self::open(&self.name, self.max_age)
    }

    fn replaced(&self) -> bool {
        self.map.is_unlinked()
    }

    fn name(&self) -> &str {
        &self.name
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_lola_joint_and_touch_maps_to_a_distinct_documented_index() {
        let mut positions = POSITION_INDEX.to_vec();
        positions.sort_unstable();
        assert_eq!(positions, (0..25).map(|j| 4 * j).collect::<Vec<_>>());
        let mut touch = TOUCH_INDEX.to_vec();
        touch.sort_unstable();
        assert_eq!(touch, (100..114).collect::<Vec<_>>());
        assert_eq!(POSITION_INDEX[0], 0, "head yaw position");
        assert_eq!(POSITION_INDEX[1], 4, "head pitch position");
        assert_eq!(POSITION_INDEX[23], 28, "l hand follows the l wrist");
        assert_eq!(TOUCH_INDEX[0], 113, "chest button");
        assert_eq!(READ_END, 1732);
        assert_eq!(OBJECT_SIZE, 3596, "docs/shm-bhuman-lbh.md, LBHData's end");
    }
}
