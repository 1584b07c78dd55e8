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
        "joint memory {name} not found (backend {backend}): is the team framework \
         (or `nao-camcal sim`) running and publishing it?"
    )]
    NotFound {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
    },
    /// A system call on the object failed (most often: permission denied).
    #[error(
        "joint memory {name} cannot be read (backend {backend}): {action} failed: {source}; \
         run the daemon as a user that may read it"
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
    /// The object is smaller than the layout.
    #[error(
        "joint memory {name} is too small: {actual} bytes, backend {backend} needs at least \
         {required}: check [joints] source and shm_name point at the same framework"
    )]
    TooSmall {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// The object's size (bytes).
        actual: usize,
        /// The bytes the layout reads (bytes).
        required: usize,
    },
    /// The object does not start with the layout's magic number.
    #[error(
        "joint memory {name} has magic {found:#010x}, expected {expected:#010x} (backend \
         {backend}): it was not written by a nao-camcal publisher; check [joints] source and shm_name"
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
        "joint memory {name} has layout version {found}, this nao-camcal reads version \
         {expected} (backend {backend}): build the publisher against the matching include/nao_camcal_shm.h"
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
        "joint memory {name} declares a struct of {found} bytes, layout version {version} has \
         {expected} (backend {backend}): build the publisher against the matching include/nao_camcal_shm.h"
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
        "joint memory {name} holds {what} = {found}, which the {backend} layout cannot have: \
         is shm_name the {backend} framework's memory, and is it the version documented in docs/?"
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
        "joint memory {name} holds no sample yet (backend {backend}): the publisher created it \
         but has not written; is its sensor loop running?"
    )]
    NoSample {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
    },
    /// The newest sample is older than the configured limit.
    #[error(
        "joint memory {name} is stale: no new sample for {age_ms} ms (backend {backend}, limit \
         {limit_ms} ms); is the team framework still running?"
    )]
    Stale {
        /// Backend that was asked for.
        backend: &'static str,
        /// Shared-memory name.
        name: String,
        /// Age of the newest sample (ms).
        age_ms: u64,
        /// `[joints] max_age_ms`.
        limit_ms: u64,
    },
    /// The sample's timestamp lies ahead of this machine's CLOCK_MONOTONIC.
    #[error(
        "joint memory {name} has a timestamp {ahead_ms} ms ahead of CLOCK_MONOTONIC (backend \
         {backend}): the publisher must stamp samples with clock_gettime(CLOCK_MONOTONIC)"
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
        "joint memory {name} kept changing while being read ({attempts} attempts, backend \
         {backend}): the publisher seems stuck mid-write; restart it"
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
    /// True for errors that a live publisher cures by itself (stale, empty, busy): the caller
    /// may keep its source and read again later.
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            Self::Stale { .. } | Self::NoSample { .. } | Self::Busy { .. }
        )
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
        };
        assert!(stale.to_string().starts_with(
            "joint memory /bhuman_mem is stale: no new sample for 250 ms (backend bhuman-lbh, limit 100 ms)"
        ));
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
        for e in [stale, missing, magic] {
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }
}
