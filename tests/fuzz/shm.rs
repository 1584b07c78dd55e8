//! Fuzz target: see main.rs.
