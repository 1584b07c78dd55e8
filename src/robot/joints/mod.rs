//! Joint samples (head joints, IMU angles, touch sensors) from the team framework's shared
//! memory, one file per layout.
//!
//! The daemon never connects to LoLA (it takes one client only, docs/nao-facts.md#lola); it
//! maps the memory the framework already publishes, read-only:
//! - `nao-camcal` (`/nao_camcal`): our own seqlocked layout, docs/shm-abi.md and
//!   include/nao_camcal_shm.h; `CamcalShmWriter` publishes it (the simulated robot does).
//! - `bhuman-lbh` (`/bhuman_mem`): libbhuman's LBHData of B-Human CodeRelease 2018, 3596
//!   bytes, docs/shm-bhuman-lbh.md. B-Human has published no shared memory since
//!   CodeRelease 2019; older releases used another layout under the same name.
//! - `naodevils` (`/ndevils_mem`): naodevilsbase's NDData of Nao Devils 2022-2024 (x86_64),
//!   3696 bytes, docs/shm-naodevils.md. Their 2019 release used another layout under the
//!   same name.
//!
//! What every reader refuses before it decodes anything: a name that is not a shared-memory
//! object (a FIFO, directory, symlink or device that any local user can put into `/dev/shm`;
//! opened without blocking and never followed), and an object of any other size than its
//! layout's whole struct (an older release's layout under the same name would otherwise be
//! misread). After decoding, a sample holding NaN, an infinity, a joint beyond 2π rad or a
//! torso angle beyond π rad is a bad sample (`JointError::BadValue`), not a pose.
//!
//! Every sample is put on this machine's CLOCK_MONOTONIC ([`monotonic_now`]) and refused
//! when older than `[joints] max_age_ms`. Our layout carries a monotonic timestamp; the two
//! foreign layouts do not carry one on our clock, so their readers date a sample by when they
//! first saw its content change (see `change.rs`); their first read therefore waits up to
//! `max_age_ms` for one change.

mod bhuman_lbh;
mod camcal;
mod change;
mod config;
mod error;
mod naodevils;
mod print;
mod shm;

pub use super::monotonic_now;
pub use camcal::CamcalShmWriter;
pub use config::{JointBackendKind, JointsConfig, DEFAULT_LOLA_SOCKET};
pub use error::JointError;

use std::time::{Duration, Instant};

/// LoLA joint order (docs/nao-facts.md#lola): index `i` of [`JointSample::positions_rad`].
pub const JOINT_NAMES: [&str; 25] = [
    "head_yaw",
    "head_pitch",
    "l_shoulder_pitch",
    "l_shoulder_roll",
    "l_elbow_yaw",
    "l_elbow_roll",
    "l_wrist_yaw",
    "l_hip_yaw_pitch",
    "l_hip_roll",
    "l_hip_pitch",
    "l_knee_pitch",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_roll",
    "r_hip_pitch",
    "r_knee_pitch",
    "r_ankle_pitch",
    "r_ankle_roll",
    "r_shoulder_pitch",
    "r_shoulder_roll",
    "r_elbow_yaw",
    "r_elbow_roll",
    "r_wrist_yaw",
    "l_hand",
    "r_hand",
];

/// LoLA touch order (docs/nao-facts.md#lola): index `i` of [`JointSample::touch`].
pub const TOUCH_NAMES: [&str; 14] = [
    "chest_button",
    "head_front",
    "head_middle",
    "head_rear",
    "l_foot_bumper_left",
    "l_foot_bumper_right",
    "l_hand_back",
    "l_hand_left",
    "l_hand_right",
    "r_foot_bumper_left",
    "r_foot_bumper_right",
    "r_hand_back",
    "r_hand_left",
    "r_hand_right",
];

/// A touch value at or above this counts as pressed (LoLA reports 0.0 / 1.0).
pub const PRESSED_THRESHOLD: f32 = 0.5;

/// Longest shared-memory name, its leading '/' included (bytes): the object's file name in
/// /dev/shm must leave room for the simulated robot's `<name>.lock` beside it (NAME_MAX 255).
pub const MAX_SHM_NAME: usize = 251;

/// One consistent reading of the robot's sensors, whatever framework published it.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSample {
    /// When the sample was taken, on CLOCK_MONOTONIC (see [`monotonic_now`]).
    pub timestamp: Duration,
    /// Joint angles in LoLA joint order ([`JOINT_NAMES`]), radians.
    pub positions_rad: [f32; 25],
    /// Torso roll and pitch as LoLA "Angles" (radians); `None` if the publisher has none.
    pub imu_angles_rad: Option<[f32; 2]>,
    /// Touch sensors in LoLA touch order ([`TOUCH_NAMES`]); chest = 0, head front = 1.
    pub touch: [f32; 14],
    /// The head's id (LoLA RobotConfig FullHeadId), if published.
    pub head_id: Option<String>,
    /// The body's id (LoLA RobotConfig BodyId), if published.
    pub body_id: Option<String>,
}

impl JointSample {
    /// Head yaw in degrees (positive looks left).
    pub fn head_yaw_deg(&self) -> f64 {
        f64::from(self.positions_rad[0]).to_degrees()
    }

    /// Head pitch in degrees (positive looks down, as on the NAO).
    pub fn head_pitch_deg(&self) -> f64 {
        f64::from(self.positions_rad[1]).to_degrees()
    }

    /// Whether touch sensor `index` (LoLA order, below 14) is pressed.
    pub fn pressed(&self, index: usize) -> bool {
        self.touch[index] >= PRESSED_THRESHOLD
    }

    /// The chest button (touch 0) is pressed.
    pub fn chest_pressed(&self) -> bool {
        self.pressed(0)
    }

    /// The front head button (touch 1) is pressed.
    pub fn head_front_pressed(&self) -> bool {
        self.pressed(1)
    }
}

/// A place joint samples come from: one shared-memory layout, or the simulated robot.
pub trait JointSource: Send {
    /// The backend's config name (`"nao-camcal"`, `"bhuman-lbh"`, `"naodevils"`, ...).
    fn backend(&self) -> &'static str;
    /// The newest consistent sample, or why there is none that is fresh.
    fn read(&mut self) -> Result<JointSample, JointError>;
}

/// Opens the configured backend: maps its memory and checks its size and header. Freshness is
/// checked by each `read`.
pub fn open(config: &JointsConfig) -> Result<Box<dyn JointSource>, JointError> {
    if config.source == JointBackendKind::Lola {
        // LoLA's client also answers every cycle and moves the head: `robot::lola` opens it.
        return Err(JointError::Lola(
            "LoLA is not a shared memory: robot::lola::LolaClient opens it".into(),
        ));
    }
    let max_age = Duration::from_millis(config.max_age_ms);
    let (backend, default_name) = backend_names(config.source);
    let name = config.shm_name.as_deref().unwrap_or(default_name);
    check_name(backend, name)?;
    Ok(match config.source {
        JointBackendKind::NaoCamcal => {
            Box::new(Reader::new(camcal::CamcalReader::open(name, max_age)?))
        }
        JointBackendKind::BhumanLbh => {
            Box::new(Reader::new(bhuman_lbh::LbhReader::open(name, max_age)?))
        }
        JointBackendKind::Naodevils => {
            Box::new(Reader::new(naodevils::NdReader::open(name, max_age)?))
        }
        JointBackendKind::Lola => unreachable!("returned above"),
    })
}

/// The backend's config name and default shared-memory name.
pub fn backend_names(kind: JointBackendKind) -> (&'static str, &'static str) {
    match kind {
        JointBackendKind::NaoCamcal => (camcal::BACKEND, camcal::DEFAULT_NAME),
        JointBackendKind::BhumanLbh => (bhuman_lbh::BACKEND, bhuman_lbh::DEFAULT_NAME),
        JointBackendKind::Naodevils => (naodevils::BACKEND, naodevils::DEFAULT_NAME),
        JointBackendKind::Lola => ("lola", DEFAULT_LOLA_SOCKET),
    }
}

/// POSIX portable form: one leading '/', 1..=254 further characters, no '/' or NUL.
fn check_name(backend: &'static str, name: &str) -> Result<(), JointError> {
    let rest = name.strip_prefix('/').unwrap_or("");
    if rest.is_empty() || rest.len() > 254 || rest.contains(['/', '\0']) {
        return Err(JointError::BadName {
            backend,
            name: name.to_string(),
        });
    }
    Ok(())
}

/// What each layout's reader gives the common [`Reader`]: one read, and opening its memory
/// again by name.
trait LayoutReader: Sized + Send {
    /// The backend's name in messages.
    const BACKEND: &'static str;
    /// One read of the current sample.
    fn read_once(&mut self) -> Result<JointSample, JointError>;
    /// The same memory opened anew by its name.
    fn reopen(&self) -> Result<Self, JointError>;
    /// Whether the mapped object's name now points at another object (or none).
    fn replaced(&self) -> bool;
    /// The shared-memory name.
    fn name(&self) -> &str;
}

/// A layout's reader as a [`JointSource`]: follows a replaced object, refuses a sample with
/// values no NAO reports, and says in a stale error how long reads have gone without a fresh
/// sample (a caller that waits for one, as `joints` and `doctor` do, waits longer than the
/// limit a sample is judged by).
struct Reader<R> {
    layout: R,
    /// When the current run of failed reads began; `None` after a good read.
    failing_since: Option<Instant>,
}

impl<R: LayoutReader> Reader<R> {
    fn new(layout: R) -> Self {
        Self {
            layout,
            failing_since: None,
        }
    }

    fn read_checked(&mut self) -> Result<JointSample, JointError> {
        let sample = match self.layout.read_once() {
            // A stale or empty object that has also been unlinked was replaced by a restarted
            // publisher (or removed): follow it instead of reporting the dead one's last
            // sample as stale forever. Busy is not among them: a publisher caught mid-write
            // is alive.
            Err(e) if outlived_its_publisher(&e) && self.layout.replaced() => {
                tracing::debug!(name = %self.layout.name(), "joint memory was replaced, reopening");
                self.layout = self.layout.reopen()?;
                self.layout.read_once()?
            }
            other => other?,
        };
        check_values(R::BACKEND, self.layout.name(), &sample)?;
        Ok(sample)
    }
}

impl<R: LayoutReader> JointSource for Reader<R> {
    fn backend(&self) -> &'static str {
        R::BACKEND
    }

    fn read(&mut self) -> Result<JointSample, JointError> {
        let started = Instant::now();
        let result = self.read_checked();
        let Err(mut error) = result else {
            self.failing_since = None;
            return result;
        };
        let since = *self.failing_since.get_or_insert(started);
        if let JointError::Stale { tried_ms, .. } = &mut error {
            if since < started {
                *tried_ms = Some(millis(since.elapsed()));
            }
        }
        Err(error)
    }
}

fn outlived_its_publisher(error: &JointError) -> bool {
    matches!(
        error,
        JointError::Stale { .. } | JointError::NoSample { .. }
    )
}

/// No NAO joint reports more than this (rad): the widest ranges are the elbow and wrist yaws,
/// ±2.09 rad, and the hands report 0 to 1. A value beyond a full turn is no joint angle.
const MAX_JOINT_RAD: f32 = std::f32::consts::TAU;

/// Torso roll and pitch (LoLA `Angles`) are angles of a direction: never beyond a half turn.
const MAX_IMU_RAD: f32 = std::f32::consts::PI;

/// Refuses a sample holding a value no robot reports: NaN or infinite anywhere the daemon
/// reads, an angle beyond [`MAX_JOINT_RAD`] / [`MAX_IMU_RAD`]. The first such value is named.
pub(crate) fn check_values(
    backend: &'static str,
    name: &str,
    sample: &JointSample,
) -> Result<(), JointError> {
    let bad = |field: String, value: f32, bound_rad: Option<f32>| JointError::BadValue {
        backend,
        name: name.to_string(),
        field,
        value,
        bound_rad,
    };
    let beyond = |value: f32, bound: f32| !value.is_finite() || value.abs() > bound;
    for (field, &value) in JOINT_NAMES.iter().zip(&sample.positions_rad) {
        if beyond(value, MAX_JOINT_RAD) {
            return Err(bad(field.to_string(), value, Some(MAX_JOINT_RAD)));
        }
    }
    if let Some(angles) = sample.imu_angles_rad {
        for (field, value) in ["IMU roll", "IMU pitch"].into_iter().zip(angles) {
            if beyond(value, MAX_IMU_RAD) {
                return Err(bad(field.to_string(), value, Some(MAX_IMU_RAD)));
            }
        }
    }
    for (field, &value) in TOUCH_NAMES.iter().zip(&sample.touch) {
        if !value.is_finite() {
            return Err(bad(format!("touch {field}"), value, None));
        }
    }
    Ok(())
}

/// The text of a fixed-size, NUL-padded id field; `None` when empty.
fn id_from_bytes(bytes: &[u8]) -> Option<String> {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    let text = String::from_utf8_lossy(&bytes[..end]).trim().to_string();
    (!text.is_empty()).then_some(text)
}

/// Milliseconds of a duration, rounded down, for error messages.
fn millis(d: Duration) -> u64 {
    u64::try_from(d.as_millis()).unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> JointSample {
        let mut positions = [0.0; 25];
        positions[0] = 0.5f32;
        positions[1] = -0.25f32;
        let mut touch = [0.0; 14];
        touch[1] = 1.0;
        JointSample {
            timestamp: Duration::ZERO,
            positions_rad: positions,
            imu_angles_rad: None,
            touch,
            head_id: None,
            body_id: None,
        }
    }

    #[test]
    fn helpers_read_lola_indices_in_degrees_and_half_is_pressed() {
        let mut s = sample();
        assert!((s.head_yaw_deg() - 28.647_889).abs() < 1e-4);
        assert!((s.head_pitch_deg() + 14.323_945).abs() < 1e-4);
        assert!(s.head_front_pressed() && !s.chest_pressed());
        s.touch[0] = 0.5;
        assert!(s.chest_pressed());
        s.touch[0] = 0.49;
        assert!(!s.chest_pressed());
    }

    #[test]
    fn names_are_checked_before_any_system_call() {
        for bad in ["", "/", "nao_camcal", "/a/b", "/a\0b"] {
            assert!(
                matches!(
                    check_name("nao-camcal", bad),
                    Err(JointError::BadName { .. })
                ),
                "{bad:?}"
            );
        }
        assert!(check_name("nao-camcal", "/nao_camcal").is_ok());
        let config = JointsConfig {
            shm_name: Some("no_slash".into()),
            ..JointsConfig::default()
        };
        assert!(matches!(open(&config), Err(JointError::BadName { .. })));
    }

    #[test]
    fn a_missing_memory_names_backend_and_default_name() {
        let config = JointsConfig {
            source: JointBackendKind::Naodevils,
            shm_name: Some(format!("/nao_camcal_missing_{}", std::process::id())),
            ..JointsConfig::default()
        };
        let err = open(&config).err().expect("no such memory");
        assert!(matches!(
            err,
            JointError::NotFound {
                backend: "naodevils",
                ..
            }
        ));
        assert_eq!(
            backend_names(JointBackendKind::BhumanLbh),
            ("bhuman-lbh", "/bhuman_mem")
        );
    }

    #[test]
    fn values_no_nao_reports_are_named_and_the_ranges_of_real_ones_pass() {
        let check = |s: &JointSample| check_values("nao-camcal", "/x", s);
        let mut s = sample();
        s.positions_rad[23] = 1.0; // a hand, fully open
        s.positions_rad[4] = -2.0857; // LElbowYaw at its limit
        s.imu_angles_rad = Some([-3.1, 1.5]);
        assert!(check(&s).is_ok());
        let refused = |s: &JointSample| match check(s) {
            Err(JointError::BadValue { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        let mut nan = s.clone();
        nan.positions_rad[0] = f32::NAN;
        assert_eq!(refused(&nan), "head_yaw");
        let mut far = s.clone();
        far.positions_rad[24] = -6.3;
        assert_eq!(refused(&far), "r_hand");
        let mut imu = s.clone();
        imu.imu_angles_rad = Some([0.0, 3.2]);
        assert_eq!(refused(&imu), "IMU pitch");
        let mut touch = s.clone();
        touch.touch[13] = f32::INFINITY;
        assert_eq!(refused(&touch), "touch r_hand_right");
        // Touch values are only required to be finite (LoLA reports 0 to 1).
        touch.touch[13] = 7.0;
        assert!(check(&touch).is_ok());
    }

    #[test]
    fn ids_stop_at_the_first_nul_and_empty_is_none() {
        assert_eq!(
            id_from_bytes(b"P0000074A04S8C700011\0\0"),
            Some("P0000074A04S8C700011".into())
        );
        assert_eq!(id_from_bytes(b"ABC"), Some("ABC".into()));
        assert_eq!(id_from_bytes(&[0; 21]), None);
    }

    #[test]
    fn monotonic_now_moves_forward() {
        let a = monotonic_now();
        let b = monotonic_now();
        assert!(b >= a && a > Duration::ZERO);
    }
}
