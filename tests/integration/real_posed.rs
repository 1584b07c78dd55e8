//! Real NAO V6 frames with a measured placement (`../shared/data/real-posed/`, not in the
//! repository; skipped with a printed reason where absent): one robot at several stops of a
//! field, the same camera at every stop, so a right calibration gives the same offset from
//! each, within what the placement's uncertainty allows.
//!
//! Each stop's scene is calibrated as its set's README states the placement: the position
//! to 40 mm (the motion-capture body sits on the head, not between the feet), the heading
//! to 1° (one constant for all stops, ±0.3° between them), the torso's tilt as the IMU gives
//! it to 0.3° (its bias against the accelerometer drifts by 0.2-0.4° between stops); no leg
//! joints were recorded, so the height is fitted within the unknown posture's σ. Printed per
//! stop: the offset with its σ (and the frames' own σ), the RMS, the fitted height and
//! placement, or the refusal; then the spread across stops.
//!
//! `NAO_CAMCAL_REAL_POSED_OUT=DIR` also writes each stop's debug pictures there.
//!
//! `cargo test --release --test integration real_posed:: -- --nocapture`

use nao_camcal::calibration::{calibrate, Calibration};
use nao_camcal::debug::{DebugDir, DebugSink, NoDebug};
use nao_camcal::scene::Scene;
use std::path::{Path, PathBuf};

/// How the sets' READMEs state the placement, as a scene's `[placement]` table.
const STATED_PLACEMENT: &str =
    "[placement]\nsigma_mm = 40.0\nsigma_heading_deg = 1.0\nsigma_tilt_deg = 0.3\n";

/// Fewest stops of a set that must calibrate (of five: the bar).
const MIN_CALIBRATED_SHARE: f64 = 0.8;
/// Largest spread of each angle across a set's accepted stops (deg): the placement's own
/// uncertainty.
const MAX_SPREAD_DEG: f64 = 1.0;

fn sets() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/real-posed");
    let Ok(entries) = std::fs::read_dir(&root) else {
        println!(
            "skipped: {} is absent (the real posed frames are not in the repository)",
            root.display()
        );
        return Vec::new();
    };
    let mut sets: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("README.md").is_file())
        .collect();
    sets.sort();
    sets
}

/// A stop's scene with the placement stated before its first view.
fn stated_scene(file: &Path) -> Scene {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let at = text.find("[[view]]").expect("a scene has views");
    let stated = format!("{}{STATED_PLACEMENT}\n{}", &text[..at], &text[at..]);
    Scene::parse(&stated, file).unwrap_or_else(|e| panic!("{e}"))
}

/// One stop's outcome.
struct Stop {
    name: String,
    result: Result<Calibration, String>,
}

fn calibrate_stop(dir: &Path) -> Stop {
    let name = dir.file_name().unwrap().to_string_lossy().to_string();
    let scene = stated_scene(&dir.join("scene.toml"));
    let input = scene.load_input().unwrap_or_else(|e| panic!("{e}"));
    let result = match std::env::var("NAO_CAMCAL_REAL_POSED_OUT") {
        Ok(out) => {
            let mut sink = DebugDir::new(&Path::new(&out).join(&name)).unwrap();
            calibrate(&input, &mut sink as &mut dyn DebugSink)
        }
        Err(_) => calibrate(&input, &mut NoDebug),
    };
    Stop {
        name,
        result: result.map_err(|e| e.to_string()),
    }
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(|a, b| a.total_cmp(b));
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    }
}

/// Catches a real frame refused for a rule the answer does not need, a wrong matching
/// accepted (one stop several degrees from the others), and a σ that does not cover what
/// the stops disagree by.
#[test]
fn the_stops_of_one_real_robot_give_one_offset_within_their_sigma() {
    for set in sets() {
        let mut stops: Vec<PathBuf> = std::fs::read_dir(&set)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.join("scene.toml").is_file())
            .collect();
        stops.sort();
        let outcomes: Vec<Stop> = stops.iter().map(|s| calibrate_stop(s)).collect();
        println!("{}:", set.display());
        for s in &outcomes {
            match &s.result {
                Ok(c) => {
                    let (o, g, f) = (&c.offset, &c.sigma, &c.sigma_frames);
                    let [h, sh] = c.placement_height_mm.unwrap_or([0.0; 2]);
                    let [dx, dy] = c.placement_mm.unwrap_or([0.0; 2]);
                    println!(
                        "  {:6} yaw {:+.2} ± {:.2} ({:.2})  pitch {:+.2} ± {:.2} ({:.2})  roll {:+.2} ± {:.2} ({:.2})°  RMS {:.2} px  height {h:+.0} ± {sh:.0} mm  shift ({dx:+.0}, {dy:+.0}) mm",
                        s.name, o.yaw_deg, g.yaw_deg, f.yaw_deg, o.pitch_deg, g.pitch_deg,
                        f.pitch_deg, o.roll_deg, g.roll_deg, f.roll_deg,
                        c.quality.reprojection_rms_px
                    );
                }
                Err(e) => println!("  {:6} refused: {e}", s.name),
            }
        }
        let accepted: Vec<(&str, &Calibration)> = outcomes
            .iter()
            .filter_map(|s| s.result.as_ref().ok().map(|c| (s.name.as_str(), c)))
            .collect();
        let share = accepted.len() as f64 / outcomes.len().max(1) as f64;
        assert!(
            share >= MIN_CALIBRATED_SHARE,
            "{}: {} of {} stops calibrate",
            set.display(),
            accepted.len(),
            outcomes.len()
        );
        type Angle = fn(&Calibration) -> (f64, f64);
        let angles: [(&str, Angle); 3] = [
            ("yaw", |c| (c.offset.yaw_deg, c.sigma.yaw_deg)),
            ("pitch", |c| (c.offset.pitch_deg, c.sigma.pitch_deg)),
            ("roll", |c| (c.offset.roll_deg, c.sigma.roll_deg)),
        ];
        for (angle, of) in angles {
            let values: Vec<f64> = accepted.iter().map(|(_, c)| of(c).0).collect();
            let spread = values.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b))
                - values.iter().fold(f64::INFINITY, |a, b| a.min(*b));
            println!("  {angle}: spread {spread:.2}° over {} stops", values.len());
            assert!(
                spread <= MAX_SPREAD_DEG,
                "{}: {angle} spreads {spread:.2}° across the stops",
                set.display()
            );
            for (k, (name, c)) in accepted.iter().enumerate() {
                let mut others: Vec<f64> = values
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != k)
                    .map(|(_, v)| *v)
                    .collect();
                let (value, sigma) = of(c);
                let centre = median(&mut others);
                assert!(
                    (value - centre).abs() <= 3.0 * sigma,
                    "{name}: {angle} {value:+.2}° lies {:.2}° from the others' median {centre:+.2}°, beyond 3σ ({sigma:.2}°)",
                    (value - centre).abs()
                );
            }
        }
    }
}
