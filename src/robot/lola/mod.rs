//! nao-camcal as LoLA's client (`[joints] source = "lola"`), for a robot whose team framework
//! is stopped: LoLA (docs/nao-facts.md#lola) serves one client, which must answer each
//! 83 Hz sensor message with an actuator message.
//!
//! - `protocol.rs`: the two MessagePack messages, and the one way to build a command, which
//!   can stiffen the head and nothing else.

pub mod protocol;

pub use protocol::{
    take_message, ActuatorMessage, BadMessage, HeadCommand, Leds, Rgb, SensorMessage,
};

pub use crate::robot::joints::DEFAULT_LOLA_SOCKET as DEFAULT_SOCKET;
