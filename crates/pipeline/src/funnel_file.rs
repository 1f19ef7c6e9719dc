//! `funnels.json`: the controller library of a run (one verified funnel per transition the
//! final strategy uses, with its coverage funnels) and the memo of every attempt — funnels,
//! failures and problems (5), each with the contracts it was computed for — that a later run
//! with the same map, robot and settings reuses. Regions are stored by name; a funnel of the
//! memo that is also in the library is stored once.

use abstraction::ControlledAbstraction;
use funnels::{Ellipsoid, Funnel};
use planner::funnel_impl::{Attempt, Memo, MinimalAttempt};
use planner::walk::{RegionId, Transition};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A transition by region names.
#[derive(Serialize, Deserialize, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Names {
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
pub(crate) struct StoredAttempt {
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
pub(crate) struct StoredMinimal {
    #[serde(flatten)]
    transition: Names,
    start: Option<Ellipsoid>,
    goal: Option<Ellipsoid>,
    funnel: Option<Funnel>,
    touched: Vec<String>,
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
}

pub(crate) struct Naming<'a>(pub(crate) &'a ControlledAbstraction);

impl Naming<'_> {
    fn transition(&self, t: &Transition) -> Names {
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
    pub(crate) fn store_attempt(&self, a: &Attempt, in_library: bool) -> StoredAttempt {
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

    pub(crate) fn store_minimal(&self, m: &MinimalAttempt) -> StoredMinimal {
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

    /// The attempt of a stored one; `library` supplies a funnel stored once, in the library.
    pub(crate) fn attempt(&self, a: &StoredAttempt, library: &LibraryIndex<'_>) -> Option<Attempt> {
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

    pub(crate) fn minimal(&self, m: &StoredMinimal) -> Option<MinimalAttempt> {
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

    fn used(&self, n: &Names) -> Option<Transition> {
        Some(Transition {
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
    library: &BTreeMap<Transition, Funnel>,
    memo: &Memo,
) -> String {
    let naming = Naming(abs);
    let invariant = |t: &Transition| -> Vec<RegionId> {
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
        // The library's funnel may carry coverage funnels grown after the attempt.
        library.get(&a.transition).is_some_and(|l| l.same_funnel(f))
            && invariant(&a.transition) == a.allowed
    };
    let attempts = stored(&memo.attempts, |a| {
        naming.store_attempt(a, matches!(&a.result, Ok(f) if in_library(a, f)))
    });
    let minimal = stored(&memo.minimal, |m| naming.store_minimal(m));
    serde_json::to_string(&FunnelFile {
        fingerprint: fingerprint.to_string(),
        mission: Some(mission),
        funnels,
        attempts,
        minimal,
    })
    .expect("funnels serialize")
}

/// Every item of a memo list in its stored form.
fn stored<T, S>(items: &[T], store: impl Fn(&T) -> S) -> Vec<S> {
    items.iter().map(store).collect()
}

/// Library funnels by (transition, invariant) names: attempts that built them refer to them.
pub(crate) type LibraryIndex<'f> = BTreeMap<(Names, Vec<String>), &'f Funnel>;

/// The memo of `funnels.json` at `path` and of the `journals` (see `crate::journal`) for
/// this fingerprint and abstraction, and the warnings to show: a file that cannot be read or
/// is not a funnel file of this version, one for another map, robot or settings, a torn
/// journal line. Entries naming regions the abstraction does not have are skipped. Nothing
/// here is trusted: `FunnelImplementer::preload` re-validates every funnel.
pub fn load_memo(
    path: &Path,
    journals: &[&Path],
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
    }
    for journal in journals {
        crate::journal::replay(journal, fingerprint, &naming, &mut memo, &mut warnings);
    }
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
pub(crate) mod tests {
    use super::*;
    use crate::output::tests::scratch;

    pub(crate) fn abstraction() -> ControlledAbstraction {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/three-regions");
        let map = workspace::Map::from_file(dir.join("map.toml")).unwrap();
        ControlledAbstraction::from_map_regions(&map, &["r1", "r2", "r3"]).unwrap()
    }

    #[test]
    fn an_unreadable_cache_is_dropped_with_a_warning() {
        let (abs, dir) = (abstraction(), scratch("garbage"));
        let cache = dir.join("funnels.json");
        assert_eq!(
            load_memo(&cache, &[], "fp", &abs).1,
            Vec::<String>::new(),
            "absent: silent"
        );
        let garbage: Vec<u8> = (0..4096u32)
            .map(|k| (k.wrapping_mul(2654435761) >> 13) as u8)
            .collect();
        std::fs::write(&cache, garbage).unwrap();
        let (memo, warnings) = load_memo(&cache, &[], "fp", &abs);
        assert!(memo.attempts.is_empty());
        assert_eq!(warnings.len(), 1);
        assert!(
            warnings[0].contains("not a funnel cache of this version"),
            "{warnings:?}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
