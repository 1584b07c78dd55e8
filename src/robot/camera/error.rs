//! What can go wrong getting frames: one error per cause, each naming the device (or the
//! simulator's socket) and the fix, on one line. [`CameraError::is_transient`] tells the
//! reopening wrapper which causes may clear up by themselves.

use std::io;

/// Why no frame came.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A `[camera]` value that cannot work.
    #[error("[camera] {key} = {value}: expected {expected}")]
    Config {
        /// The key, like `width`.
        key: &'static str,
        /// The value as configured.
        value: String,
        /// What would be valid.
        expected: &'static str,
    },
    /// The device node does not exist.
    #[error(
        "camera {device} not found: is the NAO camera driver loaded (ls /dev/video*)? \
         set [camera] device in the config"
    )]
    NotFound {
        /// The device node.
        device: String,
    },
    /// The device node exists but this user may not open it.
    #[error(
        "no permission to open camera {device}: add the user to the video group \
         (usermod -aG video $USER) or fix the udev rule of the node"
    )]
    PermissionDenied {
        /// The device node.
        device: String,
    },
    /// The path is not a V4L2 device at all (a regular file, /dev/null, ...).
    #[error(
        "{device} is not a V4L2 device: set [camera] device to the camera's node (/dev/video-top)"
    )]
    NotV4l2 {
        /// The path.
        device: String,
    },
    /// Another process streams from the device.
    #[error(
        "camera {device} is busy: another program (the team framework?) streams from it; \
         stop it or calibrate through its frames"
    )]
    Busy {
        /// The device node.
        device: String,
    },
    /// A V4L2 node that cannot capture single-planar video by streaming I/O.
    #[error(
        "{device} ({card}, driver {driver}) is not a streaming video capture device: \
         set [camera] device to the capture node, not a -metadata or output node"
    )]
    NotCapture {
        /// The device node.
        device: String,
        /// The driver's card name.
        card: String,
        /// The driver's name.
        driver: String,
    },
    /// The device has no YUYV (YUV 4:2:2) format.
    #[error(
        "camera {device} offers no YUYV format (it offers {offered}): use a camera that gives YUYV"
    )]
    NoYuyv {
        /// The device node.
        device: String,
        /// The formats it does offer, comma separated.
        offered: String,
    },
    /// The driver changed the configured frame size.
    #[error(
        "camera {device} does not give {width}x{height} in YUYV (the nearest it gives is \
         {given_width}x{given_height}{offered}): set [camera] width and height to a size it offers"
    )]
    SizeNotOffered {
        /// The device node.
        device: String,
        /// Configured width (px).
        width: u32,
        /// Configured height (px).
        height: u32,
        /// Width the driver chose (px).
        given_width: u32,
        /// Height the driver chose (px).
        given_height: u32,
        /// `"; it offers 640x480, 1280x960"` when the driver lists discrete sizes, else empty.
        offered: String,
    },
    /// `flip = "driver"` on a device without the standard flip controls.
    #[error(
        "camera {device} has no {missing} control: set [camera] flip = \"software\" \
         (the NAO's flip is a UVC extension-unit control, not a standard one)"
    )]
    FlipUnsupported {
        /// The device node.
        device: String,
        /// `"horizontal flip"` or `"vertical flip"`.
        missing: &'static str,
    },
    /// A configured control the device does not have.
    #[error("camera {device} has no control {name}: [camera.controls] may set {available}")]
    UnknownControl {
        /// The device node.
        device: String,
        /// The configured name.
        name: String,
        /// The device's controls by their normalised names, comma separated.
        available: String,
    },
    /// A configured control value outside the driver's range.
    #[error("camera {device} control {name} = {value}: expected {minimum}..={maximum}")]
    ControlOutOfRange {
        /// The device node.
        device: String,
        /// The configured name.
        name: String,
        /// The configured value.
        value: i64,
        /// The driver's minimum.
        minimum: i64,
        /// The driver's maximum.
        maximum: i64,
    },
    /// The driver refused to set a control (read-only, inactive, a kind we cannot set).
    #[error("camera {device} refused control {name} = {value} ({reason}): remove it from [camera.controls]")]
    ControlRejected {
        /// The device node.
        device: String,
        /// The configured name.
        name: String,
        /// The configured value.
        value: i64,
        /// The driver's or our reason.
        reason: String,
    },
    /// No frame within the stall timeout.
    #[error(
        "camera {device} stalled: no frame for {waited_ms} ms (check dmesg; raise \
         [camera] stall_timeout_ms if the frame rate is that low)"
    )]
    Stalled {
        /// The device node or socket.
        device: String,
        /// How long was waited (ms).
        waited_ms: u64,
    },
    /// The device went away while open (unplugged, USB reset, driver reload).
    #[error("camera {device} went away ({source}): it is reopened when it comes back")]
    Disconnected {
        /// The device node or socket.
        device: String,
        /// The operating system's reason.
        source: io::Error,
    },
    /// Another V4L2 call failed.
    #[error("camera {device}: {action} failed: {source}")]
    Io {
        /// The device node.
        device: String,
        /// What was being done, like `starting the stream`.
        action: &'static str,
        /// The operating system's reason.
        source: io::Error,
    },
    /// The simulated robot's socket cannot be connected to.
    #[error("no simulated robot at {socket} ({source}): start `nao-camcal sim` or set [camera] sim_socket")]
    SimUnavailable {
        /// The socket path.
        socket: String,
        /// The operating system's reason.
        source: io::Error,
    },
    /// The simulated robot sent something that is not a frame of the protocol.
    #[error("simulated robot at {socket} sent a bad frame: {detail}")]
    SimProtocol {
        /// The socket path.
        socket: String,
        /// What was wrong.
        detail: String,
    },
    /// The simulated robot renders another size than configured.
    #[error(
        "simulated robot at {socket} renders {given_width}x{given_height}, [camera] asks \
         {width}x{height}: make the two agree"
    )]
    SimSize {
        /// The socket path.
        socket: String,
        /// Configured width (px).
        width: u32,
        /// Configured height (px).
        height: u32,
        /// Width sent (px).
        given_width: u32,
        /// Height sent (px).
        given_height: u32,
    },
    /// The reopening wrapper's deadline passed without a frame.
    #[error("no frame from camera {device} within {waited_ms} ms{}", last_cause(.last))]
    NoFrameBefore {
        /// The device node or socket.
        device: String,
        /// How long was waited (ms).
        waited_ms: u64,
        /// The last reason a frame did not come, if any.
        last: Option<Box<CameraError>>,
    },
}

fn last_cause(last: &Option<Box<CameraError>>) -> String {
    match last {
        Some(error) => format!(": {error}"),
        None => String::new(),
    }
}

impl CameraError {
    /// Whether waiting and reopening may cure it: a missing, vanished, stalled or not yet
    /// permitted device, or a simulator that is not running. Configuration mismatches
    /// (format, size, controls) stay until the config changes.
    pub fn is_transient(&self) -> bool {
        match self {
            Self::NotFound { .. }
            | Self::PermissionDenied { .. }
            | Self::Busy { .. }
            | Self::Stalled { .. }
            | Self::Disconnected { .. }
            | Self::Io { .. }
            | Self::SimUnavailable { .. }
            | Self::SimProtocol { .. }
            | Self::NoFrameBefore { .. } => true,
            Self::Config { .. }
            | Self::NotV4l2 { .. }
            | Self::NotCapture { .. }
            | Self::NoYuyv { .. }
            | Self::SizeNotOffered { .. }
            | Self::FlipUnsupported { .. }
            | Self::UnknownControl { .. }
            | Self::ControlOutOfRange { .. }
            | Self::ControlRejected { .. }
            | Self::SimSize { .. } => false,
        }
    }
}

/// Whether an I/O error means the device itself is gone (as opposed to a call misused).
pub(crate) fn is_gone(error: &io::Error) -> bool {
    matches!(
        error.raw_os_error(),
        Some(libc::ENODEV | libc::EIO | libc::ENXIO | libc::ESHUTDOWN)
    )
}
