//! Joint memory a `joints`, `doctor` or `run` reads: missing, foreign, stale or malformed.

use super::fixtures::config;
use super::harness::{Expect, Row};

pub fn rows() -> Vec<Row> {
    vec![Row::new(
        "a joint memory that does not exist",
        |sb| {
            config(
                sb,
                "[joints]\nshm_name = \"/nao_camcal_bad_input_absent\"\n",
            )
        },
        &["joints", "--config", "config.toml"],
        Expect::Refused {
            code: None,
            needles: &["/nao_camcal_bad_input_absent"],
        },
    )]
}
