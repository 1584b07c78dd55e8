//! Why a joint sample could not be had: one line each, naming the memory, the backend and the
//! fix, because the daemon's stderr and journal show exactly this line.

use std::io;

/// A joint source failure.
#[derive(Debug, thiserror::Error)]
pub enum JointError {
    /// The configured name is not a POSIX shared-memory name.
    #[error(
        "joint memory name {name:?} is invalid (backend {backend}): set [joints] shm_name to '/' \
         followed by 1 to 254 characters without '/', e.g. \"/nao_camcal\""
    )]
    BadName {
        /// Backend that was asked for.
        backend: &'static str,
        /// The name as configured.
        name: String,
    },
    /// No object of that name exists.
    #[error(
        "joint memory {} not found (backend {backend}): is the team framework \
         (or `nao-camcal sim`) running and publishing it?",
        crate::files::echo(name)
    )]
    NotFound {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
    },
    /// LoLA's socket (`source = "lola"`): it cannot be reached, it went away, or it sends
    /// what LoLA does not. The text is the whole message, naming the socket and the fix.
    #[error("{0}")]
    Lola(String),
    /// A system call on the object failed (most often: permission denied).
    #[error(
        "joint memory {} cannot be read (backend {backend}): {action} failed: {source}; \
         run the daemon as a user that may read it",
        crate::files::echo(name)
    )]
    Os {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// The failing call.
        action: &'static str,
        /// The OS error.
        source: io::Error,
    },
    /// The name is taken by something that is not a shared-memory object (a FIFO, a
    /// directory, a symlink, a device): refused without opening it.
    #[error(
        "joint memory /dev/shm{} is {kind}, not a shared-memory object (backend \
         {backend}): remove it, or set [joints] shm_name to the memory the framework publishes",
        crate::files::echo(name)
    )]
    NotSharedMemory {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// What it is instead ("a FIFO", "a directory", ...).
        kind: &'static str,
    },
    /// The object is not the size of the layout's whole struct: another layout, or another
    /// release of the framework that used the same name.
    #[error(
        "joint memory {} is {actual} bytes, but backend {backend} reads {layout}, exactly \
         {expected} bytes: check [joints] source and shm_name match the framework and its release",
        crate::files::echo(name)
    )]
    WrongObjectSize {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// The object's size (bytes).
        actual: usize,
        /// The layout's size (bytes).
        expected: usize,
        /// The layout and the releases that publish it, in words.
        layout: &'static str,
    },
    /// The object does not start with the layout's magic number.
    #[error(
        "joint memory {} has magic {found:#010x}, expected {expected:#010x} (backend \
         {backend}): it was not written by a nao-camcal publisher; check [joints] source and shm_name",
        crate::files::echo(name)
    )]
    WrongMagic {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// The first word found.
        found: u32,
        /// The layout's magic.
        expected: u32,
    },
    /// The layout version differs from the one this build reads.
    #[error(
        "joint memory {} has layout version {found}, this nao-camcal reads version \
         {expected} (backend {backend}): build the publisher against the matching include/nao_camcal_shm.h",
        crate::files::echo(name)
    )]
    WrongVersion {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// Version found.
        found: u32,
        /// Version this build reads.
        expected: u32,
    },
    /// The struct size written by the publisher differs from the layout's.
    #[error(
        "joint memory {} declares a struct of {found} bytes, layout version {version} has \
         {expected} (backend {backend}): build the publisher against the matching include/nao_camcal_shm.h",
        crate::files::echo(name)
    )]
    WrongSize {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// Size declared in the object.
        found: u32,
        /// The layout's size.
        expected: u32,
        /// The layout version.
        version: u32,
    },
    /// A buffer index or flag word holds a value the layout cannot have.
    #[error(
        "joint memory {} holds {what} = {found}, which the {backend} layout cannot have: \
         is shm_name the {backend} framework's memory, and is it the version documented in docs/?",
        crate::files::echo(name)
    )]
    BadIndex {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// Which field.
        what: &'static str,
        /// The value found.
        found: u32,
    },
    /// The object exists but no sample was ever written into it.
    #[error(
        "joint memory {} holds no sample yet (backend {backend}): the publisher created it \
         but has not written; is its sensor loop running?",
        crate::files::echo(name)
    )]
    NoSample {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
    },
    /// The newest sample is older than the configured limit.
    #[error(
        "joint memory {} is stale: no new sample for {age_ms} ms, over the {limit_ms} ms \
         of [joints] max_age_ms (backend {backend}{}); is the team framework still running?",
        crate::files::echo(name),
        tried_note(*.tried_ms)
    )]
    Stale {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// Age of the newest sample (ms).
        age_ms: u64,
        /// `[joints] max_age_ms`: the limit the sample was judged by.
        limit_ms: u64,
        /// How long this source has been reading without a fresh sample (ms), when that is
        /// longer than the one read that failed: a caller that waited says so.
        tried_ms: Option<u64>,
    },
    /// A sample holds a value no NAO reports: not a number, infinite, or beyond any joint's
    /// or the torso's range. A bad sample, not a pose to calibrate from.
    #[error(
        "joint memory {} holds {field} = {value}{}, {} (backend {backend}): the publisher \
         wrote a bad sample; fix it, or check [joints] source matches the framework",
        crate::files::echo(name),
        unit(*.bound_rad),
        bound_note(*.value, *.bound_rad)
    )]
    BadValue {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// Which value: a joint (`head_yaw`), `IMU roll` / `IMU pitch`, or `touch <name>`.
        field: String,
        /// The value found.
        value: f32,
        /// The largest magnitude the value may have (rad); `None` for touch values (only
        /// required to be finite).
        bound_rad: Option<f32>,
    },
    /// The sample's timestamp lies ahead of this machine's CLOCK_MONOTONIC.
    #[error(
        "joint memory {} has a timestamp {ahead_ms} ms ahead of CLOCK_MONOTONIC (backend \
         {backend}): the publisher must stamp samples with clock_gettime(CLOCK_MONOTONIC)",
        crate::files::echo(name)
    )]
    FutureTimestamp {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// How far ahead (ms).
        ahead_ms: u64,
    },
    /// Every copy within the retry window was overwritten or caught mid-write.
    #[error(
        "joint memory {} kept changing while being read ({attempts} attempts, backend \
         {backend}): the publisher seems stuck mid-write; restart it",
        crate::files::echo(name)
    )]
    Busy {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// Copies tried.
        attempts: u32,
    },
}

impl JointError {
    /// True for errors that a live publisher cures by itself (stale, empty, busy, one bad
    /// sample): the caller may keep its source and read again later. A publisher that writes
    /// bad values every cycle is reported the same way each time, so a caller waiting for a
    /// good sample ends with this error, not a hang.
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            Self::Stale { .. } | Self::NoSample { .. } | Self::Busy { .. } | Self::BadValue { .. }
        )
    }
}

/// "; no fresh one in 200 ms of reading" when a caller kept reading.
fn tried_note(tried_ms: Option<u64>) -> String {
    tried_ms.map_or(String::new(), |t| {
        format!("; no fresh one in {t} ms of reading")
    })
}

fn unit(bound_rad: Option<f32>) -> &'static str {
    if bound_rad.is_some() {
        " rad"
    } else {
        ""
    }
}

fn bound_note(value: f32, bound_rad: Option<f32>) -> String {
    match bound_rad {
        Some(bound) if value.is_finite() => {
            format!("beyond the ±{bound:.2} rad any NAO can report")
        }
        _ => "not a finite number".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_one_line_and_name_memory_backend_and_numbers() {
        let stale = JointError::Stale {
            backend: "bhuman-lbh",
            name: "/bhuman_mem".into(),
            age_ms: 250,
            limit_ms: 100,
            tried_ms: None,
        };
        assert_eq!(
            stale.to_string(),
            "joint memory /bhuman_mem is stale: no new sample for 250 ms, over the 100 ms of \
             [joints] max_age_ms (backend bhuman-lbh); is the team framework still running?"
        );
        let waited = JointError::Stale {
            backend: "bhuman-lbh",
            name: "/bhuman_mem".into(),
            age_ms: 250,
            limit_ms: 100,
            tried_ms: Some(200),
        };
        assert!(waited
            .to_string()
            .contains("(backend bhuman-lbh; no fresh one in 200 ms of reading)"));
        let nan = JointError::BadValue {
            backend: "naodevils",
            name: "/ndevils_mem".into(),
            field: "head_yaw".into(),
            value: f32::NAN,
            bound_rad: Some(std::f32::consts::TAU),
        };
        assert_eq!(
            nan.to_string(),
            "joint memory /ndevils_mem holds head_yaw = NaN rad, not a finite number (backend \
             naodevils): the publisher wrote a bad sample; fix it, or check [joints] source \
             matches the framework"
        );
        let far = JointError::BadValue {
            backend: "bhuman-lbh",
            name: "/bhuman_mem".into(),
            field: "IMU roll".into(),
            value: 174.0,
            bound_rad: Some(std::f32::consts::PI),
        };
        assert!(far
            .to_string()
            .contains("holds IMU roll = 174 rad, beyond the ±3.14 rad any NAO can report"));
        let touch = JointError::BadValue {
            backend: "nao-camcal",
            name: "/nao_camcal".into(),
            field: "touch chest_button".into(),
            value: f32::INFINITY,
            bound_rad: None,
        };
        assert!(touch
            .to_string()
            .contains("holds touch chest_button = inf, not a finite number"));
        assert!(nan.is_transient() && waited.is_transient());
        let missing = JointError::NotFound {
            backend: "nao-camcal",
            name: "/nao_camcal".into(),
        };
        assert_eq!(
            missing.to_string(),
            "joint memory /nao_camcal not found (backend nao-camcal): is the team framework \
             (or `nao-camcal sim`) running and publishing it?"
        );
        let magic = JointError::WrongMagic {
            backend: "nao-camcal",
            name: "/x".into(),
            found: 0x1234,
            expected: 0x4A43_434E,
        };
        assert!(magic
            .to_string()
            .contains("0x00001234, expected 0x4a43434e"));
        for e in [stale, waited, nan, far, touch, missing, magic] {
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }
}
