//! Scenes, images and configs a user hands to `calibrate`, `lines`, `doctor` and `run`.

use super::fixtures::{config, good_offsets_kept, sample_scene, sample_scene_with, GOOD_OFFSETS};
use super::harness::{Expect, Row, Sandbox};
use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;

/// A FIFO at `name` in the sandbox: whoever opens it for reading waits for a writer.
fn fifo(sb: &Sandbox, name: &str) {
    let c = CString::new(sb.path(name).as_os_str().as_bytes()).unwrap();
    // SAFETY: c is a valid NUL-terminated path.
    assert_eq!(
        unsafe { libc::mkfifo(c.as_ptr(), 0o600) },
        0,
        "mkfifo {name}"
    );
}

/// The sample scene reading its frame from `image` instead (made by the caller).
fn scene_reading(sb: &Sandbox, image: &str) {
    sample_scene_with(sb, "image = \"frame.png\"", &format!("image = \"{image}\""));
}

/// The sample frame as a PNG whose header declares `width` × `height` px (the pixel data
/// stays 640 × 480: only a decoder that trusts the header before checking it pays).
fn png_declaring(sb: &Sandbox, name: &str, width: u32, height: u32) {
    let mut png = std::fs::read(sb.path("frame.png")).unwrap();
    // Signature (8), IHDR length (4) and type (4), then width and height, big-endian.
    png[16..20].copy_from_slice(&width.to_be_bytes());
    png[20..24].copy_from_slice(&height.to_be_bytes());
    let crc = crc32(&png[12..29]);
    png[29..33].copy_from_slice(&crc.to_be_bytes());
    sb.write(name, png);
}

/// CRC-32 (ISO-HDLC), as PNG chunks carry it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// The sample frame as a JPEG, cut to its first half.
fn truncated_jpeg(sb: &Sandbox, name: &str) {
    let frame = image::open(sb.path("frame.png")).unwrap().to_rgb8();
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 92)
        .encode_image(&frame)
        .unwrap();
    assert!(jpeg.ends_with(&[0xFF, 0xD9]));
    jpeg.truncate(jpeg.len() / 2);
    sb.write(name, jpeg);
}

/// `calibrate scene.toml --out offsets.toml`, the good offsets in place.
const CALIBRATE: &[&str] = &["calibrate", "scene.toml", "--out", "offsets.toml"];

/// A refusal with these needles in its line.
fn refused(needles: &'static [&'static str]) -> Expect {
    Expect::Refused {
        code: None,
        needles,
    }
}

/// A calibrate row: the sample scene spoiled by `spoil`, the good offsets kept.
fn calibrate_row(
    name: &'static str,
    spoil: impl Fn(&Sandbox) + 'static,
    needles: &'static [&'static str],
) -> Row {
    Row::new(
        name,
        move |sb| {
            spoil(sb);
            sb.write("offsets.toml", GOOD_OFFSETS);
        },
        CALIBRATE,
        refused(needles),
    )
    .after(good_offsets_kept)
}

/// A config row: `args` with a config made of `extra`, refused naming `needles`.
fn config_row(
    name: &'static str,
    extra: &'static str,
    args: &[&str],
    needles: &'static [&'static str],
) -> Row {
    Row::new(name, move |sb| config(sb, extra), args, refused(needles))
}

/// A config row for `run --config config.toml`: refused at the start, before any work.
fn run_row(name: &'static str, extra: &'static str, needles: &'static [&'static str]) -> Row {
    config_row(name, extra, &["run", "--config", "config.toml"], needles)
}

pub fn rows() -> Vec<Row> {
    let mut rows = vec![
        // The control: the table's own fixtures, unspoiled, calibrate and write.
        Row::new(
            "the bundled sample, unspoiled",
            |sb| {
                sample_scene(sb);
                sb.write("offsets.toml", GOOD_OFFSETS);
            },
            CALIBRATE,
            Expect::Succeeds,
        )
        .not_ours(&["frame.png", "scene.toml"])
        .after(|sb| match good_offsets_kept(sb) {
            Ok(()) => Err("the control row wrote no new offsets".into()),
            Err(_) => Ok(()),
        }),
        calibrate_row(
            "a scene whose image is missing",
            |sb| {
                sample_scene(sb);
                std::fs::remove_file(sb.path("frame.png")).unwrap();
            },
            &["frame.png", "not found"],
        ),
        calibrate_row(
            "a scene with a negative focal length",
            |sb| sample_scene_with(sb, "fx = 618.251944071889", "fx = -618.0"),
            &["[camera] fx", "focal length"],
        ),
        // Issue 22 item 4: a FIFO blocked open(2) forever; /dev/zero was read until memory
        // ran out.
        calibrate_row(
            "an image that is a FIFO",
            |sb| {
                scene_reading(sb, "pipe.png");
                fifo(sb, "pipe.png");
            },
            &["pipe.png", "FIFO", "not a regular file"],
        ),
        calibrate_row(
            "an image that is a link to /dev/zero",
            |sb| {
                scene_reading(sb, "zero.png");
                std::os::unix::fs::symlink("/dev/zero", sb.path("zero.png")).unwrap();
            },
            &["zero.png", "character device"],
        ),
        calibrate_row(
            "a scene file that is a FIFO",
            |sb| {
                sample_scene(sb);
                std::fs::remove_file(sb.path("scene.toml")).unwrap();
                fifo(sb, "scene.toml");
            },
            &["scene.toml", "FIFO"],
        ),
        calibrate_row(
            "a scene file of 5 MB",
            |sb| {
                sample_scene(sb);
                let text = std::fs::read_to_string(sb.path("scene.toml")).unwrap();
                sb.write("scene.toml", text + &"# padding\n".repeat(500_000));
            },
            &["scene.toml", "5000462 bytes", "1048576"],
        ),
        Row::new(
            "lines on a FIFO",
            |sb| fifo(sb, "pipe.png"),
            &["lines", "pipe.png"],
            refused(&["pipe.png", "FIFO"]),
        ),
        Row::new(
            "lines on a link to /dev/zero",
            |sb| std::os::unix::fs::symlink("/dev/zero", sb.path("zero.png")).unwrap(),
            &["lines", "zero.png"],
            refused(&["zero.png", "character device"]),
        ),
        // Item 5: a 20000 × 20000 header took 29 s and 7 GB to decode.
        Row::new(
            "lines on a PNG declaring 20000 × 20000 px",
            |sb| {
                sample_scene(sb);
                png_declaring(sb, "huge.png", 20_000, 20_000);
            },
            &["lines", "huge.png"],
            refused(&["huge.png", "20000×20000", "4096"]),
        ),
        calibrate_row(
            "a view image declaring 20000 × 20000 px",
            |sb| {
                scene_reading(sb, "huge.png");
                png_declaring(sb, "huge.png", 20_000, 20_000);
            },
            &["huge.png", "20000×20000", "640×480"],
        ),
        // Item 12: a cut-off JPEG decoded with its missing rows filled, rc 0.
        calibrate_row(
            "a view image that is half a JPEG",
            |sb| {
                scene_reading(sb, "half.jpg");
                truncated_jpeg(sb, "half.jpg");
            },
            &["half.jpg", "cut off"],
        ),
        Row::new(
            "lines on half a JPEG",
            |sb| {
                sample_scene(sb);
                truncated_jpeg(sb, "half.jpg");
            },
            &["lines", "half.jpg"],
            refused(&["half.jpg", "cut off"]),
        ),
        // Item 7: 10,000 views took over 60 s and 3.7 GB.
        calibrate_row(
            "a scene with 10000 views",
            |sb| {
                sample_scene(sb);
                let text = std::fs::read_to_string(sb.path("scene.toml")).unwrap();
                let view = "[[view]]\nimage=\"frame.png\"\n[view.pose]\nx_mm=0\ny_mm=0\n\
                            z_mm=500\nyaw_deg=0\npitch_deg=20\nroll_deg=0\n";
                sb.write("scene.toml", text + &view.repeat(9_999));
            },
            &["10000 [[view]]", "20"],
        ),
        // Item 13: a width out of range named only "> 0"; long keys and paths were echoed
        // whole into the line.
        calibrate_row(
            "a camera width of 99999999999",
            |sb| sample_scene_with(sb, "width = 640", "width = 99999999999"),
            &["[camera] width = 99999999999", "1 to 16384 px"],
        ),
        calibrate_row(
            "a scene key of 500000 characters",
            |sb| sample_scene_with(sb, "[fit]", &format!("[fit]\n{} = 1", "k".repeat(500_000))),
            &["unknown key", "characters)", "expected one of"],
        ),
        calibrate_row(
            "an image path of 200000 characters",
            |sb| scene_reading(sb, &format!("{}.png", "x".repeat(200_000))),
            &["(200004 characters)"],
        ),
        config_row(
            "a config key of 500000 characters",
            Box::leak(format!("[camera]\n{} = 1\n", "k".repeat(500_000)).into_boxed_str()),
            &["joints", "--config", "config.toml"],
            &["config.toml", "characters)"],
        ),
        // Item 8: a config that is a FIFO hung every command reading it.
        Row::new(
            "a config that is a FIFO",
            |sb| fifo(sb, "config.toml"),
            &["joints", "--config", "config.toml"],
            refused(&["config.toml", "FIFO"]),
        ),
        Row::new(
            "run with a config that is a FIFO",
            |sb| fifo(sb, "config.toml"),
            &["run", "--config", "config.toml"],
            refused(&["config.toml", "FIFO"]),
        ),
        // Item 9: collect_s = 1e300 passed validation and panicked on the trigger; a huge
        // time in ms overflows the Instant it is added to.
        run_row(
            "a collection time of 1e300 s",
            "[calibration]\ncollect_s = 1e300\n",
            &["[calibration] collect_s", "600 s"],
        ),
        run_row(
            "a stall timeout of i64::MAX ms",
            "[camera]\nstall_timeout_ms = 9223372036854775807\n",
            &["stall_timeout_ms", "60000 ms"],
        ),
        run_row(
            "a joint age limit of 10^15 ms",
            "[joints]\nmax_age_ms = 1000000000000000\n",
            &["[joints] max_age_ms", "10000 ms"],
        ),
        run_row(
            "a chest hold of 10^15 ms",
            "[trigger]\nchest_hold_ms = 1000000000000000\n",
            &["[trigger] chest_hold_ms", "10000 ms"],
        ),
        run_row(
            "a still time of 10^15 ms",
            "[calibration]\nstill_for_ms = 1000000000000000\n",
            &["[calibration] still_for_ms", "10000 ms"],
        ),
        run_row(
            "10000 views to collect",
            "[calibration]\nmax_views = 10000\n",
            &["[calibration] max_views", "at most 20"],
        ),
        // Item 9: the simulated robot's times panicked converting to a Duration, or were
        // ignored when negative.
        Row::new(
            "sim --duration-s 1e300",
            |sb| config(sb, ""),
            &["sim", "--config", "config.toml", "--duration-s", "1e300"],
            Expect::Refused {
                code: Some(2),
                needles: &["--duration-s", "a year"],
            },
        ),
        Row::new(
            "sim --repeat-s -5",
            |sb| config(sb, ""),
            &["sim", "--config", "config.toml", "--repeat-s", "-5"],
            Expect::Refused {
                code: Some(2),
                needles: &["--repeat-s"],
            },
        ),
        // Found by the fuzz target (tests/integration/fuzz/scene.rs): a table header cut inside a
        // character panicked; a header of spaces was echoed whole.
        calibrate_row(
            "a view header followed by a multi-byte character",
            |sb| sample_scene_with(sb, "[[view]]", "[[view]é"),
            &["scene.toml:"],
        ),
        calibrate_row(
            "a table header of 400 spaces",
            |sb| sample_scene_with(sb, "[fit]", &format!("[{}x\n[fit]", " ".repeat(400))),
            &["scene.toml:"],
        ),
    ];
    // Item 6: a field of 1e12 mm hung FieldModel::new at 100 % CPU; 1e8 took 17 s.
    for (key, value) in [
        ("length_mm", "1e12"),
        ("width_mm", "1e12"),
        ("line_width_mm", "1e12"),
        ("center_circle_diameter_mm", "1e12"),
        ("length_mm", "1e8"),
    ] {
        rows.push(calibrate_row(
            Box::leak(format!("a field with {key} = {value}").into_boxed_str()),
            move |sb| {
                sample_scene_with(
                    sb,
                    "preset = \"spl2019\"",
                    &format!("preset = \"spl2019\"\n{key} = {value}"),
                )
            },
            match key {
                "line_width_mm" => &["[field] line_width_mm", "0 to 300 mm"],
                "width_mm" => &["[field] width_mm", "0 to 30000 mm"],
                "length_mm" => &["[field] length_mm", "0 to 30000 mm"],
                _ => &["[field] center_circle_diameter_mm", "0 to 30000 mm"],
            },
        ));
    }
    rows
}
