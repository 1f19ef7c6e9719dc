//! Ending the process early without tearing an output: interrupts (SIGINT, SIGTERM) and the
//! `--timeout` watchdog share one atomic word, `2 × (writes in progress) + (stop requested ?
//! 1 : 0)`, and one exit code. With no write in progress the process ends at once; during a
//! write the last write to finish ends it. The signal handler only touches atomics and calls
//! `_exit` (both async-signal-safe).

use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};
use std::sync::Once;
use std::time::{Duration, Instant};

/// Exit code after an interrupt: 128 + SIGINT, what shells report for Ctrl-C.
pub const INTERRUPTED: i32 = 130;

static STATE: AtomicUsize = AtomicUsize::new(0);
static CODE: AtomicI32 = AtomicI32::new(INTERRUPTED);
static INSTALL: Once = Once::new();

#[cfg(unix)]
mod os {
    extern "C" {
        fn signal(signum: i32, handler: usize) -> usize;
        fn _exit(status: i32) -> !;
    }

    const SIGINT: i32 = 2;
    const SIGTERM: i32 = 15;

    extern "C" fn on_signal(_: i32) {
        super::stop(super::INTERRUPTED);
    }

    /// Routes SIGINT and SIGTERM to [`super::stop`].
    pub fn install() {
        let handler = on_signal as extern "C" fn(i32) as usize;
        // SAFETY: the handler only uses atomics and `_exit`.
        unsafe {
            signal(SIGINT, handler);
            signal(SIGTERM, handler);
        }
    }

    /// Ends the process at once, without unwinding or flushing.
    pub fn exit(code: i32) -> ! {
        // SAFETY: `_exit` is async-signal-safe and ends the process.
        unsafe { _exit(code) }
    }
}

#[cfg(not(unix))]
mod os {
    pub fn install() {}
    pub fn exit(code: i32) -> ! {
        std::process::exit(code)
    }
}

/// Requests the end of the process with `code`: now if no write is in progress, else when
/// the last one finishes.
fn stop(code: i32) {
    // The first request's code wins.
    let _ = CODE.compare_exchange(INTERRUPTED, code, Ordering::SeqCst, Ordering::SeqCst);
    let before = STATE.fetch_or(1, Ordering::SeqCst);
    if before >> 1 == 0 {
        os::exit(CODE.load(Ordering::SeqCst))
    }
}

/// Handles SIGINT and SIGTERM from now on (called at the first write, and by [`deadline`]).
pub fn install() {
    INSTALL.call_once(os::install);
}

/// Marks the start of a write.
pub fn begin() {
    install();
    if STATE.fetch_add(2, Ordering::SeqCst) & 1 == 1 {
        // Stopped before this write began: do not start it.
        end();
        loop {
            std::thread::park();
        }
    }
}

/// Marks the end of a write; ends the process if a stop was requested meanwhile.
pub fn end() {
    let before = STATE.fetch_sub(2, Ordering::SeqCst);
    if before & 1 == 1 && before >> 1 == 1 {
        os::exit(CODE.load(Ordering::SeqCst))
    }
}

/// Starts the `--timeout` watchdog: at `at`, prints `message` and ends the process with
/// `code` (the limit exit code), letting a write in progress finish first.
pub fn deadline(at: Instant, code: i32, message: String) {
    install();
    std::thread::spawn(move || {
        std::thread::sleep(at.saturating_duration_since(Instant::now()));
        eprintln!("error: {message}");
        stop(code);
    });
}

/// `now + seconds`, or `None` when that instant is not representable (a deadline too far
/// away to matter).
pub fn instant_after(seconds: f64) -> Option<Instant> {
    Duration::try_from_secs_f64(seconds)
        .ok()
        .and_then(|d| Instant::now().checked_add(d))
}
