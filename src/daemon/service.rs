//! The service loop of `nao-camcal run`: joints are polled on a thread of their own (for the
//! gesture and the head-still test), triggers arrive on one channel, and each calibration
//! runs on a blocking thread — camera open, views, the core's fit, the files — while the
//! loop keeps the systemd watchdog fed. The camera is opened only while a calibration runs,
//! so the team framework has it the rest of the time.
//!
//! SIGTERM, SIGINT and SIGHUP stop it the same way (a running calibration is ended and
//! nothing written, the joint thread joined, the trigger socket and its lock removed, exit
//! 0). SIGHUP does not reload the config, and its log line says so: a changed config is
//! applied by `systemctl restart nao-camcal`, which also shows a broken one as the unit's
//! failure. See [`StopSignals`].

use super::config::{DaemonConfig, TriggerConfig};
use super::gesture::{GestureDetector, GestureEvent};
use super::notify::{watchdog_interval, Notifier};
use super::session::{JointHistory, Offer, ViewCollector};
use super::standalone::{self, leds, HeadTour, TourStep};
use super::trigger::{self, CalibrationClaim, TriggerSender, TriggerSource};
use crate::calibration::{calibrate, Calibration, CalibrationError};
use crate::debug::{DebugDir, NoDebug};
use crate::field::{FieldDimensions, FieldModel};
use crate::geometry::Intrinsics;
use crate::robot::camera::{monotonic_now, ReopeningSource};
use crate::robot::joints::{self, JointBackendKind, JointSample, JointSource};
use crate::robot::lola::{HeadControl, HeadDrive, LolaClient, LolaJoints};
use crate::store::{self, CalibrationRecord, WrittenFiles};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};
use tracing::{info, warn};

/// How often the joint memory is read: a little faster than LoLA's 83 Hz.
const JOINT_POLL: Duration = Duration::from_millis(6);
/// How long joint samples are kept for the stillness test, at least (twice the stillness
/// window when that is longer).
const JOINT_HISTORY: Duration = Duration::from_secs(3);
/// How long to wait between attempts to open the joint memory.
const JOINT_RETRY: Duration = Duration::from_secs(1);

/// Everything a calibration needs that does not change between calibrations.
#[derive(Debug, Clone)]
pub struct Context {
    /// The configuration.
    pub config: DaemonConfig,
    /// Intrinsics of the configured frames.
    pub intrinsics: Intrinsics,
    /// The field.
    pub field: FieldModel,
}

impl Context {
    /// The context of a configuration (already validated by `config::load`).
    pub fn new(config: DaemonConfig) -> Result<Self, String> {
        let intrinsics = config.intrinsics();
        let dimensions =
            FieldDimensions::preset(&config.field.preset).map_err(|e| e.to_string())?;
        Ok(Self {
            config,
            intrinsics,
            field: FieldModel::new(dimensions),
        })
    }
}

/// What one calibration ended with.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// Accepted and written.
    Written {
        /// The result.
        calibration: Box<Calibration>,
        /// The files written.
        files: WrittenFiles,
    },
    /// No result; nothing was written.
    Failed(String),
}

/// The joint samples shared between the polling thread and calibrations.
#[derive(Debug)]
pub struct Joints {
    history: Mutex<JointHistory>,
    /// Why the joint memory cannot be read now, if it cannot.
    problem: Mutex<Option<String>>,
    /// When the polling thread last went round its loop (ms on CLOCK_MONOTONIC): the
    /// watchdog is fed only while it does.
    heartbeat_ms: std::sync::atomic::AtomicU64,
    /// Signalled when LoLA is gone for good (standalone mode): the service ends.
    lola_lost: tokio::sync::Notify,
}

impl Joints {
    fn new(config: &DaemonConfig) -> Self {
        Self {
            history: Mutex::new(JointHistory::new(
                JOINT_HISTORY.max(2 * Duration::from_millis(config.calibration.still_for_ms)),
            )),
            problem: Mutex::new(Some(format!(
                "no sample read yet from {}",
                describe_joints(config)
            ))),
            heartbeat_ms: std::sync::atomic::AtomicU64::new(monotonic_ms()),
            lola_lost: tokio::sync::Notify::new(),
        }
    }

    fn beat(&self) {
        self.heartbeat_ms.store(monotonic_ms(), Ordering::Relaxed);
    }

    /// Whether the polling thread went round its loop within `limit`.
    fn alive(&self, limit: Duration) -> bool {
        monotonic_ms().saturating_sub(self.heartbeat_ms.load(Ordering::Relaxed))
            <= limit.as_millis() as u64
    }

    /// Waits up to `patience` for the memory to be readable; the problem if it stays not.
    fn wait_readable(&self, patience: Duration) -> Option<String> {
        let until = deadline_after(patience);
        loop {
            let problem = self.problem();
            if problem.is_none() || Instant::now() >= until {
                return problem;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn history(&self) -> std::sync::MutexGuard<'_, JointHistory> {
        self.history.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn problem(&self) -> Option<String> {
        self.problem
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    fn set_problem(&self, problem: Option<String>) {
        *self.problem.lock().unwrap_or_else(|e| e.into_inner()) = problem;
    }
}

/// `now + d`, or a century from now when `d` does not fit (a duration from the config is
/// range-checked there; this only keeps an unchecked one from panicking here).
fn deadline_after(d: Duration) -> Instant {
    let now = Instant::now();
    now.checked_add(d)
        .unwrap_or_else(|| now + Duration::from_secs(100 * 365 * 86_400))
}

/// Seconds as a Duration without `from_secs_f64`'s panics: NaN and negative are 0, too
/// long is the longest.
fn seconds(s: f64) -> Duration {
    if s.is_nan() || s <= 0.0 {
        return Duration::ZERO;
    }
    Duration::try_from_secs_f64(s).unwrap_or(Duration::MAX)
}

fn monotonic_ms() -> u64 {
    monotonic_now().as_millis() as u64
}

/// Reads the joint memory until `stop`: keeps the history, feeds the gesture detector and
/// fires gesture triggers. A missing or stale memory is logged once when it starts and once
/// when it ends, and retried.
///
/// With `lola` (standalone mode) the samples come from LoLA's client instead, the chest
/// button alone is the gesture, and a LoLA that is gone ends the polling and, through
/// `Joints::lola_lost`, the service: LoLA is not reopened behind a framework that may have
/// taken it.
fn poll_joints(
    context: &Context,
    joints: &Joints,
    lola: Option<LolaJoints>,
    sender: &TriggerSender,
    stop: &AtomicBool,
) {
    let config = &context.config;
    let standalone = lola.is_some();
    let mut gesture = match standalone {
        true => GestureDetector::chest_only(&config.trigger),
        false => GestureDetector::new(&config.trigger),
    };
    let mut source: Option<Box<dyn JointSource>> =
        lola.map(|l| Box::new(l) as Box<dyn JointSource>);
    // Logged once when a kind of problem starts and once when it ends: the text changes
    // (a stale memory's age grows), the kind does not.
    let mut logged: Option<Option<std::mem::Discriminant<joints::JointError>>> = None;
    let mut report = |problem: Option<&joints::JointError>| {
        let kind = problem.map(std::mem::discriminant);
        if logged != Some(kind) {
            match problem {
                Some(p) => warn!(problem = %p, "joint memory unavailable: {p}"),
                None => info!("joint memory readable: {}", describe_joints(config)),
            }
            logged = Some(kind);
        }
        joints.set_problem(problem.map(|p| p.to_string()));
    };
    while !stop.load(Ordering::Relaxed) {
        joints.beat();
        let Some(reader) = source.as_mut() else {
            match joints::open(&config.joints) {
                Ok(s) => source = Some(s),
                Err(e) => {
                    report(Some(&e));
                    sleep_unless_stopped(JOINT_RETRY, stop);
                }
            }
            continue;
        };
        match reader.read() {
            Ok(sample) => {
                report(None);
                if config.trigger.gesture {
                    on_gesture(
                        gesture.update(
                            sample.timestamp,
                            sample.head_front_pressed(),
                            sample.chest_pressed(),
                        ),
                        sender,
                        standalone,
                    );
                }
                joints.history().push(sample);
            }
            Err(e) => {
                report(Some(&e));
                if standalone && !e.is_transient() {
                    joints.lola_lost.notify_one();
                    return;
                }
                // Stale or busy memory may come back as it is (the readers follow a recreated
                // segment themselves); anything else is opened anew.
                if !e.is_transient() {
                    source = None;
                }
                sleep_unless_stopped(Duration::from_millis(20), stop);
                continue;
            }
        }
        std::thread::sleep(JOINT_POLL);
    }
}

fn on_gesture(event: Option<GestureEvent>, sender: &TriggerSender, standalone: bool) {
    match event {
        Some(GestureEvent::Triggered) if standalone => {
            info!("chest button held: calibrating");
            let _ = sender.fire(TriggerSource::Gesture);
        }
        Some(GestureEvent::Triggered) => {
            info!("calibration gesture seen: front head button, then chest button held");
            // Refusals are logged by the sender.
            let _ = sender.fire(TriggerSource::Gesture);
        }
        Some(GestureEvent::HeadArmed) => {
            info!("front head button pressed: hold the chest button for the calibration")
        }
        Some(other) => tracing::debug!(?other, "gesture"),
        None => {}
    }
}

fn describe_joints(config: &DaemonConfig) -> String {
    if config.joints.source == JointBackendKind::Lola {
        return format!(
            "LoLA at {} (standalone: the head moves itself)",
            crate::files::echo_path(&config.joints.lola_socket)
        );
    }
    let (backend, default_name) = joints::backend_names(config.joints.source);
    let name = config.joints.shm_name.as_deref().unwrap_or(default_name);
    format!("{name} (backend {backend})")
}

fn sleep_unless_stopped(total: Duration, stop: &AtomicBool) {
    let until = Instant::now() + total;
    while Instant::now() < until && !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Progress reports of a calibration (sd_notify STATUS= and the claim's view count).
struct Progress<'a> {
    claim: &'a CalibrationClaim,
    notifier: &'a Notifier,
    max_views: usize,
}

impl Progress<'_> {
    fn views(&self, n: usize) {
        self.claim.set_views(n);
        self.status(&format!("calibrating: view {n}/{}", self.max_views));
    }

    fn status(&self, text: &str) {
        if let Err(e) = self.notifier.status(text) {
            tracing::debug!(error = %e, "sd_notify status");
        }
    }
}

/// One calibration: views from the camera while the head stands still at new poses, the
/// core's fit, the files. Never writes anything unless the result passed the gate.
///
/// With `head` (standalone mode) the head is moved through the poses by a [`HeadTour`],
/// only when the robot sits still, and let go before the fit.
pub fn calibrate_once(
    context: &Context,
    joints: &Joints,
    head: Option<&HeadControl>,
    claim: &CalibrationClaim,
    notifier: &Notifier,
    mut camera: ReopeningSource,
    stop: &AtomicBool,
) -> Outcome {
    let config = &context.config;
    let progress = Progress {
        claim,
        notifier,
        max_views: config.calibration.max_views,
    };
    progress.status("calibrating: waiting for views");
    let patience = Duration::from_millis(config.joints.max_age_ms.max(50).saturating_mul(2));
    if let Some(problem) = joints.wait_readable(patience) {
        drop(camera);
        return Outcome::Failed(format!("cannot calibrate without head joints: {problem}"));
    }
    let mut tour = match head {
        Some(head) => match sitting_still(joints, stop) {
            Ok(()) => Some(HeadTour::start(head.clone(), &config.standalone)),
            Err(why) => {
                warn!(reason = "posture", "the head is not moved: {why}");
                return Outcome::Failed(format!("refused to move the head: {why}"));
            }
        },
        None => None,
    };
    let started = monotonic_now();
    let deadline = deadline_after(seconds(config.calibration.collect_s));
    let mut collector = ViewCollector::new(&config.calibration, &config.placement);
    let (mut frames, mut moving, mut stale, mut same_pose) = (0usize, 0usize, 0usize, 0usize);
    let mut last_camera_error: Option<String> = None;
    // Frames at new still poses that no calibration could use, and the last one's problem.
    let (mut unusable, mut unusable_problem) = (0usize, None::<String>);
    while !collector.is_full() && Instant::now() < deadline {
        if stop.load(Ordering::Relaxed) {
            return Outcome::Failed("the service is stopping".to_string());
        }
        // With a tour, frames are offered only while the head is held at one of its poses:
        // the head at rest before the tour began is no pose of it.
        if tour.is_some() {
            if let Some(Err(why)) = joints.history().latest().map(standalone::check_sitting) {
                return Outcome::Failed(format!("the robot moved during the calibration: {why}"));
            }
        }
        let holding = match tour.as_mut().map(|t| t.step(collector.views().len())) {
            None | Some(TourStep::Holding) => true,
            Some(TourStep::Moving) => false,
            Some(TourStep::Done) => break,
            // The tour lets the head go as it is dropped.
            Some(TourStep::Failed(why)) => return Outcome::Failed(why),
        };
        let frame = match camera.next_frame_until(deadline) {
            Ok(f) => f,
            // The collection time ran out while waiting: the normal end.
            Err(_) if Instant::now() >= deadline && frames > 0 => break,
            Err(e) => {
                last_camera_error = Some(e.to_string());
                break;
            }
        };
        // Buffers queued before the calibration started show the head as it was then.
        if frame.timestamp < started {
            stale += 1;
            continue;
        }
        frames += 1;
        if !holding {
            moving += 1;
            continue;
        }
        let offer = collector.offer(frame, &joints.history());
        match offer {
            Offer::Taken(n) => {
                let v = &collector.views()[n - 1];
                info!(
                    view = n,
                    head_yaw_deg = v.body.head_yaw_deg,
                    head_pitch_deg = v.body.head_pitch_deg,
                    "view {n} taken at head yaw {:+.1}°, pitch {:+.1}°",
                    v.body.head_yaw_deg,
                    v.body.head_pitch_deg
                );
                progress.views(n);
            }
            Offer::Moving(_) => moving += 1,
            Offer::SamePose(_) => same_pose += 1,
            Offer::Unusable(problem) => {
                tracing::debug!(%problem, "frame not taken");
                unusable += 1;
                unusable_problem = Some(problem.to_string());
            }
            Offer::NoJoints | Offer::Full => {}
        }
    }
    drop(camera);
    if let (Some(tour), Some(head)) = (tour.take(), head) {
        if tour.skipped() > 0 {
            info!("{} pose(s) gave no view", tour.skipped());
        }
        head.set_leds(leds::FITTING);
        tour.finish();
    }
    let taken = collector.views().len();
    tracing::debug!(frames, moving, stale, taken, "views collected");
    if taken < config.calibration.min_views.max(1) {
        let no_joints = frames - moving - same_pose - taken - unusable;
        let why = match (&last_camera_error, joints.problem()) {
            (Some(e), _) => format!("the camera failed: {e}"),
            (None, Some(problem)) => format!("the head joints were lost: {problem}"),
            (None, None) if frames == 0 => "the camera delivered no frame".to_string(),
            // The head stood still at new poses, but the frames there were unusable.
            (None, None) if unusable > 0 && unusable >= moving.max(same_pose).max(no_joints) => {
                format!(
                    "{unusable} frame(s) at still head poses could not be used, the last because the {}",
                    unusable_problem.as_deref().unwrap_or_default()
                )
            }
            (None, None) if moving >= same_pose.max(no_joints) => {
                "the head never stood still (hold it still for a moment at each pose)".to_string()
            }
            (None, None) if same_pose >= no_joints => format!(
                "the head did not move to a new pose (at least {}° from the others)",
                config.calibration.min_pose_change_deg
            ),
            (None, None) => "no joint sample matched the frames' capture times".to_string(),
        };
        return Outcome::Failed(format!(
            "{taken} view(s) taken, {} needed: {why}",
            config.calibration.min_views.max(1)
        ));
    }
    let (fit, note) = collector.fit_options();
    if let Some(note) = note {
        info!("{note}");
    }
    let ids = collector
        .views()
        .first()
        .map(|v| (v.joints.head_id.clone(), v.joints.body_id.clone()));
    let input = collector.into_input(context.intrinsics, context.field.clone(), config.gate, fit);
    progress.status(&format!("calibrating: fitting {taken} views"));
    let clock = Instant::now();
    let result = match debug_sink(config) {
        Some(mut sink) => calibrate(&input, &mut sink),
        None => calibrate(&input, &mut NoDebug),
    };
    let fit_ms = clock.elapsed().as_secs_f64() * 1e3;
    let calibration = match result {
        Ok(c) => c,
        Err(e) => {
            if let CalibrationError::Gate { reason, views } = &e {
                for v in views {
                    log_view(v);
                }
                // The kind as its own journal field, for `journalctl REASON=uncertainty`.
                warn!(reason = reason.kind.name(), "the answer was refused");
            }
            return Outcome::Failed(e.to_string());
        }
    };
    for v in &calibration.views {
        log_view(v);
    }
    if stop.load(Ordering::Relaxed) {
        return Outcome::Failed("the service is stopping; the result is not written".to_string());
    }
    let (head_id, body_id) = ids.unwrap_or((None, None));
    let record = CalibrationRecord {
        calibration: calibration.clone(),
        head_id,
        body_id,
        at: SystemTime::now(),
        source: crate::robot::camera::source_name(&config.camera),
    };
    match store::write_calibration(&config.output, &record) {
        Ok(files) => {
            log_result(&calibration, &files, fit_ms);
            Outcome::Written {
                calibration: Box::new(calibration),
                files,
            }
        }
        // The offsets are in place; their history line stays pending until the next write
        // (or start) settles it.
        Err(
            e @ store::StoreError::History {
                offsets_written: true,
                ..
            },
        ) => {
            warn!(error = %e, "{e}");
            let files = WrittenFiles {
                offsets: config.output.path.clone(),
                backup: None,
                history: store::history_path(&config.output),
            };
            log_result(&calibration, &files, fit_ms);
            Outcome::Written {
                calibration: Box::new(calibration),
                files,
            }
        }
        Err(e) => Outcome::Failed(format!("the result could not be written: {e}")),
    }
}

fn debug_sink(config: &DaemonConfig) -> Option<DebugDir> {
    let dir = config.debug.dir.as_ref()?;
    let stamp = store::rfc3339_utc(SystemTime::now()).replace(':', "-");
    let path = dir.join(format!("calibration-{stamp}"));
    match DebugDir::new(&path) {
        Ok(sink) => {
            info!(dir = %path.display(), "debug pictures of this calibration go to {}", path.display());
            Some(sink)
        }
        Err(e) => {
            warn!(dir = %path.display(), error = %e, "cannot create the debug directory; calibrating without pictures");
            None
        }
    }
}

fn log_view(v: &crate::calibration::ViewReport) {
    match &v.failure {
        None => info!(
            view = %v.name,
            lines = v.lines,
            points = v.points,
            rms_px = v.reprojection_rms_px.unwrap_or(f64::NAN),
            "{}: {} lines, {} points, RMS {:.2} px",
            v.name,
            v.lines,
            v.points,
            v.reprojection_rms_px.unwrap_or(f64::NAN)
        ),
        Some(why) => info!(
            view = %v.name,
            reason = %why,
            failure_reason = why.kind.name(),
            "{} left out: {why}",
            v.name
        ),
    }
}

fn log_result(c: &Calibration, files: &WrittenFiles, fit_ms: f64) {
    let (o, s) = (&c.offset, &c.sigma);
    info!(
        offset_yaw_deg = o.yaw_deg,
        offset_pitch_deg = o.pitch_deg,
        offset_roll_deg = o.roll_deg,
        sigma_yaw_deg = s.yaw_deg,
        sigma_pitch_deg = s.pitch_deg,
        sigma_roll_deg = s.roll_deg,
        rms_px = c.quality.reprojection_rms_px,
        points = c.quality.points,
        views_used = c.quality.views_used,
        fit_ms,
        "calibrated: yaw {:+.3} ± {:.3}°, pitch {:+.3} ± {:.3}°, roll {:+.3} ± {:.3}°, RMS {:.2} px over {} points in {} views",
        o.yaw_deg, s.yaw_deg, o.pitch_deg, s.pitch_deg, o.roll_deg, s.roll_deg,
        c.quality.reprojection_rms_px, c.quality.points, c.quality.views_used
    );
    if let Some(b) = &c.body {
        info!(
            body_roll_deg = b.roll_deg,
            body_pitch_deg = b.pitch_deg,
            "body (torso) correction: roll {:+.3} ± {:.3}°, pitch {:+.3} ± {:.3}°",
            b.roll_deg,
            b.sigma_roll_deg,
            b.pitch_deg,
            b.sigma_pitch_deg
        );
    }
    match (c.placement_mm, c.placement_heading_deg) {
        (Some([dx, dy]), Some(heading)) => info!(
            placement_dx_mm = dx,
            placement_dy_mm = dy,
            placement_heading_deg = heading,
            "robot stands {dx:+.0} mm, {dy:+.0} mm off its plate, turned {heading:+.2}°"
        ),
        (Some([dx, dy]), None) => info!(
            placement_dx_mm = dx,
            placement_dy_mm = dy,
            "robot stands {dx:+.0} mm, {dy:+.0} mm off its plate (heading as placed)"
        ),
        _ => {}
    }
    info!(file = %files.offsets.display(), "offsets written to {}", files.offsets.display());
}

/// How a service run ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunLimits {
    /// Stop after this many calibrations (the demo and tests); run until a signal otherwise.
    pub calibrations: Option<usize>,
}

/// Frames (0.3-1.2 MB each) come and go with every calibration; with glibc's defaults they
/// end up in per-thread arenas that keep their pages, and a daemon that runs for weeks grows
/// by tens of MB. A fixed mmap threshold hands every large buffer back to the kernel when it
/// is freed, and two arenas bound the rest.
fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; it is safe to call at any time.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
        libc::mallopt(libc::M_ARENA_MAX, 2);
    }
}

/// Runs the service until SIGTERM, SIGINT or SIGHUP (or the limits); returns the calibrations'
/// outcomes.
pub async fn serve(
    context: Context,
    notifier: Notifier,
    limits: RunLimits,
) -> Result<Vec<Outcome>, String> {
    tune_allocator();
    // First: a stop signal from here on ends the service cleanly, never kills it.
    let mut signals = StopSignals::new()?;
    let context = Arc::new(context);
    let config = &context.config;
    let (sender, mut events) = trigger::channel(config.calibration.max_views);
    let listeners = trigger::listen(&config.trigger, &sender).map_err(|e| e.to_string())?;
    // The socket's lock tells daemons with one socket apart; two with different sockets (a
    // shell's XDG_RUNTIME_DIR against the unit's RUNTIME_DIRECTORY) but one output would
    // still write one file and one history: the output has its own lock.
    // (A missing output directory is each calibration's error to report, as before.)
    let history = store::history_path(&config.output);
    let dir = match history.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    let _output_lock = match dir.is_dir() {
        true => Some(
            crate::lock::InstanceLock::acquire(
                &crate::lock::lock_path_beside(&history),
                &format!(
                    "the offsets file {}",
                    crate::files::echo_path(&config.output.path)
                ),
                "stop the other nao-camcal first, or give this one another [output] path",
            )
            .map_err(|e| e.to_string())?,
        ),
        false => None,
    };
    // With the locks held, a line a killed predecessor left pending is settled now,
    // so that the history tells the truth before the first calibration (the write would
    // settle it too).
    match store::settle_history(&config.output) {
        Ok(s) if s.written + s.aborted > 0 => info!(
            written = s.written,
            aborted = s.aborted,
            "history: {} pending line(s) of a killed calibration settled ({} written, {} aborted)",
            s.written + s.aborted,
            s.written,
            s.aborted
        ),
        Ok(_) => {}
        Err(e) => warn!(error = %e, "history not settled: {e}"),
    }
    let joints = Arc::new(Joints::new(config));
    let stop = Arc::new(AtomicBool::new(false));
    // Standalone: LoLA is connected now, so that a LoLA that is missing or busy with the
    // framework is the service's one-line failure at start. Closed (head limp) at the end.
    let lola = match config.joints.source {
        JointBackendKind::Lola => Some(connect_lola(config)?),
        _ => None,
    };
    let head = lola.as_ref().map(LolaClient::head);
    let poller = {
        let (context, joints, sender, stop) = (
            context.clone(),
            joints.clone(),
            sender.clone(),
            stop.clone(),
        );
        let source = lola
            .as_ref()
            .map(|l| l.joints(Duration::from_millis(config.joints.max_age_ms)));
        std::thread::Builder::new()
            .name("joints".into())
            .spawn(move || poll_joints(&context, &joints, source, &sender, &stop))
            .map_err(|e| format!("cannot start the joint thread: {e}"))?
    };
    let notifier = Arc::new(notifier);
    // Fed only while the joint thread goes round (a calibration keeps the loop waiting, so
    // this task, not the loop, pings).
    let watchdog = watchdog_interval().map(|interval| {
        let (notifier, joints) = (notifier.clone(), joints.clone());
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(interval / 2);
            loop {
                tick.tick().await;
                if joints.alive(interval / 2) {
                    let _ = notifier.watchdog();
                }
            }
        })
    });
    let _ = notifier.ready();
    let _ = notifier.status("idle: waiting for a trigger");
    info!(
        camera = %crate::robot::camera::source_name(&config.camera),
        joints = %describe_joints(config),
        output = %config.output.path.display(),
        "{}",
        ready_line(&config.trigger, listeners.socket_path(), lola.is_some())
    );
    let mut outcomes = Vec::new();
    let mut lost = false;
    loop {
        if limits.calibrations.is_some_and(|n| outcomes.len() >= n) {
            break;
        }
        let event = tokio::select! {
            e = events.recv() => match e { Some(e) => e, None => break },
            signal = signals.recv() => { info!("{signal}: stopping{}", signal.note()); break }
            _ = joints.lola_lost.notified() => { lost = true; break }
        };
        let (task_context, task_joints, task_notifier, task_stop, task_head) = (
            context.clone(),
            joints.clone(),
            notifier.clone(),
            stop.clone(),
            head.clone(),
        );
        let mut task = tokio::task::spawn_blocking(move || {
            let camera = ReopeningSource::new(&task_context.config.camera);
            let outcome = calibrate_once(
                &task_context,
                &task_joints,
                task_head.as_ref(),
                &event.claim,
                &task_notifier,
                camera,
                &task_stop,
            );
            drop(event);
            outcome
        });
        // A stop asked for during a calibration ends it (nothing written) and the service.
        let mut stopping = false;
        let joined = tokio::select! {
            r = &mut task => r,
            signal = signals.recv() => {
                stopping = true;
                info!("{signal}: stopping the calibration{}", signal.note());
                stop.store(true, Ordering::Relaxed);
                (&mut task).await
            }
        };
        let outcome =
            joined.unwrap_or_else(|e| Outcome::Failed(format!("the calibration panicked: {e}")));
        if let Some(head) = &head {
            head.set_leds(match &outcome {
                Outcome::Written { .. } => leds::DONE,
                Outcome::Failed(_) => leds::FAILED,
            });
        }
        match &outcome {
            Outcome::Written { .. } => {
                let _ = notifier.status("idle: last calibration written");
            }
            Outcome::Failed(why) => {
                warn!(reason = %why, "calibration failed, nothing written: {why}");
                let _ = notifier.status("idle: last calibration failed (see the journal)");
            }
        }
        outcomes.push(outcome);
        if stopping {
            break;
        }
    }
    let _ = notifier.stopping();
    stop.store(true, Ordering::Relaxed);
    drop(listeners);
    if let Some(w) = watchdog {
        w.abort();
    }
    let _ = poller.join();
    // The head is let go and LoLA told so before the connection closes.
    let gone = head.as_ref().and_then(HeadControl::lost);
    // LoLA may have gone during the last calibration the limits allowed.
    let lost = lost || gone.is_some();
    if let Some(client) = lola {
        client.close();
    }
    if lost {
        let why = gone.or_else(|| joints.problem()).unwrap_or_default();
        return Err(format!(
            "standalone mode ends, LoLA is gone: {why}; nothing more is written (start LoLA, stop any framework that took it, and restart nao-camcal)"
        ));
    }
    Ok(outcomes)
}

/// How long the robot may take to sit still after the trigger: the chest press that started
/// the calibration may still be rocking it.
const SETTLE: Duration = Duration::from_secs(3);

/// Waits up to [`SETTLE`] for the robot to sit still; why not, if it does not.
fn sitting_still(joints: &Joints, stop: &AtomicBool) -> Result<(), String> {
    let until = Instant::now() + SETTLE;
    loop {
        let check = standalone::check_sitting_still(&joints.history());
        // Standing or lying does not pass by waiting; only stillness may.
        let sitting = joints
            .history()
            .latest()
            .is_some_and(|s| standalone::check_sitting(s).is_ok());
        if check.is_ok() || !sitting || Instant::now() >= until || stop.load(Ordering::Relaxed) {
            return check;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// LoLA's client with the head drive of `[standalone]`.
fn connect_lola(config: &DaemonConfig) -> Result<LolaClient, String> {
    if let Some(problem) = super::config::validate::standalone_poses_problem(config) {
        return Err(format!("[standalone] yaws_deg and pitches_deg: {problem}"));
    }
    let s = &config.standalone;
    let drive = HeadDrive {
        stiffness: s.head_stiffness,
        ramp_s: s.ramp_ms as f64 / 1e3,
        speed_deg_s: s.head_speed_deg_s,
    };
    let watchdog = Duration::from_millis(s.watchdog_ms);
    LolaClient::connect(&config.joints.lola_socket, drive, watchdog).map_err(|e| e.to_string())
}

/// The signals that stop the service (and the simulated robot). SIGHUP stops it as SIGTERM
/// does, with a log line, rather than reloading the config: a reload would have to rebuild
/// the joint thread, the trigger sources and the lock under a running calibration, while a
/// restart (`systemctl restart nao-camcal`) does the same from a clean start and shows a
/// broken new config as the unit's failure. Without a handler SIGHUP (a closed ssh session,
/// `kill -HUP`) killed the process silently and left its socket behind.
pub struct StopSignals {
    terminate: tokio::signal::unix::Signal,
    interrupt: tokio::signal::unix::Signal,
    hangup: tokio::signal::unix::Signal,
}

/// Which stop signal arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// `SIGTERM` (`systemctl stop`).
    Terminate,
    /// `SIGINT` (Ctrl-C).
    Interrupt,
    /// `SIGHUP` (the terminal closed, `kill -HUP`).
    Hangup,
}

impl std::fmt::Display for StopSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Terminate => "SIGTERM",
            Self::Interrupt => "SIGINT",
            Self::Hangup => "SIGHUP",
        })
    }
}

impl StopSignal {
    /// What the log line adds: a SIGHUP sender may have expected a reload.
    pub fn note(self) -> &'static str {
        match self {
            Self::Hangup => {
                " (the config is not reloaded: apply a changed one with systemctl restart nao-camcal)"
            }
            _ => "",
        }
    }
}

impl StopSignals {
    /// Installs the handlers (inside a tokio runtime); from here on these signals no longer
    /// kill the process.
    pub fn new() -> Result<Self, String> {
        use tokio::signal::unix::{signal, SignalKind};
        let install = |kind: SignalKind, name: &str| {
            signal(kind).map_err(|e| format!("cannot handle {name}: {e}"))
        };
        Ok(Self {
            terminate: install(SignalKind::terminate(), "SIGTERM")?,
            interrupt: install(SignalKind::interrupt(), "SIGINT")?,
            hangup: install(SignalKind::hangup(), "SIGHUP")?,
        })
    }

    /// The next stop signal.
    pub async fn recv(&mut self) -> StopSignal {
        tokio::select! {
            _ = self.terminate.recv() => StopSignal::Terminate,
            _ = self.interrupt.recv() => StopSignal::Interrupt,
            _ = self.hangup.recv() => StopSignal::Hangup,
        }
    }
}

/// The ready line: what starts a calibration with this config, and nothing else.
fn ready_line(
    trigger: &TriggerConfig,
    socket: Option<&std::path::Path>,
    standalone: bool,
) -> String {
    let mut ways = Vec::new();
    if trigger.gesture && standalone {
        ways.push(format!(
            "the chest button held {} s (standalone: the robot must sit)",
            trigger.chest_hold_ms as f64 / 1000.0
        ));
    } else if trigger.gesture {
        ways.push(format!(
            "the gesture (front head button, then chest button held {} s)",
            trigger.chest_hold_ms as f64 / 1000.0
        ));
    }
    if trigger.signal {
        ways.push("SIGUSR1 (systemctl kill -s USR1 nao-camcal)".to_string());
    }
    if let Some(path) = socket.filter(|_| trigger.socket) {
        ways.push(format!("nao-camcal trigger (socket {})", path.display()));
    }
    match ways.len() {
        0 => "nao-camcal ready: no trigger is on".to_string(),
        _ => format!(
            "nao-camcal ready: a calibration starts on {}",
            ways.join(" or ")
        ),
    }
}

/// The newest joint sample of a source, waiting up to `patience` for a fresh one.
pub fn read_fresh(
    source: &mut dyn JointSource,
    patience: Duration,
) -> Result<JointSample, joints::JointError> {
    let until = deadline_after(patience);
    loop {
        match source.read() {
            Ok(s) => return Ok(s),
            Err(e) if Instant::now() >= until => return Err(e),
            Err(_) => std::thread::sleep(Duration::from_millis(10)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_seconds_and_deadlines_do_not_panic() {
        assert_eq!(seconds(f64::NAN), Duration::ZERO);
        assert_eq!(seconds(-1.0), Duration::ZERO);
        assert_eq!(seconds(1e300), Duration::MAX);
        assert_eq!(seconds(f64::INFINITY), Duration::MAX);
        assert_eq!(seconds(1.5), Duration::from_millis(1500));
        assert!(deadline_after(Duration::MAX) > Instant::now() + Duration::from_secs(86_400));
    }

    #[test]
    fn the_ready_line_names_only_the_triggers_that_are_on() {
        let all = TriggerConfig {
            chest_hold_ms: 1500,
            ..TriggerConfig::default()
        };
        let socket = std::path::Path::new("/run/nao-camcal/trigger.sock");
        assert_eq!(
            ready_line(&all, Some(socket), false),
            "nao-camcal ready: a calibration starts on the gesture (front head button, then \
             chest button held 1.5 s) or SIGUSR1 (systemctl kill -s USR1 nao-camcal) or \
             nao-camcal trigger (socket /run/nao-camcal/trigger.sock)"
        );
        let socket_only = TriggerConfig {
            gesture: false,
            signal: false,
            ..TriggerConfig::default()
        };
        assert_eq!(
            ready_line(&socket_only, Some(socket), false),
            "nao-camcal ready: a calibration starts on nao-camcal trigger (socket \
             /run/nao-camcal/trigger.sock)"
        );
        let no_gesture = TriggerConfig {
            gesture: false,
            socket: false,
            ..TriggerConfig::default()
        };
        let line = ready_line(&no_gesture, None, false);
        assert!(!line.contains("gesture"), "{line}");
        assert!(
            line.ends_with("on SIGUSR1 (systemctl kill -s USR1 nao-camcal)"),
            "{line}"
        );
    }
}
