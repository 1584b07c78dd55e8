//! The layer rule of docs/architecture.md ("## Layers"), checked on the source: every
//! top-level module imports only from layers below its own, and no files of one directory
//! import each other, directly or round a longer circle.
//!
//! The check reads the library's files from `src/lib.rs` down its `mod` declarations and
//! collects every `crate::…`, `super::…` and `self::…` path outside comments and strings
//! (`use` trees included). A path names a file through the module it starts with, or
//! through the name a directory's own file re-exports (`pub use model::FieldModel`).
//! Test code (items under `#[cfg(test)]` and the files they declare) is left out: tests of
//! the lower layers render their frames with `sim`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The top-level modules, bottom layer first. A module may import from the layers above it
/// in this list (the lower ones), never from its own layer or a later one.
const LAYERS: &[&[&str]] = &[
    &["geometry", "field", "cv", "debug", "files"],
    &["kinematics", "lock", "robot"],
    &["pipeline"],
    &["calibration"],
    &["report", "scene"],
    &["store", "sim"],
    &["cli", "inspect", "bench"],
    &["daemon"],
];

/// Circles allowed, each as its directory and files: none; a stale entry fails too.
const KNOWN_CIRCLES: &[&str] = &[];

/// One token of Rust source, with its line.
#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Str(String),
    PathSep,
    Punct(char),
}

/// Splits `text` into tokens, dropping comments, whitespace, numbers, lifetimes and chars.
fn tokens(text: &str) -> Vec<(Tok, usize)> {
    let chars: Vec<char> = text.chars().collect();
    let (mut out, mut i, mut line) = (Vec::new(), 0, 1);
    let at = |i: usize| chars.get(i).copied().unwrap_or('\0');
    while i < chars.len() {
        let (c, start_line) = (chars[i], line);
        let ident = |c: char| c.is_alphanumeric() || c == '_';
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c == '/' && at(i + 1) == '/' {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            loop {
                match (at(i), at(i + 1)) {
                    ('/', '*') => (depth, i) = (depth + 1, i + 2),
                    ('*', '/') => (depth, i) = (depth - 1, i + 2),
                    ('\0', _) => break,
                    (ch, _) => {
                        line += usize::from(ch == '\n');
                        i += 1;
                    }
                }
                if depth == 0 {
                    break;
                }
            }
        } else if let Some((text, end)) = string_at(&chars, i) {
            line += text.matches('\n').count();
            out.push((Tok::Str(text), start_line));
            i = end;
        } else if c == '\'' {
            // A char literal ('a', '\n', '°') or a lifetime ('a).
            if at(i + 1) == '\\' {
                i += 3;
                while i < chars.len() && chars[i] != '\'' {
                    i += 1;
                }
                i += 1;
            } else if at(i + 2) == '\'' {
                i += 3;
            } else {
                i += 1;
                while i < chars.len() && ident(chars[i]) {
                    i += 1;
                }
            }
        } else if c.is_ascii_digit() {
            while i < chars.len() && ident(chars[i]) {
                i += 1;
            }
        } else if ident(c) {
            let start = i;
            while i < chars.len() && ident(chars[i]) {
                i += 1;
            }
            let word: String = chars[start..i].iter().collect();
            out.push((Tok::Ident(word), start_line));
        } else if c == ':' && at(i + 1) == ':' {
            out.push((Tok::PathSep, start_line));
            i += 2;
        } else {
            out.push((Tok::Punct(c), start_line));
            i += 1;
        }
    }
    out
}

/// The string literal starting at `i` ("…", r"…", r#"…"#, b"…", br"…"): its raw text and
/// the index after it.
fn string_at(chars: &[char], i: usize) -> Option<(String, usize)> {
    let mut j = i;
    if chars.get(j) == Some(&'b') {
        j += 1;
    }
    let raw = chars.get(j) == Some(&'r');
    if raw {
        j += 1;
    }
    let hashes = chars
        .get(j..)
        .unwrap_or(&[])
        .iter()
        .take_while(|&&c| c == '#')
        .count();
    if (!raw && hashes > 0) || chars.get(j + hashes) != Some(&'"') {
        return None;
    }
    // An identifier like `br` or `r` right before: only a literal when it starts here.
    if i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_') {
        return None;
    }
    let start = j + hashes + 1;
    let mut k = start;
    while k < chars.len() {
        match chars[k] {
            '\\' if !raw => k += 2,
            '"' if chars[k + 1..]
                .iter()
                .take(hashes)
                .filter(|&&c| c == '#')
                .count()
                == hashes =>
            {
                let text = chars[start..k].iter().collect();
                return Some((text, k + 1 + hashes));
            }
            _ => k += 1,
        }
    }
    None
}

/// One `use` or inline path, resolved to the module path it names from the crate root.
#[derive(Debug)]
struct Import {
    path: Vec<String>,
    line: usize,
}

/// What one file holds for the check.
#[derive(Debug, Default)]
struct Parsed {
    /// Modules declared with `mod NAME;`, with their `#[path]` if any, and whether only
    /// under `#[cfg(test)]`.
    children: Vec<(String, Option<String>, bool)>,
    /// The paths used outside test code.
    imports: Vec<Import>,
    /// Names brought in by `use CHILD::…` (re-exports for the files beside it): name → child.
    reexports: BTreeMap<String, String>,
}

/// The index after the item starting at `i`: after its `;` or its closing `}`.
fn skip_item(toks: &[(Tok, usize)], mut i: usize) -> usize {
    let mut depth = 0usize;
    while i < toks.len() {
        match toks[i].0 {
            Tok::Punct('(' | '[' | '{') => depth += 1,
            Tok::Punct(')' | ']') => depth = depth.saturating_sub(1),
            Tok::Punct('}') => {
                depth = depth.saturating_sub(1);
                if depth == 0 {
                    return i + 1;
                }
            }
            Tok::Punct(';') if depth == 0 => return i + 1,
            _ => {}
        }
        i += 1;
    }
    i
}

/// The index after the group whose opening bracket is at `i`.
fn skip_group(toks: &[(Tok, usize)], mut i: usize) -> usize {
    let mut depth = 0usize;
    while i < toks.len() {
        match toks[i].0 {
            Tok::Punct('(' | '[' | '{') => depth += 1,
            Tok::Punct(')' | ']' | '}') => {
                depth -= 1;
                if depth == 0 {
                    return i + 1;
                }
            }
            _ => {}
        }
        i += 1;
    }
    i
}

fn is_punct(toks: &[(Tok, usize)], i: usize, c: char) -> bool {
    matches!(toks.get(i), Some((Tok::Punct(p), _)) if *p == c)
}

fn ident_at(toks: &[(Tok, usize)], i: usize) -> Option<&str> {
    match toks.get(i) {
        Some((Tok::Ident(w), _)) => Some(w),
        _ => None,
    }
}

/// Whether the attribute starting at `i` (`#[…]`) is exactly `#[cfg(test)]`.
fn is_cfg_test(toks: &[(Tok, usize)], i: usize) -> bool {
    let want = ["#", "[", "cfg", "(", "test", ")", "]"];
    want.iter().enumerate().all(|(k, w)| match toks.get(i + k) {
        Some((Tok::Ident(x), _)) => x == w,
        Some((Tok::Punct(p), _)) => p.to_string() == *w,
        _ => false,
    })
}

/// A path tree at `i` (`a::b::{c, d::e}`, `x::*`), flattened: each full path and the index
/// after the tree.
fn path_tree(toks: &[(Tok, usize)], mut i: usize) -> (Vec<Vec<String>>, usize) {
    let mut prefix = Vec::new();
    loop {
        match toks.get(i) {
            Some((Tok::Ident(w), _)) => {
                prefix.push(w.clone());
                i += 1;
            }
            Some((Tok::Punct('*'), _)) => return (vec![prefix], i + 1),
            Some((Tok::Punct('{'), _)) => {
                let mut all = Vec::new();
                i += 1;
                while !is_punct(toks, i, '}') && i < toks.len() {
                    let (paths, next) = path_tree(toks, i);
                    for p in paths {
                        let mut full = prefix.clone();
                        // `{self, …}` names the prefix itself.
                        full.extend(p.into_iter().skip_while(|s| s == "self"));
                        all.push(full);
                    }
                    // Past the entry and its comma (or past a token no entry starts with).
                    i = next.max(i + 1);
                    if is_punct(toks, i, ',') {
                        i += 1;
                    }
                }
                return (all, i + 1);
            }
            _ => return (vec![prefix], i),
        }
        // `as NAME` renames; the path stays what it names.
        if ident_at(toks, i) == Some("as") {
            i += 2;
        }
        if toks.get(i).map(|t| &t.0) != Some(&Tok::PathSep) {
            return (vec![prefix], i);
        }
        i += 1;
    }
}

/// A path written in `module` as the module path from the crate root, or None when it does
/// not start at `crate`, `super` or `self`.
fn resolve(module: &[String], written: &[String]) -> Option<Vec<String>> {
    let mut base = match written.first().map(String::as_str) {
        Some("crate") => Vec::new(),
        Some("self" | "super") => module.to_vec(),
        _ => return None,
    };
    let mut rest = written
        .iter()
        .skip(usize::from(written[0] == "crate"))
        .peekable();
    while let Some(s) = rest.peek() {
        match s.as_str() {
            "super" => {
                base.pop();
            }
            "self" => {}
            _ => break,
        }
        rest.next();
    }
    base.extend(rest.cloned());
    Some(base)
}

/// Reads one file of module `module`.
fn parse(text: &str, module: &[String]) -> Parsed {
    let toks = tokens(text);
    let mut parsed = Parsed::default();
    let mut i = 0;
    let mut path_attr: Option<String> = None;
    let mut uses = Vec::new();
    while i < toks.len() {
        let test = is_cfg_test(&toks, i);
        if test {
            i += 7;
        }
        // Further attributes: a `#[path]` is kept for the `mod` it stands on. Others are read
        // on (`#[error("…", crate::files::echo(…))]` uses what it names).
        while is_punct(&toks, i, '#') && is_punct(&toks, i + 1, '[') {
            if ident_at(&toks, i + 2) != Some("path") {
                if !test {
                    break;
                }
                i = skip_group(&toks, i + 1);
                continue;
            }
            if let Some((Tok::Str(p), _)) = toks.get(i + 4) {
                path_attr = Some(p.clone());
            }
            i = skip_group(&toks, i + 1);
        }
        // `mod NAME;` (after any visibility): a child file.
        let mut j = i;
        if ident_at(&toks, j) == Some("pub") {
            j += 1;
            if is_punct(&toks, j, '(') {
                j = skip_group(&toks, j);
            }
        }
        if ident_at(&toks, j) == Some("mod") && is_punct(&toks, j + 2, ';') {
            if let Some(name) = ident_at(&toks, j + 1) {
                parsed
                    .children
                    .push((name.to_string(), path_attr.take(), test));
            }
            i = j + 3;
            continue;
        }
        if test {
            i = skip_item(&toks, i);
            continue;
        }
        // `use CHILD::…;` in a directory's own file: names for the files beside CHILD.
        if ident_at(&toks, j) == Some("use") {
            let (paths, _) = path_tree(&toks, j + 1);
            for p in paths.into_iter().filter(|p| p.len() >= 2) {
                if let Some(first) = p.iter().find(|s| *s != "self") {
                    uses.push((p[p.len() - 1].clone(), first.clone()));
                }
            }
        }
        let starts_path = matches!(ident_at(&toks, i), Some("crate" | "super" | "self"))
            && toks.get(i + 1).map(|t| &t.0) == Some(&Tok::PathSep)
            && !(i > 0 && toks[i - 1].0 == Tok::PathSep);
        if starts_path {
            let line = toks[i].1;
            let (paths, next) = path_tree(&toks, i);
            for written in paths {
                if let Some(path) = resolve(module, &written) {
                    parsed.imports.push(Import { path, line });
                }
            }
            i = next;
            continue;
        }
        i += 1;
    }
    for (name, first) in uses {
        if parsed.children.iter().any(|(child, _, _)| *child == first) {
            parsed.reexports.insert(name, first);
        }
    }
    parsed
}

/// A library file: where it is, its module path, and what it holds.
struct SourceFile {
    path: PathBuf,
    module: Vec<String>,
    parsed: Parsed,
}

/// Every file of the library reached from `src/lib.rs` outside test code.
fn library() -> Vec<SourceFile> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    let mut todo = vec![(src.join("lib.rs"), Vec::new(), src.clone())];
    while let Some((path, module, dir)) = todo.pop() {
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        let parsed = parse(&text, &module);
        for (name, attr, test) in &parsed.children {
            if *test {
                continue;
            }
            let mut child = module.clone();
            child.push(name.clone());
            let (file, child_dir) = match attr {
                Some(attr) => (path.parent().unwrap().join(attr), dir.join(name)),
                None if dir.join(format!("{name}.rs")).exists() => {
                    (dir.join(format!("{name}.rs")), dir.join(name))
                }
                None => (dir.join(name).join("mod.rs"), dir.join(name)),
            };
            todo.push((file, child, child_dir));
        }
        files.push(SourceFile {
            path,
            module,
            parsed,
        });
    }
    files
}

/// One import between two modules of a directory: the importing file and line.
type Uses = BTreeMap<(String, String), (PathBuf, usize)>;

/// The imports between the child modules of each directory module (the crate root is
/// `[]`), keyed by that directory.
fn module_graphs(files: &[SourceFile]) -> BTreeMap<Vec<String>, Uses> {
    let by_module: BTreeMap<&[String], &Parsed> = files
        .iter()
        .map(|f| (f.module.as_slice(), &f.parsed))
        .collect();
    let mut graphs: BTreeMap<Vec<String>, Uses> = BTreeMap::new();
    for file in files {
        for import in &file.parsed.imports {
            for level in 0..file.module.len() {
                let dir = &file.module[..level];
                if import.path.len() <= level || import.path[..level] != *dir {
                    break;
                }
                let (from, named) = (&file.module[level], &import.path[level]);
                if from == named {
                    continue;
                }
                let Some(parent) = by_module.get(dir) else {
                    break;
                };
                let is_module = parent.children.iter().any(|(n, _, t)| n == named && !t);
                let to = if is_module {
                    named
                } else {
                    match parent.reexports.get(named) {
                        Some(child) if child != from => child,
                        // Defined in the directory's own file, or the importer's own re-export.
                        _ => break,
                    }
                };
                let rel = file.path.strip_prefix(env!("CARGO_MANIFEST_DIR")).unwrap();
                graphs
                    .entry(dir.to_vec())
                    .or_default()
                    .entry((from.clone(), to.clone()))
                    .or_insert((rel.to_path_buf(), import.line));
                break;
            }
        }
    }
    graphs
}

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|layer| layer.contains(&module))
}

/// The circles of one graph: each set of modules that reach each other (more than one).
fn circles(uses: &Uses) -> Vec<BTreeSet<String>> {
    let nodes: BTreeSet<&String> = uses.keys().flat_map(|(a, b)| [a, b]).collect();
    let reach = |from: &String| {
        let mut seen = BTreeSet::new();
        let mut todo = vec![from];
        while let Some(n) = todo.pop() {
            for ((a, b), _) in uses.range((n.clone(), String::new())..) {
                if a != n {
                    break;
                }
                if seen.insert(b) {
                    todo.push(b);
                }
            }
        }
        seen
    };
    let reached: BTreeMap<&String, BTreeSet<&String>> =
        nodes.iter().map(|n| (*n, reach(n))).collect();
    let mut found: Vec<BTreeSet<String>> = Vec::new();
    for n in &nodes {
        let circle: BTreeSet<String> = nodes
            .iter()
            .filter(|m| reached[*n].contains(*m) && reached[*m].contains(*n))
            .map(|m| (*m).clone())
            .collect();
        if circle.len() > 1 && !found.contains(&circle) {
            found.push(circle);
        }
    }
    found
}

/// Every broken rule, one line each.
fn problems(files: &[SourceFile]) -> Vec<String> {
    let graphs = module_graphs(files);
    let mut problems = Vec::new();
    let root = graphs.get(&Vec::new()).cloned().unwrap_or_default();
    let tops: BTreeSet<&str> = files
        .iter()
        .filter(|f| f.module.len() == 1)
        .map(|f| f.module[0].as_str())
        .collect();
    for top in &tops {
        if layer_of(top).is_none() {
            problems.push(format!(
                "module {top} is in no layer: add it to LAYERS in src/layers.rs and docs/architecture.md"
            ));
        }
    }
    for name in LAYERS.iter().flat_map(|layer| layer.iter()) {
        if !tops.contains(name) {
            problems.push(format!(
                "LAYERS names {name}, which is no module of the library: remove it"
            ));
        }
    }
    for ((from, to), (file, line)) in &root {
        if let (Some(a), Some(b)) = (layer_of(from), layer_of(to)) {
            if a <= b {
                problems.push(format!(
                    "{}:{line}: {from} (layer {}) imports {to} (layer {}): a module imports only from lower layers",
                    file.display(),
                    a + 1,
                    b + 1
                ));
            }
        }
    }
    let mut known: BTreeSet<&str> = KNOWN_CIRCLES.iter().copied().collect();
    for (dir, uses) in &graphs {
        for circle in circles(uses) {
            let name = format!(
                "{}: {}",
                if dir.is_empty() {
                    "crate".to_string()
                } else {
                    dir.join("/")
                },
                circle.iter().cloned().collect::<Vec<_>>().join(", ")
            );
            if known.remove(name.as_str()) {
                continue;
            }
            let at: Vec<String> = uses
                .iter()
                .filter(|((a, b), _)| circle.contains(a) && circle.contains(b))
                .map(|((a, b), (file, line))| format!("{a} → {b} at {}:{line}", file.display()))
                .collect();
            problems.push(format!("import circle {name} ({})", at.join("; ")));
        }
    }
    for gone in known {
        problems.push(format!(
            "the circle {gone} is gone: remove it from KNOWN_CIRCLES in src/layers.rs"
        ));
    }
    problems
}

#[test]
fn modules_import_only_from_lower_layers_and_never_round_a_circle() {
    let problems = problems(&library());
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

#[test]
fn the_reader_sees_paths_in_use_trees_and_code_but_not_in_comments_strings_or_tests() {
    let text = r##"
        //! See crate::daemon::config.
        use super::{model::{FieldModel, PaintedLine}, self as here};
        use crate::store::{self, StoreError};
        /* crate::sim::render */
        fn f() { let s = "crate::sim::x"; let r = r#"crate::sim::y"#; let c = '"';
                 crate::files::echo(&s); }
        #[cfg(test)]
        mod tests { use crate::sim::Rng; }
        #[cfg(test)]
        mod cases;
        mod dimensions;
        pub use dimensions::FieldDimensions;
    "##;
    let module = vec!["field".to_string(), "edges".to_string()];
    let parsed = parse(text, &module);
    let paths: Vec<String> = parsed.imports.iter().map(|i| i.path.join("::")).collect();
    assert_eq!(
        paths,
        [
            "field::model::FieldModel",
            "field::model::PaintedLine",
            "field",
            "store",
            "store::StoreError",
            "files::echo"
        ]
    );
    let children: Vec<(&str, bool)> = parsed
        .children
        .iter()
        .map(|(n, _, t)| (n.as_str(), *t))
        .collect();
    assert_eq!(children, [("cases", true), ("dimensions", false)]);
    assert_eq!(parsed.reexports["FieldDimensions"], "dimensions");
}

#[test]
fn a_circle_is_every_module_that_reaches_back() {
    let edge = |a: &str, b: &str| ((a.to_string(), b.to_string()), (PathBuf::new(), 0));
    let uses: Uses = [
        edge("a", "b"),
        edge("b", "c"),
        edge("c", "a"),
        edge("c", "d"),
    ]
    .into_iter()
    .collect();
    let found = circles(&uses);
    let names: Vec<Vec<&str>> = found
        .iter()
        .map(|c| c.iter().map(String::as_str).collect())
        .collect();
    assert_eq!(names, [["a", "b", "c"]]);
}
