//! Where offsets go: `--out`, `[output] path`, the backup and the history.

use super::fixtures::sample_scene;
use super::harness::{Expect, Row};

pub fn rows() -> Vec<Row> {
    vec![Row::new(
        "an --out in a folder that does not exist",
        sample_scene,
        &["calibrate", "scene.toml", "--out", "nope/offsets.toml"],
        Expect::Refused {
            code: None,
            needles: &["nope", "does not exist"],
        },
    )
    .after(|sb| match sb.path("nope").exists() {
        false => Ok(()),
        true => Err("the missing folder was created".into()),
    })]
}
