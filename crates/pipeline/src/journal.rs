//! The funnel journal: the incremental, shared funnel cache.
//!
//! Every funnel attempt and problem (5) a run computes is appended as one record the
//! moment it exists (`FunnelImplementer::on_record`), and synced, so a run killed after
//! minutes of funnels loses none of them. The journal is content-addressed: one file per
//! fingerprint (map, robot, funnel settings, file-format and crate versions), `FINGERPRINT.log`
//! under the user's cache folder (`--cache DIR`, else `$XDG_CACHE_HOME/dynabs/funnels`, else
//! `~/.cache/dynabs/funnels`), so runs into any output folder share it; without a cache
//! folder it lives in the output folder and is removed once `funnels.json` holds everything.
//!
//! Format: the magic `DYNABSJ1`, then records `[u32 little-endian length][deflate(JSON)]`, the
//! first one the fingerprint. Appends take an exclusive `flock` (runs of one map in several
//! folders at once), replays a shared one. An interrupt never tears a record
//! (`output::interrupt`); a record torn by SIGKILL ends the replay with a warning. Nothing
//! replayed is trusted: `FunnelImplementer::preload` re-validates every funnel.

use crate::funnel_file::{LibraryIndex, Naming, StoredAttempt, StoredMinimal};
use abstraction::ControlledAbstraction;
use planner::funnel_impl::{Memo, Record};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"DYNABSJ1";

/// One record of the journal.
#[derive(Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Entry {
    /// The first record: what the entries were computed for.
    Fingerprint(String),
    Attempt(StoredAttempt),
    Minimal(StoredMinimal),
}

fn encode(entry: &Entry) -> Vec<u8> {
    let json = serde_json::to_vec(entry).expect("entries serialize");
    let mut z = flate2::write::DeflateEncoder::new(Vec::new(), flate2::Compression::fast());
    z.write_all(&json).expect("into memory");
    let body = z.finish().expect("into memory");
    let mut record = (body.len() as u32).to_le_bytes().to_vec();
    record.extend(body);
    record
}

/// The records of a journal's bytes, how many bytes they take (magic included), and whether
/// a torn record follows.
fn decode(bytes: &[u8]) -> (Vec<Entry>, usize, bool) {
    let mut out = Vec::new();
    let Some(mut rest) = bytes.strip_prefix(MAGIC.as_slice()) else {
        return (out, 0, !bytes.is_empty());
    };
    let mut valid = MAGIC.len();
    while !rest.is_empty() {
        let entry = rest.get(..4).and_then(|len| {
            let len = u32::from_le_bytes(len.try_into().ok()?) as usize;
            let body = rest.get(4..4 + len)?;
            let mut json = Vec::new();
            flate2::read::DeflateDecoder::new(body)
                .read_to_end(&mut json)
                .ok()?;
            Some((serde_json::from_slice::<Entry>(&json).ok()?, 4 + len))
        });
        let Some((entry, used)) = entry else {
            return (out, valid, true);
        };
        out.push(entry);
        valid += used;
        rest = &rest[used..];
    }
    (out, valid, false)
}

/// The shared cache folder: `--cache DIR`, else `$XDG_CACHE_HOME/dynabs`, else
/// `$HOME/.cache/dynabs` (None when neither variable is set).
pub fn cache_folder(flag: Option<&Path>) -> Option<PathBuf> {
    if let Some(dir) = flag {
        return Some(dir.to_path_buf());
    }
    let env = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    env("XDG_CACHE_HOME")
        .map(|d| d.join("dynabs"))
        .or_else(|| env("HOME").map(|h| h.join(".cache").join("dynabs")))
}

/// The journal of `fingerprint` in the cache folder `dir`.
pub fn shared_path(dir: &Path, fingerprint: &str) -> PathBuf {
    let name: String = fingerprint
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    dir.join("funnels").join(format!("{name}.log"))
}

/// An open journal that records a run's new results.
pub struct Journal<'a> {
    naming: Naming<'a>,
    file: std::sync::Mutex<Option<std::fs::File>>,
    path: PathBuf,
    /// Removed by [`Journal::finish`] (a journal in the output folder, not a shared one).
    transient: bool,
}

impl<'a> Journal<'a> {
    /// Continues the journal at `path` when it is one of `fingerprint`, else starts it anew.
    pub fn open(
        path: &Path,
        fingerprint: &str,
        abs: &'a ControlledAbstraction,
        transient: bool,
    ) -> std::io::Result<Journal<'a>> {
        let file = Journal::open_file(path, fingerprint)?;
        Ok(Journal {
            naming: Naming(abs),
            file: std::sync::Mutex::new(Some(file)),
            path: path.to_path_buf(),
            transient,
        })
    }

    fn open_file(path: &Path, fingerprint: &str) -> std::io::Result<std::fs::File> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .append(true)
            .open(path)?;
        f.lock()?;
        // Bounded, and an error beyond the limit: a journal read short would look torn and be
        // cut.
        let bytes = files::read_from(&f).map_err(io_error)?;
        let (entries, valid, torn) = decode(&bytes);
        let ours = matches!(entries.first(), Some(Entry::Fingerprint(fp)) if fp == fingerprint);
        if ours && torn {
            // Appends after a torn record would be lost to the replay: cut it off.
            f.set_len(valid as u64)?;
        }
        if !ours {
            f.set_len(0)?;
            f.write_all(MAGIC)?;
            f.write_all(&encode(&Entry::Fingerprint(fingerprint.into())))?;
            f.sync_data()?;
        }
        f.unlock()?;
        Ok(f)
    }

    /// Appends `r` (called from worker threads).
    pub fn record(&self, r: Record<'_>) {
        let entry = match r {
            Record::Attempt(a) => Entry::Attempt(self.naming.store_attempt(a, false)),
            Record::Minimal(m) => Entry::Minimal(self.naming.store_minimal(m)),
        };
        let record = encode(&entry);
        let mut guard = self.file.lock().unwrap_or_else(|e| e.into_inner());
        let Some(f) = guard.as_mut() else {
            return;
        };
        crate::output::interrupt::begin();
        let ok = f
            .lock()
            .and_then(|()| f.write_all(&record))
            .and_then(|()| f.sync_data())
            .and_then(|()| f.unlock());
        crate::output::interrupt::end();
        if let Err(e) = ok {
            eprintln!(
                "warning: {}: cannot append to the funnel journal ({e}); funnels are not saved until the run ends",
                self.path.display()
            );
            *guard = None;
        }
    }

    /// Ends the journal of a run whose `funnels.json` is written: a journal in the output
    /// folder is removed (the file holds everything); a shared one stays, it is the cache.
    pub fn finish(&self) {
        *self.file.lock().unwrap_or_else(|e| e.into_inner()) = None;
        if self.transient {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Adds the entries of the journal at `path` (if it is one of `fingerprint`) to `memo`.
pub(crate) fn replay(
    path: &Path,
    fingerprint: &str,
    naming: &Naming<'_>,
    memo: &mut Memo,
    warnings: &mut Vec<String>,
) {
    let bytes = match read_shared(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return,
        Err(e) => {
            warnings.push(format!("{}: {e}", path.display()));
            return;
        }
    };
    let (entries, _, torn) = decode(&bytes);
    if !matches!(entries.first(), Some(Entry::Fingerprint(fp)) if fp == fingerprint) {
        return;
    }
    let library = LibraryIndex::new();
    for entry in &entries[1..] {
        match entry {
            Entry::Attempt(a) => memo.attempts.extend(naming.attempt(a, &library)),
            Entry::Minimal(m) => memo.minimal.extend(naming.minimal(m)),
            Entry::Fingerprint(_) => {}
        }
    }
    if torn {
        warnings.push(format!(
            "{}: the last record is torn (a killed run?); the {} before it are used",
            path.display(),
            entries.len() - 1
        ));
    }
}

/// The bytes of `path` under a shared lock (no append in progress), within the input limit.
fn read_shared(path: &Path) -> std::io::Result<Vec<u8>> {
    let f = std::fs::File::open(path)?;
    f.lock_shared()?;
    files::read_from(&f).map_err(io_error)
}

fn io_error(e: files::ReadError) -> std::io::Error {
    match e {
        files::ReadError::Io(e) => e,
        other => std::io::Error::other(other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::funnel_file::load_memo;
    use crate::funnel_file::tests::abstraction;
    use crate::output::tests::scratch;
    use planner::funnel_impl::Attempt;
    use planner::walk::Transition;

    fn failed(abs: &ControlledAbstraction, why: &str) -> Attempt {
        let id = |n: &str| abs.region_id(n).unwrap();
        Attempt {
            transition: Transition {
                pred: Some(id("r1")),
                region: id("r2"),
                action: id("r2"),
            },
            allowed: vec![id("r2")],
            start: None,
            goal: None,
            result: Err(why.into()),
        }
    }

    #[test]
    fn a_killed_run_leaves_a_journal_the_next_run_replays() {
        let (abs, dir) = (abstraction(), scratch("replay"));
        let cache = dir.join("funnels.json");
        let path = shared_path(&dir, "fp");
        let journal = Journal::open(&path, "fp", &abs, false).unwrap();
        journal.record(Record::Attempt(&failed(&abs, "first")));
        journal.record(Record::Attempt(&failed(&abs, "second")));
        drop(journal); // killed: no funnels.json, no finish
                       // A record torn by the kill.
        let mut bytes = std::fs::read(&path).unwrap();
        let whole = bytes.len();
        bytes.extend(
            &encode(&Entry::Attempt(
                Naming(&abs).store_attempt(&failed(&abs, "third"), false),
            ))[..9],
        );
        std::fs::write(&path, &bytes).unwrap();
        let (memo, warnings) = load_memo(&cache, &[&path], "fp", &abs);
        assert_eq!(
            memo.attempts,
            [failed(&abs, "first"), failed(&abs, "second")]
        );
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(
            warnings[0].contains("the last record is torn"),
            "{warnings:?}"
        );
        // Continuing it cuts the torn tail off and keeps what it had.
        let journal = Journal::open(&path, "fp", &abs, false).unwrap();
        assert_eq!(std::fs::metadata(&path).unwrap().len() as usize, whole);
        journal.record(Record::Attempt(&failed(&abs, "fourth")));
        let (memo, _) = load_memo(&cache, &[&path], "fp", &abs);
        assert_eq!(memo.attempts.len(), 3);
        // Another fingerprint: the journal is not used, and a new one starts over it.
        assert!(load_memo(&cache, &[&path], "other", &abs)
            .0
            .attempts
            .is_empty());
        let journal = Journal::open(&path, "other", &abs, true).unwrap();
        journal.record(Record::Attempt(&failed(&abs, "fifth")));
        let (memo, _) = load_memo(&cache, &[&path], "other", &abs);
        assert_eq!(memo.attempts, [failed(&abs, "fifth")]);
        // A transient journal is removed when the run has written its funnel file.
        journal.finish();
        assert!(!path.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn records_are_compressed() {
        let abs = abstraction();
        let entry =
            Entry::Attempt(Naming(&abs).store_attempt(&failed(&abs, &"x".repeat(10_000)), false));
        assert!(encode(&entry).len() < 1_000);
        let mut bytes = MAGIC.to_vec();
        bytes.extend(encode(&entry));
        let (entries, valid, torn) = decode(&bytes);
        assert!(!torn && entries.len() == 1 && valid == bytes.len());
        assert!(decode(b"{\"old\": \"json lines\"}\n").2, "not a journal");
    }
}
