//! Fuzz target: the shared-memory sample decoders of all three backends (nao-camcal's
//! seqlocked layout, B-Human's LBHData, Nao Devils' NDData), through the crate's public
//! reader (`joints::open`, then `JointSource::read`) on real POSIX shared memory: each case
//! writes its bytes into an object of its own name under /dev/shm, reads it, and unlinks it.
//!
//! Inputs: raw bytes of any size and of each layout's exact size, and good samples (written
//! from the layout docs, docs/shm-*.md) with bytes flipped, words and floats replaced by
//! extremes, and the object cut or grown. Every read must end, Ok or Err, within a second
//! and without a panic; a sample handed out must hold only values a NAO reports (finite,
//! joints within 2π rad, torso angles within π); a good sample with one value made NaN or
//! infinite must be refused as a bad value.
//!
//! The foreign layouts carry no timestamp: their reader accepts a sample only after it saw
//! the memory change, so a "ticker" thread keeps changing a word the readers copy but do not
//! interpret (an FSR value in every LBHData row, the timestamp of every NDData buffer), as a
//! live framework would.

use nao_camcal::robot::joints::{self, monotonic_now, JointError, JointSample};
use nao_camcal::robot::joints::{JointBackendKind, JointsConfig};
use proptest::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Longest one case's read may take: the readers wait at most `max_age_ms` for a change and
/// retry a torn copy for 3 ms.
const READ_LIMIT: Duration = Duration::from_secs(1);

const BACKENDS: [JointBackendKind; 3] = [
    JointBackendKind::NaoCamcal,
    JointBackendKind::BhumanLbh,
    JointBackendKind::Naodevils,
];

// Layout facts from docs/shm-abi.md, docs/shm-bhuman-lbh.md and docs/shm-naodevils.md.
const CC_SIZE: usize = 240;
const LBH_SIZE: usize = 3596;
const LBH_ROWS: usize = 76;
const LBH_ROW_BYTES: usize = 552;
const ND_SIZE: usize = 3696;
const ND_BUFFERS: usize = 48;
const ND_DATA_BYTES: usize = 648;

fn layout_size(kind: JointBackendKind) -> usize {
    match kind {
        JointBackendKind::NaoCamcal => CC_SIZE,
        JointBackendKind::BhumanLbh => LBH_SIZE,
        JointBackendKind::Naodevils => ND_SIZE,
        JointBackendKind::Lola => unreachable!("LoLA is a socket, not a layout"),
    }
}

/// A good joint value for LoLA joint `l` (rad, within every joint's range).
fn joint(l: usize) -> f32 {
    l as f32 * 0.08 - 1.0
}

fn put_f32(bytes: &mut [u8], offset: usize, value: f32) {
    bytes[offset..offset + 4].copy_from_slice(&value.to_le_bytes());
}

fn put_u32(bytes: &mut [u8], offset: usize, value: u32) {
    bytes[offset..offset + 4].copy_from_slice(&value.to_le_bytes());
}

/// The byte offsets of every f32 the reader of `kind` interprets (joints, IMU angles,
/// touch), with the field's kind: 0 joint, 1 IMU, 2 touch. Foreign layouts: in every row
/// or buffer, so whichever the index picks holds the value.
fn read_floats(kind: JointBackendKind) -> Vec<(Vec<usize>, u8)> {
    match kind {
        JointBackendKind::Lola => unreachable!("LoLA is a socket, not a layout"),
        JointBackendKind::NaoCamcal => (0..25)
            .map(|l| (vec![24 + 4 * l], 0))
            .chain((0..2).map(|i| (vec![124 + 4 * i], 1)))
            .chain((0..14).map(|k| (vec![136 + 4 * k], 2)))
            .collect(),
        JointBackendKind::BhumanLbh => {
            let rows = |index: usize| {
                (0..3)
                    .map(|r| LBH_ROWS + r * LBH_ROW_BYTES + 4 * index)
                    .collect()
            };
            (0..25)
                .map(|j| (rows(4 * j), 0))
                .chain([(rows(120), 1), (rows(121), 1)])
                .chain((100..114).map(|i| (rows(i), 2)))
                .collect()
        }
        JointBackendKind::Naodevils => {
            let buffers = |offset: usize| {
                (0..3)
                    .map(|b| ND_BUFFERS + b * ND_DATA_BYTES + offset)
                    .collect()
            };
            (0..25)
                .map(|l| (buffers(180 + 4 * l), 0))
                .chain((0..2).map(|i| (buffers(12 + 4 * i), 1)))
                .chain((0..14).map(|k| (buffers(488 + 4 * k), 2)))
                .collect()
        }
    }
}

/// A good sample of `kind`'s layout, byte for byte as its docs describe it. Our layout's
/// timestamp is stamped when the object is written ([`stamp`]).
fn good_sample(kind: JointBackendKind) -> Vec<u8> {
    let mut bytes = vec![0u8; layout_size(kind)];
    match kind {
        JointBackendKind::Lola => unreachable!("LoLA is a socket, not a layout"),
        JointBackendKind::NaoCamcal => {
            put_u32(&mut bytes, 0, 0x4A43_434E);
            put_u32(&mut bytes, 4, 1);
            put_u32(&mut bytes, 8, CC_SIZE as u32);
            put_u32(&mut bytes, 12, 2);
            put_u32(&mut bytes, 132, 1);
            bytes[192..197].copy_from_slice(b"HEAD1");
            bytes[216..221].copy_from_slice(b"BODY1");
        }
        JointBackendKind::BhumanLbh => {
            put_u32(&mut bytes, 4, 1); // newestSensors
            bytes[16..21].copy_from_slice(b"BODY1");
            bytes[37..42].copy_from_slice(b"HEAD1");
        }
        JointBackendKind::Naodevils => {
            bytes[0..5].copy_from_slice(b"BODY1");
            bytes[21..26].copy_from_slice(b"HEAD1");
            bytes[44] = 0x06; // their constructor's flags: snap 2, clean 1, dirty 0
            for b in 0..3 {
                put_u32(&mut bytes, ND_BUFFERS + b * ND_DATA_BYTES + 644, 17);
            }
        }
    }
    for (i, (offsets, what)) in read_floats(kind).into_iter().enumerate() {
        let value = match what {
            0 => joint(i),
            1 => 0.05,
            _ => (i % 2) as f32,
        };
        for offset in offsets {
            put_f32(&mut bytes, offset, value);
        }
    }
    bytes
}

/// Sets our layout's timestamp to now, unless the object is too short to hold one.
fn stamp(kind: JointBackendKind, bytes: &mut [u8]) {
    if kind == JointBackendKind::NaoCamcal && bytes.len() >= 24 {
        let ns = monotonic_now().as_nanos() as u64;
        bytes[16..24].copy_from_slice(&ns.to_le_bytes());
    }
}

/// Words a live framework changes every cycle that the reader of `kind` copies but does not
/// interpret: changing them makes the change-dated readers accept a sample.
fn tick_offsets(kind: JointBackendKind) -> Vec<usize> {
    match kind {
        JointBackendKind::Lola => unreachable!("LoLA is a socket, not a layout"),
        JointBackendKind::NaoCamcal => Vec::new(),
        JointBackendKind::BhumanLbh => (0..3)
            .map(|r| LBH_ROWS + r * LBH_ROW_BYTES + 4 * 137)
            .collect(),
        JointBackendKind::Naodevils => (0..3)
            .map(|b| ND_BUFFERS + b * ND_DATA_BYTES + 644)
            .collect(),
    }
}

/// A POSIX shared-memory object holding given bytes, mapped read-write; unlinked on drop.
struct Object {
    name: String,
    ptr: *mut u8,
    len: usize,
}

// SAFETY: the mapping is only written through atomics after creation.
unsafe impl Send for Object {}
unsafe impl Sync for Object {}

impl Object {
    fn new(bytes: &[u8]) -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let name = format!("/ncj_fuzz_{}_{n}", std::process::id());
        let c = std::ffi::CString::new(name.clone()).unwrap();
        // SAFETY: plain libc calls on a fresh name; the mapping is as long as the object.
        unsafe {
            let fd = libc::shm_open(
                c.as_ptr(),
                libc::O_CREAT | libc::O_EXCL | libc::O_RDWR,
                0o600,
            );
            assert!(fd >= 0, "shm_open: {}", std::io::Error::last_os_error());
            assert_eq!(libc::ftruncate(fd, bytes.len() as libc::off_t), 0);
            let mut ptr = std::ptr::null_mut();
            if !bytes.is_empty() {
                let p = libc::mmap(
                    std::ptr::null_mut(),
                    bytes.len(),
                    libc::PROT_READ | libc::PROT_WRITE,
                    libc::MAP_SHARED,
                    fd,
                    0,
                );
                assert_ne!(p, libc::MAP_FAILED);
                ptr = p.cast::<u8>();
                std::ptr::copy_nonoverlapping(bytes.as_ptr(), ptr, bytes.len());
            }
            libc::close(fd);
            Self {
                name,
                ptr,
                len: bytes.len(),
            }
        }
    }

    fn bump(&self, offset: usize) {
        assert!(offset.is_multiple_of(4) && offset + 4 <= self.len);
        // SAFETY: in bounds and aligned (the mapping is page-aligned).
        unsafe { AtomicU32::from_ptr(self.ptr.add(offset).cast()) }.fetch_add(1, Ordering::Relaxed);
    }
}

impl Drop for Object {
    fn drop(&mut self) {
        let c = std::ffi::CString::new(self.name.clone()).unwrap();
        // SAFETY: ptr/len as mapped; the name is ours.
        unsafe {
            if !self.ptr.is_null() {
                libc::munmap(self.ptr.cast(), self.len);
            }
            libc::shm_unlink(c.as_ptr());
        }
    }
}

/// Writes `bytes` into a fresh object and reads it as `kind` (twice: a first read and one
/// with the reader's state after it), with a ticker when the object has the layout's size.
/// Panics on a read past [`READ_LIMIT`] or a sample holding values no NAO reports.
fn read_as(
    kind: JointBackendKind,
    bytes: &[u8],
    max_age_ms: u64,
) -> Result<JointSample, JointError> {
    let object = Arc::new(Object::new(bytes));
    let stop = Arc::new(AtomicBool::new(false));
    let ticks = if bytes.len() == layout_size(kind) {
        tick_offsets(kind)
    } else {
        Vec::new()
    };
    let ticker = (!ticks.is_empty()).then(|| {
        let (object, stop) = (object.clone(), stop.clone());
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                for &offset in &ticks {
                    object.bump(offset);
                }
                std::thread::sleep(Duration::from_micros(500));
            }
        })
    });
    let config = JointsConfig {
        source: kind,
        shm_name: Some(object.name.clone()),
        max_age_ms,
        ..JointsConfig::default()
    };
    let started = Instant::now();
    let result = joints::open(&config).and_then(|mut source| {
        let first = source.read();
        let second = source.read();
        second.or(first)
    });
    let took = started.elapsed();
    stop.store(true, Ordering::Relaxed);
    if let Some(ticker) = ticker {
        ticker.join().unwrap();
    }
    assert!(took < READ_LIMIT, "{kind:?}: a read took {took:?}");
    if let Ok(sample) = &result {
        assert_plausible(sample);
    }
    result
}

/// A handed-out sample holds only values a NAO reports.
fn assert_plausible(sample: &JointSample) {
    for (l, p) in sample.positions_rad.iter().enumerate() {
        assert!(
            p.is_finite() && p.abs() <= std::f32::consts::TAU,
            "joint {l} = {p}"
        );
    }
    for a in sample.imu_angles_rad.iter().flatten() {
        assert!(a.is_finite() && a.abs() <= std::f32::consts::PI, "IMU {a}");
    }
    for t in &sample.touch {
        assert!(t.is_finite(), "touch {t}");
    }
}

fn backend() -> impl Strategy<Value = JointBackendKind> {
    (0..3usize).prop_map(|i| BACKENDS[i])
}

/// Floats a broken or hostile publisher writes.
fn extreme_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(-f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::MAX),
        Just(f32::MIN),
        Just(f32::MIN_POSITIVE),
        Just(-0.0f32),
        Just(1e30f32),
        Just(7.0f32),
        Just(-3.2f32),
        any::<f32>(),
    ]
}

/// Words a broken or hostile publisher writes.
fn extreme_u32() -> impl Strategy<Value = u32> {
    prop_oneof![
        Just(0u32),
        Just(1),
        Just(2),
        Just(3),
        Just(u32::MAX),
        Just(1 << 31),
        Just(0x4A43_434E),
        any::<u32>(),
    ]
}

/// One spoiling of a good sample.
#[derive(Debug, Clone)]
enum Mutation {
    /// XOR a byte at (offset modulo the length).
    Flip(usize, u8),
    /// Replace the aligned word at (offset modulo the length) by a float.
    Float(usize, f32),
    /// Replace the aligned word at (offset modulo the length) by an integer.
    Word(usize, u32),
    /// Cut the object to (length modulo its size + 1).
    Cut(usize),
    /// Grow the object by this many bytes of a fill byte.
    Grow(usize, u8),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 1..=255u8).prop_map(|(o, x)| Mutation::Flip(o, x)),
        4 => (any::<usize>(), extreme_f32()).prop_map(|(o, v)| Mutation::Float(o, v)),
        3 => (any::<usize>(), extreme_u32()).prop_map(|(o, v)| Mutation::Word(o, v)),
        1 => any::<usize>().prop_map(Mutation::Cut),
        1 => (1..5000usize, any::<u8>()).prop_map(|(n, b)| Mutation::Grow(n, b)),
    ]
}

fn apply(bytes: &mut Vec<u8>, mutation: &Mutation) {
    let at = |offset: usize, len: usize| if len == 0 { 0 } else { offset % len };
    match *mutation {
        Mutation::Flip(o, x) if !bytes.is_empty() => {
            let i = at(o, bytes.len());
            bytes[i] ^= x;
        }
        Mutation::Float(o, v) if bytes.len() >= 4 => {
            let i = at(o, bytes.len() - 3) & !3;
            put_f32(bytes, i, v);
        }
        Mutation::Word(o, v) if bytes.len() >= 4 => {
            let i = at(o, bytes.len() - 3) & !3;
            put_u32(bytes, i, v);
        }
        Mutation::Cut(n) => {
            let len = n % (bytes.len() + 1);
            bytes.truncate(len);
        }
        Mutation::Grow(n, fill) => bytes.resize(bytes.len() + n, fill),
        _ => {}
    }
}

proptest! {
    /// Raw bytes of any size, as any backend: refused (mostly for the size) or read, never a
    /// panic or a hang.
    #[test]
    fn raw_bytes_of_any_size_are_read_or_refused(
        kind in backend(),
        bytes in prop::collection::vec(any::<u8>(), 0..4200),
    ) {
        let _ = read_as(kind, &bytes, 10);
    }

    /// Raw bytes of exactly a layout's size (past the size check, into the decoders).
    #[test]
    fn raw_bytes_of_the_layouts_size_are_read_or_refused(
        kind in backend(),
        seed in prop::collection::vec(any::<u8>(), 1..64),
        fill in any::<u8>(),
    ) {
        let size = layout_size(kind);
        let mut bytes = vec![fill; size];
        for (i, b) in seed.iter().cycle().take(size).enumerate() {
            if i % 3 == 0 {
                bytes[i] = *b;
            }
        }
        let _ = read_as(kind, &bytes, 10);
    }

    /// Good samples spoiled a few ways (flipped bytes, extreme words and floats, cut or grown):
    /// read or refused; an object of another size is refused for its size.
    #[test]
    fn mutated_good_samples_are_read_or_refused(
        kind in backend(),
        mutations in prop::collection::vec(mutation(), 1..6),
    ) {
        let mut bytes = good_sample(kind);
        // Stamped first, so a mutation may hit the timestamp too.
        stamp(kind, &mut bytes);
        for m in &mutations {
            apply(&mut bytes, m);
        }
        let result = read_as(kind, &bytes, 200);
        if bytes.len() != layout_size(kind) {
            prop_assert!(
                matches!(result, Err(JointError::WrongObjectSize { .. })),
                "{} bytes: {:?}", bytes.len(), result.map(|_| ())
            );
        }
    }

    /// A good sample with one value it reads made NaN or infinite (or an angle far out of
    /// range) is refused as a bad value, in every layout.
    #[test]
    fn a_good_sample_with_one_value_not_finite_is_refused(
        kind in backend(),
        pick in any::<prop::sample::Index>(),
        bad in prop_oneof![
            Just(f32::NAN),
            Just(-f32::NAN),
            Just(f32::INFINITY),
            Just(f32::NEG_INFINITY),
        ],
        far in prop_oneof![Just(None), Just(Some(1e30f32)), Just(Some(-7.0f32))],
    ) {
        let mut bytes = good_sample(kind);
        let fields = read_floats(kind);
        let (offsets, what) = &fields[pick.index(fields.len())];
        // Touch values are only required to be finite.
        let value = match far {
            Some(v) if *what != 2 => v,
            _ => bad,
        };
        for &offset in offsets {
            put_f32(&mut bytes, offset, value);
        }
        stamp(kind, &mut bytes);
        let result = read_as(kind, &bytes, 200);
        prop_assert!(
            matches!(result, Err(JointError::BadValue { .. })),
            "{kind:?} with {value} at {offsets:?}: {:?}", result.map(|_| ())
        );
    }
}

/// The good samples themselves are read (else the properties above prove nothing).
#[test]
fn the_good_samples_are_read() {
    for kind in BACKENDS {
        let mut bytes = good_sample(kind);
        stamp(kind, &mut bytes);
        let sample = read_as(kind, &bytes, 200).unwrap_or_else(|e| panic!("{kind:?}: {e}"));
        assert_eq!(sample.positions_rad[0], joint(0), "{kind:?}");
        assert_eq!(sample.head_id.as_deref(), Some("HEAD1"), "{kind:?}");
    }
}
