//! Property tests with generated inputs for every parser nao-camcal trusts with what a user
//! or another process hands it: the scene file, the daemon config, the shared-memory sample
//! decoders, the B-Human cfg reader and the image loader. Stable Rust, so `proptest` rather
//! than `cargo fuzz`: each target mutates good inputs (bytes flipped, cut, spliced, numbers
//! swapped for extremes) as well as drawing raw bytes, and must return (Ok or a clear Err)
//! without panicking, hanging or allocating without bound.
//!
//! The budget: `PROPTEST_CASES` cases per target (CI sets it; 256 by default). A failure
//! prints its minimal input: keep it as a row of the bad-input table (tests/integration/bad_input).

mod bhuman;
mod config;
mod image;
mod mutate;
mod scene;
mod shm;
