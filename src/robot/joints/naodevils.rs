//! Nao Devils naodevilsbase's `/ndevils_mem` (NDData, V6): a lock-free triple buffer of
//! `SensorData` whose state is one atomic byte. Offsets and assumptions: docs/shm-naodevils.md.
//!
//! Flag byte: bit 6 = new write, bits 5-4 = dirty (the writer's), bits 3-2 = clean (newest
//! complete), bits 1-0 = snap (the framework's). Their reader swaps snap and clean with a
//! compare-exchange; we are a second reader and must not (the framework would lose the
//! sample), so we copy the newest complete buffer (clean if a new write is pending, else
//! snap) and accept it only if the flag byte is unchanged afterwards and the copy took less
//! than `ABA_GUARD`: a buffer only becomes the writer's after a flag change.
//!
//! Freshness: `SensorData::timestamp` is milliseconds since naodevilsbase started on the
//! steady clock, but that start point is not in the memory, so it cannot be put on our
//! CLOCK_MONOTONIC; it advances every cycle, so freshness is by change detection (`change.rs`).

use super::camcal::open_map;
use super::change::{read_fresh, ChangeClock, Look};
use super::shm::{self, ShmMap, ABA_GUARD};
use super::{id_from_bytes, JointError, JointSample};
use std::sync::atomic::{fence, Ordering};
use std::time::{Duration, Instant};

pub(crate) const BACKEND: &str = "naodevils";
pub(crate) const DEFAULT_NAME: &str = "/ndevils_mem";

const OFF_BODY_ID: usize = 0;
const OFF_HEAD_ID: usize = 21;
const ID_BYTES: usize = 21;
const OFF_SENSOR_FLAGS: usize = 44;
const OFF_SENSOR_BUFFERS: usize = 48;
const SENSOR_DATA_BYTES: usize = 648;
const SENSOR_DATA_WORDS: usize = SENSOR_DATA_BYTES / 4;
/// The bytes this reader touches: everything up to the end of the sensor triple buffer.
const READ_END: usize = OFF_SENSOR_BUFFERS + 3 * SENSOR_DATA_BYTES;
/// The whole NDData of 2022-2024 as naodevilsbase (built for x86_64) truncates the object to
/// (docs/shm-naodevils.md): after the sensors, the actuators' flag byte padded to 4 and three
/// 560-byte `ActuatorData`, `state` (4), `ndevilsStartTime` (8, at 3680), the atomic float
/// `transitionToFramework` (4), padding to the struct's 8-byte alignment. The reader requires
/// exactly this size: Nao Devils' 2019 release used another layout under the same name.
pub(crate) const OBJECT_SIZE: usize =
    ((READ_END + 1).next_multiple_of(4) + 3 * 560 + 4 + 8 + 4).next_multiple_of(8);
/// What the size error calls this layout.
const LAYOUT: &str = "Nao Devils 2022-2024's NDData (their 2019 release used another layout)";

// Offsets inside SensorData (fields in alphabetical order, like LoLA's keys).
const IN_ANGLE: usize = 12;
const IN_POSITION: usize = 180;
const IN_TOUCH: usize = 488;
const IN_TIMESTAMP: usize = 644;

const NEW_WRITE: u8 = 0x40;

/// The buffer holding the newest complete sample, or why the flag byte is not a state the
/// triple buffer can be in (`Ok(None)`: all zero, the object was not initialised yet).
fn newest_buffer(flags: u8) -> Result<Option<usize>, u8> {
    if flags == 0 {
        return Ok(None);
    }
    let snap = flags & 0x3;
    let clean = (flags >> 2) & 0x3;
    let dirty = (flags >> 4) & 0x3;
    let mut roles = [snap, clean, dirty];
    roles.sort_unstable();
    if flags & 0x80 != 0 || roles != [0, 1, 2] {
        return Err(flags);
    }
    Ok(Some(usize::from(if flags & NEW_WRITE != 0 {
        clean
    } else {
        snap
    })))
}

/// Reads naodevilsbase's NDData.
pub(crate) struct NdReader {
    name: String,
    map: ShmMap,
    max_age: Duration,
    clock: ChangeClock,
}

impl NdReader {
    /// Maps the object if it is exactly one NDData.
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
        let mut data = [0u32; SENSOR_DATA_WORDS];
        let copied = shm::retry_consistent(|| {
            let start = Instant::now();
            let flags = self.map.load_u8(OFF_SENSOR_FLAGS, Ordering::Acquire);
            let index = match newest_buffer(flags) {
                Ok(Some(index)) => index,
                other => return Some(other.map(|_| false)),
            };
            self.map
                .copy_words(OFF_SENSOR_BUFFERS + index * SENSOR_DATA_BYTES, &mut data);
            fence(Ordering::Acquire);
            let again = self.map.load_u8(OFF_SENSOR_FLAGS, Ordering::Relaxed);
            (again == flags && start.elapsed() < ABA_GUARD).then_some(Ok(true))
        })
        .map_err(|attempts| JointError::Busy {
            backend: BACKEND,
            name: self.name.clone(),
            attempts,
        })?
        .map_err(|flags| JointError::BadIndex {
            backend: BACKEND,
            name: self.name.clone(),
            what: "the sensor triple-buffer flags",
            found: u32::from(flags),
        })?;
        let no_sample = || JointError::NoSample {
            backend: BACKEND,
            name: self.name.clone(),
        };
        // Not initialised, or initialised but never written (timestamp still 0).
        if !copied || data[IN_TIMESTAMP / 4] == 0 {
            return Err(no_sample());
        }
        let value = |offset: usize, i: usize| f32::from_bits(data[offset / 4 + i]);
        let mut head = [0u8; ID_BYTES];
        let mut body = [0u8; ID_BYTES];
        self.map.copy_bytes(OFF_HEAD_ID, &mut head);
        self.map.copy_bytes(OFF_BODY_ID, &mut body);
        let sample = JointSample {
            timestamp: Duration::ZERO, // dated by the change clock
            positions_rad: std::array::from_fn(|i| value(IN_POSITION, i)),
            imu_angles_rad: Some([value(IN_ANGLE, 0), value(IN_ANGLE, 1)]),
            touch: std::array::from_fn(|i| value(IN_TOUCH, i)),
            head_id: id_from_bytes(&head),
            body_id: id_from_bytes(&body),
        };
        Ok((data.to_vec(), sample))
    }
}

impl super::LayoutReader for NdReader {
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
    fn the_newest_buffer_is_clean_after_a_write_and_snap_after_a_read() {
        // Initial state of their constructor: dirty 0, clean 1, snap 2, no new write.
        assert_eq!(newest_buffer(0x06), Ok(Some(2)));
        // After finishWrite: new write set, clean and dirty swapped (clean 0, dirty 1).
        assert_eq!(newest_buffer(0x40 | (1 << 4) | 2), Ok(Some(0)));
        // After beginRead: snap and clean swapped, new write cleared.
        assert_eq!(newest_buffer((1 << 4) | (2 << 2)), Ok(Some(0)));
        assert_eq!(newest_buffer(0), Ok(None));
        assert_eq!(newest_buffer(0x15), Err(0x15), "two roles on buffer 1");
        assert_eq!(newest_buffer(0x86), Err(0x86), "unused bit set");
        assert_eq!(newest_buffer(0x0F), Err(0x0F), "index 3");
    }

    #[test]
    fn sensor_data_offsets_follow_the_alphabetical_fields() {
        // acc 3, angle 2, battery 4, current 25, fsr 8, gyro 3 floats before position.
        assert_eq!(IN_ANGLE, 3 * 4);
        assert_eq!(IN_POSITION, (3 + 2 + 4 + 25 + 8 + 3) * 4);
        // position 25, sonar 2, stiffness 25, temperature 25 before touch.
        assert_eq!(IN_TOUCH, IN_POSITION + (25 + 2 + 25 + 25) * 4);
        // touch 14, status 25 ints before the timestamp, which ends the struct.
        assert_eq!(IN_TIMESTAMP, IN_TOUCH + (14 + 25) * 4);
        assert_eq!(SENSOR_DATA_BYTES, IN_TIMESTAMP + 4);
        assert_eq!(READ_END, 1992);
        assert_eq!(
            OBJECT_SIZE, 3696,
            "docs/shm-naodevils.md, NDData's end on x86_64"
        );
    }
}
