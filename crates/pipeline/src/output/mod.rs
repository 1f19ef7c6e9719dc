//! Output files. A regular file is written atomically: a temporary file beside the target,
//! then a rename, so an interrupted run leaves the previous file or none, never a truncated
//! one. Around that:
//! - a symbolic link is followed, and its target is written (the link stays a link);
//! - a FIFO or a character device (`/dev/null`, `/dev/stdout`) is written directly, never
//!   replaced by a regular file;
//! - temporary names are short (`.dynabs-PID-N.tmp`), whatever the length of the target's;
//! - temporaries left by a killed run (its PID no longer alive) are removed by the next write
//!   into the same folder;
//! - [`check_output`] and [`OutDir::open`] check every output before the work starts, and
//!   refuse an output that is one of the run's own inputs;
//! - [`OutDir`] holds an exclusive lock on the output folder, so two runs into one folder
//!   never mix their outputs (the second waits).
//!
//! An interrupt (SIGINT, SIGTERM) or `--timeout` never tears an output (see `interrupt.rs`).

pub mod interrupt;

use crate::error::Error;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The prefix of temporary files; [`clean_stale`] recognises them by it.
const TMP_PREFIX: &str = ".dynabs-";

/// How many symbolic links [`resolve`] follows before it calls the chain a loop (Linux's).
const MAX_LINKS: usize = 40;

/// Writes `contents` to `path` (see the module docs).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), Error> {
    interrupt::begin();
    let result = write(path, contents);
    interrupt::end();
    result
}

fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::BadInput(format!("{}: {what}", path.display()))
}

/// What is at an output path (after following symbolic links).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Nothing yet, or a regular file: replaced atomically.
    Replace,
    /// A FIFO or a character device: written in place.
    Stream,
}

/// `path` with every symbolic link followed, also a dangling one (whose target will be
/// created).
fn resolve(path: &Path) -> Result<PathBuf, Error> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p).map_err(|e| bad(path, e))?;
                p = match p.parent() {
                    Some(dir) if to.is_relative() => dir.join(to),
                    _ => to,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(bad(path, "is a symbolic link loop"))
}

/// The kind of the (resolved) target, or why it cannot be an output.
fn kind(target: &Path, shown: &Path) -> Result<Kind, Error> {
    let meta = match std::fs::metadata(target) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Kind::Replace),
        Err(e) => return Err(bad(shown, e)),
    };
    let t = meta.file_type();
    if t.is_dir() {
        return Err(bad(shown, "is a directory, not a file"));
    }
    if t.is_file() {
        return Ok(Kind::Replace);
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() || t.is_char_device() {
            return Ok(Kind::Stream);
        }
    }
    Err(bad(
        shown,
        "is a special file (block device or socket), not an output",
    ))
}

fn write(path: &Path, contents: &[u8]) -> Result<(), Error> {
    let target = resolve(path)?;
    match kind(&target, path)? {
        Kind::Stream => std::fs::OpenOptions::new()
            .write(true)
            .open(&target)
            .and_then(|mut f| f.write_all(contents))
            .map_err(|e| bad(path, format_args!("cannot write: {e}"))),
        Kind::Replace => replace(&target, path, contents),
    }
}

fn folder_of(target: &Path) -> &Path {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A fresh temporary path beside `target` (after removing stale ones there).
fn temporary_for(target: &Path, shown: &Path) -> Result<PathBuf, Error> {
    static SEQ: AtomicUsize = AtomicUsize::new(0);
    let dir = folder_of(target);
    if target.file_name().is_none() {
        return Err(bad(shown, "not a file name"));
    }
    clean_stale(dir);
    Ok(dir.join(format!(
        "{TMP_PREFIX}{}-{}.tmp",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::Relaxed)
    )))
}

fn replace(target: &Path, shown: &Path, contents: &[u8]) -> Result<(), Error> {
    let tmp = temporary_for(target, shown)?;
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(bad(shown, format_args!("cannot write: {e}")));
    }
    std::fs::rename(&tmp, target).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        bad(
            shown,
            format_args!("cannot rename the temporary file onto it: {e}"),
        )
    })
}

/// An output written piece by piece (a trajectory as it is simulated), with the guarantees
/// of [`write_atomic`]: a regular file appears complete at [`Stream::finish`] or not at all (a
/// kill leaves a temporary that the next write removes); a FIFO or device is written directly.
pub struct Stream {
    out: Option<std::io::BufWriter<std::fs::File>>,
    /// (temporary, target) when the target is replaced at the end.
    rename: Option<(PathBuf, PathBuf)>,
    shown: PathBuf,
}

impl Stream {
    /// Starts writing `path`.
    pub fn create(path: &Path) -> Result<Stream, Error> {
        let target = resolve(path)?;
        let cannot = |e: std::io::Error| bad(path, format_args!("cannot write: {e}"));
        let (file, rename) = match kind(&target, path)? {
            Kind::Stream => (
                std::fs::OpenOptions::new()
                    .write(true)
                    .open(&target)
                    .map_err(cannot)?,
                None,
            ),
            Kind::Replace => {
                let tmp = temporary_for(&target, path)?;
                (
                    std::fs::File::create(&tmp).map_err(cannot)?,
                    Some((tmp, target)),
                )
            }
        };
        Ok(Stream {
            out: Some(std::io::BufWriter::new(file)),
            rename,
            shown: path.to_path_buf(),
        })
    }

    /// Appends `bytes`.
    pub fn write(&mut self, bytes: &[u8]) -> Result<(), Error> {
        let out = self.out.as_mut().expect("a stream is open until finished");
        out.write_all(bytes)
            .map_err(|e| bad(&self.shown, format_args!("cannot write: {e}")))
    }

    /// Completes the output (the rename, for a regular file).
    pub fn finish(mut self) -> Result<(), Error> {
        let shown = self.shown.clone();
        let cannot = |e: std::io::Error| bad(&shown, format_args!("cannot write: {e}"));
        let out = self.out.take().expect("a stream is open until finished");
        let file = out.into_inner().map_err(|e| cannot(e.into_error()))?;
        let Some((tmp, target)) = self.rename.take() else {
            return Ok(());
        };
        interrupt::begin();
        let result = file
            .sync_all()
            .and_then(|()| std::fs::rename(&tmp, &target));
        interrupt::end();
        result.map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            cannot(e)
        })
    }
}

impl Drop for Stream {
    /// An unfinished stream leaves nothing: its temporary is removed.
    fn drop(&mut self) {
        if let Some((tmp, _)) = self.rename.take() {
            self.out = None;
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// The PID in a temporary file's name: `.dynabs-PID-N.tmp`, or the `.NAME.tmpPID` of earlier
/// versions.
fn temporary_pid(name: &str) -> Option<u32> {
    if let Some(rest) = name.strip_prefix(TMP_PREFIX) {
        let (pid, n) = rest.strip_suffix(".tmp")?.split_once('-')?;
        n.parse::<usize>().ok()?;
        return pid.parse().ok();
    }
    let (_, pid) = name.strip_prefix('.')?.rsplit_once(".tmp")?;
    pid.parse().ok()
}

#[cfg(unix)]
fn alive(pid: u32) -> bool {
    extern "C" {
        fn kill(pid: i32, sig: i32) -> i32;
    }
    let Ok(pid) = i32::try_from(pid) else {
        return false;
    };
    // SAFETY: signal 0 only checks that the process exists; no signal is sent.
    let r = unsafe { kill(pid, 0) };
    // EPERM: it exists but belongs to someone else.
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(1)
}

#[cfg(not(unix))]
fn alive(_: u32) -> bool {
    true
}

/// Removes the temporary files in `dir` whose writer is no longer running (a run killed
/// during a write).
fn clean_stale(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(temporary_pid) else {
            continue;
        };
        if pid != std::process::id() && !alive(pid) && e.path().is_file() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The identity of a file (device and inode), to tell whether an output is an input.
#[cfg(unix)]
fn identity(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn identity(path: &Path) -> Option<PathBuf> {
    path.canonicalize().ok()
}

/// Checks, before any work, that `path` can be an output: not a directory or special file,
/// in an existing folder, and none of `inputs`.
pub fn check_output(path: &Path, inputs: &[&Path]) -> Result<(), Error> {
    let target = resolve(path)?;
    kind(&target, path)?;
    if let Some(id) = identity(&target) {
        if let Some(input) = inputs.iter().find(|i| identity(i).as_ref() == Some(&id)) {
            return Err(bad(
                path,
                format_args!(
                    "is an input of this run ({}); choose another output",
                    input.display()
                ),
            ));
        }
    }
    let dir = folder_of(&target);
    if !dir.is_dir() {
        return Err(bad(
            path,
            format_args!("the folder {} does not exist", dir.display()),
        ));
    }
    Ok(())
}

/// An output folder, created if needed and locked for this process (released on drop).
pub struct OutDir {
    dir: PathBuf,
    _lock: std::fs::File,
}

/// The lock file inside an output folder.
pub const LOCK_FILE: &str = ".dynabs.lock";

impl OutDir {
    /// Creates and locks `dir` (waiting, with a message, while another run holds it) and
    /// checks that none of the files `names` it will write is one of `inputs`.
    pub fn open(dir: &Path, inputs: &[&Path], names: &[&str]) -> Result<OutDir, Error> {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad(dir, format_args!("cannot create the output folder: {e}")))?;
        let lock_path = dir.join(LOCK_FILE);
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(|e| bad(&lock_path, format_args!("cannot open the lock file: {e}")))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                eprintln!(
                    "waiting: another dynabs run is writing to {} (lock {LOCK_FILE})",
                    dir.display()
                );
                lock.lock()
                    .map_err(|e| bad(&lock_path, format_args!("cannot lock: {e}")))?;
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(bad(&lock_path, format_args!("cannot lock: {e}")))
            }
        }
        let out = OutDir {
            dir: dir.to_path_buf(),
            _lock: lock,
        };
        for name in names {
            check_output(&out.path(name), inputs)?;
        }
        Ok(out)
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path of output `name`.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Starts streaming output `name` (see [`Stream`]).
    pub fn stream(&self, name: &str) -> Result<Stream, Error> {
        Stream::create(&self.path(name))
    }

    /// Writes output `name` (see [`write_atomic`]).
    pub fn write(&self, name: &str, contents: &[u8]) -> Result<(), Error> {
        write_atomic(&self.path(name), contents)
    }

    /// Removes outputs of an earlier run that this run does not produce, so no stale strategy
    /// or picture is mistaken for this run's.
    pub fn remove_stale(&self, names: &[&str]) {
        for name in names {
            let _ = std::fs::remove_file(self.path(name));
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A fresh, empty scratch folder for the unit tests of this crate (`name` unique among them).
    pub(crate) fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dynabs-cli-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = scratch("replace");
        let f = dir.join("a.json");
        write_atomic(&f, b"{\"old\": 1}").unwrap();
        write_atomic(&f, b"{\"new\": 2}").unwrap();
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "{\"new\": 2}");
        assert_eq!(names(&dir), ["a.json"]);
        // a folder that does not exist: a clear error naming the file
        let e = write_atomic(&dir.join("no/such/b.json"), b"x").unwrap_err();
        assert!(
            e.to_string().contains("no/such/b.json: cannot write"),
            "{e}"
        );
        // a name at the file-name limit still works: the temporary's name is short
        let long = dir.join("x".repeat(250));
        write_atomic(&long, b"long").unwrap();
        assert_eq!(std::fs::read(&long).unwrap(), b"long");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn writes_through_links_and_into_fifos() {
        let dir = scratch("links");
        std::fs::write(dir.join("target.json"), b"old").unwrap();
        std::os::unix::fs::symlink("target.json", dir.join("link.json")).unwrap();
        write_atomic(&dir.join("link.json"), b"new").unwrap();
        let link = std::fs::symlink_metadata(dir.join("link.json")).unwrap();
        assert!(link.file_type().is_symlink(), "the link stays a link");
        assert_eq!(std::fs::read(dir.join("target.json")).unwrap(), b"new");
        // a dangling link: its target is created
        std::os::unix::fs::symlink("made.json", dir.join("dangling")).unwrap();
        write_atomic(&dir.join("dangling"), b"made").unwrap();
        assert_eq!(std::fs::read(dir.join("made.json")).unwrap(), b"made");
        // a loop is an error, not a hang
        std::os::unix::fs::symlink("l2", dir.join("l1")).unwrap();
        std::os::unix::fs::symlink("l1", dir.join("l2")).unwrap();
        let e = write_atomic(&dir.join("l1"), b"x").unwrap_err();
        assert!(e.to_string().contains("symbolic link loop"), "{e}");
        // a FIFO is written in place, and stays a FIFO
        let fifo = dir.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            let reader = {
                let fifo = fifo.clone();
                std::thread::spawn(move || std::fs::read(fifo).unwrap())
            };
            write_atomic(&fifo, b"through the pipe").unwrap();
            assert_eq!(reader.join().unwrap(), b"through the pipe");
            use std::os::unix::fs::FileTypeExt;
            assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
        }
        // /dev/null stays a device
        write_atomic(Path::new("/dev/null"), b"gone").unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn removes_temporaries_of_dead_runs_only() {
        let dir = scratch("stale");
        // PIDs above the kernel's maximum (2^22) are never alive.
        let dead = [".dynabs-99999999-0.tmp", ".funnels.json.tmp99999999"];
        for n in dead {
            std::fs::write(dir.join(n), b"torn").unwrap();
        }
        let mine = format!(".dynabs-{}-12345.tmp", std::process::id());
        std::fs::write(dir.join(&mine), b"in progress").unwrap();
        std::fs::write(dir.join(".keep.tmpx"), b"not ours").unwrap();
        write_atomic(&dir.join("a"), b"a").unwrap();
        assert_eq!(names(&dir), [mine.as_str(), ".keep.tmpx", "a"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_stream_appears_whole_or_not_at_all() {
        let dir = scratch("stream");
        let mut done = Stream::create(&dir.join("t.csv")).unwrap();
        done.write(b"t,x\n").unwrap();
        assert!(!dir.join("t.csv").exists(), "nothing before finish");
        done.write(b"0,1\n").unwrap();
        done.finish().unwrap();
        assert_eq!(std::fs::read(dir.join("t.csv")).unwrap(), b"t,x\n0,1\n");
        let mut dropped = Stream::create(&dir.join("u.csv")).unwrap();
        dropped.write(b"half").unwrap();
        drop(dropped);
        assert_eq!(
            names(&dir),
            ["t.csv"],
            "an unfinished stream leaves nothing"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn refuses_an_input_as_output() {
        let dir = scratch("inputs");
        let input = dir.join("mission.toml");
        std::fs::write(&input, b"name = 'x'").unwrap();
        let e = check_output(&dir.join("./mission.toml"), &[&input]).unwrap_err();
        assert!(e.to_string().contains("is an input of this run"), "{e}");
        assert!(check_output(&dir.join("other.toml"), &[&input]).is_ok());
        let e = check_output(&dir.join("none/x"), &[&input]).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        let e = check_output(&dir, &[]).unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_second_open_waits_for_the_first() {
        let dir = scratch("lock");
        let first = OutDir::open(&dir, &[], &["a"]).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let d = dir.clone();
        let second = std::thread::spawn(move || {
            let out = OutDir::open(&d, &[], &["a"]).unwrap();
            tx.send(()).unwrap();
            drop(out);
        });
        std::thread::sleep(std::time::Duration::from_millis(300));
        assert!(rx.try_recv().is_err(), "the second open must wait");
        drop(first);
        rx.recv_timeout(std::time::Duration::from_secs(10))
            .expect("the second open proceeds once the first is dropped");
        second.join().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
