//! From a byte offset in the config text to the line and the key a person looks for, and
//! serde's messages in the words of the config file (keys, numbers, quoted choices) rather
//! than Rust's (`u32`, `struct CameraConfig`).

use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// The config text parsed with the position of every key and value.
pub(super) struct Document<'a> {
    text: &'a str,
    root: Spanned<DeTable<'a>>,
}

impl<'a> Document<'a> {
    /// Parses `text`; a TOML syntax error is the parser's error.
    pub(super) fn parse(text: &'a str) -> Result<Self, toml::de::Error> {
        Ok(Self {
            text,
            root: DeTable::parse(text)?,
        })
    }

    /// The key whose name or value holds byte `at`, as `[table] key`; empty when none does.
    pub(super) fn key_at(&self, at: usize) -> String {
        let mut path = Vec::new();
        if path_at(self.root.get_ref(), at, &mut path) {
            let (last, tables) = path.split_last().expect("a found path has a key");
            key_name(&tables.join("."), last)
        } else {
            String::new()
        }
    }

    /// 1-based line of `key` in the dotted `table` ("" for the top level); the table's own
    /// line when the key is absent (its value is the default); `None` without the table.
    pub(super) fn line_of_key(&self, table: &str, key: &str) -> Option<usize> {
        let mut current = self.root.get_ref();
        let mut table_line = None;
        for name in table.split('.').filter(|n| !n.is_empty()) {
            let (k, v) = entry(current, name)?;
            table_line = Some(k.span().start);
            current = v.get_ref().as_table()?;
        }
        let at = match entry(current, key) {
            Some((k, _)) => k.span().start,
            None => table_line?,
        };
        Some(line_of(self.text, at))
    }
}

fn entry<'t, 'a>(
    table: &'t DeTable<'a>,
    name: &str,
) -> Option<(
    &'t Spanned<std::borrow::Cow<'a, str>>,
    &'t Spanned<DeValue<'a>>,
)> {
    table.iter().find(|(k, _)| k.get_ref() == name)
}

/// Pushes the keys down to the deepest entry whose key or value holds `at`.
fn path_at(table: &DeTable<'_>, at: usize, path: &mut Vec<String>) -> bool {
    for (key, value) in table.iter() {
        path.push(key.get_ref().to_string());
        // Children first: a `[table]`'s own span need not cover its entries.
        if let DeValue::Table(child) = value.get_ref() {
            if path_at(child, at, path) {
                return true;
            }
        }
        if key.span().contains(&at) || value.span().contains(&at) {
            return true;
        }
        path.pop();
    }
    false
}

/// `[table] key`, or `key` at the top level, or `[table]` for the table itself.
pub(super) fn key_name(table: &str, key: &str) -> String {
    match (table.is_empty(), key.is_empty()) {
        (true, _) => key.to_string(),
        (false, true) => format!("[{table}]"),
        (false, false) => format!("[{table}] {key}"),
    }
}

/// 1-based line of byte `at` in `text`.
pub(super) fn line_of(text: &str, at: usize) -> usize {
    let at = at.min(text.len());
    1 + text.as_bytes()[..at]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// The message with its line breaks and runs of blanks turned into single spaces.
pub(super) fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// serde's message as "expected …, found …" in the file's words.
pub(super) fn plain_serde_message(message: &str) -> String {
    let m = one_line(message);
    if let Some(rest) = m.strip_prefix("unknown field ") {
        if let Some((_, expected)) = rest.split_once(", ") {
            return format!("unknown key, {}", expected.replace('`', ""));
        }
    }
    if let Some(rest) = m.strip_prefix("unknown variant ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            return format!(
                "expected {}, found {}",
                quoted_choices(expected),
                quoted(found)
            );
        }
    }
    if let Some(rest) = m.strip_prefix("invalid length ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            return format!("expected {expected}, found {found} values");
        }
    }
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = m.strip_prefix(prefix) {
            if let Some((found, expected)) = rest.rsplit_once(", expected ") {
                return format!(
                    "expected {}, found {}",
                    plain_type(expected),
                    found.replace('`', "")
                );
            }
        }
    }
    m
}

fn plain_type(expected: &str) -> String {
    match expected {
        "u8" | "u16" | "u32" | "u64" | "usize" => "a whole number >= 0".into(),
        "i8" | "i16" | "i32" | "i64" | "isize" => "a whole number".into(),
        "f32" | "f64" => "a number".into(),
        "a boolean" => "true or false".into(),
        "path string" | "a string" => "a string in quotes".into(),
        "a sequence" => "an array".into(),
        "a map" => "a table".into(),
        other if other.starts_with("struct ") => "a table".into(),
        other => other.replace('`', ""),
    }
}

/// "`a`, `b` or `c`" / "one of `a`, `b`, `c`" as `"a", "b" or "c"`.
fn quoted_choices(expected: &str) -> String {
    let list = expected.strip_prefix("one of ").unwrap_or(expected);
    let names: Vec<String> = list
        .split(", ")
        .flat_map(|part| part.split(" or "))
        .map(quoted)
        .collect();
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => names.join(""),
    }
}

fn quoted(name: &str) -> String {
    format!("\"{}\"", name.trim().trim_matches('`'))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serde_messages_read_as_config_words() {
        assert_eq!(
            plain_serde_message("unknown field `widht`, expected one of `width`, `fps`"),
            "unknown key, expected one of width, fps"
        );
        assert_eq!(
            plain_serde_message("invalid type: string \"640\", expected u32"),
            "expected a whole number >= 0, found string \"640\""
        );
        assert_eq!(
            plain_serde_message("invalid value: integer `-5`, expected u32"),
            "expected a whole number >= 0, found integer -5"
        );
        assert_eq!(
            plain_serde_message(
                "unknown variant `upside`, expected one of `software`, `driver`, `none`"
            ),
            "expected \"software\", \"driver\" or \"none\", found \"upside\""
        );
        assert_eq!(
            plain_serde_message("unknown variant `x`, expected `toml` or `bhuman`"),
            "expected \"toml\" or \"bhuman\", found \"x\""
        );
        assert_eq!(
            plain_serde_message("invalid length 2, expected an array of length 5"),
            "expected an array of length 5, found 2 values"
        );
        assert_eq!(plain_serde_message("duplicate\n key"), "duplicate key");
    }

    #[test]
    fn keys_are_found_by_offset_and_by_name() {
        let text = "[camera]\nwidth = 640\n\n[camera.controls]\ngain = 3\n";
        let doc = Document::parse(text).unwrap();
        let at = text.find("640").unwrap();
        assert_eq!(doc.key_at(at), "[camera] width");
        assert_eq!(
            doc.key_at(text.find("gain").unwrap()),
            "[camera.controls] gain"
        );
        assert_eq!(doc.line_of_key("camera", "width"), Some(2));
        assert_eq!(doc.line_of_key("camera.controls", "gain"), Some(5));
        assert_eq!(
            doc.line_of_key("camera", "fps"),
            Some(1),
            "absent key: its table"
        );
        assert_eq!(doc.line_of_key("gate", "max_rms_px"), None);
    }
}
