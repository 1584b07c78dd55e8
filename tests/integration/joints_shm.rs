//! The three joint-memory readers against writers that follow the *documented* layouts byte
//! for byte (docs/shm-abi.md, docs/shm-bhuman-lbh.md, docs/shm-naodevils.md): raw offsets
//! into a real POSIX shared-memory mapping, written here independently of the readers' code.
//!
//! Soak tests publish at 83 Hz (the LoLA rate) for 10 s with a slow, two-part write (a pause in
//! the middle of each sample) and a pattern in which every value derives from one counter, so
//! any torn or mis-mapped read is caught; the reader polls concurrently and must never accept
//! a torn, outdated or stale sample. The foreign layouts also run the framework's own reader
//! (libbhuman's reservation index, Nao Devils' snap/clean swap) beside ours, as on a robot.

use nao_camcal::robot::joints::{self, monotonic_now, JointError, JointSample, JointSource};
use nao_camcal::robot::joints::{JointBackendKind, JointsConfig};
use std::process::Command;
use std::sync::atomic::{fence, AtomicBool, AtomicU32, AtomicU8, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::thread;
use std::time::{Duration, Instant};

const PERIOD: Duration = Duration::from_micros(12_048); // 83 Hz
const SOAK: Duration = Duration::from_secs(10);
const MID_WRITE_PAUSE: Duration = Duration::from_micros(200);
const READ_GAP: Duration = Duration::from_micros(300);
const MAX_AGE_MS: u64 = 100;

fn unique(tag: &str) -> String {
    format!("/ncj_test_{tag}_{}", std::process::id())
}

fn config(source: JointBackendKind, name: &str) -> JointsConfig {
    JointsConfig {
        source,
        shm_name: Some(name.to_string()),
        max_age_ms: MAX_AGE_MS,
        ..JointsConfig::default()
    }
}

/// A read-write mapping made the way the frameworks make theirs; unlinked on drop.
struct RawShm {
    name: String,
    ptr: *mut u8,
    len: usize,
}

// SAFETY: shared memory accessed only through atomics.
unsafe impl Send for RawShm {}
unsafe impl Sync for RawShm {}

impl RawShm {
    fn create(name: &str, len: usize) -> Self {
        let c = std::ffi::CString::new(name).unwrap();
        unsafe {
            libc::shm_unlink(c.as_ptr());
            let fd = libc::shm_open(
                c.as_ptr(),
                libc::O_CREAT | libc::O_EXCL | libc::O_RDWR,
                0o600,
            );
            assert!(
                fd >= 0,
                "shm_open {name}: {}",
                std::io::Error::last_os_error()
            );
            assert_eq!(libc::ftruncate(fd, len as libc::off_t), 0);
            let ptr = libc::mmap(
                std::ptr::null_mut(),
                len.max(1),
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                fd,
                0,
            );
            assert_ne!(ptr, libc::MAP_FAILED);
            libc::close(fd);
            Self {
                name: name.to_string(),
                ptr: ptr.cast(),
                len,
            }
        }
    }

    fn word(&self, offset: usize) -> &AtomicU32 {
        assert!(offset.is_multiple_of(4) && offset + 4 <= self.len);
        unsafe { AtomicU32::from_ptr(self.ptr.add(offset).cast()) }
    }

    fn byte(&self, offset: usize) -> &AtomicU8 {
        assert!(offset < self.len);
        unsafe { AtomicU8::from_ptr(self.ptr.add(offset)) }
    }

    fn put_u32(&self, offset: usize, value: u32) {
        self.word(offset).store(value, Ordering::Relaxed);
    }

    fn put_f32(&self, offset: usize, value: f32) {
        self.put_u32(offset, value.to_bits());
    }

    fn put_bytes(&self, offset: usize, bytes: &[u8]) {
        for (i, b) in bytes.iter().enumerate() {
            self.byte(offset + i).store(*b, Ordering::Relaxed);
        }
    }
}

impl RawShm {
    fn unlink_name(&self) {
        let c = std::ffi::CString::new(self.name.clone()).unwrap();
        unsafe { libc::shm_unlink(c.as_ptr()) };
    }
}

impl Drop for RawShm {
    fn drop(&mut self) {
        let c = std::ffi::CString::new(self.name.clone()).unwrap();
        unsafe {
            libc::munmap(self.ptr.cast(), self.len.max(1));
            libc::shm_unlink(c.as_ptr());
        }
    }
}

/// The value every joint `l` (LoLA order) carries in sample `c`: exact in f32, and within a
/// joint's range (below 2π rad, which readers refuse) for the fewer than 1600 samples a test
/// publishes (10 s at 83 Hz are 830).
fn joint_value(c: u64, l: usize) -> f32 {
    assert!(
        c < 1600,
        "sample {c}: the joint pattern leaves the joints' range"
    );
    c as f32 / 256.0 + l as f32 / 65536.0
}

/// Touch `k` (LoLA order) in sample `c`: a pattern that differs between neighbours.
fn touch_value(c: u64, k: usize) -> f32 {
    if (c + k as u64).is_multiple_of(3) {
        1.0
    } else {
        0.0
    }
}

/// Torso roll and pitch of sample `c`: exact, within ±π rad for c < 1600.
fn imu_value(c: u64) -> [f32; 2] {
    [c as f32 / 512.0, -(c as f32) / 1024.0]
}

/// The counter a consistent, correctly mapped sample was made from, or what is wrong with it.
fn counter_of(s: &JointSample, head: &str, body: &str) -> Result<u64, String> {
    let c = (s.positions_rad[0] * 256.0) as u64;
    for l in 0..25 {
        if s.positions_rad[l] != joint_value(c, l) {
            return Err(format!("joint {l} = {} in sample {c}", s.positions_rad[l]));
        }
    }
    for k in 0..14 {
        if s.touch[k] != touch_value(c, k) {
            return Err(format!("touch {k} = {} in sample {c}", s.touch[k]));
        }
    }
    if s.imu_angles_rad != Some(imu_value(c)) {
        return Err(format!("imu {:?} in sample {c}", s.imu_angles_rad));
    }
    if s.head_id.as_deref() != Some(head) || s.body_id.as_deref() != Some(body) {
        return Err(format!("ids {:?} / {:?}", s.head_id, s.body_id));
    }
    Ok(c)
}

/// When each sample's publication started and completed, in order.
#[derive(Default)]
struct PublishLog(Mutex<Vec<Publication>>);

#[derive(Clone, Copy)]
struct Publication {
    began: Duration,
    done: Duration,
    counter: u64,
}

impl PublishLog {
    fn push(&self, began: Duration, counter: u64) {
        let done = monotonic_now();
        self.0.lock().unwrap().push(Publication {
            began,
            done,
            counter,
        });
    }

    /// The newest publication completed by `t`.
    fn newest_done_by(&self, t: Duration) -> Option<Publication> {
        let log = self.0.lock().unwrap();
        let n = log.partition_point(|p| p.done <= t);
        n.checked_sub(1).map(|i| log[i])
    }

    /// The newest counter whose publication had completed by `t` (0: none).
    fn newest_by(&self, t: Duration) -> u64 {
        self.newest_done_by(t).map_or(0, |p| p.counter)
    }

    /// Whether a reader that reports stale at some moment of `[before, after]` may be right:
    /// the newest sample out when the read began was started over `max_age` before it ended.
    /// If not, the writer was on time and the stale report is the reader's fault; if so, the
    /// writer was starved (a busy machine), which a soak does not judge the reader by.
    fn writer_was_late(&self, before: Duration, after: Duration, max_age: Duration) -> bool {
        self.newest_done_by(before)
            .is_none_or(|p| after.saturating_sub(p.began) > max_age)
    }

    /// Whether `[before, after]` overlapped no write: it lies between the completion of one
    /// publication and the start of the next. Returns the sample out all that time.
    fn quiet_during(&self, before: Duration, after: Duration) -> Option<u64> {
        let log = self.0.lock().unwrap();
        let n = log.partition_point(|p| p.done <= before);
        let out = log.get(n.checked_sub(1)?)?;
        let next_began = log.get(n).map_or(Duration::MAX, |p| p.began);
        (next_began >= after).then_some(out.counter)
    }

    fn count(&self) -> usize {
        self.0.lock().unwrap().len()
    }

    fn last(&self) -> Option<Publication> {
        self.0.lock().unwrap().last().copied()
    }
}

/// Stops the writer and framework threads when a test ends, also by a panic, so they drop
/// their mappings and unlink the memory.
struct StopOnDrop(Arc<AtomicBool>);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Runs `publish(c)` for c = 1, 2, ... at 83 Hz until `stop`, logging each completion.
fn spawn_writer(
    stop: Arc<AtomicBool>,
    log: Arc<PublishLog>,
    mut publish: impl FnMut(u64) + Send + 'static,
) -> thread::JoinHandle<()> {
    thread::spawn(move || {
        let start = Instant::now();
        let mut c = 0u64;
        while !stop.load(Ordering::Relaxed) {
            c += 1;
            let began = monotonic_now();
            publish(c);
            log.push(began, c);
            let next = start + PERIOD * c as u32;
            if let Some(wait) = next.checked_duration_since(Instant::now()) {
                thread::sleep(wait);
            }
        }
    })
}

/// Runs `step` every `period` until `stop` (a framework's own reader).
fn spawn_framework(
    stop: Arc<AtomicBool>,
    period: Duration,
    mut step: impl FnMut() + Send + 'static,
) -> thread::JoinHandle<()> {
    thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            step();
            thread::sleep(period);
        }
    })
}

fn wait_for_first(log: &PublishLog) {
    let start = Instant::now();
    while log.count() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "writer never published"
        );
        thread::sleep(Duration::from_millis(1));
    }
}

/// At most this long a soak goes on past `SOAK` to reach its counts on a busy machine.
const SOAK_CAP: Duration = Duration::from_secs(60);

/// Polls `reader` for `SOAK` while the writer runs; panics on any torn, mis-mapped, outdated,
/// stale or backwards sample, or any error but a rare "busy".
///
/// A busy machine may starve the writer (its samples go stale), the reader (it misses
/// samples) or either in the middle of a write (reads find it busy): the soak judges the
/// reader only where the writer was on time and the read overlapped no write, and goes on
/// past `SOAK` (at most `SOAK_CAP`) until it has judged enough reads.
fn soak(reader: &mut dyn JointSource, log: &PublishLog, head: &str, body: &str) {
    let max_age = Duration::from_millis(MAX_AGE_MS);
    let start = Instant::now();
    let (mut reads, mut accepted, mut starved) = (0u64, 0u64, 0u64);
    let mut busy_reads = Vec::new();
    let mut accepted_reads = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    let mut last = 0u64;
    let enough = |reads: u64, published: usize| reads >= 5_000 && published >= 700;
    while start.elapsed() < SOAK || (!enough(reads, log.count()) && start.elapsed() < SOAK_CAP) {
        let before = monotonic_now();
        reads += 1;
        let read = reader.read();
        let after = monotonic_now();
        match read {
            Ok(sample) => {
                let c = counter_of(&sample, head, body)
                    .unwrap_or_else(|e| panic!("{} accepted a torn sample: {e}", reader.backend()));
                let age = before.saturating_sub(sample.timestamp);
                assert!(age <= max_age, "accepted a stale sample: {age:?} old");
                let due = log.newest_by(before.saturating_sub(max_age));
                assert!(
                    c >= due,
                    "accepted sample {c}, but {due} was out {max_age:?} before"
                );
                assert!(c >= last, "went back from sample {last} to {c}");
                seen.insert(c);
                accepted_reads.push((before, after));
                last = c;
                accepted += 1;
            }
            Err(JointError::Busy { .. }) => busy_reads.push((before, after)),
            // The name is unlinked (see the callers): a stale memory is then taken for one
            // whose publisher went away, and the reader, looking for its successor, finds none.
            Err(e @ (JointError::Stale { .. } | JointError::NotFound { .. })) => {
                assert!(
                    log.writer_was_late(before, after, max_age),
                    "{}: stale while the writer was on time: {e}",
                    reader.backend()
                );
                starved += 1;
            }
            Err(e) => panic!(
                "{}: unexpected error during the soak: {e}",
                reader.backend()
            ),
        }
        thread::sleep(READ_GAP);
    }
    let published = log.count() as u64;
    // Busy while no write was under way is the reader's doing; the samples it had a clean
    // chance at are those out during a whole accepted read.
    let busy = busy_reads
        .iter()
        .filter(|(b, a)| log.quiet_during(*b, *a).is_some())
        .count() as u64;
    let chances: std::collections::BTreeSet<u64> = accepted_reads
        .iter()
        .filter_map(|(b, a)| log.quiet_during(*b, *a))
        .collect();
    let missed = chances.difference(&seen).count() as u64;
    let chances = chances.len() as u64;
    eprintln!(
        "{}: {reads} reads in {:.1} s, {accepted} accepted, {} busy ({busy} with no write under \
         way), {starved} stale behind a starved writer, {} of {published} samples seen, \
         {missed} of {chances} missed that a whole read saw out",
        reader.backend(),
        start.elapsed().as_secs_f64(),
        busy_reads.len(),
        seen.len(),
    );
    assert!(
        reads >= 5_000,
        "only {reads} reads in {:?}",
        start.elapsed()
    );
    assert!(busy * 20 <= reads, "{busy} of {reads} reads were busy");
    assert!(
        published >= 700,
        "the writer published only {published} samples"
    );
    assert!(
        chances * 2 >= published,
        "only {chances} of {published} samples were out during a whole read"
    );
    assert!(
        missed * 10 <= chances,
        "missed {missed} of the {chances} samples a whole read saw out"
    );
}

/// The three soaks, started together by whichever soak test runs first, so they overlap
/// however few test threads libtest uses (2 on a 2-core machine); each test joins its own.
struct Soaks {
    camcal: Mutex<Option<thread::JoinHandle<()>>>,
    bhuman: Mutex<Option<thread::JoinHandle<()>>>,
    naodevils: Mutex<Option<thread::JoinHandle<()>>>,
}

static SOAKS: OnceLock<Soaks> = OnceLock::new();

fn join_soak(pick: fn(&Soaks) -> &Mutex<Option<thread::JoinHandle<()>>>) {
    let soaks = SOAKS.get_or_init(|| Soaks {
        camcal: Mutex::new(Some(thread::spawn(camcal_soak))),
        bhuman: Mutex::new(Some(thread::spawn(bhuman_soak))),
        naodevils: Mutex::new(Some(thread::spawn(naodevils_soak))),
    });
    let handle = pick(soaks)
        .lock()
        .unwrap()
        .take()
        .expect("each soak is joined once");
    if let Err(panic) = handle.join() {
        std::panic::resume_unwind(panic);
    }
}

// ---------------------------------------------------------------------------------------------
// nao-camcal, docs/shm-abi.md

const CC_SIZE: usize = 240;
const CC_HEAD: &str = "CCHEAD00000000000001";
const CC_BODY: &str = "CCBODY00000000000002";

fn camcal_header(shm: &RawShm, magic: u32, version: u32, size: u32) {
    shm.put_u32(4, version);
    shm.put_u32(8, size);
    shm.put_u32(12, 0);
    shm.word(0).store(magic, Ordering::Release);
}

/// One seqlocked sample at the documented offsets; pauses mid-write.
fn camcal_publish(shm: &RawShm, c: u64, stamp: Duration) {
    camcal_publish_poisoned(shm, c, stamp, None);
}

/// As [`camcal_publish`], with the f32 at byte `poison.0` set to `poison.1` inside the write.
fn camcal_publish_poisoned(shm: &RawShm, c: u64, stamp: Duration, poison: Option<(usize, f32)>) {
    let seq = shm.word(12).load(Ordering::Relaxed);
    shm.put_u32(12, seq + 1);
    fence(Ordering::Release);
    let ns = stamp.as_nanos() as u64;
    shm.put_u32(16, ns as u32);
    shm.put_u32(20, (ns >> 32) as u32);
    for l in 0..12 {
        shm.put_f32(24 + 4 * l, joint_value(c, l));
    }
    thread::sleep(MID_WRITE_PAUSE);
    for l in 12..25 {
        shm.put_f32(24 + 4 * l, joint_value(c, l));
    }
    let imu = imu_value(c);
    shm.put_f32(124, imu[0]);
    shm.put_f32(128, imu[1]);
    shm.put_u32(132, 1);
    for k in 0..14 {
        shm.put_f32(136 + 4 * k, touch_value(c, k));
    }
    let mut id = [0u8; 24];
    id[..20].copy_from_slice(CC_HEAD.as_bytes());
    shm.put_bytes(192, &id);
    id[..20].copy_from_slice(CC_BODY.as_bytes());
    shm.put_bytes(216, &id);
    if let Some((offset, value)) = poison {
        shm.put_f32(offset, value);
    }
    fence(Ordering::Release);
    shm.put_u32(12, seq + 2);
}

fn camcal_memory(name: &str) -> Arc<RawShm> {
    let shm = Arc::new(RawShm::create(name, CC_SIZE));
    camcal_header(&shm, 0x4A43_434E, 1, CC_SIZE as u32);
    shm
}

/// Catches: a seqlock that accepts a copy taken while the sequence was odd or changed.
#[test]
fn camcal_reader_never_accepts_a_torn_or_stale_sample_in_a_10_s_soak() {
    join_soak(|soaks| &soaks.camcal);
}

fn camcal_soak() {
    let name = unique("cc_soak");
    let shm = camcal_memory(&name);
    let (stop, log) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(PublishLog::default()),
    );
    let _stop_on_panic = StopOnDrop(stop.clone());
    let writer = {
        let shm = shm.clone();
        spawn_writer(stop.clone(), log.clone(), move |c| {
            camcal_publish(&shm, c, monotonic_now())
        })
    };
    wait_for_first(&log);
    let mut reader = joints::open(&config(JointBackendKind::NaoCamcal, &name)).expect("open");
    assert_eq!(reader.backend(), "nao-camcal");
    // Both sides are mapped: drop the name now, so nothing is left behind even if the process
    // exits before this soak's test joins it (when the other soaks' tests are filtered out).
    shm.unlink_name();
    soak(reader.as_mut(), &log, CC_HEAD, CC_BODY);
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
}

#[test]
fn camcal_memory_that_stops_being_written_turns_stale_at_the_limit() {
    let name = unique("cc_stale");
    let shm = camcal_memory(&name);
    let mut reader = joints::open(&config(JointBackendKind::NaoCamcal, &name)).expect("open");
    let err = reader.read().unwrap_err();
    assert!(matches!(err, JointError::NoSample { .. }), "{err}");
    assert!(err.to_string().contains(&name));
    let writer_shm = shm.clone();
    stale_after_writer_stops(reader.as_mut(), false, move |c| {
        camcal_publish(&writer_shm, c, monotonic_now())
    });
    drop(shm);
}

/// Publishes at 83 Hz for 0.3 s while polling every ms (all reads good), stops, keeps polling:
/// reads stay good until the limit and turn stale within a few ms after it.
///
/// `dated_by_look`: the layout has no timestamp and the reader dates a sample by the first look
/// that saw it, which is no later than the first read started after the last publication
/// and no earlier than its completion (with a timestamp the date is that of the start of the
/// publication, when the writer stamped it).
///
/// A busy machine may starve the writer while it runs (a stale read is then excused) or the
/// test between two reads (so a stale report is judged by the reads before it, not by how late
/// it came).
fn stale_after_writer_stops(
    reader: &mut dyn JointSource,
    dated_by_look: bool,
    publish: impl FnMut(u64) + Send + 'static,
) {
    let (stop, log) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(PublishLog::default()),
    );
    let _stop_on_panic = StopOnDrop(stop.clone());
    let mut writer = Some(spawn_writer(stop.clone(), log.clone(), publish));
    wait_for_first(&log);
    let started = Instant::now();
    let limit = Duration::from_millis(MAX_AGE_MS);
    let mut last = None;
    let mut dated_by = None;
    let mut earliest_date = Duration::ZERO;
    // A read reporting busy after the limit (instead of stale) more than this late fails.
    let late = Duration::from_millis(40);
    loop {
        if last.is_none() && started.elapsed() > Duration::from_millis(300) {
            stop.store(true, Ordering::Relaxed);
            writer.take().unwrap().join().unwrap();
            let publication = log.last().expect("published");
            last = Some(publication.done);
            earliest_date = if dated_by_look {
                publication.done
            } else {
                publication.began
            };
        }
        let before = monotonic_now();
        if let (Some(last), None) = (last, dated_by) {
            dated_by = Some(if dated_by_look { before } else { last });
        }
        match (reader.read(), last) {
            (Ok(_), None) | (Err(JointError::Busy { .. }), None) => {}
            (Err(JointError::Busy { .. }), Some(last)) => assert!(
                before <= dated_by.unwrap() + limit + late,
                "{}: busy, not stale, {:?} after the last publication",
                reader.backend(),
                before - last
            ),
            (Err(e @ JointError::Stale { .. }), None) => {
                let after = monotonic_now();
                assert!(
                    log.writer_was_late(before, after, limit),
                    "stale while the writer ran on time: {e}"
                );
            }
            (Ok(_), Some(last)) => assert!(
                before <= dated_by.unwrap() + limit,
                "{}: accepted a sample {:?} after the last publication",
                reader.backend(),
                before - last
            ),
            (Err(e @ JointError::Stale { .. }), Some(last)) => {
                let after = monotonic_now();
                // Dated no earlier than the start of the last write (camcal) or its completion
                // (change detection): never stale before the limit. Not late either: every
                // read after the limit that was not stale has failed above.
                assert!(
                    after + Duration::from_millis(1) >= earliest_date + limit,
                    "stale too early: {:?} after the last sample was out",
                    after.saturating_sub(last)
                );
                let text = e.to_string();
                assert!(
                    text.contains("is stale")
                        && text.contains("over the 100 ms of [joints] max_age_ms"),
                    "{text}"
                );
                assert!(text.contains(reader.backend()), "{text}");
                return;
            }
            (Err(e), None) => panic!("error while the writer runs: {e}"),
            (Err(e), Some(_)) => panic!("unexpected error after the writer stopped: {e}"),
        }
        thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn camcal_memory_with_a_foreign_magic_version_or_size_is_refused() {
    let name = unique("cc_header");
    let shm = RawShm::create(&name, CC_SIZE);
    let open = || {
        joints::open(&config(JointBackendKind::NaoCamcal, &name))
            .err()
            .expect("refused")
    };

    camcal_header(&shm, 0xDEAD_BEEF, 1, CC_SIZE as u32);
    let err = open();
    assert!(
        matches!(
            err,
            JointError::WrongMagic {
                found: 0xDEAD_BEEF,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("0xdeadbeef") && err.to_string().contains(&name));

    camcal_header(&shm, 0x4A43_434E, 2, CC_SIZE as u32);
    let err = open();
    assert!(
        matches!(
            err,
            JointError::WrongVersion {
                found: 2,
                expected: 1,
                ..
            }
        ),
        "{err}"
    );

    camcal_header(&shm, 0x4A43_434E, 1, 244);
    let err = open();
    assert!(
        matches!(
            err,
            JointError::WrongSize {
                found: 244,
                expected: 240,
                ..
            }
        ),
        "{err}"
    );
}

/// Catches a reader that checks only a minimum size: an older layout under the same name
/// (B-Human 2017's 5160-byte `/bhuman_mem`) read as head yaw -11.46° and IMU roll 9969°.
#[test]
fn memories_of_any_other_size_than_the_layout_are_refused_naming_the_release_it_reads() {
    for (kind, size, release, tag) in [
        (
            JointBackendKind::NaoCamcal,
            CC_SIZE,
            "nao-camcal layout version 1",
            "cc_size",
        ),
        (
            JointBackendKind::BhumanLbh,
            LBH_SIZE,
            "B-Human CodeRelease 2018",
            "lbh_size",
        ),
        (
            JointBackendKind::Naodevils,
            ND_SIZE,
            "Nao Devils 2022-2024",
            "nd_size",
        ),
    ] {
        for actual in [0, size - 1, size + 1, 4096, 5160] {
            let name = unique(&format!("{tag}_{actual}"));
            let _shm = RawShm::create(&name, actual);
            let err = joints::open(&config(kind, &name))
                .err()
                .expect("wrong size");
            assert!(
                matches!(err, JointError::WrongObjectSize { actual: a, expected, .. } if a == actual && expected == size),
                "{err}"
            );
            let text = err.to_string();
            assert!(
                text.contains(&name)
                    && text.contains(&format!("is {actual} bytes"))
                    && text.contains(&format!("exactly {size} bytes"))
                    && text.contains(release),
                "{text}"
            );
            assert!(text.len() < 290, "{} characters: {text}", text.len());
        }
    }
    // Which releases: B-Human has published none since 2019, Nao Devils 2019 used another.
    let name = unique("lbh_2017");
    let _shm = RawShm::create(&name, 5160);
    let text = joints::open(&config(JointBackendKind::BhumanLbh, &name))
        .err()
        .unwrap()
        .to_string();
    assert!(text.contains("since CodeRelease 2019"), "{text}");
    let name = unique("nd_2019");
    let _shm = RawShm::create(&name, 5000);
    let text = joints::open(&config(JointBackendKind::Naodevils, &name))
        .err()
        .unwrap()
        .to_string();
    assert!(text.contains("2019 release used another layout"), "{text}");
}

/// A name in /dev/shm that is not a shared-memory object, removed on drop.
struct Planted(std::path::PathBuf);

impl Planted {
    fn path(name: &str) -> std::path::PathBuf {
        std::path::PathBuf::from(format!("/dev/shm{name}"))
    }

    fn fifo(name: &str) -> Self {
        let path = Self::path(name);
        let _ = std::fs::remove_file(&path);
        let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o666) }, 0, "mkfifo");
        Self(path)
    }

    fn symlink(name: &str, target: &str) -> Self {
        let path = Self::path(name);
        let _ = std::fs::remove_file(&path);
        std::os::unix::fs::symlink(target, &path).unwrap();
        Self(path)
    }

    fn dir(name: &str) -> Self {
        let path = Self::path(name);
        std::fs::create_dir(&path).unwrap();
        Self(path)
    }

    /// A character device node like /dev/null's (1, 3); `None` when not root.
    fn char_device(name: &str) -> Option<Self> {
        if unsafe { libc::geteuid() } != 0 {
            eprintln!("not root: no device node made in /dev/shm, that case not run");
            return None;
        }
        let path = Self::path(name);
        let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
        let made = unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) };
        assert_eq!(made, 0, "mknod: {}", std::io::Error::last_os_error());
        Some(Self(path))
    }
}

impl Drop for Planted {
    fn drop(&mut self) {
        if std::fs::remove_file(&self.0).is_err() {
            let _ = std::fs::remove_dir(&self.0);
        }
    }
}

/// Makes a planted name (`None`: this kind cannot be made here).
type Plant = fn(&str) -> Option<Planted>;

/// Catches: `open` blocking for ever on a FIFO (this test would hang, run under a watchdog),
/// a symlink followed to /dev/zero, a directory or device taken for memory.
#[test]
fn names_that_are_fifos_links_directories_or_devices_are_refused_at_once() {
    let (done, watchdog) = std::sync::mpsc::channel::<()>();
    let name = unique("planted");
    let checks = thread::spawn(move || {
        let kinds: [(&str, Plant); 4] = [
            ("a FIFO", |n| Some(Planted::fifo(n))),
            ("a symbolic link", |n| {
                Some(Planted::symlink(n, "/dev/zero"))
            }),
            ("a directory", |n| Some(Planted::dir(n))),
            ("a character device", Planted::char_device),
        ];
        for (kind, plant) in kinds {
            let Some(_planted) = plant(&name) else {
                continue;
            };
            for backend in [
                JointBackendKind::NaoCamcal,
                JointBackendKind::BhumanLbh,
                JointBackendKind::Naodevils,
            ] {
                let started = Instant::now();
                let err = joints::open(&config(backend, &name))
                    .err()
                    .expect("refused");
                // A blocking open would never return; a second is a busy machine's margin.
                assert!(started.elapsed() < Duration::from_secs(1));
                assert!(
                    matches!(&err, JointError::NotSharedMemory { kind: k, .. } if *k == kind),
                    "{kind}: {err}"
                );
                let text = err.to_string();
                assert!(
                    text.contains(&format!("/dev/shm{name} is {kind}"))
                        && text.contains("remove it, or set [joints] shm_name"),
                    "{text}"
                );
            }
            // The creator (the simulated robot's writer) neither follows nor replaces it.
            let err = joints::CamcalShmWriter::create(&name)
                .err()
                .expect("refused");
            assert!(
                matches!(&err, JointError::NotSharedMemory { kind: k, .. } if *k == kind),
                "creator, {kind}: {err}"
            );
            let meta = std::fs::symlink_metadata(Planted::path(&name)).unwrap();
            assert!(!meta.is_file(), "the creator replaced {kind}");
        }
        let _ = done.send(());
    });
    match watchdog.recv_timeout(Duration::from_secs(5)) {
        Ok(()) => checks.join().unwrap(),
        Err(_) if checks.is_finished() => checks.join().unwrap(),
        Err(_) => {
            let _ = std::fs::remove_file(Planted::path(&unique("planted")));
            panic!("opening a planted name hung for 5 s");
        }
    }
}

/// Catches: `CamcalShmWriter::create` writing through a symlink planted under its name (a
/// local user pointing `/dev/shm/nao_camcal` at a file of the daemon's user).
#[test]
fn the_writer_does_not_follow_a_symlink_to_a_regular_file() {
    let target = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(target.path(), b"not yours").unwrap();
    let name = unique("link_to_file");
    let _planted = Planted::symlink(&name, target.path().to_str().unwrap());
    assert!(joints::CamcalShmWriter::create(&name).is_err());
    assert_eq!(std::fs::read(target.path()).unwrap(), b"not yours");
    assert!(std::fs::symlink_metadata(Planted::path(&name))
        .unwrap()
        .file_type()
        .is_symlink());
}

#[test]
fn missing_memories_name_the_memory_the_backend_and_the_fix() {
    for kind in [
        JointBackendKind::NaoCamcal,
        JointBackendKind::BhumanLbh,
        JointBackendKind::Naodevils,
    ] {
        let name = unique("missing");
        let err = joints::open(&config(kind, &name)).err().expect("missing");
        let (backend, _) = joints::backend_names(kind);
        assert_eq!(
            err.to_string(),
            format!(
                "joint memory {name} not found (backend {backend}): is the team framework \
                 (or `nao-camcal sim`) running and publishing it?"
            )
        );
    }
}

/// Catches a header that drifted from the Rust layout: a C program built from
/// include/nao_camcal_shm.h publishes, the reader must read exactly its values.
#[test]
fn a_c_publisher_built_from_the_header_is_read_back() {
    let Ok(cc) = which_cc() else {
        eprintln!("no C compiler (cc) found; header check not run");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let source = dir.path().join("publish.c");
    let binary = dir.path().join("publish");
    let name = unique("c_header");
    std::fs::write(
        &source,
        format!(
            r#"#include "nao_camcal_shm.h"
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>
int main(void) {{
  shm_unlink("{name}");
  int fd = shm_open("{name}", O_CREAT | O_EXCL | O_RDWR, 0644);
  if (fd < 0 || ftruncate(fd, sizeof(struct nao_camcal_shm)) != 0) return 1;
  struct nao_camcal_shm *shm = mmap(NULL, sizeof *shm, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  if (shm == MAP_FAILED) return 2;
  close(fd);
  nao_camcal_shm_init(shm);
  strcpy(shm->head_id, "CHEAD");
  strcpy(shm->body_id, "CBODY");
  nao_camcal_shm_begin_write(shm);
  shm->timestamp_ns = nao_camcal_shm_now_ns();
  for (int i = 0; i < NAO_CAMCAL_SHM_JOINTS; ++i) shm->positions[i] = 0.01f * (float)i;
  shm->imu_angles[0] = 0.125f;
  shm->imu_angles[1] = -0.25f;
  shm->imu_valid = 1;
  shm->touch[1] = 1.0f;
  nao_camcal_shm_end_write(shm);
  return 0;
}}
"#
        ),
    )
    .unwrap();
    let include = concat!(env!("CARGO_MANIFEST_DIR"), "/include");
    let status = Command::new(cc)
        .args(["-std=c11", "-Wall", "-Werror", "-I", include])
        .arg(&source)
        .arg("-o")
        .arg(&binary)
        .arg("-lrt")
        .status()
        .unwrap();
    assert!(status.success(), "the header does not compile as C11");
    assert!(
        Command::new(&binary).status().unwrap().success(),
        "publisher failed"
    );
    struct Unlink(String);
    impl Drop for Unlink {
        fn drop(&mut self) {
            let c = std::ffi::CString::new(self.0.clone()).unwrap();
            unsafe { libc::shm_unlink(c.as_ptr()) };
        }
    }
    let _unlink = Unlink(name.clone());
    let mut reader = joints::open(&config(JointBackendKind::NaoCamcal, &name)).expect("open");
    let sample = reader.read().expect("fresh sample from C");
    assert_eq!(sample.positions_rad[24], 0.24f32);
    assert_eq!(sample.imu_angles_rad, Some([0.125, -0.25]));
    assert!(sample.head_front_pressed() && !sample.chest_pressed());
    assert_eq!(sample.head_id.as_deref(), Some("CHEAD"));
    assert_eq!(sample.body_id.as_deref(), Some("CBODY"));
}

fn which_cc() -> Result<&'static str, ()> {
    for cc in ["cc", "gcc", "clang"] {
        if Command::new(cc).arg("--version").output().is_ok() {
            return Ok(cc);
        }
    }
    Err(())
}

// ---------------------------------------------------------------------------------------------
// bhuman-lbh, docs/shm-bhuman-lbh.md

const LBH_SIZE: usize = 3596;
const LBH_ROW: usize = 76;
const LBH_ROW_BYTES: usize = 552;
const LBH_HEAD: &str = "LBHHEAD0000000000001";
const LBH_BODY: &str = "LBHBODY0000000000002";
/// The doc's joint table: LoLA index of B-Human joint j.
const LBH_LOLA_OF_JOINT: [usize; 25] = [
    0, 1, 2, 3, 4, 5, 6, 23, 18, 19, 20, 21, 22, 24, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17,
];
/// The doc's touch table: LoLA touch index of sensors 100..=113.
const LBH_LOLA_OF_TOUCH: [usize; 14] = [1, 2, 3, 6, 7, 8, 11, 12, 13, 4, 5, 9, 10, 0];

fn lbh_memory(name: &str) -> Arc<RawShm> {
    let shm = Arc::new(RawShm::create(name, LBH_SIZE));
    shm.put_bytes(16, LBH_BODY.as_bytes());
    shm.put_bytes(37, LBH_HEAD.as_bytes());
    shm
}

/// libbhuman's publish: fill the row that is neither newest nor reserved, then make it newest.
fn lbh_publish(shm: &RawShm, c: u64) {
    lbh_publish_poisoned(shm, c, None);
}

/// As [`lbh_publish`], with sensor `poison.0` of the row set to `poison.1` before publishing.
fn lbh_publish_poisoned(shm: &RawShm, c: u64, poison: Option<(usize, f32)>) {
    let reading = shm.word(0).load(Ordering::Acquire);
    let newest = shm.word(4).load(Ordering::Acquire);
    let row = (0..3).find(|&r| r != newest && r != reading).unwrap() as usize;
    let at = |index: usize| LBH_ROW + row * LBH_ROW_BYTES + 4 * index;
    for (j, &l) in LBH_LOLA_OF_JOINT.iter().enumerate() {
        if j == 12 {
            thread::sleep(MID_WRITE_PAUSE);
        }
        shm.put_f32(at(4 * j), joint_value(c, l));
        for k in 1..4 {
            shm.put_f32(at(4 * j + k), c as f32); // current, temperature, status
        }
    }
    for (i, &k) in LBH_LOLA_OF_TOUCH.iter().enumerate() {
        shm.put_f32(at(100 + i), touch_value(c, k));
    }
    for index in 114..138 {
        shm.put_f32(at(index), c as f32); // gyro, acc, battery, fsr
    }
    let imu = imu_value(c);
    shm.put_f32(at(120), imu[0]);
    shm.put_f32(at(121), imu[1]);
    if let Some((index, value)) = poison {
        shm.put_f32(at(index), value);
    }
    shm.word(4).store(row as u32, Ordering::Release);
}

/// B-Human's process reserving the newest row for itself.
fn lbh_framework_reserve(shm: &RawShm) {
    let newest = shm.word(4).load(Ordering::Acquire);
    shm.word(0).store(newest, Ordering::Release);
}

/// Catches: reading the reserved or the being-written row, a wrong joint or touch mapping,
/// and writing into the framework's reservation (the framework's index would be overwritten
/// with ours and the writer would pick a row the framework reads).
#[test]
fn bhuman_reader_never_accepts_a_torn_or_stale_sample_in_a_10_s_soak() {
    join_soak(|soaks| &soaks.bhuman);
}

fn bhuman_soak() {
    framework_soak(
        JointBackendKind::BhumanLbh,
        lbh_memory(&unique("lbh_soak")),
        lbh_publish,
        (Duration::from_micros(11_000), lbh_framework_reserve),
        (LBH_HEAD, LBH_BODY),
    );
}

/// A soak of a framework layout: our writer at 83 Hz, the framework's own reader beside ours
/// at `framework.0` intervals, and our reader checking every sample it accepts.
fn framework_soak(
    kind: JointBackendKind,
    shm: Arc<RawShm>,
    publish: fn(&RawShm, u64),
    framework: (Duration, fn(&RawShm)),
    (head, body): (&str, &str),
) {
    let name = shm.name.clone();
    let (stop, log) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(PublishLog::default()),
    );
    let _stop_on_panic = StopOnDrop(stop.clone());
    let writer = {
        let shm = shm.clone();
        spawn_writer(stop.clone(), log.clone(), move |c| publish(&shm, c))
    };
    let framework = {
        let shm = shm.clone();
        spawn_framework(stop.clone(), framework.0, move || (framework.1)(&shm))
    };
    wait_for_first(&log);
    let mut reader = joints::open(&config(kind, &name)).expect("open");
    assert_eq!(reader.backend(), joints::backend_names(kind).0);
    // Both sides are mapped: drop the name now, so nothing is left behind even if the process
    // exits before this soak's test joins it (when the other soaks' tests are filtered out).
    shm.unlink_name();
    soak(reader.as_mut(), &log, head, body);
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
    framework.join().unwrap();
}

#[test]
fn bhuman_memory_nobody_writes_is_stale_and_a_stopped_writer_turns_stale_at_the_limit() {
    let name = unique("lbh_stale");
    let shm = lbh_memory(&name);
    let mut reader = joints::open(&config(JointBackendKind::BhumanLbh, &name)).expect("open");
    // No timestamp in LBHData: the first read waits for one change and gives up at the limit.
    let start = Instant::now();
    let err = reader.read().unwrap_err();
    assert!(matches!(err, JointError::Stale { .. }), "{err}");
    assert!(start.elapsed() >= Duration::from_millis(MAX_AGE_MS));
    let writer_shm = shm.clone();
    stale_after_writer_stops(reader.as_mut(), true, move |c| lbh_publish(&writer_shm, c));
    drop(shm);
}

#[test]
fn bhuman_memory_with_an_impossible_buffer_index_is_refused() {
    let name = unique("lbh_index");
    let shm = lbh_memory(&name);
    shm.word(4).store(7, Ordering::Release);
    let mut reader = joints::open(&config(JointBackendKind::BhumanLbh, &name)).expect("open");
    let err = reader.read().unwrap_err();
    assert!(
        matches!(
            err,
            JointError::BadIndex {
                what: "newestSensors",
                found: 7,
                ..
            }
        ),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// naodevils, docs/shm-naodevils.md

const ND_SIZE: usize = 3696;
const ND_FLAGS: usize = 44;
const ND_BUFFERS: usize = 48;
const ND_DATA_BYTES: usize = 648;
const ND_HEAD: &str = "NDHEAD00000000000001";
const ND_BODY: &str = "NDBODY00000000000002";

fn nd_memory(name: &str) -> Arc<RawShm> {
    let shm = Arc::new(RawShm::create(name, ND_SIZE));
    shm.put_bytes(0, ND_BODY.as_bytes());
    shm.put_bytes(21, ND_HEAD.as_bytes());
    shm.byte(ND_FLAGS).store(0x06, Ordering::Release); // their constructor
    shm
}

/// naodevilsbase's publish: write the dirty buffer, then set new-write and swap clean/dirty.
fn nd_publish(shm: &RawShm, c: u64) {
    nd_publish_poisoned(shm, c, None);
}

/// As [`nd_publish`], with the f32 at byte `poison.0` of the buffer set to `poison.1`.
fn nd_publish_poisoned(shm: &RawShm, c: u64, poison: Option<(usize, f32)>) {
    let flags = shm.byte(ND_FLAGS).load(Ordering::Acquire);
    let dirty = usize::from((flags >> 4) & 3);
    let at = |offset: usize| ND_BUFFERS + dirty * ND_DATA_BYTES + offset;
    for i in 0..3 {
        shm.put_f32(at(4 * i), c as f32); // acc
    }
    let imu = imu_value(c);
    shm.put_f32(at(12), imu[0]);
    shm.put_f32(at(16), imu[1]);
    for i in 0..25 {
        shm.put_f32(at(36 + 4 * i), c as f32); // current
    }
    for l in 0..25 {
        if l == 12 {
            thread::sleep(MID_WRITE_PAUSE);
        }
        shm.put_f32(at(180 + 4 * l), joint_value(c, l));
    }
    for k in 0..14 {
        shm.put_f32(at(488 + 4 * k), touch_value(c, k));
    }
    shm.put_u32(at(644), 5 + 12 * c as u32); // ms since their start
    if let Some((offset, value)) = poison {
        shm.put_f32(at(offset), value);
    }
    let word = shm.byte(ND_FLAGS);
    let mut now = word.load(Ordering::Relaxed);
    loop {
        let next = 0x40 | ((now & 0x0C) << 2) | ((now & 0x30) >> 2) | (now & 0x03);
        match word.compare_exchange_weak(now, next, Ordering::Release, Ordering::Relaxed) {
            Ok(_) => break,
            Err(actual) => now = actual,
        }
    }
}

/// Their framework's beginRead: swap snap and clean if there is a new write.
fn nd_framework_begin_read(shm: &RawShm) {
    let word = shm.byte(ND_FLAGS);
    let mut now = word.load(Ordering::Acquire);
    while now & 0x40 != 0 {
        let next = (now & 0x30) | ((now & 0x03) << 2) | ((now & 0x0C) >> 2);
        match word.compare_exchange_weak(now, next, Ordering::AcqRel, Ordering::Acquire) {
            Ok(_) => break,
            Err(actual) => now = actual,
        }
    }
}

/// Catches: reading the dirty buffer, not re-checking the flags after the copy, reading the
/// stale snap while a newer clean buffer waits, and swapping the flags ourselves.
#[test]
fn naodevils_reader_never_accepts_a_torn_or_stale_sample_in_a_10_s_soak() {
    join_soak(|soaks| &soaks.naodevils);
}

fn naodevils_soak() {
    framework_soak(
        JointBackendKind::Naodevils,
        nd_memory(&unique("nd_soak")),
        nd_publish,
        (Duration::from_micros(13_000), nd_framework_begin_read),
        (ND_HEAD, ND_BODY),
    );
}

#[test]
fn naodevils_memory_before_the_first_packet_has_no_sample_and_a_stopped_writer_turns_stale() {
    let name = unique("nd_stale");
    let shm = nd_memory(&name);
    let mut reader = joints::open(&config(JointBackendKind::Naodevils, &name)).expect("open");
    let err = reader.read().unwrap_err();
    assert!(matches!(err, JointError::NoSample { .. }), "{err}");
    let writer_shm = shm.clone();
    stale_after_writer_stops(reader.as_mut(), true, move |c| nd_publish(&writer_shm, c));
    drop(shm);
}

#[test]
fn naodevils_memory_with_impossible_flags_is_refused() {
    let name = unique("nd_flags");
    let shm = nd_memory(&name);
    shm.byte(ND_FLAGS).store(0x15, Ordering::Release); // buffer 1 is both snap and clean
    let mut reader = joints::open(&config(JointBackendKind::Naodevils, &name)).expect("open");
    let err = reader.read().unwrap_err();
    assert!(
        matches!(err, JointError::BadIndex { found: 0x15, .. }),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// Values no NAO reports, in every layout

/// Publishes poisoned samples at 83 Hz and reads them for up to 1 s: every read must be refused
/// (never a sample), and the refusal must name the field, the value, the backend and the memory.
fn refuses_poisoned_samples(
    kind: JointBackendKind,
    shm: Arc<RawShm>,
    publish: impl FnMut(u64) + Send + 'static,
    field: &str,
    value: &str,
) {
    let name = shm.name.clone();
    let (stop, log) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(PublishLog::default()),
    );
    let _stop_on_panic = StopOnDrop(stop.clone());
    let writer = spawn_writer(stop.clone(), log.clone(), publish);
    wait_for_first(&log);
    let mut reader = joints::open(&config(kind, &name)).expect("open");
    let started = Instant::now();
    let mut refused = 0;
    let mut last_refusal = None;
    // Until a dozen refusals (a writer starved on a busy machine makes reads busy or stale
    // in between: those are skipped, not judged), at most 10 s.
    while refused <= 10 && started.elapsed() < Duration::from_secs(10) {
        match reader.read() {
            Ok(sample) => panic!("{name}: accepted a sample with {field} = {value}: {sample:?}"),
            Err(e) if matches!(&e, JointError::BadValue { field: f, .. } if f == field) => {
                refused += 1;
                last_refusal = Some(e);
            }
            Err(JointError::Busy { .. } | JointError::Stale { .. }) => {}
            Err(e) => panic!("{name}: {e}"),
        }
        thread::sleep(Duration::from_millis(2));
    }
    let err = last_refusal.expect("no refusal within 10 s");
    let text = err.to_string();
    let (backend, _) = joints::backend_names(kind);
    assert!(
        text.contains(&format!("holds {field} = {value}"))
            && text.contains(&name)
            && text.contains(backend),
        "{text}"
    );
    assert!(
        err.is_transient(),
        "one bad sample does not close the memory"
    );
    assert!(refused > 10, "only {refused} refusals");
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
}

/// Catches: NaN or infinite joint, IMU or touch values passed on as a pose (the fit then
/// blamed the camera, "looking at the sky?"), and an IMU roll far beyond a half turn (what
/// B-Human 2017's layout reads as) taken for a measurement.
#[test]
fn samples_with_nan_infinite_or_impossible_values_are_refused_in_every_layout() {
    let name = unique("cc_nan");
    let shm = camcal_memory(&name);
    for (offset, value, field, shown) in [
        (24, f32::NAN, "head_yaw", "NaN rad"),
        (124, f32::INFINITY, "IMU roll", "inf rad"),
        (136, f32::NAN, "touch chest_button", "NaN,"),
        (28, 7.0, "head_pitch", "7 rad"),
    ] {
        let writer_shm = shm.clone();
        refuses_poisoned_samples(
            JointBackendKind::NaoCamcal,
            shm.clone(),
            move |c| {
                camcal_publish_poisoned(&writer_shm, c, monotonic_now(), Some((offset, value)))
            },
            field,
            shown,
        );
    }
    for (index, value, field, shown) in [
        (0, f32::NAN, "head_yaw", "NaN rad"),
        (120, 174.0, "IMU roll", "174 rad"),
        (113, f32::NEG_INFINITY, "touch chest_button", "-inf,"),
    ] {
        let shm = lbh_memory(&unique("lbh_nan"));
        let writer_shm = shm.clone();
        refuses_poisoned_samples(
            JointBackendKind::BhumanLbh,
            shm,
            move |c| lbh_publish_poisoned(&writer_shm, c, Some((index, value))),
            field,
            shown,
        );
    }
    for (offset, value, field, shown) in [
        (180, f32::NAN, "head_yaw", "NaN rad"),
        (16, f32::NEG_INFINITY, "IMU pitch", "-inf rad"),
        (488 + 4, f32::NAN, "touch head_front", "NaN,"),
    ] {
        let shm = nd_memory(&unique("nd_nan"));
        let writer_shm = shm.clone();
        refuses_poisoned_samples(
            JointBackendKind::Naodevils,
            shm,
            move |c| nd_publish_poisoned(&writer_shm, c, Some((offset, value))),
            field,
            shown,
        );
    }
}

/// Catches a stale message that names only the sample limit while its caller waited longer:
/// a source read again and again says how long it has gone without a fresh sample.
#[test]
fn a_stale_error_after_repeated_reads_says_how_long_they_tried() {
    let name = unique("cc_tried");
    let shm = camcal_memory(&name);
    camcal_publish(&shm, 1, monotonic_now() - Duration::from_secs(5));
    let mut reader = joints::open(&config(JointBackendKind::NaoCamcal, &name)).expect("open");
    let first_read = Instant::now();
    let first = reader.read().unwrap_err().to_string();
    assert!(
        first.contains("over the 100 ms of [joints] max_age_ms") && !first.contains("of reading"),
        "{first}"
    );
    thread::sleep(Duration::from_millis(250));
    let later = reader.read().unwrap_err();
    // Since the first failing read: at least the sleep, at most what passed (a busy machine
    // may stretch the sleep).
    let passed = first_read.elapsed().as_millis() as u64;
    match &later {
        JointError::Stale {
            tried_ms: Some(t),
            limit_ms: 100,
            ..
        } => assert!((250..=passed).contains(t), "{later} ({passed} ms passed)"),
        other => panic!("{other}"),
    }
    assert!(later.to_string().contains("ms of reading)"), "{later}");
    // A good read ends the run of failures.
    camcal_publish(&shm, 2, monotonic_now());
    reader.read().expect("fresh");
    camcal_publish(&shm, 3, monotonic_now() - Duration::from_secs(5));
    let again = reader.read().unwrap_err().to_string();
    assert!(!again.contains("of reading"), "{again}");
}

/// Catches the daemon's joint thread blocking in `open()` on a FIFO named by [joints]
/// shm_name: SIGTERM logged "stopping" and the process never exited.
#[test]
fn the_daemon_exits_on_sigterm_while_its_joint_memory_is_a_fifo() {
    let dir = tempfile::tempdir().unwrap();
    let name = unique("daemon_fifo");
    let _fifo = Planted::fifo(&name);
    let root = dir.path().display();
    let config_path = dir.path().join("config.toml");
    std::fs::write(
        &config_path,
        format!(
            "[camera]\nsource = \"sim\"\nsim_socket = \"{root}/frames.sock\"\n\n\
             [trigger]\nsocket_path = \"{root}/trigger.sock\"\n\n\
             [output]\npath = \"{root}/offsets.toml\"\n\n\
             [joints]\nshm_name = \"{name}\"\n"
        ),
    )
    .unwrap();
    let log = dir.path().join("stderr.log");
    let mut child = Command::new(env!("CARGO_BIN_EXE_nao-camcal"))
        .args(["run", "--config"])
        .arg(&config_path)
        .env_remove("RUST_LOG")
        .env_remove("NOTIFY_SOCKET")
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    struct Reap<'a>(&'a mut std::process::Child);
    impl Drop for Reap<'_> {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let child = Reap(&mut child);
    // Ready: the service loop runs (the joint thread has started before it).
    let started = Instant::now();
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("ready")
    {
        assert!(started.elapsed() < Duration::from_secs(10), "never ready");
        assert!(child.0.try_wait().unwrap().is_none(), "exited early");
        thread::sleep(Duration::from_millis(20));
    }
    // The joint thread has met the FIFO (and not blocked on it) once it logs it.
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("is a FIFO")
    {
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "the FIFO never logged"
        );
        thread::sleep(Duration::from_millis(20));
    }
    unsafe { libc::kill(child.0.id() as libc::pid_t, libc::SIGTERM) };
    let signalled = Instant::now();
    let status = loop {
        if let Some(status) = child.0.try_wait().unwrap() {
            break status;
        }
        assert!(
            signalled.elapsed() < Duration::from_secs(5),
            "no exit within 5 s of SIGTERM; stderr:\n{}",
            std::fs::read_to_string(&log).unwrap_or_default()
        );
        thread::sleep(Duration::from_millis(10));
    };
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    eprintln!("exited {:?} after SIGTERM: {status}", signalled.elapsed());
    assert!(
        text.contains(&format!("/dev/shm{name} is a FIFO")),
        "the joint memory problem is logged: {text}"
    );
}
