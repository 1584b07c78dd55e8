//! The frame source: YUYV to luma, control names, the errors of devices that are not
//! cameras, and the simulated robot's frame socket end to end (including the server going
//! away and coming back). Real V4L2 streaming against a kernel driver is tests/vivid.rs
//! (vivid in a VM), not here.

use image::GrayImage;
use nao_camcal::robot::camera::{
    control_key, luma_from_yuyv, monotonic_now, open, Backoff, CameraError, Frame, FrameServer,
    FrameSource, ReopeningSource, SimFrameSource, HEADER_LEN, MAGIC, REQUEST_FRAME,
};
use nao_camcal::robot::camera::{CameraConfig, FrameSourceKind};
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::time::{Duration, Instant};

/// A 4×2 YUYV image, packed: Y values 1 2 3 4 / 5 6 7 8, chroma 100 + k.
const YUYV_4X2: [u8; 16] = [
    1, 100, 2, 101, 3, 102, 4, 103, //
    5, 104, 6, 105, 7, 106, 8, 107,
];

#[test]
fn luma_is_every_second_byte() {
    let luma = luma_from_yuyv(&YUYV_4X2, 4, 2, 8, false).unwrap();
    assert_eq!((luma.width(), luma.height()), (4, 2));
    assert_eq!(luma.as_raw(), &[1, 2, 3, 4, 5, 6, 7, 8]);
}

#[test]
fn software_flip_turns_by_180_degrees() {
    let luma = luma_from_yuyv(&YUYV_4X2, 4, 2, 8, true).unwrap();
    assert_eq!(luma.as_raw(), &[8, 7, 6, 5, 4, 3, 2, 1]);
    // A 180° turn maps (x, y) to (w-1-x, h-1-y).
    let upright = luma_from_yuyv(&YUYV_4X2, 4, 2, 8, false).unwrap();
    assert_eq!(luma.get_pixel(0, 0), upright.get_pixel(3, 1));
    assert_eq!(luma.get_pixel(1, 1), upright.get_pixel(2, 0));
}

#[test]
fn packed_stride_zero_means_two_bytes_per_pixel() {
    let luma = luma_from_yuyv(&YUYV_4X2, 2, 4, 0, false).unwrap();
    assert_eq!(luma.as_raw(), &[1, 2, 3, 4, 5, 6, 7, 8]);
}

#[test]
fn short_yuyv_buffer_is_an_error() {
    let error = luma_from_yuyv(&YUYV_4X2[..15], 4, 2, 8, false).unwrap_err();
    assert_eq!((error.got, error.need), (15, 16));
}

#[test]
fn control_names_are_normalised() {
    assert_eq!(
        control_key("White Balance, Automatic"),
        "white_balance_automatic"
    );
    assert_eq!(
        control_key("Exposure Time, Absolute"),
        "exposure_time_absolute"
    );
    assert_eq!(control_key("Auto Exposure"), "auto_exposure");
    assert_eq!(control_key("Gain"), "gain");
    assert_eq!(control_key(" Red Balance (x1000) "), "red_balance_x1000");
    assert_eq!(control_key("auto_exposure"), "auto_exposure");
    assert_eq!(control_key("Power-Line  Frequency"), "power_line_frequency");
}

fn v4l2_config(device: &Path) -> CameraConfig {
    CameraConfig {
        device: device.to_owned(),
        ..CameraConfig::default()
    }
}

fn open_error(config: &CameraConfig) -> CameraError {
    match open(config) {
        Ok(source) => panic!("{} opened as a camera", source.describe()),
        Err(error) => error,
    }
}

#[test]
fn missing_device_names_the_node_and_the_fix() {
    let error = open_error(&v4l2_config(Path::new("/dev/video-top")));
    assert!(matches!(error, CameraError::NotFound { .. }), "{error:?}");
    assert_eq!(
        error.to_string(),
        "camera /dev/video-top not found: is the NAO camera driver loaded (ls /dev/video*)? \
         set [camera] device in the config"
    );
    assert!(error.is_transient());
}

#[test]
fn regular_file_is_not_a_v4l2_device() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("video0");
    std::fs::write(&file, b"not a camera").unwrap();
    let error = open_error(&v4l2_config(&file));
    assert!(matches!(error, CameraError::NotV4l2 { .. }), "{error:?}");
    let message = error.to_string();
    assert!(
        message.starts_with(&format!("{} is not a V4L2 device", file.display())),
        "{message}"
    );
    assert!(message.contains("set [camera] device"), "{message}");
    assert!(!error.is_transient());
}

#[test]
fn dev_null_and_a_directory_are_not_v4l2_devices() {
    for path in ["/dev/null", "/tmp"] {
        let error = open_error(&v4l2_config(Path::new(path)));
        assert!(
            matches!(error, CameraError::NotV4l2 { .. }),
            "{path}: {error:?}"
        );
        assert!(error
            .to_string()
            .starts_with(&format!("{path} is not a V4L2 device")));
    }
}

#[test]
fn reopening_a_missing_camera_gives_up_at_the_deadline_with_the_reason() {
    let mut source =
        ReopeningSource::new(&v4l2_config(Path::new("/dev/video-nao-camcal-none"))).with_backoff(
            Backoff::new(Duration::from_millis(1), Duration::from_millis(2)),
        );
    let error = source
        .next_frame_until(Instant::now() + Duration::from_millis(30))
        .unwrap_err();
    assert!(
        matches!(error, CameraError::NoFrameBefore { .. }),
        "{error:?}"
    );
    let message = error.to_string();
    assert!(
        message.starts_with("no frame from camera /dev/video-nao-camcal-none within "),
        "{message}"
    );
    assert!(
        message.contains("not found: is the NAO camera driver loaded"),
        "{message}"
    );
    assert!(!source.is_open());
}

const W: u32 = 8;
const H: u32 = 6;

/// Frames whose pixels are `base + x + W * y` and whose sequence counts from 1.
fn renderer(base: u8) -> impl FnMut() -> Frame + Send + 'static {
    let mut sequence = 0;
    move || {
        sequence += 1;
        Frame {
            luma: GrayImage::from_fn(W, H, |x, y| image::Luma([base + (x + W * y) as u8])),
            timestamp: monotonic_now(),
            sequence,
        }
    }
}

fn sim_config(socket: &Path) -> CameraConfig {
    CameraConfig {
        source: FrameSourceKind::Sim,
        sim_socket: socket.to_owned(),
        width: W,
        height: H,
        ..CameraConfig::default()
    }
}

#[test]
fn sim_frames_arrive_with_size_bytes_and_rising_timestamps() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("frames.sock");
    let server = FrameServer::spawn(UnixListener::bind(&socket).unwrap(), renderer(10)).unwrap();
    let mut source = open(&sim_config(&socket)).unwrap();
    assert!(
        source.describe().contains("frames.sock"),
        "{}",
        source.describe()
    );
    let frames: Vec<Frame> = (0..3).map(|_| source.next_frame().unwrap()).collect();
    for (k, frame) in frames.iter().enumerate() {
        assert_eq!((frame.luma.width(), frame.luma.height()), (W, H));
        assert_eq!(
            frame.luma.as_raw(),
            &(10..10 + (W * H) as u8).collect::<Vec<u8>>()
        );
        assert_eq!(frame.sequence, k as u32 + 1);
    }
    assert!(frames.windows(2).all(|p| p[1].timestamp > p[0].timestamp));
    assert!(frames[2].timestamp <= monotonic_now());
    server.stop().unwrap();
}

#[test]
fn sim_header_on_the_wire() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("frames.sock");
    let server = FrameServer::spawn(UnixListener::bind(&socket).unwrap(), renderer(0)).unwrap();
    let mut client = UnixStream::connect(&socket).unwrap();
    client.write_all(&[REQUEST_FRAME]).unwrap();
    let mut header = [0; HEADER_LEN];
    client.read_exact(&mut header).unwrap();
    assert_eq!(header[..4], MAGIC);
    assert_eq!(header[4..12], [8, 0, 0, 0, 6, 0, 0, 0]);
    assert_eq!(header[20..24], [1, 0, 0, 0]);
    let mut luma = vec![0; (W * H) as usize];
    client.read_exact(&mut luma).unwrap();
    assert_eq!(luma[(W * H - 1) as usize], (W * H - 1) as u8);
    drop(client);
    server.stop().unwrap();
}

#[test]
fn sim_of_another_size_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("frames.sock");
    let server = FrameServer::spawn(UnixListener::bind(&socket).unwrap(), renderer(0)).unwrap();
    let config = CameraConfig {
        width: 640,
        height: 480,
        ..sim_config(&socket)
    };
    let error = open(&config).unwrap().next_frame().unwrap_err();
    assert!(matches!(error, CameraError::SimSize { .. }), "{error:?}");
    assert!(
        error
            .to_string()
            .contains("renders 8x6, [camera] asks 640x480"),
        "{error}"
    );
    assert!(!error.is_transient());
    server.stop().unwrap();
}

#[test]
fn missing_sim_names_the_socket() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("frames.sock");
    let error = open_error(&sim_config(&socket));
    assert!(
        matches!(error, CameraError::SimUnavailable { .. }),
        "{error:?}"
    );
    let message = error.to_string();
    assert!(
        message.starts_with(&format!("no simulated robot at {}", socket.display())),
        "{message}"
    );
    assert!(message.contains("start `nao-camcal sim`"), "{message}");
}

#[test]
fn plain_sim_client_reconnects_on_the_next_call() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("frames.sock");
    let first = FrameServer::spawn(UnixListener::bind(&socket).unwrap(), renderer(0)).unwrap();
    let mut source = SimFrameSource::open(&sim_config(&socket)).unwrap();
    let before = source.next_frame().unwrap();
    assert_eq!(before.luma.as_raw()[0], 0);

    first.stop().unwrap();
    std::fs::remove_file(&socket).unwrap();
    let error = source.next_frame().unwrap_err();
    assert!(
        matches!(error, CameraError::Disconnected { .. }),
        "{error:?}"
    );
    let error = source.next_frame().unwrap_err();
    assert!(
        matches!(error, CameraError::SimUnavailable { .. }),
        "{error:?}"
    );

    let second = FrameServer::spawn(UnixListener::bind(&socket).unwrap(), renderer(100)).unwrap();
    let after = source.next_frame().unwrap();
    assert_eq!(after.luma.as_raw()[0], 100);
    assert!(after.timestamp > before.timestamp);
    second.stop().unwrap();
}

#[test]
fn reopening_sim_client_waits_for_the_server_to_come_back() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("frames.sock");
    let first = FrameServer::spawn(UnixListener::bind(&socket).unwrap(), renderer(0)).unwrap();
    let mut source = ReopeningSource::new(&sim_config(&socket)).with_backoff(Backoff::new(
        Duration::from_millis(1),
        Duration::from_millis(5),
    ));
    let before = source.next_frame_until(far()).unwrap();
    assert_eq!(before.luma.as_raw()[0], 0);
    assert!(source.is_open());

    first.stop().unwrap();
    std::fs::remove_file(&socket).unwrap();
    let error = source
        .next_frame_until(Instant::now() + Duration::from_millis(30))
        .unwrap_err();
    let CameraError::NoFrameBefore {
        last: Some(last), ..
    } = &error
    else {
        panic!("expected a deadline with a reason, got {error:?}");
    };
    assert!(
        matches!(**last, CameraError::SimUnavailable { .. }),
        "{last:?}"
    );
    assert!(!source.is_open());

    // The server comes back while the client waits.
    let restart = {
        let socket = socket.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            FrameServer::spawn(UnixListener::bind(&socket).unwrap(), renderer(100)).unwrap()
        })
    };
    let after = source.next_frame_until(far()).unwrap();
    assert_eq!(after.luma.as_raw()[0], 100);
    assert_eq!(after.sequence, 1);
    assert!(after.timestamp > before.timestamp);
    restart.join().unwrap().stop().unwrap();
}

fn far() -> Instant {
    Instant::now() + Duration::from_secs(30)
}
