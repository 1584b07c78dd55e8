//! Our own layout, `/nao_camcal`: one seqlocked sample on CLOCK_MONOTONIC. The byte layout is
//! the contract in docs/shm-abi.md and include/nao_camcal_shm.h; the offsets below must match
//! both (the C header asserts them with `offsetof`).

use super::shm::{self, ShmMap};
use super::{id_from_bytes, millis, monotonic_now, JointError, JointSample};
use std::sync::atomic::{fence, Ordering};
use std::time::Duration;

pub(crate) const BACKEND: &str = "nao-camcal";
pub(crate) const DEFAULT_NAME: &str = "/nao_camcal";

/// The bytes "NCCJ" read as a little-endian u32.
pub(crate) const MAGIC: u32 = 0x4A43_434E;
pub(crate) const VERSION: u32 = 1;
pub(crate) const STRUCT_SIZE: usize = 240;
/// What the size error calls this layout.
const LAYOUT: &str = "nao-camcal layout version 1 (include/nao_camcal_shm.h)";

const OFF_MAGIC: usize = 0;
const OFF_VERSION: usize = 4;
const OFF_STRUCT_SIZE: usize = 8;
const OFF_SEQUENCE: usize = 12;
/// Everything from here to the end is the seqlocked payload.
const OFF_PAYLOAD: usize = 16;
const OFF_TIMESTAMP_NS: usize = 16;
const OFF_POSITIONS: usize = 24;
const OFF_IMU_ANGLES: usize = 124;
const OFF_IMU_VALID: usize = 132;
const OFF_TOUCH: usize = 136;
const OFF_HEAD_ID: usize = 192;
const OFF_BODY_ID: usize = 216;
const ID_BYTES: usize = 24;
const PAYLOAD_WORDS: usize = (STRUCT_SIZE - OFF_PAYLOAD) / 4;

/// Index of the payload word at byte `offset`.
const fn word(offset: usize) -> usize {
    (offset - OFF_PAYLOAD) / 4
}

type Payload = [u32; PAYLOAD_WORDS];

fn encode(sample: &JointSample) -> Payload {
    let mut w = [0u32; PAYLOAD_WORDS];
    let ns = u64::try_from(sample.timestamp.as_nanos()).unwrap_or(u64::MAX);
    w[word(OFF_TIMESTAMP_NS)] = ns as u32;
    w[word(OFF_TIMESTAMP_NS) + 1] = (ns >> 32) as u32;
    for (i, p) in sample.positions_rad.iter().enumerate() {
        w[word(OFF_POSITIONS) + i] = p.to_bits();
    }
    let angles = sample.imu_angles_rad.unwrap_or([0.0; 2]);
    w[word(OFF_IMU_ANGLES)] = angles[0].to_bits();
    w[word(OFF_IMU_ANGLES) + 1] = angles[1].to_bits();
    w[word(OFF_IMU_VALID)] = u32::from(sample.imu_angles_rad.is_some());
    for (i, t) in sample.touch.iter().enumerate() {
        w[word(OFF_TOUCH) + i] = t.to_bits();
    }
    put_id(&mut w, OFF_HEAD_ID, sample.head_id.as_deref());
    put_id(&mut w, OFF_BODY_ID, sample.body_id.as_deref());
    w
}

/// NUL-padded, at most `ID_BYTES - 1` bytes of text (cut at a character boundary).
fn put_id(w: &mut Payload, offset: usize, id: Option<&str>) {
    let text = id.unwrap_or("");
    let mut end = text.len().min(ID_BYTES - 1);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let mut bytes = [0u8; ID_BYTES];
    bytes[..end].copy_from_slice(&text.as_bytes()[..end]);
    for (i, chunk) in bytes.chunks_exact(4).enumerate() {
        w[word(offset) + i] = u32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
    }
}

fn get_id(w: &Payload, offset: usize) -> Option<String> {
    let bytes: Vec<u8> = w[word(offset)..word(offset) + ID_BYTES / 4]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    id_from_bytes(&bytes)
}

fn decode(w: &Payload) -> JointSample {
    let ns =
        u64::from(w[word(OFF_TIMESTAMP_NS)]) | (u64::from(w[word(OFF_TIMESTAMP_NS) + 1]) << 32);
    let f = |offset: usize, i: usize| f32::from_bits(w[word(offset) + i]);
    JointSample {
        timestamp: Duration::from_nanos(ns),
        positions_rad: std::array::from_fn(|i| f(OFF_POSITIONS, i)),
        imu_angles_rad: (w[word(OFF_IMU_VALID)] != 0)
            .then(|| [f(OFF_IMU_ANGLES, 0), f(OFF_IMU_ANGLES, 1)]),
        touch: std::array::from_fn(|i| f(OFF_TOUCH, i)),
        head_id: get_id(w, OFF_HEAD_ID),
        body_id: get_id(w, OFF_BODY_ID),
    }
}

/// Maps the object `name` read-only if it is a shared-memory object of exactly `size` bytes,
/// the whole struct of `layout` (the words the size error names it by); a backend-independent
/// failure becomes this backend's error.
pub(crate) fn open_map(
    backend: &'static str,
    name: &str,
    size: usize,
    layout: &'static str,
) -> Result<ShmMap, JointError> {
    ShmMap::open_read_only(name, size)
        .map_err(|failure| map_failure(backend, name, failure, size, layout))
}

fn map_failure(
    backend: &'static str,
    name: &str,
    failure: shm::OpenFailure,
    expected: usize,
    layout: &'static str,
) -> JointError {
    let name = name.to_string();
    match failure {
        shm::OpenFailure::NotFound => JointError::NotFound { backend, name },
        shm::OpenFailure::NotShm(kind) => JointError::NotSharedMemory {
            backend,
            name,
            kind,
        },
        shm::OpenFailure::Size(actual) => JointError::WrongObjectSize {
            backend,
            name,
            actual,
            expected,
            layout,
        },
        shm::OpenFailure::Os(action, source) => JointError::Os {
            backend,
            name,
            action,
            source,
        },
    }
}

/// Reads `/nao_camcal` (or a renamed copy).
pub(crate) struct CamcalReader {
    name: String,
    map: ShmMap,
    max_age: Duration,
}

impl CamcalReader {
    /// Maps the object and checks size, magic, version and declared struct size.
    pub(crate) fn open(name: &str, max_age: Duration) -> Result<Self, JointError> {
        let map = open_map(BACKEND, name, STRUCT_SIZE, LAYOUT)?;
        let owned = || name.to_string();
        let magic = map.load_u32(OFF_MAGIC, Ordering::Acquire);
        if magic != MAGIC {
            return Err(JointError::WrongMagic {
                backend: BACKEND,
                name: owned(),
                found: magic,
                expected: MAGIC,
            });
        }
        let version = map.load_u32(OFF_VERSION, Ordering::Relaxed);
        if version != VERSION {
            return Err(JointError::WrongVersion {
                backend: BACKEND,
                name: owned(),
                found: version,
                expected: VERSION,
            });
        }
        let size = map.load_u32(OFF_STRUCT_SIZE, Ordering::Relaxed);
        if size != STRUCT_SIZE as u32 {
            return Err(JointError::WrongSize {
                backend: BACKEND,
                name: owned(),
                found: size,
                expected: STRUCT_SIZE as u32,
                version,
            });
        }
        Ok(Self {
            name: owned(),
            map,
            max_age,
        })
    }

    /// The seqlock read: an even sequence, the payload, the same sequence again.
    fn copy(&self) -> Result<(u32, Payload), JointError> {
        let mut words = [0u32; PAYLOAD_WORDS];
        shm::retry_consistent(|| {
            let before = self.map.load_u32(OFF_SEQUENCE, Ordering::Acquire);
            if before & 1 == 1 {
                return None;
            }
            self.map.copy_words(OFF_PAYLOAD, &mut words);
            fence(Ordering::Acquire);
            let after = self.map.load_u32(OFF_SEQUENCE, Ordering::Relaxed);
            (before == after).then_some((before, words))
        })
        .map_err(|attempts| JointError::Busy {
            backend: BACKEND,
            name: self.name.clone(),
            attempts,
        })
    }

    fn read_once(&self) -> Result<JointSample, JointError> {
        let (sequence, words) = self.copy()?;
        if sequence == 0 {
            return Err(JointError::NoSample {
                backend: BACKEND,
                name: self.name.clone(),
            });
        }
        let sample = decode(&words);
        let now = monotonic_now();
        if sample.timestamp > now + self.max_age {
            return Err(JointError::FutureTimestamp {
                backend: BACKEND,
                name: self.name.clone(),
                ahead_ms: millis(sample.timestamp - now),
            });
        }
        let age = now.saturating_sub(sample.timestamp);
        if age > self.max_age {
            return Err(JointError::Stale {
                backend: BACKEND,
                name: self.name.clone(),
                age_ms: millis(age),
                limit_ms: millis(self.max_age),
                tried_ms: None,
            });
        }
        Ok(sample)
    }
}

impl super::LayoutReader for CamcalReader {
    const BACKEND: &'static str = BACKEND;

    fn read_once(&mut self) -> Result<JointSample, JointError> {
        CamcalReader::read_once(self)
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

/// Publishes samples into a fresh `/nao_camcal`-layout object (the simulated robot uses it;
/// so can any Rust framework). The object is unlinked on drop if it is still ours.
pub struct CamcalShmWriter {
    name: String,
    map: ShmMap,
    sequence: u32,
}

impl CamcalShmWriter {
    /// Creates the object `name` (e.g. `/nao_camcal`), replacing any old one, and writes the
    /// header. Readers see "no sample yet" until the first `publish`.
    pub fn create(name: &str) -> Result<Self, JointError> {
        super::check_name(BACKEND, name)?;
        let map = ShmMap::create(name, STRUCT_SIZE)
            .map_err(|failure| map_failure(BACKEND, name, failure, STRUCT_SIZE, LAYOUT))?;
        map.store_u32(OFF_VERSION, VERSION, Ordering::Relaxed);
        map.store_u32(OFF_STRUCT_SIZE, STRUCT_SIZE as u32, Ordering::Relaxed);
        map.store_u32(OFF_SEQUENCE, 0, Ordering::Relaxed);
        // Magic last: a reader that sees it sees a complete header.
        map.store_u32(OFF_MAGIC, MAGIC, Ordering::Release);
        Ok(Self {
            name: name.to_string(),
            map,
            sequence: 0,
        })
    }

    /// The object's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Writes one sample under the seqlock (sequence odd while writing).
    pub fn publish(&mut self, sample: &JointSample) {
        let words = encode(sample);
        let writing = self.sequence.wrapping_add(1);
        // 0 means "never written"; skip it when the counter wraps.
        let done = match writing.wrapping_add(1) {
            0 => 2,
            n => n,
        };
        self.map.store_u32(OFF_SEQUENCE, writing, Ordering::Relaxed);
        fence(Ordering::Release);
        for (i, w) in words.iter().enumerate() {
            self.map
                .store_u32(OFF_PAYLOAD + 4 * i, *w, Ordering::Relaxed);
        }
        fence(Ordering::Release);
        self.map.store_u32(OFF_SEQUENCE, done, Ordering::Relaxed);
        self.sequence = done;
    }
}

impl Drop for CamcalShmWriter {
    fn drop(&mut self) {
        if self.map.is_named(&self.name) {
            shm::unlink(&self.name);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::joints::{JointSource, Reader};

    fn unique(tag: &str) -> String {
        format!("/nao_camcal_unit_{tag}_{}", std::process::id())
    }

    fn sample(at: Duration) -> JointSample {
        JointSample {
            timestamp: at,
            positions_rad: std::array::from_fn(|i| i as f32 * 0.01),
            imu_angles_rad: Some([0.02, -0.03]),
            touch: std::array::from_fn(|i| if i == 1 { 1.0 } else { 0.0 }),
            head_id: Some("P0000074A04S8C700011".into()),
            body_id: Some("P0000074A03S8C400004".into()),
        }
    }

    #[test]
    fn the_payload_words_sit_at_the_documented_offsets() {
        let s = sample(Duration::from_nanos(0x0102_0304_0506_0708));
        let w = encode(&s);
        assert_eq!(PAYLOAD_WORDS, 56);
        assert_eq!(w[0], 0x0506_0708, "timestamp low word at 16");
        assert_eq!(w[1], 0x0102_0304, "timestamp high word at 20");
        assert_eq!(w[(24 - 16) / 4 + 3], 0.03f32.to_bits(), "positions at 24");
        assert_eq!(w[(124 - 16) / 4 + 1], (-0.03f32).to_bits(), "imu at 124");
        assert_eq!(w[(132 - 16) / 4], 1, "imu_valid at 132");
        assert_eq!(w[(136 - 16) / 4 + 1], 1.0f32.to_bits(), "touch at 136");
        assert_eq!(w[(192 - 16) / 4].to_le_bytes(), *b"P000", "head id at 192");
        assert_eq!(
            w[(216 - 16) / 4 + 1].to_le_bytes(),
            *b"0074",
            "body id at 216"
        );
        assert_eq!(decode(&w), s);
    }

    #[test]
    fn long_ids_are_cut_below_the_field_size_and_absent_imu_stays_absent() {
        let mut s = sample(Duration::from_secs(1));
        s.head_id = Some("é".repeat(20));
        s.imu_angles_rad = None;
        let back = decode(&encode(&s));
        assert_eq!(
            back.head_id,
            Some("é".repeat(11)),
            "22 of 23 bytes, whole chars"
        );
        assert_eq!(back.imu_angles_rad, None);
    }

    #[test]
    fn a_published_sample_reads_back_and_an_old_one_is_stale() {
        let name = unique("roundtrip");
        let mut writer = CamcalShmWriter::create(&name).expect("create");
        let mut reader = Reader::new(
            CamcalReader::open(&name, Duration::from_millis(100)).expect("open reader"),
        );
        assert!(matches!(reader.read(), Err(JointError::NoSample { .. })));

        let fresh = sample(monotonic_now());
        writer.publish(&fresh);
        assert_eq!(reader.read().expect("fresh sample"), fresh);

        writer.publish(&sample(monotonic_now() - Duration::from_millis(400)));
        match reader.read() {
            Err(JointError::Stale {
                age_ms, limit_ms, ..
            }) => assert!(age_ms >= 400 && limit_ms == 100, "{age_ms}"),
            other => panic!("expected stale, got {other:?}"),
        }
        writer.publish(&sample(monotonic_now() + Duration::from_secs(3600)));
        assert!(matches!(
            reader.read(),
            Err(JointError::FutureTimestamp { .. })
        ));
        drop(writer);
        assert!(matches!(
            CamcalReader::open(&name, Duration::from_millis(100)),
            Err(JointError::NotFound { .. })
        ));
    }

    #[test]
    fn a_reader_follows_a_publisher_that_recreated_the_memory() {
        let name = unique("recreate");
        let mut first = CamcalShmWriter::create(&name).expect("create");
        first.publish(&sample(monotonic_now()));
        let mut reader =
            Reader::new(CamcalReader::open(&name, Duration::from_millis(100)).expect("open"));
        reader.read().expect("first");
        // The first publisher hangs (never publishes again) and a new one takes over.
        let mut second = CamcalShmWriter::create(&name).expect("recreate");
        first.publish(&sample(monotonic_now() - Duration::from_secs(1)));
        let mut newer = sample(monotonic_now());
        newer.positions_rad[0] = 1.25;
        second.publish(&newer);
        assert_eq!(reader.read().expect("follows the new object"), newer);
        drop(first);
        assert!(
            second.map.is_named(&name),
            "dropping the old writer keeps the new name"
        );
    }
}
