//! The daemon config: mutations of the reference config (every key, commented) and of a
//! short one, and raw text. A config that parses must hold the bounds its validation
//! promises (the times turn into `Duration`s added to `Instant`s).

use super::mutate::{apply, config, mutations, one_line, timed};
use nao_camcal::daemon::config::parse;
use proptest::prelude::*;
use std::path::Path;
use std::time::{Duration, Instant};

const REFERENCE: &str = include_str!("../../../config/nao-camcal.toml");

/// A short config with the keys a team changes most, uncommented.
const SHORT: &str = r#"
[camera]
source = "sim"
width = 1280
height = 960
fps = 30
stall_timeout_ms = 2000
[camera.controls]
gain = 160
[intrinsics]
fx = 1216.0
fy = 1219.0
cx = 640.0
cy = 480.0
distortion = [0.0, 0.0, 0.0, 0.0, 0.0]
[placement]
x_mm = -3000.0
y_mm = 100.0
theta_deg = 180.0
sigma_mm = 20.0
[joints]
source = "bhuman-lbh"
shm_name = "/bhuman_mem"
max_age_ms = 200
[trigger]
gesture = false
socket_path = "/tmp/x/trigger.sock"
[calibration]
max_views = 12
collect_s = 30.0
translation = "free"
[output]
path = "/tmp/x/cameraCalibration.cfg"
format = "bhuman"
history = "/tmp/x/history"
[debug]
dir = "/tmp/x/debug"
"#;

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let text = String::from_utf8_lossy(bytes);
    match timed("config::parse", || parse(&text, Path::new("fuzz.toml")))? {
        Ok(c) => {
            // Every time the daemon adds to an Instant must fit.
            let now = Instant::now();
            for ms in [
                c.camera.stall_timeout_ms,
                c.joints.max_age_ms,
                c.trigger.chest_hold_ms,
                c.trigger.head_to_chest_ms,
                c.calibration.still_for_ms,
            ] {
                prop_assert!(
                    now.checked_add(Duration::from_millis(ms)).is_some(),
                    "{ms} ms"
                );
            }
            let collect = Duration::try_from_secs_f64(c.calibration.collect_s);
            prop_assert!(collect.is_ok(), "collect_s = {}", c.calibration.collect_s);
            prop_assert!(now.checked_add(collect.unwrap()).is_some());
            prop_assert!(c.calibration.max_views <= nao_camcal::calibration::MAX_VIEWS);
        }
        Err(e) => one_line(&format!("error: {e}"))?,
    }
    Ok(())
}

#[test]
fn the_seeds_parse() {
    for seed in [REFERENCE, SHORT] {
        parse(seed, Path::new("seed.toml")).unwrap();
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_mutated_reference_config_parses_or_is_refused_in_one_line(m in mutations()) {
        check(&apply(REFERENCE.as_bytes(), &m))?;
    }

    #[test]
    fn a_mutated_short_config_parses_or_is_refused_in_one_line(m in mutations()) {
        check(&apply(SHORT.as_bytes(), &m))?;
    }

    #[test]
    fn raw_bytes_are_refused_in_one_line(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        check(&bytes)?;
    }
}
