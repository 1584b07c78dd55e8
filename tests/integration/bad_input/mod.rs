//! The bad-input table: every input a hostile or careless user has been seen to give (issue
//! 22 and every finding since), each run through the real binary in a sandbox folder.
//!
//! Every row must end the way the README promises, whatever its input:
//! - no panic (exit code 101 or "panicked" on stderr), no hang past [`HANG_LIMIT`];
//! - a refusal is exactly one stderr line, `error: …`, under [`MAX_LINE`] characters, that
//!   contains the row's needles (what names the thing and the fix);
//! - no file the row marks as not ours is replaced, truncated or changed in mode, and a
//!   row's `after` check (a good calibration kept, a node left a node) holds.
//!
//! Add a row for every new finding, in the module of the part it exercises. Faults that need
//! a running daemon, a signal or a kill at a chosen moment have their own tests beside the
//! part (daemon_signals.rs, store.rs); their findings are listed in [`elsewhere`].

mod fixtures;
mod harness;
mod inputs;
mod joints;
mod output;

use harness::{run_row, Row};

/// Runs every row; fails with every failing row's account at once.
fn check(rows: Vec<Row>) {
    let failures: Vec<String> = rows.iter().filter_map(|row| run_row(row).err()).collect();
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn every_input_row_is_refused_cleanly() {
    check(inputs::rows());
}

#[test]
fn every_output_row_is_refused_cleanly() {
    check(output::rows());
}

#[test]
fn every_joint_memory_row_is_refused_cleanly() {
    check(joints::rows());
}
