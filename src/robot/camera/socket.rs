//! Frames of the simulated robot (`nao-camcal sim`) over a Unix stream socket: the client
//! [`SimFrameSource`] for the daemon and the server loop [`serve_frames`] for the simulator.
//!
//! # Protocol
//!
//! One request and one answer per frame; the server renders only when asked, so the
//! client's pace is the frame rate.
//!
//! 1. Client → server: one byte, [`REQUEST_FRAME`] (`b'F'`).
//! 2. Server → client: a [`HEADER_LEN`]-byte header, integers little-endian:
//!
//!    | bytes | field                                  |
//!    |-------|----------------------------------------|
//!    | 0..4  | magic [`MAGIC`] (`b"NCF1"`)            |
//!    | 4..8  | width, u32 (px)                        |
//!    | 8..12 | height, u32 (px)                       |
//!    | 12..20| timestamp, u64 (ns on CLOCK_MONOTONIC) |
//!    | 20..24| sequence, u32                          |
//!
//!    then `width * height` luma bytes, rows top first. Frames are upright: no flip applies.
//!
//! Any other request byte, or the end of either stream, ends the connection. The server
//! serves one client at a time and accepts the next when it leaves.

use super::config::CameraConfig;
use super::error::CameraError;
use super::{Frame, FrameSource};
use image::GrayImage;
use std::io::{self, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;
use tracing::{debug, info};

/// First four bytes of every frame header.
pub const MAGIC: [u8; 4] = *b"NCF1";
/// Sends the one-byte frame request with `MSG_NOSIGNAL`: a server gone mid-way is an
/// error to report (doctor's FAIL line), not a SIGPIPE that kills a command that restored
/// SIGPIPE's default action for its stdout.
fn send_request(stream: &std::os::unix::net::UnixStream) -> io::Result<()> {
    use std::os::fd::AsRawFd;
    loop {
        // SAFETY: the buffer is one valid byte; the descriptor is the stream's own.
        let sent = unsafe {
            libc::send(
                stream.as_raw_fd(),
                [REQUEST_FRAME].as_ptr().cast(),
                1,
                libc::MSG_NOSIGNAL,
            )
        };
        match sent {
            1 => return Ok(()),
            0 => return Err(io::Error::from(io::ErrorKind::WriteZero)),
            _ => {
                let e = io::Error::last_os_error();
                if e.kind() != io::ErrorKind::Interrupted {
                    return Err(e);
                }
            }
        }
    }
}

/// The request for one frame.
pub const REQUEST_FRAME: u8 = b'F';
/// Bytes in a frame header.
pub const HEADER_LEN: usize = 24;

/// The daemon's end: asks the simulator for frames, reconnecting on the next call after the
/// simulator went away.
pub struct SimFrameSource {
    socket: PathBuf,
    name: String,
    width: u32,
    height: u32,
    stall_timeout: Duration,
    stream: Option<UnixStream>,
}

impl SimFrameSource {
    /// Connects to `config.sim_socket`, expecting frames of the configured size.
    pub fn open(config: &CameraConfig) -> Result<Self, CameraError> {
        Self::connect(
            &config.sim_socket,
            config.width,
            config.height,
            Duration::from_millis(config.stall_timeout_ms),
        )
    }

    /// Connects to `socket`, expecting `width`×`height` frames at most `stall_timeout` apart.
    pub fn connect(
        socket: &Path,
        width: u32,
        height: u32,
        stall_timeout: Duration,
    ) -> Result<Self, CameraError> {
        let mut source = Self {
            socket: socket.to_owned(),
            name: socket.display().to_string(),
            width,
            height,
            stall_timeout,
            stream: None,
        };
        source.connected()?;
        info!(socket = %source.name, "connected to the simulated robot's frames");
        Ok(source)
    }

    fn connected(&mut self) -> Result<&mut UnixStream, CameraError> {
        let stream = match self.stream.take() {
            Some(stream) => stream,
            None => {
                let unavailable = |source| CameraError::SimUnavailable {
                    socket: self.name.clone(),
                    source,
                };
                let stream = UnixStream::connect(&self.socket).map_err(unavailable)?;
                stream
                    .set_read_timeout(Some(self.stall_timeout))
                    .and_then(|()| stream.set_write_timeout(Some(self.stall_timeout)))
                    .map_err(unavailable)?;
                stream
            }
        };
        Ok(self.stream.insert(stream))
    }

    fn exchange(&mut self) -> Result<Frame, CameraError> {
        let (name, width, height) = (self.name.clone(), self.width, self.height);
        let stall_ms = self.stall_timeout.as_millis() as u64;
        let lost = |source: io::Error| match source.kind() {
            io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => CameraError::Stalled {
                device: name.clone(),
                waited_ms: stall_ms,
            },
            _ => CameraError::Disconnected {
                device: name.clone(),
                source,
            },
        };
        let stream = self.connected()?;
        send_request(stream).map_err(lost)?;
        let mut header = [0; HEADER_LEN];
        stream.read_exact(&mut header).map_err(lost)?;
        let header = Header::parse(&header).map_err(|detail| CameraError::SimProtocol {
            socket: name.clone(),
            detail,
        })?;
        if (header.width, header.height) != (width, height) {
            return Err(CameraError::SimSize {
                socket: name,
                width,
                height,
                given_width: header.width,
                given_height: header.height,
            });
        }
        let mut luma = vec![0; width as usize * height as usize];
        stream.read_exact(&mut luma).map_err(lost)?;
        let luma = GrayImage::from_raw(width, height, luma).ok_or(CameraError::SimProtocol {
            socket: name,
            detail: "frame size overflows".into(),
        })?;
        Ok(Frame {
            luma,
            timestamp: Duration::from_nanos(header.timestamp_ns),
            sequence: header.sequence,
        })
    }
}

impl FrameSource for SimFrameSource {
    fn describe(&self) -> String {
        format!(
            "simulated robot at {}: {}x{} luma",
            self.name, self.width, self.height
        )
    }

    /// On any error the connection is dropped (it may be mid-frame); the next call
    /// connects anew.
    fn next_frame(&mut self) -> Result<Frame, CameraError> {
        let frame = self.exchange();
        if frame.is_err() {
            self.stream = None;
        }
        frame
    }
}

/// The fixed part of a frame on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Header {
    width: u32,
    height: u32,
    timestamp_ns: u64,
    sequence: u32,
}

impl Header {
    fn of(frame: &Frame) -> Self {
        Self {
            width: frame.luma.width(),
            height: frame.luma.height(),
            timestamp_ns: u64::try_from(frame.timestamp.as_nanos()).unwrap_or(u64::MAX),
            sequence: frame.sequence,
        }
    }

    fn encode(&self) -> [u8; HEADER_LEN] {
        let mut bytes = [0; HEADER_LEN];
        bytes[0..4].copy_from_slice(&MAGIC);
        bytes[4..8].copy_from_slice(&self.width.to_le_bytes());
        bytes[8..12].copy_from_slice(&self.height.to_le_bytes());
        bytes[12..20].copy_from_slice(&self.timestamp_ns.to_le_bytes());
        bytes[20..24].copy_from_slice(&self.sequence.to_le_bytes());
        bytes
    }

    fn parse(bytes: &[u8; HEADER_LEN]) -> Result<Self, String> {
        if bytes[0..4] != MAGIC {
            return Err(format!(
                "magic {:02x?} instead of {:02x?} (\"NCF1\")",
                &bytes[0..4],
                MAGIC
            ));
        }
        let u32_at = |at: usize| {
            u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
        };
        let mut timestamp = [0; 8];
        timestamp.copy_from_slice(&bytes[12..20]);
        Ok(Self {
            width: u32_at(4),
            height: u32_at(8),
            timestamp_ns: u64::from_le_bytes(timestamp),
            sequence: u32_at(20),
        })
    }
}

/// Serves `render`ed frames to one client after another, forever; returns only when
/// accepting fails. For a server that can be stopped, see [`FrameServer`].
pub fn serve_frames(
    listener: UnixListener,
    mut render: impl FnMut() -> Frame + Send,
) -> io::Result<()> {
    serve(&listener, &mut render, &ServerState::default())
}

/// [`serve_frames`] on its own thread, stopped by [`FrameServer::stop`] or on drop.
pub struct FrameServer {
    state: Arc<ServerState>,
    listener: UnixListener,
    thread: Option<JoinHandle<io::Result<()>>>,
}

impl FrameServer {
    /// Starts serving `render`ed frames on `listener`.
    pub fn spawn(
        listener: UnixListener,
        mut render: impl FnMut() -> Frame + Send + 'static,
    ) -> io::Result<Self> {
        let state = Arc::new(ServerState::default());
        let ours = listener.try_clone()?;
        let theirs = Arc::clone(&state);
        let thread = std::thread::Builder::new()
            .name("frame-server".into())
            .spawn(move || serve(&listener, &mut render, &theirs))?;
        Ok(Self {
            state,
            listener: ours,
            thread: Some(thread),
        })
    }

    /// Ends the current connection, stops accepting and waits for the thread. Returns the
    /// serving loop's error if it had failed earlier.
    pub fn stop(mut self) -> io::Result<()> {
        self.halt()
    }

    fn halt(&mut self) -> io::Result<()> {
        let Some(thread) = self.thread.take() else {
            return Ok(());
        };
        self.state.stop.store(true, Ordering::SeqCst);
        if let Some(client) = lock(&self.state.client).take() {
            // Ignored: the client may have left already.
            let _ = client.shutdown(std::net::Shutdown::Both);
        }
        // Wakes the blocked accept() (Linux answers it with EINVAL); connecting covers the
        // kernels that do not.
        // SAFETY: shutdown(2) on a socket fd we hold open.
        unsafe { libc::shutdown(self.listener.as_raw_fd(), libc::SHUT_RDWR) };
        if let Some(path) = self
            .listener
            .local_addr()
            .ok()
            .and_then(|a| a.as_pathname().map(Path::to_owned))
        {
            let _ = UnixStream::connect(path);
        }
        thread
            .join()
            .unwrap_or_else(|_| Err(io::Error::other("the frame server thread panicked")))
    }
}

impl Drop for FrameServer {
    fn drop(&mut self) {
        if let Err(error) = self.halt() {
            debug!(%error, "frame server ended with an error");
        }
    }
}

/// What a [`FrameServer`] shares with its thread.
#[derive(Default)]
struct ServerState {
    stop: AtomicBool,
    /// A handle on the connection being served, so that stopping can end it.
    client: Mutex<Option<UnixStream>>,
}

fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn serve(
    listener: &UnixListener,
    render: &mut dyn FnMut() -> Frame,
    state: &ServerState,
) -> io::Result<()> {
    loop {
        let accepted = listener.accept();
        if state.stop.load(Ordering::SeqCst) {
            return Ok(());
        }
        let client = match accepted {
            Ok((client, _)) => client,
            Err(error)
                if matches!(error.raw_os_error(), Some(libc::EINTR | libc::ECONNABORTED)) =>
            {
                continue
            }
            Err(error) => return Err(error),
        };
        *lock(&state.client) = Some(client.try_clone()?);
        // Checked after publishing the handle, so a stop in between still ends this client.
        if state.stop.load(Ordering::SeqCst) {
            return Ok(());
        }
        debug!("frame client connected");
        match serve_client(client, render, state) {
            Ok(()) => debug!("frame client left"),
            Err(error) => debug!(%error, "frame client lost"),
        }
        lock(&state.client).take();
    }
}

fn serve_client(
    mut client: UnixStream,
    render: &mut dyn FnMut() -> Frame,
    state: &ServerState,
) -> io::Result<()> {
    let mut request = [0; 1];
    while !state.stop.load(Ordering::SeqCst) {
        match client.read(&mut request) {
            Ok(0) => return Ok(()),
            Ok(_) => {}
            Err(error) if error.kind() == io::ErrorKind::Interrupted => continue,
            Err(error) => return Err(error),
        }
        if request[0] != REQUEST_FRAME {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "request byte {:#04x} instead of {REQUEST_FRAME:#04x}",
                    request[0]
                ),
            ));
        }
        let frame = render();
        client.write_all(&Header::of(&frame).encode())?;
        client.write_all(frame.luma.as_raw())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_round_trips_little_endian() {
        let header = Header {
            width: 640,
            height: 480,
            timestamp_ns: 0x0102_0304_0506_0708,
            sequence: 7,
        };
        let bytes = header.encode();
        assert_eq!(&bytes[..8], b"NCF1\x80\x02\x00\x00");
        assert_eq!(&bytes[12..20], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(Header::parse(&bytes), Ok(header));
    }

    #[test]
    fn wrong_magic_is_named() {
        let mut bytes = [0; HEADER_LEN];
        bytes[..4].copy_from_slice(b"JPEG");
        assert!(Header::parse(&bytes).unwrap_err().contains("instead of"));
    }
}
