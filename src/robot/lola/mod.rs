//! nao-camcal as LoLA's client (`[joints] source = "lola"`), for a robot whose team framework
//! is stopped: LoLA (docs/nao-facts.md#lola) serves one client, which must answer each
//! 83 Hz sensor message with an actuator message.
//!
//! - `protocol.rs`: the two MessagePack messages, and the one way to build a command, which
//!   can stiffen the head and nothing else.
//! - `connection.rs`: the socket: one whole sensor message in, one command out.
//! - `motion.rs`: the head's drive, cycle by cycle (stiffness ramps, bounded speed).
//! - `client.rs`: the thread that answers every cycle, the watchdog, the release on close;
//!   the joint samples as a `JointSource`, the head as a `HeadControl`.

mod client;
mod connection;
mod motion;
pub mod protocol;

pub use client::{sample_of, HeadControl, HeadStatus, LolaClient, LolaJoints, CYCLE};
pub use motion::{Goal, HeadDrive};
pub use protocol::{
    take_message, ActuatorMessage, BadMessage, HeadCommand, Leds, Rgb, SensorMessage,
};

pub use crate::robot::joints::DEFAULT_LOLA_SOCKET as DEFAULT_SOCKET;
