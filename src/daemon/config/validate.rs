//! The checks serde cannot make: ranges, keys that must agree, names that must exist. Each
//! rule is written next to its key in `config/nao-camcal.toml`; the first broken one is
//! reported, with the key it belongs to so that the error can point at its line.

use super::{BodyFit, DaemonConfig, IntrinsicsConfig};
use crate::field::FieldDimensions;
use crate::robot::camera::{CameraConfig, FrameSourceKind};
use crate::store::OutputConfig;
use std::path::Path;

/// The frame sizes accepted: the NAO V6 upper camera's 4:3 modes at 30 fps
/// (docs/nao-facts.md#cameras); the default intrinsics and the gate's RMS scale from 640.
pub const FRAME_SIZES: [(u32, u32); 2] = [(640, 480), (1280, 960)];

/// Longest Unix socket path (`sun_path` is 108 bytes with the terminating zero).
const MAX_SOCKET_PATH: usize = 107;

/// A broken rule: the key it belongs to and what was expected.
#[derive(Debug)]
pub(super) struct Problem {
    /// Dotted table name, "" for the top level.
    pub table: &'static str,
    /// The key in that table; "" for the table as a whole.
    pub key: String,
    /// "expected …, found …".
    pub problem: String,
}

type Checked = Result<(), Problem>;

fn problem(table: &'static str, key: &str, text: impl Into<String>) -> Problem {
    Problem {
        table,
        key: key.to_string(),
        problem: text.into(),
    }
}

/// Every rule, table by table.
pub(super) fn check(c: &DaemonConfig) -> Checked {
    camera(&c.camera)?;
    if let Some(i) = &c.intrinsics {
        intrinsics(i, &c.camera)?;
    }
    let field = FieldDimensions::preset(&c.field.preset).map_err(|e| {
        problem(
            "field",
            "preset",
            e.to_string()
                .replace("unknown field preset ", "unknown preset "),
        )
    })?;
    placement(c, &field)?;
    joints(c)?;
    trigger(c)?;
    calibration(c)?;
    gate(c)?;
    output(&c.output)?;
    standalone(c)?;
    if let Some(dir) = &c.debug.dir {
        if dir.as_os_str().is_empty() {
            return Err(problem(
                "debug",
                "dir",
                "expected a directory, found \"\" (leave the key out for no pictures)",
            ));
        }
    }
    Ok(())
}

fn camera(c: &CameraConfig) -> Checked {
    const T: &str = "camera";
    let Some(&(_, height)) = FRAME_SIZES.iter().find(|(w, _)| *w == c.width) else {
        return Err(problem(
            T,
            "width",
            format!("expected 640 or 1280, found {}", c.width),
        ));
    };
    if c.height != height {
        return Err(problem(
            T,
            "height",
            format!(
                "expected {height} with width {}, found {}",
                c.width, c.height
            ),
        ));
    }
    if !(1..=60).contains(&c.fps) {
        return Err(problem(
            T,
            "fps",
            format!("expected 1 to 60, found {}", c.fps),
        ));
    }
    if !(2..=32).contains(&c.buffers) {
        return Err(problem(
            T,
            "buffers",
            format!("expected 2 to 32, found {}", c.buffers),
        ));
    }
    let frame_ms = 1000 / u64::from(c.fps);
    at_most(T, "stall_timeout_ms", c.stall_timeout_ms, 60_000)?;
    if c.stall_timeout_ms <= frame_ms {
        return Err(problem(
            T,
            "stall_timeout_ms",
            format!(
                "expected more than one frame period ({frame_ms} ms at {} fps), found {}",
                c.fps, c.stall_timeout_ms
            ),
        ));
    }
    match c.source {
        FrameSourceKind::V4l2 if !c.device.is_absolute() => {
            return Err(problem(
                T,
                "device",
                format!(
                    "expected an absolute device path like \"/dev/video-top\", found {:?}",
                    c.device
                ),
            ))
        }
        FrameSourceKind::Sim => socket_path(T, "sim_socket", &c.sim_socket)?,
        _ => {}
    }
    for name in c.controls.keys() {
        let plain = !name.is_empty()
            && name
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_');
        if !plain {
            return Err(problem(
                "camera.controls",
                name,
                "expected a V4L2 control name in lower case with underscores, like auto_exposure",
            ));
        }
    }
    Ok(())
}

fn intrinsics(i: &IntrinsicsConfig, camera: &CameraConfig) -> Checked {
    const T: &str = "intrinsics";
    for (key, value) in [("fx", i.fx), ("fy", i.fy)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(problem(
                T,
                key,
                format!("expected a focal length > 0 px, found {value}"),
            ));
        }
    }
    for (key, value, size, axis) in [
        ("cx", i.cx, camera.width, "width"),
        ("cy", i.cy, camera.height, "height"),
    ] {
        if !(value.is_finite() && value > 0.0 && value < f64::from(size)) {
            return Err(problem(
                T,
                key,
                format!("expected a principal point inside the frame (0 to {size} px, the [camera] {axis}), found {value}"),
            ));
        }
    }
    if let Some(k) = i.distortion.iter().find(|k| !k.is_finite()) {
        return Err(problem(
            T,
            "distortion",
            format!("expected finite coefficients, found {k}"),
        ));
    }
    Ok(())
}

fn placement(c: &DaemonConfig, field: &FieldDimensions) -> Checked {
    const T: &str = "placement";
    let p = &c.placement;
    let half_x = field.length_mm / 2.0 + field.border_strip_width_mm;
    let half_y = field.width_mm / 2.0 + field.border_strip_width_mm;
    for (key, value, half) in [("x_mm", p.x_mm, half_x), ("y_mm", p.y_mm, half_y)] {
        if !(value.is_finite() && value.abs() <= half) {
            return Err(problem(
                T,
                key,
                format!(
                    "expected a position on the \"{}\" field and its border (-{half} to {half} mm), found {value}",
                    c.field.preset
                ),
            ));
        }
    }
    if !p.theta_deg.is_finite() {
        return Err(problem(
            T,
            "theta_deg",
            format!("expected a heading in degrees, found {}", p.theta_deg),
        ));
    }
    let k = &c.calibration;
    for (key, sigma, max, unit) in [
        ("sigma_mm", p.sigma_mm, 1000.0, "mm"),
        ("sigma_heading_deg", p.sigma_heading_deg, 30.0, "deg"),
    ] {
        let Some(sigma) = sigma else { continue };
        if !(sigma.is_finite() && sigma > 0.0 && sigma <= max) {
            return Err(problem(
                T,
                key,
                format!("expected a 1σ above 0 and at most {max} {unit}, found {sigma}"),
            ));
        }
        if k.placement != crate::calibration::Freedom::Free {
            return Err(problem(
                T,
                key,
                "expected no key with [calibration] placement = \"fixed\" (a stated uncertainty is fitted), found one".to_string(),
            ));
        }
    }
    if p.sigma_heading_deg.is_some() && k.heading == BodyFit::Fixed {
        return Err(problem(
            T,
            "sigma_heading_deg",
            "expected no key with [calibration] heading = \"fixed\" (a stated uncertainty is fitted), found one".to_string(),
        ));
    }
    Ok(())
}

fn joints(c: &DaemonConfig) -> Checked {
    const T: &str = "joints";
    if let Some(name) = &c.joints.shm_name {
        let valid = name.len() >= 2
            && name.len() <= crate::robot::joints::MAX_SHM_NAME
            && name.starts_with('/')
            && !name[1..].contains('/');
        if !valid {
            return Err(problem(
                T,
                "shm_name",
                format!("expected a shared-memory name like \"/nao_camcal\" (one leading '/', no other, at most {} bytes), found {:?}", crate::robot::joints::MAX_SHM_NAME, crate::files::echo(name)),
            ));
        }
    }
    time_ms(T, "max_age_ms", c.joints.max_age_ms, 10_000)?;
    socket_path(T, "lola_socket", &c.joints.lola_socket)?;
    Ok(())
}

/// The envelope the head's poses must stay in (deg): inside the NAO's head limits (yaw
/// ±119.5°, pitch −38.5° to +29.5°), with the pitch narrower at wide yaws, where the head
/// meets the shoulders (docs/nao-facts.md#lola).
pub const POSE_YAW_MAX_DEG: f64 = 60.0;
/// Highest head pitch (looking down) a pose may have at `yaw_deg`.
pub fn pose_pitch_max_deg(yaw_deg: f64) -> f64 {
    if yaw_deg.abs() <= 20.0 {
        26.0
    } else if yaw_deg.abs() <= 45.0 {
        20.0
    } else {
        15.0
    }
}
/// Lowest head pitch (looking up) a pose may have.
pub const POSE_PITCH_MIN_DEG: f64 = -20.0;

/// Why the standalone poses cannot give the calibration its views, if they cannot: one view
/// per pose, so from `[calibration] min_views` to `max_views` poses.
pub fn standalone_poses_problem(c: &DaemonConfig) -> Option<String> {
    let poses = c.standalone.poses().len();
    let (min, max) = (c.calibration.min_views, c.calibration.max_views);
    (poses > max || poses < min).then(|| {
        format!("expected from [calibration] min_views = {min} to max_views = {max} poses (yaws × pitches: one view each), found {poses}")
    })
}

fn standalone(c: &DaemonConfig) -> Checked {
    const T: &str = "standalone";
    let s = &c.standalone;
    for (key, list) in [("yaws_deg", &s.yaws_deg), ("pitches_deg", &s.pitches_deg)] {
        if list.is_empty() || list.len() > 10 {
            return Err(problem(
                T,
                key,
                format!("expected 1 to 10 angles, found {}", list.len()),
            ));
        }
    }
    if let Some(&yaw) = s
        .yaws_deg
        .iter()
        .find(|y| !(y.is_finite() && y.abs() <= POSE_YAW_MAX_DEG))
    {
        return Err(problem(
            T,
            "yaws_deg",
            format!("expected head yaws within ±{POSE_YAW_MAX_DEG}°, found {yaw}"),
        ));
    }
    for [yaw, pitch] in s.poses() {
        let max = pose_pitch_max_deg(yaw);
        if !(pitch.is_finite() && (POSE_PITCH_MIN_DEG..=max).contains(&pitch)) {
            return Err(problem(
                T,
                "pitches_deg",
                format!("expected head pitches from {POSE_PITCH_MIN_DEG}° to {max}° at head yaw {yaw}° (the head meets the shoulders beyond), found {pitch}"),
            ));
        }
    }
    let poses = s.poses().len();
    // Checked only where the poses are used: a shared-memory daemon's max_views is its own
    // (`run --standalone` checks again when it connects to LoLA).
    let lola = c.joints.source == crate::robot::joints::JointBackendKind::Lola;
    if lola && (poses > c.calibration.max_views || poses < c.calibration.min_views) {
        return Err(problem(
            T,
            "yaws_deg",
            standalone_poses_problem(c).unwrap_or_default(),
        ));
    }
    if !(s.head_stiffness.is_finite() && s.head_stiffness > 0.0 && s.head_stiffness <= 0.6) {
        return Err(problem(
            T,
            "head_stiffness",
            format!("expected a stiffness above 0 and at most 0.6 (a hand must overrule the head), found {}", s.head_stiffness),
        ));
    }
    if !(s.head_speed_deg_s.is_finite() && s.head_speed_deg_s >= 5.0 && s.head_speed_deg_s <= 120.0)
    {
        return Err(problem(
            T,
            "head_speed_deg_s",
            format!("expected 5 to 120 deg/s, found {}", s.head_speed_deg_s),
        ));
    }
    time_ms(T, "ramp_ms", s.ramp_ms, 5_000)?;
    if s.ramp_ms < 100 {
        return Err(problem(
            T,
            "ramp_ms",
            format!(
                "expected at least 100 ms (a smooth take-over), found {}",
                s.ramp_ms
            ),
        ));
    }
    time_ms(T, "reach_ms", s.reach_ms, 30_000)?;
    time_ms(T, "hold_ms", s.hold_ms, 30_000)?;
    time_ms(T, "watchdog_ms", s.watchdog_ms, 10_000)?;
    if s.watchdog_ms < 100 {
        return Err(problem(
            T,
            "watchdog_ms",
            format!(
                "expected at least 100 ms (frames come every 33 ms), found {}",
                s.watchdog_ms
            ),
        ));
    }
    Ok(())
}

fn trigger(c: &DaemonConfig) -> Checked {
    const T: &str = "trigger";
    let t = &c.trigger;
    if !(t.gesture || t.signal || t.socket) {
        return Err(problem(
            T,
            "",
            "expected at least one of gesture, signal or socket = true, found all false (nothing could start a calibration)",
        ));
    }
    if let Some(path) = &t.socket_path {
        socket_path(T, "socket_path", path)?;
    }
    time_ms(T, "chest_hold_ms", t.chest_hold_ms, 10_000)?;
    time_ms(T, "head_to_chest_ms", t.head_to_chest_ms, 60_000)?;
    Ok(())
}

fn calibration(c: &DaemonConfig) -> Checked {
    const T: &str = "calibration";
    let k = &c.calibration;
    if k.min_views == 0 {
        return Err(problem(T, "min_views", "expected at least 1, found 0"));
    }
    let max = crate::calibration::MAX_VIEWS;
    if k.max_views > max {
        return Err(problem(
            T,
            "max_views",
            format!(
                "expected at most {max} (a calibration takes no more), found {}",
                k.max_views
            ),
        ));
    }
    if k.max_views < k.min_views {
        return Err(problem(
            T,
            "max_views",
            format!(
                "expected at least min_views ({}), found {}",
                k.min_views, k.max_views
            ),
        ));
    }
    if k.body == BodyFit::Free && k.max_views < 2 {
        return Err(problem(
            T,
            "body",
            format!("expected \"auto\" or \"fixed\" with max_views = {} (\"free\" needs two head poses or more), found \"free\"", k.max_views),
        ));
    }
    if k.heading == BodyFit::Free && k.placement != crate::calibration::Freedom::Free {
        return Err(problem(
            T,
            "heading",
            "expected \"auto\" or \"fixed\" with placement = \"fixed\" (the heading turns the placement), found \"free\"".to_string(),
        ));
    }
    not_negative(
        T,
        "heading_min_pitch_span_deg",
        k.heading_min_pitch_span_deg,
        "an angle >= 0 deg",
    )?;
    if !(k.collect_s.is_finite() && k.collect_s > 0.0 && k.collect_s <= MAX_COLLECT_S) {
        return Err(problem(
            T,
            "collect_s",
            format!(
                "expected a time above 0 and at most {MAX_COLLECT_S} s, found {}",
                k.collect_s
            ),
        ));
    }
    at_most(T, "still_for_ms", k.still_for_ms, 10_000)?;
    positive(
        T,
        "still_speed_deg_s",
        k.still_speed_deg_s,
        "a speed > 0 deg/s",
    )?;
    not_negative(
        T,
        "min_pose_change_deg",
        k.min_pose_change_deg,
        "an angle >= 0 deg",
    )?;
    not_negative(
        T,
        "body_min_yaw_span_deg",
        k.body_min_yaw_span_deg,
        "an angle >= 0 deg",
    )?;
    Ok(())
}

fn gate(c: &DaemonConfig) -> Checked {
    const T: &str = "gate";
    let g = &c.gate;
    positive(T, "max_rms_px", g.max_rms_px, "a bound > 0 px")?;
    positive(T, "max_rotation_deg", g.max_rotation_deg, "a bound > 0 deg")?;
    positive(
        T,
        "max_translation_mm",
        g.max_translation_mm,
        "a bound > 0 mm",
    )?;
    positive(
        T,
        "max_sigma_rotation_deg",
        g.max_sigma_rotation_deg,
        "a bound > 0 deg",
    )?;
    positive(
        T,
        "max_sigma_translation_mm",
        g.max_sigma_translation_mm,
        "a bound > 0 mm",
    )?;
    if g.min_points_per_direction == 0 {
        return Err(problem(
            T,
            "min_points_per_direction",
            "expected at least 1, found 0",
        ));
    }
    if !(0.0..=1.0).contains(&g.min_model_support) {
        return Err(problem(
            T,
            "min_model_support",
            format!(
                "expected a share from 0 to 1, found {}",
                g.min_model_support
            ),
        ));
    }
    Ok(())
}

fn output(o: &OutputConfig) -> Checked {
    const T: &str = "output";
    file_path(T, "path", &o.path)?;
    if o.format == crate::store::OutputFormat::Hulks
        && crate::store::hulks::head_id_of(&o.path).is_none()
    {
        return Err(problem(
            T,
            "path",
            format!(
                "expected HULKs' per-head file etc/parameters/head.<head id>.json with format = \"hulks\", found {}",
                crate::files::echo_path(&o.path)
            ),
        ));
    }
    if let Some(history) = &o.history {
        file_path(T, "history", history)?;
        if history == &o.path {
            return Err(problem(
                T,
                "history",
                "expected a file other than path, found the same file",
            ));
        }
        // The backup is renamed over its path at every write: the history there would go.
        if o.backup && history == &crate::store::backup_path(&o.path) {
            return Err(problem(
                T,
                "history",
                "expected a file other than the backup <path>.bak, found the backup",
            ));
        }
    }
    // Only a regular file (or none) is replaced: a directory, device, FIFO or socket at the
    // offsets file, its backup or its history is refused now, not at the first write.
    crate::store::check_output_kinds(o).map_err(|e| {
        problem(
            T,
            e.role.key(),
            format!(
                "expected a regular file (or none), found {} at {}: {}",
                e.found(),
                crate::files::echo_path(&e.path),
                e.role.fix()
            ),
        )
    })
}

/// Longest view collection (s): five head poses take a person half a minute.
const MAX_COLLECT_S: f64 = 600.0;

/// A time in ms above 0 and at most `max`: every time becomes a `Duration` added to an
/// `Instant`, which a huge one overflows.
fn time_ms(table: &'static str, key: &'static str, value: u64, max: u64) -> Checked {
    if value == 0 {
        return Err(problem(
            table,
            key,
            format!("expected a time above 0 and at most {max} ms, found 0"),
        ));
    }
    at_most(table, key, value, max)
}

/// A time in ms of at most `max` (0 allowed where the key says so).
fn at_most(table: &'static str, key: &'static str, value: u64, max: u64) -> Checked {
    if value > max {
        return Err(problem(
            table,
            key,
            format!("expected a time of at most {max} ms, found {value}"),
        ));
    }
    Ok(())
}

fn positive(table: &'static str, key: &'static str, value: f64, expected: &str) -> Checked {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(problem(
            table,
            key,
            format!("expected {expected}, found {value}"),
        ))
    }
}

fn not_negative(table: &'static str, key: &'static str, value: f64, expected: &str) -> Checked {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(problem(
            table,
            key,
            format!("expected {expected}, found {value}"),
        ))
    }
}

/// A path that names a file: not empty, not ending in '/'.
fn file_path(table: &'static str, key: &'static str, path: &Path) -> Checked {
    let text = path.as_os_str().to_string_lossy();
    if text.is_empty() || text.ends_with('/') || path.file_name().is_none() {
        return Err(problem(
            table,
            key,
            format!("expected a path with a file name, found {text:?}"),
        ));
    }
    Ok(())
}

fn socket_path(table: &'static str, key: &'static str, path: &Path) -> Checked {
    file_path(table, key, path)?;
    let len = path.as_os_str().len();
    if len > MAX_SOCKET_PATH {
        return Err(problem(
            table,
            key,
            format!("expected a socket path of at most {MAX_SOCKET_PATH} bytes, found {len}"),
        ));
    }
    Ok(())
}
