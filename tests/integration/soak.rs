//! Soak: 1000 triggers through the trigger socket against the simulated robot (head still at
//! one pose, one view per calibration), each a whole calibration with its files written.
//! Reports the resident memory's growth after a warm-up (bar: ≤ 5 MB) and every error.
//! It takes a few minutes, so it is not part of `cargo test`; CI runs it with
//! `cargo test --release --test integration -- --ignored --nocapture soak::`
//! (SOAK_TRIGGERS=N for fewer).

use nao_camcal::daemon::config::DaemonConfig;
use nao_camcal::daemon::notify::Notifier;
use nao_camcal::daemon::service::{serve, Context, Outcome, RunLimits};
use nao_camcal::daemon::trigger::send_trigger;
use nao_camcal::robot::camera::FrameSourceKind;
use nao_camcal::sim::robot::{HeadScript, SimRobot, SimTruth, SimWorld};
use std::time::{Duration, Instant};

/// Resident set size of this process (kB), from /proc.
fn rss_kb() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

#[test]
#[ignore = "minutes long: run with --ignored (CI does)"]
fn a_thousand_triggers_without_errors_or_memory_growth() {
    let triggers: usize = std::env::var("SOAK_TRIGGERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000);
    // Allocator arenas and thread pools settle within the first hundred calibrations.
    let warm_up = (triggers / 10).clamp(1, 100);
    let dir = tempfile::tempdir().unwrap();
    let mut config = DaemonConfig::default();
    config.camera.source = FrameSourceKind::Sim;
    config.camera.sim_socket = dir.path().join("frames.sock");
    config.joints.shm_name = Some(format!("/nao_camcal_soak_{}", std::process::id()));
    config.trigger.signal = false;
    config.trigger.gesture = false;
    config.trigger.socket_path = Some(dir.path().join("trigger.sock"));
    config.output.path = dir.path().join("offsets.toml");
    config.calibration.max_views = 1;
    config.calibration.collect_s = 5.0;
    // No torso tilt error: from one head pose it cannot be told from the camera's pitch and
    // would be measured as part of the camera offset.
    let truth = SimTruth {
        body_error_deg: [0.0; 2],
        ..SimTruth::draw(3)
    };
    let script = HeadScript::still_at(0.0, 18.0);
    let world = SimWorld::new(&config, truth, 3).unwrap();
    let robot = SimRobot::start(&config, world, script, 3).unwrap();
    let socket = dir.path().join("trigger.sock");
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let started = Instant::now();
    let (outcomes, rss_after_warm_up) = runtime.block_on(async move {
        let service = tokio::spawn(serve(
            Context::new(config).unwrap(),
            Notifier::disabled(),
            RunLimits {
                calibrations: Some(triggers),
            },
        ));
        let client = tokio::task::spawn_blocking(move || {
            let mut accepted = 0;
            let mut rss = 0;
            let mut unanswered = 0;
            while accepted < triggers {
                assert!(unanswered < 2000, "the daemon stopped answering");
                match send_trigger(&socket) {
                    Ok(reply) if reply == "accepted" => {
                        accepted += 1;
                        if accepted == warm_up {
                            rss = rss_kb();
                        }
                        if accepted % 100 == 0 {
                            println!("  {accepted} triggers: RSS {} kB", rss_kb());
                        }
                    }
                    // Busy with the previous one.
                    Ok(_) => std::thread::sleep(Duration::from_millis(5)),
                    // Not listening yet (or no more).
                    Err(_) => {
                        unanswered += 1;
                        std::thread::sleep(Duration::from_millis(5));
                    }
                }
            }
            rss
        });
        let rss = client.await.unwrap();
        (service.await.unwrap().unwrap(), rss)
    });
    let rss_end = rss_kb();
    robot.stop();
    let elapsed = started.elapsed().as_secs_f64();
    let mut errors = std::collections::BTreeMap::<String, usize>::new();
    let mut worst = 0.0f64;
    for o in &outcomes {
        match o {
            Outcome::Written { calibration, .. } => {
                let e = (calibration.offset.to_isometry().inner.rotation.inverse()
                    * truth.offset.to_isometry().inner.rotation)
                    .angle()
                    .to_degrees();
                worst = worst.max(e);
            }
            Outcome::Failed(why) => *errors.entry(why.clone()).or_default() += 1,
        }
    }
    let growth_kb = rss_end.saturating_sub(rss_after_warm_up);
    println!(
        "soak: {} triggers in {elapsed:.0} s ({:.0} ms each), {} written, {} failed; RSS {} kB after {warm_up}, {} kB at the end: growth {:.2} MB (bar 5 MB); worst rotation error {worst:.3}°",
        outcomes.len(),
        elapsed * 1e3 / outcomes.len() as f64,
        outcomes.len() - errors.values().sum::<usize>(),
        errors.values().sum::<usize>(),
        rss_after_warm_up,
        rss_end,
        growth_kb as f64 / 1024.0
    );
    for (why, n) in &errors {
        println!("  {n}× {why}");
    }
    assert_eq!(outcomes.len(), triggers);
    assert!(errors.is_empty(), "calibrations failed: {errors:?}");
    assert!(growth_kb <= 5 * 1024, "RSS grew by {growth_kb} kB");
    assert!(worst < 0.2, "worst rotation error {worst:.3}°");
}
