//! Work inside one view split over the machine's cores when they would otherwise idle: a
//! single view runs its stages one after another, so without this the second core of the
//! robot (and of the bench machine) waits. When several views run side by side, each on its
//! own thread, every core is busy already and the work stays on the calling thread.
//! Results never depend on the split: every helper returns what the serial loop would.
//!
//! OpenCV's own thread pool is switched off the first time a view starts: its parallel loops
//! would compete with these threads and the views' threads for the same two cores (on a
//! loaded bench machine a single view ran about twice as long with it on).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

/// Threads running a view's stages right now (see [`Busy`]).
static BUSY: AtomicUsize = AtomicUsize::new(0);

fn cores() -> usize {
    static CORES: OnceLock<usize> = OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Marks the calling thread as busy with a view until dropped.
pub struct Busy(());

impl Busy {
    /// Counts the calling thread in.
    pub fn enter() -> Self {
        static OPENCV_SERIAL: OnceLock<()> = OnceLock::new();
        OPENCV_SERIAL.get_or_init(|| {
            // Only a speed setting: OpenCV runs the same code on one thread if it refuses.
            let _ = opencv::core::set_num_threads(1);
        });
        BUSY.fetch_add(1, Ordering::Relaxed);
        Busy(())
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        BUSY.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Whether a second thread would find an idle core.
fn spare_core() -> bool {
    BUSY.load(Ordering::Relaxed) < cores()
}

/// Runs both closures, side by side when a core is spare.
pub fn join<A: Send, B: Send>(
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    if !spare_core() {
        return (a(), b());
    }
    std::thread::scope(|s| {
        // The second thread counts as busy, so that what it calls does not split again.
        let other = s.spawn(|| {
            let _busy = Busy::enter();
            b()
        });
        let first = a();
        (first, other.join().expect("a parallel stage panicked"))
    })
}

/// `f` of every index in `0..n`, in order; the upper half on a second thread when a core
/// is spare.
pub fn map<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    if n < 2 || !spare_core() {
        return (0..n).map(f).collect();
    }
    let mid = n / 2;
    let f = &f;
    let (mut low, high) = join(
        || (0..mid).map(f).collect::<Vec<T>>(),
        || (mid..n).map(f).collect::<Vec<T>>(),
    );
    low.extend(high);
    low
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The split must keep every index once and in order, busy or not.
    #[test]
    fn map_keeps_order_and_count() {
        let serial: Vec<usize> = (0..101).map(|i| i * i).collect();
        assert_eq!(map(101, |i| i * i), serial);
        let _busy: Vec<Busy> = (0..cores()).map(|_| Busy::enter()).collect();
        assert_eq!(map(101, |i| i * i), serial);
        assert_eq!(map(1, |i| i + 7), vec![7]);
        assert!(map(0, |i| i).is_empty());
    }
}
