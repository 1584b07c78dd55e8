//! One row of the table: a sandbox folder, a command of the real binary, what must come of it.

use std::collections::BTreeMap;
use std::io::Read;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

pub const BIN: &str = env!("CARGO_BIN_EXE_nao-camcal");

/// Longest any row may take: a hang is a failure, not a slow test. A row takes well under a
/// second; the margin is for a machine whose cores are busy with other work (the rows run
/// beside the accuracy suite in one test binary).
pub const HANG_LIMIT: Duration = Duration::from_secs(30);

/// Longest error line a row may print (a person reads it in a journal or a terminal).
pub const MAX_LINE: usize = 300;

/// What a row's command must end in.
pub enum Expect {
    /// A refusal: this exit code (or any non-zero one with `None`), one `error: ` line with
    /// every needle in it.
    Refused {
        code: Option<i32>,
        needles: &'static [&'static str],
    },
    /// Success (exit 0); stderr may hold log lines.
    Succeeds,
}

/// A check on the sandbox after a row's run.
pub type Check = Box<dyn Fn(&Sandbox) -> Result<(), String>>;

/// A row of the table.
pub struct Row {
    /// What the input is, as the finding described it.
    pub name: &'static str,
    /// Makes the sandbox's files (the folder is empty and is the command's working folder).
    pub setup: Box<dyn Fn(&Sandbox)>,
    /// The command's arguments (paths relative to the sandbox).
    pub args: Vec<String>,
    pub expect: Expect,
    /// Files (relative to the sandbox) that are not ours to replace: each must keep its
    /// type, inode, mode and contents.
    pub not_ours: &'static [&'static str],
    /// Any further check on the sandbox after the run.
    pub after: Option<Check>,
    /// Environment variables for the command.
    pub env: Vec<(String, String)>,
}

impl Row {
    /// A row running `args` in a sandbox that `setup` fills, expecting `expect`.
    pub fn new(
        name: &'static str,
        setup: impl Fn(&Sandbox) + 'static,
        args: &[&str],
        expect: Expect,
    ) -> Self {
        Self {
            name,
            setup: Box::new(setup),
            args: args.iter().map(|a| a.to_string()).collect(),
            expect,
            not_ours: &[],
            after: None,
            env: Vec::new(),
        }
    }

    /// Marks files that must come out of the run exactly as they went in.
    pub fn not_ours(mut self, files: &'static [&'static str]) -> Self {
        self.not_ours = files;
        self
    }

    /// Adds a check on the sandbox after the run.
    pub fn after(mut self, check: impl Fn(&Sandbox) -> Result<(), String> + 'static) -> Self {
        self.after = Some(Box::new(check));
        self
    }

    /// Sets an environment variable for the command.
    #[allow(dead_code)] // for rows that need one (RUNTIME_DIRECTORY, NOTIFY_SOCKET)
    pub fn env(mut self, key: &str, value: &str) -> Self {
        self.env.push((key.to_string(), value.to_string()));
        self
    }
}

/// The row's folder.
pub struct Sandbox {
    dir: tempfile::TempDir,
}

impl Sandbox {
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    pub fn root(&self) -> &Path {
        self.dir.path()
    }

    pub fn write(&self, name: &str, bytes: impl AsRef<[u8]>) {
        let path = self.path(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).unwrap();
        }
        std::fs::write(path, bytes).unwrap();
    }
}

/// What a file is, to tell whether a run replaced or changed it.
#[derive(Debug, PartialEq)]
struct Identity {
    kind: &'static str,
    inode: u64,
    mode: u32,
    contents: Option<Vec<u8>>,
}

fn identity(path: &Path) -> Option<Identity> {
    let meta = std::fs::symlink_metadata(path).ok()?;
    let t = meta.file_type();
    let kind = if t.is_symlink() {
        "symlink"
    } else if t.is_file() {
        "file"
    } else if t.is_dir() {
        "directory"
    } else if t.is_char_device() {
        "char device"
    } else if t.is_block_device() {
        "block device"
    } else if t.is_fifo() {
        "fifo"
    } else {
        "socket"
    };
    let contents = if t.is_file() {
        std::fs::read(path).ok()
    } else if t.is_symlink() {
        std::fs::read_link(path)
            .ok()
            .map(|p| p.as_os_str().as_encoded_bytes().to_vec())
    } else {
        None
    };
    Some(Identity {
        kind,
        inode: meta.ino(),
        mode: meta.mode(),
        contents,
    })
}

/// Runs one row; the error says what went wrong, with the row's name and its output.
pub fn run_row(row: &Row) -> Result<(), String> {
    let sandbox = Sandbox {
        dir: tempfile::tempdir().unwrap(),
    };
    (row.setup)(&sandbox);
    let before: BTreeMap<&str, Option<Identity>> = row
        .not_ours
        .iter()
        .map(|f| (*f, identity(&sandbox.path(f))))
        .collect();

    let mut command = Command::new(BIN);
    command
        .current_dir(sandbox.root())
        .args(&row.args)
        .env_remove("RUST_LOG")
        .env("XDG_RUNTIME_DIR", sandbox.root())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in &row.env {
        command.env(k, v);
    }
    let started = Instant::now();
    let mut child = command
        .spawn()
        .map_err(|e| format!("{}: spawn: {e}", row.name))?;
    // Read both pipes on threads so a chatty child cannot block on a full pipe.
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let out_reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = out.read_to_end(&mut v);
        v
    });
    let err_reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = err.read_to_end(&mut v);
        v
    });
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > HANG_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "{}: hung: no exit within {HANG_LIMIT:?} (args {:?})",
                row.name, row.args
            ));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let stdout = out_reader.join().unwrap();
    let stderr = String::from_utf8_lossy(&err_reader.join().unwrap()).into_owned();
    let show = |what: &str| {
        format!(
            "{}: {what}\n  args: {:?}\n  exit: {:?}\n  stderr: {}\n  stdout: {}",
            row.name,
            row.args,
            status.code(),
            shorten(&stderr),
            shorten(&String::from_utf8_lossy(&stdout))
        )
    };
    if status.code() == Some(101) || stderr.contains("panicked") {
        return Err(show("panicked"));
    }
    match &row.expect {
        Expect::Succeeds => {
            if !status.success() {
                return Err(show("expected success"));
            }
        }
        Expect::Refused { code, needles } => {
            if status.success() {
                return Err(show("expected a refusal, got exit 0"));
            }
            if let Some(code) = code {
                if status.code() != Some(*code) {
                    return Err(show(&format!("expected exit code {code}")));
                }
            }
            let lines: Vec<&str> = stderr.lines().collect();
            if lines.len() != 1 || !lines[0].starts_with("error: ") {
                return Err(show(
                    "expected exactly one stderr line starting with \"error: \"",
                ));
            }
            let line = lines[0];
            if line.chars().count() >= MAX_LINE {
                return Err(show(&format!(
                    "the error line has {} characters (limit {MAX_LINE})",
                    line.chars().count()
                )));
            }
            for needle in *needles {
                if !line.contains(needle) {
                    return Err(show(&format!("expected {needle:?} in the error line")));
                }
            }
        }
    }
    for (file, was) in &before {
        let now = identity(&sandbox.path(file));
        if &now != was {
            return Err(show(&format!(
                "{file} is not ours but was changed: before {}, after {}",
                describe(was),
                describe(&now)
            )));
        }
    }
    if let Some(check) = &row.after {
        check(&sandbox).map_err(|e| show(&e))?;
    }
    Ok(())
}

fn describe(id: &Option<Identity>) -> String {
    match id {
        None => "absent".into(),
        Some(i) => format!(
            "{} inode {} mode {:o} ({} bytes)",
            i.kind,
            i.inode,
            i.mode,
            i.contents.as_ref().map_or(0, |c| c.len())
        ),
    }
}

fn shorten(text: &str) -> String {
    if text.len() > 2000 {
        let cut = (0..=2000)
            .rev()
            .find(|i| text.is_char_boundary(*i))
            .unwrap();
        format!("{}… ({} bytes)", &text[..cut], text.len())
    } else {
        text.to_string()
    }
}
