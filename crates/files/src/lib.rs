//! Reading the tool's input files safely, for every crate that reads one (specs, maps,
//! missions, event scripts, controller libraries).
//!
//! Invariant: [`read`] never reads more than [`max_bytes`] + 1 bytes, so `/dev/zero` or a
//! runaway pipe cannot exhaust memory, and its error says *why* a path cannot be read — not
//! found, a directory, a symlink loop, a device — instead of a generic I/O message.
//!
//! Regular files and pipes (`<(...)`, `/dev/stdin` from a pipe) are read; directories and
//! devices are refused.

use std::io::Read;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// The default input size limit: 256 MiB. The largest shared corpus spec is 0.3 MB, but a
/// controller library (`funnels.json`, every funnel with its proof) runs to tens of MB.
pub const DEFAULT_MAX_BYTES: u64 = 256 << 20;

static MAX_BYTES: AtomicU64 = AtomicU64::new(DEFAULT_MAX_BYTES);

/// Sets the size limit of every input file read from now on (the CLI's `--max-input-mb`).
pub fn set_max_bytes(limit: u64) {
    MAX_BYTES.store(limit, Ordering::Relaxed);
}

/// The current input size limit in bytes.
pub fn max_bytes() -> u64 {
    MAX_BYTES.load(Ordering::Relaxed)
}

/// Why an input file cannot be read. The message is meant to follow `FILE: `.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// Nothing at that path.
    #[error("not found")]
    NotFound,
    /// A directory where a file was expected.
    #[error("is a directory, not a file")]
    Directory,
    /// A chain of symbolic links that never ends.
    #[error("is a symbolic link loop")]
    SymlinkLoop,
    /// A device or socket.
    #[error("is a {0}, not a file")]
    Special(&'static str),
    /// Longer than the limit.
    #[error("is larger than the input limit of {limit_mib} MiB (raise it with --max-input-mb)")]
    TooLarge {
        /// The limit in MiB (rounded up).
        limit_mib: u64,
    },
    /// Any other I/O failure (permissions, …).
    #[error("cannot read the file: {0}")]
    Io(std::io::Error),
}

/// ELOOP on Linux and the BSDs' value, which `io::ErrorKind` does not name on stable Rust.
fn is_loop(e: &std::io::Error) -> bool {
    matches!(e.raw_os_error(), Some(40) | Some(62))
}

fn classify(e: std::io::Error) -> ReadError {
    if e.kind() == std::io::ErrorKind::NotFound {
        ReadError::NotFound
    } else if is_loop(&e) {
        ReadError::SymlinkLoop
    } else {
        ReadError::Io(e)
    }
}

/// Checks that `path` names something [`read`] accepts (a regular file or a pipe), following
/// symbolic links, without reading it.
pub fn check(path: &Path) -> Result<(), ReadError> {
    let meta = std::fs::metadata(path).map_err(classify)?;
    let kind = meta.file_type();
    if kind.is_dir() {
        return Err(ReadError::Directory);
    }
    if kind.is_file() {
        return Ok(());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return Ok(());
        }
        if kind.is_char_device() {
            return Err(ReadError::Special("character device"));
        }
        if kind.is_block_device() {
            return Err(ReadError::Special("block device"));
        }
        if kind.is_socket() {
            return Err(ReadError::Special("socket"));
        }
    }
    Err(ReadError::Special("special file"))
}

/// Reads the whole of `path`, refusing what [`check`] refuses and anything longer than
/// [`max_bytes`].
pub fn read(path: &Path) -> Result<Vec<u8>, ReadError> {
    check(path)?;
    read_from(std::fs::File::open(path).map_err(classify)?)
}

/// Everything `reader` gives, refusing more than [`max_bytes`] (for a file the caller opened
/// itself, e.g. to lock it first).
pub fn read_from(reader: impl Read) -> Result<Vec<u8>, ReadError> {
    let limit = max_bytes();
    let mut bytes = Vec::new();
    reader
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(ReadError::Io)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge {
            limit_mib: limit.div_ceil(1 << 20),
        });
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("dynabs-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn names_the_cause() {
        let d = scratch("cause");
        assert!(matches!(read(&d.join("none")), Err(ReadError::NotFound)));
        assert!(matches!(read(&d), Err(ReadError::Directory)));
        std::fs::write(d.join("a"), b"abc").unwrap();
        assert_eq!(read(&d.join("a")).unwrap(), b"abc");
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(d.join("l2"), d.join("l1")).unwrap();
            std::os::unix::fs::symlink(d.join("l1"), d.join("l2")).unwrap();
            assert!(matches!(read(&d.join("l1")), Err(ReadError::SymlinkLoop)));
            assert!(matches!(
                read(Path::new("/dev/null")),
                Err(ReadError::Special("character device"))
            ));
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn stops_at_the_limit() {
        let d = scratch("limit");
        std::fs::write(d.join("big"), vec![b'x'; 3 << 20]).unwrap();
        // The limit is process-wide; this test is the only one that changes it.
        set_max_bytes(2 << 20);
        let e = read(&d.join("big")).unwrap_err();
        set_max_bytes(DEFAULT_MAX_BYTES);
        assert!(matches!(e, ReadError::TooLarge { limit_mib: 2 }), "{e}");
        assert!(e.to_string().contains("--max-input-mb"));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
