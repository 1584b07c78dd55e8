//! Scenes, images and configs a user hands to `calibrate`, `lines`, `doctor` and `run`.

use super::fixtures::{good_offsets_kept, sample_scene, sample_scene_with, GOOD_OFFSETS};
use super::harness::{Expect, Row};

pub fn rows() -> Vec<Row> {
    vec![
        // The control: the table's own fixtures, unspoiled, calibrate and write.
        Row::new(
            "the bundled sample, unspoiled",
            |sb| {
                sample_scene(sb);
                sb.write("offsets.toml", GOOD_OFFSETS);
            },
            &["calibrate", "scene.toml", "--out", "offsets.toml"],
            Expect::Succeeds,
        )
        .not_ours(&["frame.png", "scene.toml"])
        .after(|sb| match good_offsets_kept(sb) {
            Ok(()) => Err("the control row wrote no new offsets".into()),
            Err(_) => Ok(()),
        }),
        Row::new(
            "a scene whose image is missing",
            |sb| {
                sample_scene(sb);
                std::fs::remove_file(sb.path("frame.png")).unwrap();
                sb.write("offsets.toml", GOOD_OFFSETS);
            },
            &["calibrate", "scene.toml", "--out", "offsets.toml"],
            Expect::Refused {
                code: None,
                needles: &["frame.png"],
            },
        )
        .after(good_offsets_kept),
        Row::new(
            "a scene with a negative focal length",
            |sb| sample_scene_with(sb, "fx = 618.251944071889", "fx = -618.0"),
            &["calibrate", "scene.toml"],
            Expect::Refused {
                code: None,
                needles: &["fx"],
            },
        ),
    ]
}
