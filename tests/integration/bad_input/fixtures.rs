//! Good inputs the rows spoil one thing of.

use super::harness::Sandbox;

/// The bundled sample scene: `scene.toml` and `frame.png` in the sandbox (calibrates).
pub fn sample_scene(sb: &Sandbox) {
    let sample = concat!(env!("CARGO_MANIFEST_DIR"), "/samples/penalty-area");
    for name in ["scene.toml", "frame.png"] {
        std::fs::copy(format!("{sample}/{name}"), sb.path(name)).unwrap();
    }
}

/// The sample scene with `from` replaced by `to` in its text.
pub fn sample_scene_with(sb: &Sandbox, from: &str, to: &str) {
    sample_scene(sb);
    let text = std::fs::read_to_string(sb.path("scene.toml")).unwrap();
    assert!(text.contains(from), "the sample scene has no {from:?}");
    sb.write("scene.toml", text.replacen(from, to, 1));
}

/// A daemon config, `config.toml`, whose paths all lie in the sandbox (output
/// `offsets.toml`, trigger socket `trigger.sock`, frames from the simulated robot), with the
/// keys of `extra` set over them (`extra` that is not TOML is appended as it is).
pub fn config(sb: &Sandbox, extra: &str) {
    let root = sb.root().display();
    let base = format!(
        "[camera]\nsource = \"sim\"\nsim_socket = \"{root}/frames.sock\"\n\n\
         [trigger]\nsocket_path = \"{root}/trigger.sock\"\n\n\
         [output]\npath = \"{root}/offsets.toml\"\n"
    );
    let text = match extra.parse::<toml::Table>() {
        Ok(extra) => {
            let mut table: toml::Table = base.parse().unwrap();
            for (name, value) in extra {
                match (table.get_mut(&name), value) {
                    (Some(toml::Value::Table(t)), toml::Value::Table(keys)) => t.extend(keys),
                    (_, value) => {
                        table.insert(name, value);
                    }
                }
            }
            toml::to_string(&table).unwrap()
        }
        Err(_) => format!("{base}\n{extra}"),
    };
    sb.write("config.toml", text);
}

/// A good calibration that a refused run must keep.
pub const GOOD_OFFSETS: &str = "# a good calibration from this morning\n[offsets]\nyaw_deg = 0.5\n";

/// Checks that `offsets.toml` still holds [`GOOD_OFFSETS`].
pub fn good_offsets_kept(sb: &Sandbox) -> Result<(), String> {
    match std::fs::read_to_string(sb.path("offsets.toml")) {
        Ok(t) if t == GOOD_OFFSETS => Ok(()),
        Ok(t) => Err(format!("the good offsets file was replaced by: {t}")),
        Err(e) => Err(format!("the good offsets file is gone: {e}")),
    }
}
