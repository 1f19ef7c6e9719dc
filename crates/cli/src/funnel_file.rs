//! `funnels.json`: the controller library of a run (one verified funnel per transition the
//! final strategy uses) and the memo of every attempt — funnels, failures and problems (5),
//! the inner tubes and bridges of reactive composition (Definition 4.2), each with the
//! contracts it was computed for — that a later run with the same map, robot and settings
//! reuses. Regions are stored by name; a funnel of the memo that is also in the library is
//! stored once (bridges are stored whole; a takeover by the new transition's own funnel is
//! stored as its Monte Carlo report only).

use abstraction::ControlledAbstraction;
use funnels::{Ellipsoid, Funnel, McReport, Tube};
use planner::funnel_impl::{Attempt, BridgeAttempt, Memo, MinimalAttempt, Record};
use planner::walk::{RegionId, Switch, UsedTransition};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A transition by region names.
#[derive(Serialize, Deserialize, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Names {
    pred: Option<String>,
    region: String,
    action: String,
}

/// One funnel of the controller library: the transition, its invariant, the funnel.
#[derive(Serialize, Deserialize)]
struct LibraryFunnel {
    #[serde(flatten)]
    transition: Names,
    allowed: Vec<String>,
    funnel: Funnel,
}

/// One remembered attempt. `funnel` is absent when it is the library's funnel of the same
/// transition and invariant; `failure` is set when no funnel was found.
#[derive(Serialize, Deserialize)]
struct StoredAttempt {
    #[serde(flatten)]
    transition: Names,
    allowed: Vec<String>,
    start: Option<Ellipsoid>,
    goal: Option<Ellipsoid>,
    #[serde(default)]
    funnel: Option<Funnel>,
    #[serde(default)]
    failure: Option<String>,
}

/// One remembered problem (5): the minimal funnel and the regions it touches, or none.
#[derive(Serialize, Deserialize)]
struct StoredMinimal {
    #[serde(flatten)]
    transition: Names,
    start: Option<Ellipsoid>,
    goal: Option<Ellipsoid>,
    funnel: Option<Funnel>,
    touched: Vec<String>,
}

/// One remembered inner tube of the funnel of a transition (by its contracts).
#[derive(Serialize, Deserialize)]
struct StoredTube {
    #[serde(flatten)]
    transition: Names,
    start: Option<Ellipsoid>,
    goal: Option<Ellipsoid>,
    #[serde(default)]
    tube: Option<Tube>,
    #[serde(default)]
    failure: Option<String>,
}

/// One remembered bridge: the switch (the active transition and the new action), the grid
/// index it leaves from, its contracts and invariant, the funnel or why none was found.
#[derive(Serialize, Deserialize)]
struct StoredBridge {
    #[serde(flatten)]
    transition: Names,
    to: String,
    index: usize,
    start: Ellipsoid,
    goal: Option<Ellipsoid>,
    allowed: Vec<String>,
    #[serde(default)]
    funnel: Option<Funnel>,
    #[serde(default)]
    failure: Option<String>,
}

/// One remembered takeover check (the Monte Carlo report from the tube slice).
#[derive(Serialize, Deserialize)]
struct StoredTakeover {
    #[serde(flatten)]
    transition: Names,
    to: String,
    index: usize,
    start: Ellipsoid,
    goal: Option<Ellipsoid>,
    mc: McReport,
}

/// What the library was verified for: enough for `dynabs verify` to re-check it from the
/// output folder alone.
#[derive(Serialize, Deserialize, Clone)]
pub struct StoredMission {
    /// The map, as TOML.
    pub map: String,
    /// The robot (with its disturbance bounds).
    pub robot: funnels::Unicycle,
    /// The funnel settings (Monte Carlo samples and seed among them).
    pub settings: funnels::Settings,
    /// The abstraction's regions, in its order.
    pub regions: Vec<String>,
    /// slugs' initial-state semantics of the spec: "default" or "robotics".
    pub init: String,
}

#[derive(Serialize, Deserialize)]
struct FunnelFile {
    fingerprint: String,
    #[serde(default)]
    mission: Option<StoredMission>,
    funnels: Vec<LibraryFunnel>,
    #[serde(default)]
    attempts: Vec<StoredAttempt>,
    #[serde(default)]
    minimal: Vec<StoredMinimal>,
    #[serde(default)]
    tubes: Vec<StoredTube>,
    #[serde(default)]
    bridges: Vec<StoredBridge>,
    #[serde(default)]
    takeovers: Vec<StoredTakeover>,
}

struct Naming<'a>(&'a ControlledAbstraction);

impl Naming<'_> {
    fn transition(&self, t: &UsedTransition) -> Names {
        Names {
            pred: t.pred.map(|p| self.0.name(p).to_string()),
            region: self.0.name(t.region).to_string(),
            action: self.0.name(t.action).to_string(),
        }
    }
    fn regions(&self, ids: &[RegionId]) -> Vec<String> {
        ids.iter().map(|&r| self.0.name(r).to_string()).collect()
    }
    fn ids(&self, names: &[String]) -> Option<Vec<RegionId>> {
        names.iter().map(|n| self.0.region_id(n)).collect()
    }
    fn store_attempt(&self, a: &Attempt, in_library: bool) -> StoredAttempt {
        let (funnel, failure) = match &a.result {
            Ok(_) if in_library => (None, None),
            Ok(f) => (Some(f.clone()), None),
            Err(e) => (None, Some(e.clone())),
        };
        StoredAttempt {
            transition: self.transition(&a.transition),
            allowed: self.regions(&a.allowed),
            start: a.start.clone(),
            goal: a.goal.clone(),
            funnel,
            failure,
        }
    }

    fn store_minimal(&self, m: &MinimalAttempt) -> StoredMinimal {
        StoredMinimal {
            transition: self.transition(&m.transition),
            start: m.start.clone(),
            goal: m.goal.clone(),
            funnel: m.result.as_ref().map(|r| r.0.clone()),
            touched: m
                .result
                .as_ref()
                .map(|r| self.regions(&r.1))
                .unwrap_or_default(),
        }
    }

    fn store_bridge(&self, b: &BridgeAttempt) -> StoredBridge {
        StoredBridge {
            transition: self.transition(&b.switch.from),
            to: self.0.name(b.switch.to).to_string(),
            index: b.index,
            start: b.start.clone(),
            goal: b.goal.clone(),
            allowed: self.regions(&b.allowed),
            funnel: b.result.as_ref().ok().cloned(),
            failure: b.result.as_ref().err().cloned(),
        }
    }

    /// The attempt of a stored one; `library` supplies a funnel stored once, in the library.
    fn attempt(&self, a: &StoredAttempt, library: &LibraryIndex<'_>) -> Option<Attempt> {
        let (t, allowed) = (self.used(&a.transition)?, self.ids(&a.allowed)?);
        let result = match (&a.funnel, &a.failure) {
            (_, Some(e)) => Err(e.clone()),
            (Some(f), None) => Ok(f.clone()),
            (None, None) => Ok((*library.get(&(a.transition.clone(), a.allowed.clone()))?).clone()),
        };
        Some(Attempt {
            transition: t,
            allowed,
            start: a.start.clone(),
            goal: a.goal.clone(),
            result,
        })
    }

    fn minimal(&self, m: &StoredMinimal) -> Option<MinimalAttempt> {
        let result = match &m.funnel {
            Some(f) => Some((f.clone(), self.ids(&m.touched)?)),
            None => None,
        };
        Some(MinimalAttempt {
            transition: self.used(&m.transition)?,
            start: m.start.clone(),
            goal: m.goal.clone(),
            result,
        })
    }

    fn bridge(&self, b: &StoredBridge) -> Option<BridgeAttempt> {
        let result = match (&b.funnel, &b.failure) {
            (Some(f), None) => Ok(f.clone()),
            (None, Some(e)) => Err(e.clone()),
            _ => return None,
        };
        Some(BridgeAttempt {
            switch: Switch {
                from: self.used(&b.transition)?,
                to: self.0.region_id(&b.to)?,
            },
            index: b.index,
            start: b.start.clone(),
            goal: b.goal.clone(),
            allowed: self.ids(&b.allowed)?,
            result,
        })
    }

    fn used(&self, n: &Names) -> Option<UsedTransition> {
        Some(UsedTransition {
            pred: match &n.pred {
                Some(p) => Some(self.0.region_id(p)?),
                None => None,
            },
            region: self.0.region_id(&n.region)?,
            action: self.0.region_id(&n.action)?,
        })
    }
}

/// The JSON text of `funnels.json`: the library (transition → funnel, with the invariant in
/// force) and the memo.
pub fn to_json(
    fingerprint: &str,
    mission: StoredMission,
    abs: &ControlledAbstraction,
    library: &BTreeMap<UsedTransition, Funnel>,
    memo: &Memo,
) -> String {
    let naming = Naming(abs);
    let invariant = |t: &UsedTransition| -> Vec<RegionId> {
        abs.effective_invariant(t.pred, t.region, t.action)
            .map(|s| s.iter().copied().collect())
            .unwrap_or_default()
    };
    let funnels: Vec<LibraryFunnel> = library
        .iter()
        .map(|(t, f)| LibraryFunnel {
            transition: naming.transition(t),
            allowed: naming.regions(&invariant(t)),
            funnel: f.clone(),
        })
        .collect();
    let in_library = |a: &Attempt, f: &Funnel| {
        library.get(&a.transition) == Some(f) && invariant(&a.transition) == a.allowed
    };
    let attempts = memo
        .attempts
        .iter()
        .map(|a| naming.store_attempt(a, matches!(&a.result, Ok(f) if in_library(a, f))))
        .collect();
    let minimal = memo
        .minimal
        .iter()
        .map(|m| naming.store_minimal(m))
        .collect();
    let tubes = memo
        .tubes
        .iter()
        .map(|a| StoredTube {
            transition: naming.transition(&a.transition),
            start: a.start.clone(),
            goal: a.goal.clone(),
            tube: a.result.as_ref().ok().cloned(),
            failure: a.result.as_ref().err().cloned(),
        })
        .collect();
    let bridges = memo
        .bridges
        .iter()
        .map(|b| naming.store_bridge(b))
        .collect();
    let takeovers = memo
        .takeovers
        .iter()
        .map(|a| StoredTakeover {
            transition: naming.transition(&a.switch.from),
            to: abs.name(a.switch.to).to_string(),
            index: a.index,
            start: a.start.clone(),
            goal: a.goal.clone(),
            mc: a.mc.clone(),
        })
        .collect();
    serde_json::to_string(&FunnelFile {
        fingerprint: fingerprint.to_string(),
        mission: Some(mission),
        funnels,
        attempts,
        minimal,
        tubes,
        bridges,
        takeovers,
    })
    .expect("funnels serialize")
}

/// Library funnels by (transition, invariant) names: attempts that built them refer to them.
type LibraryIndex<'f> = BTreeMap<(Names, Vec<String>), &'f Funnel>;

/// The memo of `funnels.json` at `path` and of the journal beside it (see [`Journal`]) for
/// this fingerprint and abstraction, and the warnings to show: a file that cannot be read or
/// is not a funnel file of this version, one for another map, robot or settings, a torn
/// journal line. Entries naming regions the abstraction does not have are skipped. Nothing
/// here is trusted: `FunnelImplementer::preload` re-validates every funnel.
pub fn load_memo(
    path: &Path,
    fingerprint: &str,
    abs: &ControlledAbstraction,
) -> (Memo, Vec<String>) {
    let naming = Naming(abs);
    let mut memo = Memo::default();
    let mut warnings = Vec::new();
    if let Some(file) = read_funnel_file(path, fingerprint, &mut warnings) {
        let library: LibraryIndex<'_> = file
            .funnels
            .iter()
            .map(|l| ((l.transition.clone(), l.allowed.clone()), &l.funnel))
            .collect();
        memo.attempts = file
            .attempts
            .iter()
            .filter_map(|a| naming.attempt(a, &library))
            .collect();
        memo.minimal = file
            .minimal
            .iter()
            .filter_map(|m| naming.minimal(m))
            .collect();
        memo.bridges = file
            .bridges
            .iter()
            .filter_map(|b| naming.bridge(b))
            .collect();
    }
    Journal::replay(
        &journal_path(path),
        fingerprint,
        &naming,
        &mut memo,
        &mut warnings,
    );
    (memo, warnings)
}

/// The funnel file at `path` if it can be used; why not in `warnings` (nothing when absent).
fn read_funnel_file(
    path: &Path,
    fingerprint: &str,
    warnings: &mut Vec<String>,
) -> Option<FunnelFile> {
    let bytes = match files::read(path) {
        Ok(b) => b,
        Err(files::ReadError::NotFound) => return None,
        Err(e) => {
            warnings.push(format!("{}: {e}; recomputing its funnels", path.display()));
            return None;
        }
    };
    let Ok(file) = serde_json::from_slice::<FunnelFile>(&bytes) else {
        warnings.push(format!(
            "{} is not a funnel cache of this version; recomputing",
            path.display()
        ));
        return None;
    };
    if file.fingerprint != fingerprint {
        warnings.push(format!(
            "{} was computed for another map, robot or settings; recomputing",
            path.display()
        ));
        return None;
    }
    Some(file)
}

/// The journal beside a funnel file: `funnels.json` → `funnels.journal`.
pub fn journal_path(funnel_file: &Path) -> PathBuf {
    funnel_file.with_extension("journal")
}

/// One line of the journal.
#[derive(Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum JournalLine {
    /// The first line: what the entries were computed for.
    Fingerprint(String),
    Attempt(StoredAttempt),
    Minimal(StoredMinimal),
    Bridge(StoredBridge),
}

/// The incremental funnel cache of a run in progress: every funnel attempt, problem (5) and
/// bridge computed is appended as one JSON line (and synced) as soon as it exists, so a run
/// killed after minutes of funnels loses none of them. An interrupt never tears a line
/// (`output::interrupt`); a line torn by SIGKILL is skipped with a warning by the next run,
/// which replays the rest and re-validates it like any cached funnel. The journal is removed
/// once the run has written `funnels.json`, which then holds everything.
pub struct Journal<'a> {
    naming: Naming<'a>,
    file: std::sync::Mutex<Option<std::fs::File>>,
    path: PathBuf,
}

impl<'a> Journal<'a> {
    /// Starts (or continues, when its fingerprint is the same) the journal at `path`.
    pub fn open(path: &Path, fingerprint: &str, abs: &'a ControlledAbstraction) -> Journal<'a> {
        let header = serde_json::to_string(&JournalLine::Fingerprint(fingerprint.into()))
            .expect("a string serializes");
        let same = std::fs::read(path)
            .ok()
            .and_then(|b| {
                b.split(|&c| c == b'\n')
                    .next()
                    .map(|l| l == header.as_bytes())
            })
            .unwrap_or(false);
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(same)
            .write(true)
            .truncate(!same)
            .open(path);
        let journal = Journal {
            naming: Naming(abs),
            file: std::sync::Mutex::new(file.ok()),
            path: path.to_path_buf(),
        };
        if !same {
            journal.append_line(&header);
        }
        journal
    }

    /// Appends `r` (called from worker threads; a failing disk only loses the cache).
    pub fn record(&self, r: Record<'_>) {
        let line = match r {
            Record::Attempt(a) => JournalLine::Attempt(self.naming.store_attempt(a, false)),
            Record::Minimal(m) => JournalLine::Minimal(self.naming.store_minimal(m)),
            Record::Bridge(b) => JournalLine::Bridge(self.naming.store_bridge(b)),
        };
        self.append_line(&serde_json::to_string(&line).expect("entries serialize"));
    }

    fn append_line(&self, line: &str) {
        use std::io::Write;
        let mut guard = self.file.lock().unwrap_or_else(|e| e.into_inner());
        let Some(f) = guard.as_mut() else {
            return;
        };
        crate::output::interrupt::begin();
        let ok = f
            .write_all(format!("{line}\n").as_bytes())
            .and_then(|()| f.sync_data());
        crate::output::interrupt::end();
        if let Err(e) = ok {
            eprintln!(
                "warning: {}: cannot append to the funnel journal ({e}); a killed run will recompute",
                self.path.display()
            );
            *guard = None;
        }
    }

    /// Removes the journal (its entries are in the funnel file now).
    pub fn finish(&self) {
        *self.file.lock().unwrap_or_else(|e| e.into_inner()) = None;
        let _ = std::fs::remove_file(&self.path);
    }

    /// Adds the entries of the journal at `path` to `memo`.
    fn replay(
        path: &Path,
        fingerprint: &str,
        naming: &Naming<'_>,
        memo: &mut Memo,
        warnings: &mut Vec<String>,
    ) {
        let bytes = match files::read(path) {
            Ok(b) => b,
            Err(files::ReadError::NotFound) => return,
            Err(e) => {
                warnings.push(format!("{}: {e}", path.display()));
                return;
            }
        };
        let mut lines = bytes.split(|&c| c == b'\n').enumerate();
        match lines
            .next()
            .map(|(_, l)| serde_json::from_slice::<JournalLine>(l))
        {
            Some(Ok(JournalLine::Fingerprint(f))) if f == fingerprint => {}
            _ => return,
        }
        let library = LibraryIndex::new();
        for (n, line) in lines.filter(|(_, l)| !l.is_empty()) {
            match serde_json::from_slice::<JournalLine>(line) {
                Ok(JournalLine::Attempt(a)) => memo.attempts.extend(naming.attempt(&a, &library)),
                Ok(JournalLine::Minimal(m)) => memo.minimal.extend(naming.minimal(&m)),
                Ok(JournalLine::Bridge(b)) => memo.bridges.extend(naming.bridge(&b)),
                Ok(JournalLine::Fingerprint(_)) | Err(_) => warnings.push(format!(
                    "{}:{}: not a journal entry (torn by a kill?); skipped",
                    path.display(),
                    n + 1
                )),
            }
        }
    }
}

/// A transition by region names: (predecessor, region, action).
pub type NamedTransition = (Option<String>, String, String);

/// The controller library of a funnel file, by region names, with what it was verified for
/// (for `dynabs verify`; nothing in it is trusted there).
pub struct Library {
    /// The mission record.
    pub mission: StoredMission,
    /// (predecessor, region, action) by name, and the funnel.
    pub funnels: Vec<(NamedTransition, Funnel)>,
}

/// Reads the library of `path` (Err: unreadable, not a funnel file, or written by a version that
/// did not record its mission).
pub fn load_library(path: &Path) -> Result<Library, String> {
    let bytes = files::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let file: FunnelFile = serde_json::from_slice(&bytes)
        .map_err(|e| format!("{}: not a funnel file of this version: {e}", path.display()))?;
    let mission = file.mission.ok_or_else(|| {
        format!(
            "{}: no mission record (written by an older version)",
            path.display()
        )
    })?;
    Ok(Library {
        mission,
        funnels: file
            .funnels
            .into_iter()
            .map(|l| {
                (
                    (l.transition.pred, l.transition.region, l.transition.action),
                    l.funnel,
                )
            })
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn abstraction() -> ControlledAbstraction {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/three-regions");
        let map = workspace::Map::from_file(dir.join("map.toml")).unwrap();
        ControlledAbstraction::from_map_regions(&map, &["r1", "r2", "r3"]).unwrap()
    }

    fn failed(abs: &ControlledAbstraction, why: &str) -> Attempt {
        let id = |n: &str| abs.region_id(n).unwrap();
        Attempt {
            transition: UsedTransition {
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

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dynabs-journal-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_killed_run_leaves_a_journal_the_next_run_replays() {
        let (abs, dir) = (abstraction(), scratch("replay"));
        let cache = dir.join("funnels.json");
        let journal = Journal::open(&journal_path(&cache), "fp", &abs);
        journal.record(Record::Attempt(&failed(&abs, "first")));
        journal.record(Record::Attempt(&failed(&abs, "second")));
        drop(journal); // killed: no funnels.json, no finish
                       // A line torn by the kill.
        let path = journal_path(&cache);
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("{\"attempt\":{\"pred\":\"r1\",\"reg");
        std::fs::write(&path, text).unwrap();
        let (memo, warnings) = load_memo(&cache, "fp", &abs);
        assert_eq!(
            memo.attempts,
            [failed(&abs, "first"), failed(&abs, "second")]
        );
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(
            warnings[0].contains("funnels.journal:4: not a journal entry"),
            "{warnings:?}"
        );
        // Another fingerprint: the journal is not used, and a new one starts over it.
        assert!(load_memo(&cache, "other", &abs).0.attempts.is_empty());
        let journal = Journal::open(&path, "other", &abs);
        journal.record(Record::Attempt(&failed(&abs, "third")));
        assert_eq!(
            load_memo(&cache, "other", &abs).0.attempts,
            [failed(&abs, "third")]
        );
        // Finished: the journal is gone (its entries are in funnels.json by then).
        journal.finish();
        assert!(!path.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_unreadable_cache_is_dropped_with_a_warning() {
        let (abs, dir) = (abstraction(), scratch("garbage"));
        let cache = dir.join("funnels.json");
        assert_eq!(
            load_memo(&cache, "fp", &abs).1,
            Vec::<String>::new(),
            "absent: silent"
        );
        let garbage: Vec<u8> = (0..4096u32)
            .map(|k| (k.wrapping_mul(2654435761) >> 13) as u8)
            .collect();
        std::fs::write(&cache, garbage).unwrap();
        let (memo, warnings) = load_memo(&cache, "fp", &abs);
        assert!(memo.attempts.is_empty());
        assert_eq!(warnings.len(), 1);
        assert!(
            warnings[0].contains("not a funnel cache of this version"),
            "{warnings:?}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
