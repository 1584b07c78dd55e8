//! Joint samples (head joints, IMU angles, touch sensors) from the team framework's shared
//! memory, one file per layout.
//!
//! The daemon never connects to LoLA (it takes one client only, anchors.md §3.4); it maps the
//! memory the framework already publishes, read-only:
//! - `nao-camcal` (`/nao_camcal`): our own seqlocked layout, docs/shm-abi.md and
//!   include/nao_camcal_shm.h; `CamcalShmWriter` publishes it (the simulated robot does).
//! - `bhuman-lbh` (`/bhuman_mem`): libbhuman's LBHData, docs/shm-bhuman-lbh.md.
//! - `naodevils` (`/ndevils_mem`): naodevilsbase's NDData, docs/shm-naodevils.md.
//!
//! Every sample is put on this machine's CLOCK_MONOTONIC ([`monotonic_now`]) and refused
//! when older than `[joints] max_age_ms`. Our layout carries a monotonic timestamp; the two
//! foreign layouts do not carry one on our clock, so their readers date a sample by when they
//! first saw its content change (see `change.rs`); their first read therefore waits up to
//! `max_age_ms` for one change.

mod bhuman_lbh;
mod camcal;
mod change;
mod error;
mod naodevils;
mod print;
mod shm;

pub use super::monotonic_now;
pub use camcal::CamcalShmWriter;
pub use error::JointError;

use crate::daemon::config::{JointBackendKind, JointsConfig};
use std::time::Duration;

/// LoLA joint order (anchors.md §3.4): index `i` of [`JointSample::positions_rad`].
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

/// LoLA touch order (anchors.md §3.4): index `i` of [`JointSample::touch`].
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
    let max_age = Duration::from_millis(config.max_age_ms);
    let (backend, default_name) = backend_names(config.source);
    let name = config.shm_name.as_deref().unwrap_or(default_name);
    check_name(backend, name)?;
    Ok(match config.source {
        JointBackendKind::NaoCamcal => Box::new(camcal::CamcalReader::open(name, max_age)?),
        JointBackendKind::BhumanLbh => Box::new(bhuman_lbh::LbhReader::open(name, max_age)?),
        JointBackendKind::Naodevils => Box::new(naodevils::NdReader::open(name, max_age)?),
    })
}

/// The backend's config name and default shared-memory name.
pub fn backend_names(kind: JointBackendKind) -> (&'static str, &'static str) {
    match kind {
        JointBackendKind::NaoCamcal => (camcal::BACKEND, camcal::DEFAULT_NAME),
        JointBackendKind::BhumanLbh => (bhuman_lbh::BACKEND, bhuman_lbh::DEFAULT_NAME),
        JointBackendKind::Naodevils => (naodevils::BACKEND, naodevils::DEFAULT_NAME),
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

/// A stale or empty object that has also been unlinked was replaced by a restarted
/// publisher (or removed): the reader reopens the name rather than report the dead object.
/// Busy is not among them: a publisher caught mid-write is alive.
/// What each layout's reader gives the common [`JointSource`]: one read, and opening its
/// memory again by name.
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

impl<R: LayoutReader> JointSource for R {
    fn backend(&self) -> &'static str {
        R::BACKEND
    }

    fn read(&mut self) -> Result<JointSample, JointError> {
        match self.read_once() {
            // A restarted publisher replaces the object; follow it instead of reporting the
            // dead one's last sample as stale forever.
            Err(e) if outlived_its_publisher(&e) && self.replaced() => {
                tracing::debug!(name = %self.name(), "joint memory was replaced, reopening");
                *self = self.reopen()?;
                self.read_once()
            }
            other => other,
        }
    }
}

fn outlived_its_publisher(error: &JointError) -> bool {
    matches!(
        error,
        JointError::Stale { .. } | JointError::NoSample { .. }
    )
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
            max_age_ms: 100,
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
