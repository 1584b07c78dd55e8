//! Shared by the service tests (`daemon.rs` here, `vivid.rs` inside its VM): run the service
//! for one calibration and trigger it through its socket, as `nao-camcal trigger` does.

use nao_camcal::daemon::config::DaemonConfig;
use nao_camcal::daemon::notify::Notifier;
use nao_camcal::daemon::service::{serve, Context, Outcome, RunLimits};
use nao_camcal::daemon::trigger::send_trigger;
use std::path::PathBuf;
use std::time::Duration;

/// The runtime the service runs on in production: two workers.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// Serves one calibration, triggered through `socket` once it exists and `warm_up` has
/// passed (the joint thread needs a moment to see the memory); fails when the service takes
/// longer than `limit`.
pub fn trigger_and_serve(
    config: DaemonConfig,
    socket: PathBuf,
    warm_up: Duration,
    limit: Duration,
) -> Vec<Outcome> {
    let context = Context::new(config).unwrap();
    runtime().block_on(async move {
        let service = tokio::spawn(serve(
            context,
            Notifier::disabled(),
            RunLimits {
                calibrations: Some(1),
            },
        ));
        let reply = tokio::task::spawn_blocking(move || {
            for _ in 0..100 {
                if socket.exists() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            std::thread::sleep(warm_up);
            send_trigger(&socket)
        })
        .await
        .unwrap();
        assert_eq!(reply.as_deref().ok(), Some("accepted"), "{reply:?}");
        tokio::time::timeout(limit, service)
            .await
            .unwrap_or_else(|_| panic!("the calibration did not finish within {limit:?}"))
            .unwrap()
            .unwrap()
    })
}
