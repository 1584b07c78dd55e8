//! The binary's command line: clap's argument types for every subcommand, each turned into
//! the plain options the library's command functions take. Only `src/main.rs` declares this
//! tree, so the library has no clap in its types.

pub mod calibrate;
pub mod daemon;
pub mod render;
