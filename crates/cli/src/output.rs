//! Output files, written atomically: a temporary file beside the target, then a rename, so an
//! interrupted run leaves the previous file or none, never a truncated one.
//!
//! An interrupt (SIGINT, SIGTERM) must not leave the temporary file behind either: from the
//! first write on, the process handles those signals itself. With no write in progress it
//! ends at once (exit code 130, as a shell reports a Ctrl-C); during a write it lets the write
//! finish (rename included) and ends right after it.

use crate::exit::CliError;
use std::io::Write;
use std::path::Path;

/// Exit code after an interrupt: 128 + SIGINT, what shells report for Ctrl-C.
pub const INTERRUPTED: i32 = 130;

#[cfg(unix)]
mod interrupt {
    //! The signal side: one atomic word, `2 × (writes in progress) + (interrupted ? 1 : 0)`,
    //! and a handler that only touches it and calls `_exit` (both async-signal-safe).

    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Once;

    static STATE: AtomicUsize = AtomicUsize::new(0);
    static INSTALL: Once = Once::new();

    const SIGINT: i32 = 2;
    const SIGTERM: i32 = 15;

    extern "C" {
        fn signal(signum: i32, handler: usize) -> usize;
        fn _exit(status: i32) -> !;
    }

    extern "C" fn on_signal(_: i32) {
        let before = STATE.fetch_or(1, Ordering::SeqCst);
        if before >> 1 == 0 {
            // SAFETY: `_exit` is async-signal-safe and ends the process without unwinding.
            unsafe { _exit(super::INTERRUPTED) }
        }
        // A write is in progress: the last one to finish ends the process.
    }

    /// Marks the start of a write (installing the handler on first use).
    pub fn begin() {
        INSTALL.call_once(|| {
            let handler = on_signal as extern "C" fn(i32) as usize;
            // SAFETY: the handler only uses an atomic and `_exit`.
            unsafe {
                signal(SIGINT, handler);
                signal(SIGTERM, handler);
            }
        });
        if STATE.fetch_add(2, Ordering::SeqCst) & 1 == 1 {
            // Interrupted before this write began: do not start it.
            end();
            loop {
                std::thread::park();
            }
        }
    }

    /// Marks the end of a write; ends the process if an interrupt came meanwhile.
    pub fn end() {
        let before = STATE.fetch_sub(2, Ordering::SeqCst);
        if before & 1 == 1 && before >> 1 == 1 {
            // SAFETY: as in the handler; every write has completed.
            unsafe { _exit(super::INTERRUPTED) }
        }
    }
}

#[cfg(not(unix))]
mod interrupt {
    pub fn begin() {}
    pub fn end() {}
}

/// Writes `contents` to `path` atomically (see the module docs).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), CliError> {
    interrupt::begin();
    let result = write_then_rename(path, contents);
    interrupt::end();
    result
}

fn write_then_rename(path: &Path, contents: &[u8]) -> Result<(), CliError> {
    let fail = |what: &str, e: std::io::Error| {
        CliError::BadInput(format!("{}: cannot {what}: {e}", path.display()))
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| CliError::BadInput(format!("{}: not a file name", path.display())))?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(fail("write", e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        fail("rename the temporary file onto", e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("dynabs-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("a.json");
        write_atomic(&f, b"{\"old\": 1}").unwrap();
        write_atomic(&f, b"{\"new\": 2}").unwrap();
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "{\"new\": 2}");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["a.json"]);
        // a folder that does not exist: a clear error naming the file
        let e = write_atomic(&dir.join("no/such/b.json"), b"x").unwrap_err();
        assert!(
            e.to_string().contains("no/such/b.json: cannot write"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
