//! The LoLA robot over real sockets, with a small client written here from the protocol's
//! types: what it sends, how its head follows, what it logs, whom it serves.

use super::lola::{LolaHandle, LolaRobotOptions, ROBOT_CONFIG};
use super::posture::{Posture, SITTING_HIP_HEIGHT_MM};
use super::robot::{FrameSink, HeadState, SimRobot, SimSettings, SimTruth, SimWorld};
use crate::geometry::{Intrinsics, Offset};
use crate::kinematics::{world_from_camera, CameraName, Placement, DEFAULT_HIP_HEIGHT_MM};
use crate::robot::camera::{CameraConfig, FrameSource, SimFrameSource};
use crate::robot::joints::{JointSample, JointsConfig};
use crate::robot::lola::protocol::{take_message, ActuatorMessage, SensorMessage};
use crate::robot::lola::{HeadCommand, Leds};
use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

/// A robot on sockets in its own folder (dropped with it), with no hidden truth.
struct Bench {
    robot: SimRobot,
    lola: LolaHandle,
    settings: SimSettings,
    world: SimWorld,
    _dir: tempfile::TempDir,
}

fn settings(dir: &std::path::Path) -> SimSettings {
    SimSettings {
        field_preset: "spl2020".into(),
        intrinsics: Intrinsics::nao_v6_upper(160, 120),
        placement: Placement {
            x_mm: -3000.0,
            y_mm: 0.0,
            theta_deg: 0.0,
        },
        camera: CameraConfig {
            width: 160,
            height: 120,
            sim_socket: dir.join("frames.sock"),
            ..CameraConfig::default()
        },
        joints: JointsConfig {
            lola_socket: dir.join("robocup"),
            ..JointsConfig::default()
        },
    }
}

fn bench(options: LolaRobotOptions) -> Bench {
    let dir = tempfile::tempdir().unwrap();
    let settings = settings(dir.path());
    let truth = SimTruth {
        offset: Offset::ZERO,
        placement_error_mm: [0.0; 2],
        body_error_deg: [0.0; 2],
    };
    let world = SimWorld::new(settings.clone(), truth, 5).unwrap();
    let robot = SimRobot::start_lola(
        settings.clone(),
        world.clone(),
        options,
        5,
        &FrameSink::Socket,
    )
    .unwrap();
    let lola = robot.lola().expect("a LoLA robot has a handle");
    Bench {
        robot,
        lola,
        settings,
        world,
        _dir: dir,
    }
}

/// LoLA's client, as small as a test can make it.
struct Client {
    stream: UnixStream,
    input: Vec<u8>,
}

impl Client {
    fn connect(bench: &Bench) -> Self {
        let stream = UnixStream::connect(&bench.settings.joints.lola_socket).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        Self {
            stream,
            input: Vec::new(),
        }
    }

    /// The next sensor message; `None` at the end of the stream (a reset fails the test:
    /// LoLA's robot ends a connection cleanly).
    fn next(&mut self) -> Option<SensorMessage> {
        loop {
            if let Some((message, used)) = take_message::<SensorMessage>(&self.input).unwrap() {
                self.input.drain(..used);
                return Some(message);
            }
            let mut chunk = [0u8; 4096];
            match self.stream.read(&mut chunk) {
                Ok(0) => return None,
                Ok(n) => self.input.extend_from_slice(&chunk[..n]),
                Err(e) => panic!("no sensor message: {e}"),
            }
        }
    }

    fn send(&mut self, message: &ActuatorMessage) {
        self.stream.write_all(&message.to_bytes()).unwrap();
    }

    /// Answers every sensor message with `command` for `seconds`; the messages seen.
    fn hold(
        &mut self,
        command: impl Fn(&SensorMessage) -> ActuatorMessage,
        seconds: f64,
    ) -> Vec<SensorMessage> {
        let until = Instant::now() + Duration::from_secs_f64(seconds);
        let mut seen = Vec::new();
        while Instant::now() < until {
            let message = self.next().expect("the robot is still there");
            self.send(&command(&message));
            seen.push(message);
        }
        seen
    }

    /// Reads until the end of the stream: true if it ends within `seconds`.
    fn ends_within(&mut self, seconds: f64) -> bool {
        let until = Instant::now() + Duration::from_secs_f64(seconds);
        while Instant::now() < until {
            if self.next().is_none() {
                return true;
            }
        }
        false
    }
}

/// The head commanded to (yaw, pitch) in deg at `stiffness`.
fn head(
    yaw_deg: f64,
    pitch_deg: f64,
    stiffness: f32,
) -> impl Fn(&SensorMessage) -> ActuatorMessage {
    move |sensors| {
        HeadCommand {
            head_rad: [yaw_deg.to_radians() as f32, pitch_deg.to_radians() as f32],
            head_stiffness: stiffness,
            leds: Leds::OFF,
        }
        .message(&sensors.position)
    }
}

fn deg(rad: f32) -> f64 {
    f64::from(rad).to_degrees()
}

#[test]
fn sensor_messages_come_whole_at_83_hz_with_the_sitting_body_and_a_v6_config() {
    let b = bench(LolaRobotOptions::default());
    let mut client = Client::connect(&b);
    let started = Instant::now();
    let seen = client.hold(head(0.0, 0.0, 0.0), 1.0);
    let rate = seen.len() as f64 / started.elapsed().as_secs_f64();
    assert!((70.0..=95.0).contains(&rate), "{rate} Hz");
    let m = &seen[seen.len() / 2];
    // The arrays decoded at their lengths (25 positions): check the sitting legs in them.
    assert_eq!(m.position.len(), 25);
    assert!(
        (deg(m.position[10]) - 120.0).abs() < 1e-3,
        "{:?}",
        m.position
    );
    assert!((deg(m.position[14]) + 55.0).abs() < 1e-3);
    assert!(
        m.angles.iter().all(|a| a.abs() < 1e-9),
        "upright: {:?}",
        m.angles
    );
    assert_eq!(m.robot_config, ROBOT_CONFIG.map(String::from));
    assert_eq!(m.head_id(), "P0000074A04S8C700011");
    assert_eq!(m.touch, [0.0; 14]);
    assert_eq!(m.stiffness, [0.0; 25]);
    drop(client);
    assert!(b.lola.wait_until_no_client(Duration::from_secs(1)));
    let log = b.lola.log();
    assert_eq!((log.clients_accepted, log.clients_disconnected), (1, 1));
    assert!(log.sensor_messages_sent >= seen.len() as u64);
    assert!(log.actuator_messages_received >= seen.len() as u64 - 1);
    assert!(log.unanswered_cycles <= 5, "{log:?}");
    assert!(log.body_never_stiffened() && log.head_limp_at_every_disconnect());
    b.robot.stop();
}

#[test]
fn a_commanded_head_pose_is_followed_with_the_lag_and_the_encoders_read_it() {
    let b = bench(LolaRobotOptions::default());
    let mut client = Client::connect(&b);
    client.hold(head(30.0, 15.0, 0.6), 0.1);
    let [yaw, pitch] = b.lola.log().head_true_deg;
    // Part way: at most 120°/s for 0.1 s (plus a cycle or two of scheduling).
    assert!(yaw > 3.0 && yaw < 24.0, "{yaw}");
    assert!(pitch > 1.5 && pitch < 15.0, "{pitch}");
    let seen = client.hold(head(30.0, 15.0, 0.6), 0.9);
    let log = b.lola.log();
    let [yaw, pitch] = log.head_true_deg;
    assert!(
        (yaw - 30.0).abs() < 0.2 && (pitch - 15.0).abs() < 0.2,
        "{yaw} {pitch}"
    );
    assert_eq!(log.head_commanded_deg.map(|d| d.round()), [30.0, 15.0]);
    let last = seen.last().unwrap();
    assert!((deg(last.position[0]) - 30.0).abs() < 0.2 + 0.05);
    assert_eq!(
        (last.stiffness[0], last.stiffness[1], last.stiffness[9]),
        (0.6, 0.6, 0.0)
    );
    assert_eq!(log.last_head_stiffness, Some(0.6));
}

#[test]
fn a_limp_head_stays_and_a_stuck_yaw_and_the_pitch_limit_hold() {
    let b = bench(LolaRobotOptions {
        start_head_deg: [10.0, 5.0],
        stuck_yaw_deg: Some(20.0),
        ..LolaRobotOptions::default()
    });
    let mut client = Client::connect(&b);
    client.hold(head(60.0, -20.0, 0.09), 0.4);
    assert_eq!(b.lola.log().head_true_deg, [10.0, 5.0]);
    client.hold(head(60.0, 50.0, 1.0), 1.0);
    let [yaw, pitch] = b.lola.log().head_true_deg;
    assert!((19.9..=20.0).contains(&yaw), "{yaw}");
    assert!((29.4..=29.5).contains(&pitch), "{pitch}");
    client.hold(head(-150.0, -80.0, 1.0), 1.2);
    let [yaw, pitch] = b.lola.log().head_true_deg;
    assert!((-20.0..-19.9).contains(&yaw), "{yaw}");
    assert!((-38.5..-38.4).contains(&pitch), "{pitch}");
}

#[test]
fn the_log_keeps_a_body_stiffness_and_the_head_stiffness_each_client_left_with() {
    let b = bench(LolaRobotOptions::default());
    let mut client = Client::connect(&b);
    client.hold(head(0.0, 10.0, 0.5), 0.1);
    // A client with a bug: the right knee stiffened. Logged, not refused.
    client.hold(
        |s| {
            let mut m = head(0.0, 10.0, 0.5)(s);
            m.stiffness[15] = 0.4;
            m
        },
        0.1,
    );
    drop(client);
    let mut client = Client::connect(&b);
    client.hold(head(0.0, 10.0, 0.5), 0.1);
    client.hold(head(0.0, 10.0, 0.0), 0.1);
    drop(client);
    assert!(b.lola.wait_until_no_client(Duration::from_secs(1)));
    let log = b.lola.log();
    assert_eq!(log.largest_body_stiffness, Some((15, 0.4)));
    assert!(!log.body_never_stiffened());
    assert_eq!(log.head_stiffness_at_disconnect, vec![0.5, 0.0]);
    assert!(!log.head_limp_at_every_disconnect());
    assert_eq!((log.clients_accepted, log.clients_disconnected), (2, 2));
    assert_eq!(log.last_head_stiffness, Some(0.0));
    assert!(!log.connected);
}

#[test]
fn a_second_client_is_refused_while_one_is_served_and_a_broken_message_drops_one() {
    let b = bench(LolaRobotOptions::default());
    let mut first = Client::connect(&b);
    first.hold(head(0.0, 0.0, 0.0), 0.1);
    let mut second = Client::connect(&b);
    assert!(
        second.ends_within(1.0),
        "the second client is closed at once"
    );
    first.hold(head(0.0, 0.0, 0.0), 0.1);
    // Not an actuator message: the client is dropped.
    first
        .stream
        .write_all(&rmp_serde::to_vec(&42u8).unwrap())
        .unwrap();
    assert!(first.ends_within(1.0));
    let mut third = Client::connect(&b);
    assert!(third.next().is_some(), "served once the first is gone");
    let log = b.lola.log();
    assert_eq!((log.clients_accepted, log.clients_refused), (2, 1));
    assert_eq!(log.broken_messages, 1);
}

#[test]
fn drop_connection_closes_the_client_and_serves_no_one_again() {
    let b = bench(LolaRobotOptions::default());
    let mut client = Client::connect(&b);
    client.hold(head(0.0, 0.0, 0.3), 0.1);
    b.lola.drop_connection();
    assert!(
        client.ends_within(1.0),
        "the client reads the end of the stream"
    );
    std::thread::sleep(Duration::from_millis(50));
    let refused = match UnixStream::connect(&b.settings.joints.lola_socket) {
        Err(_) => true,
        Ok(stream) => {
            let mut late = Client {
                stream,
                input: Vec::new(),
            };
            late.stream
                .set_read_timeout(Some(Duration::from_millis(300)))
                .unwrap();
            late.ends_within(0.5)
        }
    };
    assert!(refused);
    let log = b.lola.log();
    assert_eq!(log.head_stiffness_at_disconnect, vec![0.3]);
    // The scripted drop, for a client mid-way.
    let scripted = bench(LolaRobotOptions {
        drop_after_s: Some(0.3),
        ..LolaRobotOptions::default()
    });
    let mut client = Client::connect(&scripted);
    assert!(client.ends_within(1.5));
}

#[test]
fn a_client_that_stops_reading_is_dropped_and_the_head_keeps_moving() {
    let b = bench(LolaRobotOptions::default());
    let mut client = Client::connect(&b);
    let first = client.next().unwrap();
    client.send(&head(20.0, 0.0, 1.0)(&first));
    let until = Instant::now() + Duration::from_secs(10);
    while b.lola.log().stalled_clients == 0 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(50));
    }
    let log = b.lola.log();
    assert_eq!(log.stalled_clients, 1, "{log:?}");
    assert!(log.sensor_messages_skipped > 0);
    assert!(
        (log.head_true_deg[0] - 20.0).abs() < 0.2,
        "the cycle ran on"
    );
    assert!(log.unanswered_cycles > 10);
}

#[test]
fn the_chest_button_is_held_as_pressed_or_scripted() {
    let b = bench(LolaRobotOptions {
        chest_press_at_s: Some(0.2),
        ..LolaRobotOptions::default()
    });
    let mut client = Client::connect(&b);
    let started = Instant::now();
    let mut pressed = Vec::new();
    while started.elapsed() < Duration::from_secs(2) {
        let m = client.next().unwrap();
        client.send(&head(0.0, 0.0, 0.0)(&m));
        if m.touch[0] == 1.0 {
            pressed.push(started.elapsed().as_secs_f64());
        }
        assert_eq!(&m.touch[1..4], &[0.0; 3], "head buttons never");
    }
    let held = pressed.last().unwrap() - pressed.first().unwrap();
    assert!((held - 1.3).abs() < 0.1, "{held}");
    b.lola.press_chest(Duration::from_millis(300));
    let seen = client.hold(head(0.0, 0.0, 0.0), 0.6);
    let count = seen.iter().filter(|m| m.touch[0] == 1.0).count();
    assert!((20..=30).contains(&count), "{count} of {}", seen.len());
}

/// The daemon's body state from a sensor message (its session's own function).
fn daemon_body(m: &SensorMessage) -> crate::kinematics::BodyState {
    crate::daemon::session::body_state(&JointSample {
        timestamp: Duration::ZERO,
        positions_rad: m.position,
        imu_angles_rad: Some(m.angles),
        touch: m.touch,
        head_id: Some(m.head_id().into()),
        body_id: Some(m.body_id().into()),
    })
}

#[test]
fn sitting_and_standing_the_daemons_kinematics_find_the_true_camera() {
    let b = bench(LolaRobotOptions {
        start_head_deg: [15.0, 12.0],
        ..LolaRobotOptions::default()
    });
    let mut client = Client::connect(&b);
    for (posture, hip_mm) in [
        (Posture::Sitting, SITTING_HIP_HEIGHT_MM),
        (Posture::Standing, DEFAULT_HIP_HEIGHT_MM),
    ] {
        b.lola.set_posture(posture);
        client.hold(head(0.0, 0.0, 0.0), 0.05);
        let m = client.next().unwrap();
        let body = daemon_body(&m);
        assert!(
            (body.hip_height_mm - hip_mm).abs() < 0.01,
            "{posture:?} {body:?}"
        );
        let nominal = world_from_camera(&b.settings.placement, &body, CameraName::Top);
        let [yaw_deg, pitch_deg] = b.lola.log().head_true_deg;
        let head = HeadState {
            yaw_deg,
            pitch_deg,
            head_front: false,
            chest: false,
        };
        let truth = b.world.true_camera(&head, posture);
        let apart = (nominal.inner.translation.vector - truth.inner.translation.vector).norm();
        let angle = (nominal.inner.rotation.inverse() * truth.inner.rotation).angle();
        // Only the encoders' noise (±0.05° on each head joint) between the two.
        assert!(
            apart < 0.5 && angle.to_degrees() < 0.08,
            "{posture:?}: {apart} mm, {angle}"
        );
    }
}

#[test]
fn frames_show_the_heads_true_pose_not_the_commanded_one() {
    let b = bench(LolaRobotOptions {
        start_head_deg: [0.0, 15.0],
        stuck_yaw_deg: Some(20.0),
        ..LolaRobotOptions::default()
    });
    let mut client = Client::connect(&b);
    client.hold(head(60.0, 15.0, 1.0), 1.0);
    let mut frames = SimFrameSource::open(&b.settings.camera).unwrap();
    let frame = frames.next_frame().unwrap();
    let at = |yaw_deg: f64| {
        let head = HeadState {
            yaw_deg,
            pitch_deg: 15.0,
            head_front: false,
            chest: false,
        };
        b.world
            .render(&head, Posture::Sitting, 5 + u64::from(frame.sequence))
    };
    let differ = |other: &image::GrayImage| {
        let sum: f64 = (frame.luma.as_raw().iter().zip(other.as_raw()))
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).abs())
            .sum();
        sum / other.as_raw().len() as f64
    };
    let (true_pose, commanded) = (differ(&at(20.0)), differ(&at(60.0)));
    assert!(
        true_pose < 1.0 && commanded > 5.0,
        "{true_pose} {commanded}"
    );
}
