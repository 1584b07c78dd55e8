//! A POSIX shared-memory object mapped into this process (`open` in `/dev/shm` + `mmap`).
//!
//! The object is opened as glibc's `shm_open` does it, by its path under `/dev/shm` (the
//! same object: publishers using `shm_open` and we interoperate), with `open(2)` instead:
//! before glibc 2.34 `shm_open` lives in librt, and the NAO binary needs only libc, libm,
//! libpthread and libdl (docs/nao-build.md).
//!
//! Readers map read-only: the daemon is a second reader next to the team framework and must
//! never write into the framework's memory (libbhuman's and Nao Devils' own readers *do*
//! write a reservation index or swap flags; doing that here would steal their samples).
//! Every access goes through atomic loads and stores of at most 32 bits, which are plain
//! moves on x86 and sound on read-only pages; 64-bit values are read as two words inside a
//! consistency check (seqlock or index re-check) instead.
//!
//! Known limit: if the publisher shrinks the object with `ftruncate` while it is mapped, a
//! read past the new end raises SIGBUS. Publishers recreate (unlink + create) or keep the
//! size, as all three layouts' writers do.

use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicU32, AtomicU8, Ordering};
use std::time::{Duration, Instant};

/// Why an object could not be mapped.
#[derive(Debug)]
pub(crate) enum OpenFailure {
    /// No object of that name exists.
    NotFound,
    /// The name is taken by something that is not a shared-memory object (`kind`: "a FIFO",
    /// "a directory", "a symbolic link", ...): any local user can make one in `/dev/shm`, and
    /// opening a FIFO would block for ever, so it is neither opened nor replaced.
    NotShm(&'static str),
    /// The object is not the size the layout has (its size in bytes).
    Size(usize),
    /// The object exists but a system call failed (`action` names it).
    Os(&'static str, io::Error),
}

/// A mapped shared-memory object; unmapped on drop.
pub(crate) struct ShmMap {
    ptr: *mut u8,
    len: usize,
    fd: OwnedFd,
}

// SAFETY: the mapping is process-wide memory; all accesses are atomic loads/stores, so moving
// the owner to another thread is sound.
unsafe impl Send for ShmMap {}

impl ShmMap {
    /// Maps an existing object read-only if it is exactly `len` bytes (a layout's whole
    /// struct: an object of another size is another layout, or another release of it).
    pub(crate) fn open_read_only(name: &str, len: usize) -> Result<Self, OpenFailure> {
        let fd = open_object(name)?;
        let stat = fstat(&fd).map_err(|e| OpenFailure::Os("fstat", e))?;
        let actual = usize::try_from(stat.st_size).unwrap_or(usize::MAX);
        if actual != len {
            return Err(OpenFailure::Size(actual));
        }
        Self::map(fd, len, libc::PROT_READ).map_err(|e| OpenFailure::Os("mmap", e))
    }

    /// Creates a fresh object of `len` zero bytes, replacing an old shared-memory object of
    /// that name (readers still mapping the old one see it unlinked and reopen), and maps it
    /// read-write. A name taken by anything else (a planted FIFO or symlink) is refused and
    /// left alone; `O_CREAT | O_EXCL` never follows a symlink planted in between.
    pub(crate) fn create(name: &str, len: usize) -> Result<Self, OpenFailure> {
        let c_name = c_name(name);
        match lstat(&c_name) {
            Ok(stat) => {
                if let Some(kind) = not_regular(stat.st_mode) {
                    return Err(OpenFailure::NotShm(kind));
                }
                // SAFETY: c_name is a valid NUL-terminated string; ENOENT is fine here.
                unsafe { libc::unlink(c_name.as_ptr()) };
            }
            Err(e) if e.raw_os_error() == Some(libc::ENOENT) => {}
            Err(e) => return Err(OpenFailure::Os("lstat", e)),
        }
        // SAFETY: as above.
        let raw = unsafe {
            libc::open(
                c_name.as_ptr(),
                libc::O_RDWR | libc::O_CREAT | libc::O_EXCL | SHM_FLAGS,
                0o644 as libc::c_uint,
            )
        };
        if raw < 0 {
            return Err(OpenFailure::Os("creating", io::Error::last_os_error()));
        }
        // SAFETY: raw is a fresh descriptor we own.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };
        // SAFETY: fd is valid.
        if unsafe { libc::ftruncate(fd.as_raw_fd(), len as libc::off_t) } != 0 {
            let err = io::Error::last_os_error();
            // SAFETY: as above.
            unsafe { libc::unlink(c_name.as_ptr()) };
            return Err(OpenFailure::Os("ftruncate", err));
        }
        Self::map(fd, len, libc::PROT_READ | libc::PROT_WRITE)
            .map_err(|e| OpenFailure::Os("mmap", e))
    }

    fn map(fd: OwnedFd, len: usize, prot: libc::c_int) -> io::Result<Self> {
        if len == 0 {
            // mmap refuses length 0 (no layout is empty; only a test would ask).
            return Ok(Self {
                ptr: std::ptr::null_mut(),
                len,
                fd,
            });
        }
        // SAFETY: fd is a valid shm descriptor; we ask the kernel for a fresh shared mapping.
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                prot,
                libc::MAP_SHARED,
                fd.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return Err(io::Error::last_os_error());
        }
        Ok(Self {
            ptr: ptr.cast(),
            len,
            fd,
        })
    }

    /// Size of the mapping in bytes (the object's size when it was opened).
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// True once the object was unlinked (its publisher replaced or removed it): reading on
    /// would only ever see the last sample of a dead object.
    pub(crate) fn is_unlinked(&self) -> bool {
        fstat(&self.fd).is_ok_and(|stat| stat.st_nlink == 0)
    }

    /// True if `name` still refers to this very object (same inode), so unlinking it removes
    /// ours and not a successor's.
    pub(crate) fn is_named(&self, name: &str) -> bool {
        let Ok(other) = open_object(name) else {
            return false;
        };
        match (inode(&self.fd), inode(&other)) {
            (Some(a), Some(b)) => a == b,
            _ => false,
        }
    }

    fn check(&self, offset: usize, size: usize, align: usize) {
        assert!(
            offset.is_multiple_of(align) && offset + size <= self.len,
            "shared-memory access at {offset}+{size} outside the {} mapped bytes",
            self.len
        );
    }

    /// An atomic byte load.
    pub(crate) fn load_u8(&self, offset: usize, order: Ordering) -> u8 {
        self.check(offset, 1, 1);
        // SAFETY: in bounds (checked); AtomicU8 has alignment 1; loads are fine on read-only pages.
        unsafe { AtomicU8::from_ptr(self.ptr.add(offset)) }.load(order)
    }

    /// An atomic 32-bit load (native byte order, little-endian on the NAO).
    pub(crate) fn load_u32(&self, offset: usize, order: Ordering) -> u32 {
        self.check(offset, 4, 4);
        // SAFETY: in bounds and 4-aligned (checked; the mapping is page-aligned).
        unsafe { AtomicU32::from_ptr(self.ptr.add(offset).cast()) }.load(order)
    }

    /// An atomic 32-bit store; only on a mapping made by `create`.
    pub(crate) fn store_u32(&self, offset: usize, value: u32, order: Ordering) {
        self.check(offset, 4, 4);
        // SAFETY: in bounds and aligned; `create` maps read-write.
        unsafe { AtomicU32::from_ptr(self.ptr.add(offset).cast()) }.store(value, order)
    }

    /// Relaxed word-by-word copy of `out.len()` 32-bit words starting at `offset`.
    pub(crate) fn copy_words(&self, offset: usize, out: &mut [u32]) {
        self.check(offset, out.len() * 4, 4);
        for (i, word) in out.iter_mut().enumerate() {
            *word = self.load_u32(offset + 4 * i, Ordering::Relaxed);
        }
    }

    /// Relaxed byte-by-byte copy (for the unaligned id strings of other frameworks).
    pub(crate) fn copy_bytes(&self, offset: usize, out: &mut [u8]) {
        self.check(offset, out.len(), 1);
        for (i, byte) in out.iter_mut().enumerate() {
            *byte = self.load_u8(offset + i, Ordering::Relaxed);
        }
    }
}

impl Drop for ShmMap {
    fn drop(&mut self) {
        if !self.ptr.is_null() {
            // SAFETY: ptr/len are exactly what mmap returned.
            unsafe { libc::munmap(self.ptr.cast(), self.len) };
        }
    }
}

/// Removes the name `name` (the object lives on while mapped).
pub(crate) fn unlink(name: &str) {
    let c_name = c_name(name);
    // SAFETY: valid NUL-terminated string.
    unsafe { libc::unlink(c_name.as_ptr()) };
}

/// The flags `shm_open` adds: no symlinks, closed on exec.
const SHM_FLAGS: libc::c_int = libc::O_NOFOLLOW | libc::O_CLOEXEC;

/// Where the POSIX object `name` ("/nao-camcal-joints") lives: `/dev/shm/nao-camcal-joints`.
fn c_name(name: &str) -> CString {
    // Names are checked by `check_name` before they get here; a NUL cannot pass it.
    CString::new(format!("/dev/shm/{}", name.trim_start_matches('/'))).unwrap_or_default()
}

/// Opens the object `name` read-only, without blocking and without following a symlink,
/// and only if it is a regular file (what a shared-memory object is): a FIFO would block
/// `open` for ever, a directory or device is no memory. `lstat` first, so a device node is
/// not even opened; `fstat` after, so one swapped in meanwhile is still refused.
fn open_object(name: &str) -> Result<OwnedFd, OpenFailure> {
    let c_name = c_name(name);
    match lstat(&c_name) {
        Ok(stat) => {
            if let Some(kind) = not_regular(stat.st_mode) {
                return Err(OpenFailure::NotShm(kind));
            }
        }
        Err(e) if e.raw_os_error() == Some(libc::ENOENT) => return Err(OpenFailure::NotFound),
        Err(e) => return Err(OpenFailure::Os("lstat", e)),
    }
    // SAFETY: c_name is a valid NUL-terminated string.
    let raw = unsafe {
        libc::open(
            c_name.as_ptr(),
            libc::O_RDONLY | libc::O_NONBLOCK | SHM_FLAGS,
            0,
        )
    };
    if raw < 0 {
        let err = io::Error::last_os_error();
        return Err(match err.raw_os_error() {
            Some(libc::ENOENT) => OpenFailure::NotFound,
            Some(libc::ELOOP) => OpenFailure::NotShm("a symbolic link"),
            _ => OpenFailure::Os("open", err),
        });
    }
    // SAFETY: raw is a fresh descriptor we own.
    let fd = unsafe { OwnedFd::from_raw_fd(raw) };
    let stat = fstat(&fd).map_err(|e| OpenFailure::Os("fstat", e))?;
    match not_regular(stat.st_mode) {
        Some(kind) => Err(OpenFailure::NotShm(kind)),
        None => Ok(fd),
    }
}

/// What a file that is not a regular file is, in words; `None` for a regular file.
fn not_regular(mode: libc::mode_t) -> Option<&'static str> {
    match mode & libc::S_IFMT {
        libc::S_IFREG => None,
        libc::S_IFIFO => Some("a FIFO"),
        libc::S_IFDIR => Some("a directory"),
        libc::S_IFLNK => Some("a symbolic link"),
        libc::S_IFCHR => Some("a character device"),
        libc::S_IFBLK => Some("a block device"),
        libc::S_IFSOCK => Some("a socket"),
        _ => Some("not a regular file"),
    }
}

fn lstat(path: &CString) -> io::Result<libc::stat> {
    // SAFETY: lstat into a zeroed stat buffer; path is NUL-terminated.
    let mut stat: libc::stat = unsafe { std::mem::zeroed() };
    if unsafe { libc::lstat(path.as_ptr(), &mut stat) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(stat)
}

fn fstat(fd: &OwnedFd) -> io::Result<libc::stat> {
    // SAFETY: fstat into a zeroed stat buffer on a valid descriptor.
    let mut stat: libc::stat = unsafe { std::mem::zeroed() };
    if unsafe { libc::fstat(fd.as_raw_fd(), &mut stat) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(stat)
}

fn inode(fd: &OwnedFd) -> Option<(libc::dev_t, libc::ino_t)> {
    fstat(fd).ok().map(|stat| (stat.st_dev, stat.st_ino))
}

/// How long a consistent copy may take before it is retried. Both foreign layouts can only
/// hand a torn buffer to a checker that looks at an index before and after the copy if the
/// writer published twice meanwhile (an A-B-A of the index); their writers publish once per
/// LoLA cycle (12 ms), so a copy shorter than this cannot see that.
pub(crate) const ABA_GUARD: Duration = Duration::from_millis(1);

/// How long a reader keeps retrying a copy that was overwritten or caught mid-write. A real
/// publisher writes a few hundred bytes in well under a microsecond; a sample still changing
/// after this window means a publisher that hangs mid-write (or a starved reader).
pub(crate) const RETRY_WINDOW: Duration = Duration::from_millis(3);

/// Runs `attempt` until it yields a consistent copy, for at least 4 tries and at most
/// `RETRY_WINDOW`; `Err(attempts)` when it never did.
pub(crate) fn retry_consistent<T>(mut attempt: impl FnMut() -> Option<T>) -> Result<T, u32> {
    let start = Instant::now();
    let mut attempts = 0u32;
    loop {
        attempts += 1;
        if let Some(value) = attempt() {
            return Ok(value);
        }
        if attempts >= 4 && start.elapsed() > RETRY_WINDOW {
            return Err(attempts);
        }
        if attempts < 16 {
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unique(tag: &str) -> String {
        format!("/nao_camcal_shmtest_{tag}_{}", std::process::id())
    }

    #[test]
    fn a_created_object_is_seen_by_a_read_only_mapping_and_unlinking_is_noticed() {
        let name = unique("basic");
        let writer = ShmMap::create(&name, 64).expect("create");
        writer.store_u32(8, 0xDEAD_BEEF, Ordering::Release);
        assert!(matches!(
            ShmMap::open_read_only(&name, 60),
            Err(OpenFailure::Size(64))
        ));
        let reader = ShmMap::open_read_only(&name, 64)
            .map_err(|_| ())
            .expect("open");
        assert_eq!(reader.len(), 64);
        assert_eq!(reader.load_u32(8, Ordering::Acquire), 0xDEAD_BEEF);
        assert_eq!(reader.load_u8(8, Ordering::Relaxed), 0xEF, "little-endian");
        assert!(writer.is_named(&name));
        assert!(!reader.is_unlinked());
        unlink(&name);
        assert!(reader.is_unlinked());
        assert!(!writer.is_named(&name));
    }

    #[test]
    fn a_missing_object_is_not_found() {
        assert!(matches!(
            ShmMap::open_read_only(&unique("missing"), 64),
            Err(OpenFailure::NotFound)
        ));
    }

    /// Catches: a FIFO blocking `open` for ever (this test would hang), a directory mapped,
    /// a symlink followed, and the creator replacing or following what it did not make.
    #[test]
    fn names_that_are_not_shared_memory_are_refused_by_reader_and_creator_alike() {
        let dir = unique("dir");
        let fifo = unique("fifo");
        let link = unique("link");
        let path = |name: &str| format!("/dev/shm{name}");
        std::fs::create_dir(path(&dir)).unwrap();
        let c = CString::new(path(&fifo)).unwrap();
        // SAFETY: valid path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let target = tempfile::NamedTempFile::new().unwrap();
        std::os::unix::fs::symlink(target.path(), path(&link)).unwrap();
        for (name, kind) in [
            (&dir, "a directory"),
            (&fifo, "a FIFO"),
            (&link, "a symbolic link"),
        ] {
            match ShmMap::open_read_only(name, 64) {
                Err(OpenFailure::NotShm(k)) => assert_eq!(k, kind),
                other => panic!("{name}: {:?}", other.map(|m| m.len())),
            }
            match ShmMap::create(name, 64) {
                Err(OpenFailure::NotShm(k)) => assert_eq!(k, kind),
                other => panic!("{name}: {:?}", other.map(|m| m.len())),
            }
            let meta = std::fs::symlink_metadata(path(name)).expect("left in place");
            assert!(!meta.is_file(), "{name} was replaced");
        }
        assert_eq!(std::fs::metadata(target.path()).unwrap().len(), 0);
        std::fs::remove_dir(path(&dir)).unwrap();
        std::fs::remove_file(path(&fifo)).unwrap();
        std::fs::remove_file(path(&link)).unwrap();
    }

    #[test]
    fn retries_stop_after_the_window_and_report_the_attempts() {
        let attempts = retry_consistent(|| None::<()>).unwrap_err();
        assert!(attempts >= 4);
        let mut n = 0;
        assert_eq!(
            retry_consistent(|| {
                n += 1;
                (n == 3).then_some(n)
            }),
            Ok(3)
        );
    }
}
