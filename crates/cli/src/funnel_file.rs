//! `funnels.json`: the controller library of a run (one verified funnel per transition the
//! final strategy uses) and the memo of every attempt — funnels, failures and problems (5),
//! the inner tubes and bridges of reactive composition (Definition 4.2), each with the
//! contracts it was computed for — that a later run with the same map, robot and settings
//! reuses. Regions are stored by name; a funnel of the memo that is also in the library is
//! stored once (bridges are stored whole; a takeover by the new transition's own funnel is
//! stored as its Monte Carlo report only).

use abstraction::ControlledAbstraction;
use funnels::{Ellipsoid, Funnel, McReport, Tube};
use planner::funnel_impl::{
    Attempt, BridgeAttempt, Memo, MinimalAttempt, TakeoverAttempt, TubeAttempt,
};
use planner::walk::{RegionId, Switch, UsedTransition};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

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
        .map(|a| {
            let (funnel, failure) = match &a.result {
                Ok(f) if in_library(a, f) => (None, None),
                Ok(f) => (Some(f.clone()), None),
                Err(e) => (None, Some(e.clone())),
            };
            StoredAttempt {
                transition: naming.transition(&a.transition),
                allowed: naming.regions(&a.allowed),
                start: a.start.clone(),
                goal: a.goal.clone(),
                funnel,
                failure,
            }
        })
        .collect();
    let minimal = memo
        .minimal
        .iter()
        .map(|m| StoredMinimal {
            transition: naming.transition(&m.transition),
            start: m.start.clone(),
            goal: m.goal.clone(),
            funnel: m.result.as_ref().map(|r| r.0.clone()),
            touched: m
                .result
                .as_ref()
                .map(|r| naming.regions(&r.1))
                .unwrap_or_default(),
        })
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
        .map(|b| StoredBridge {
            transition: naming.transition(&b.switch.from),
            to: abs.name(b.switch.to).to_string(),
            index: b.index,
            start: b.start.clone(),
            goal: b.goal.clone(),
            allowed: naming.regions(&b.allowed),
            funnel: b.result.as_ref().ok().cloned(),
            failure: b.result.as_ref().err().cloned(),
        })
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

/// The memo stored in `path` for this fingerprint and abstraction (empty, with a note on
/// stderr, when the file is missing, of another version, or for another map, robot or
/// settings). Entries naming regions the abstraction does not have are skipped.
pub fn load_memo(path: &Path, fingerprint: &str, abs: &ControlledAbstraction) -> Memo {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Memo::default();
    };
    let Ok(file) = serde_json::from_str::<FunnelFile>(&text) else {
        eprintln!(
            "warning: {} is not a funnel cache of this version; recomputing",
            path.display()
        );
        return Memo::default();
    };
    if file.fingerprint != fingerprint {
        eprintln!(
            "note: {} was computed for another map, robot or settings; recomputing",
            path.display()
        );
        return Memo::default();
    }
    let naming = Naming(abs);
    let library: BTreeMap<(Names, Vec<String>), &Funnel> = file
        .funnels
        .iter()
        .map(|l| ((l.transition.clone(), l.allowed.clone()), &l.funnel))
        .collect();
    let mut memo = Memo::default();
    for a in &file.attempts {
        let (Some(t), Some(allowed)) = (naming.used(&a.transition), naming.ids(&a.allowed)) else {
            continue;
        };
        let result = match (&a.funnel, &a.failure) {
            (_, Some(e)) => Err(e.clone()),
            (Some(f), None) => Ok(f.clone()),
            (None, None) => match library.get(&(a.transition.clone(), a.allowed.clone())) {
                Some(f) => Ok((*f).clone()),
                None => continue,
            },
        };
        memo.attempts.push(Attempt {
            transition: t,
            allowed,
            start: a.start.clone(),
            goal: a.goal.clone(),
            result,
        });
    }
    for m in &file.minimal {
        let Some(t) = naming.used(&m.transition) else {
            continue;
        };
        let result = match &m.funnel {
            Some(f) => match naming.ids(&m.touched) {
                Some(touched) => Some((f.clone(), touched)),
                None => continue,
            },
            None => None,
        };
        memo.minimal.push(MinimalAttempt {
            transition: t,
            start: m.start.clone(),
            goal: m.goal.clone(),
            result,
        });
    }
    for a in &file.tubes {
        let Some(t) = naming.used(&a.transition) else {
            continue;
        };
        let result = match (&a.tube, &a.failure) {
            (Some(tube), None) => Ok(tube.clone()),
            (None, Some(e)) => Err(e.clone()),
            _ => continue,
        };
        memo.tubes.push(TubeAttempt {
            transition: t,
            start: a.start.clone(),
            goal: a.goal.clone(),
            result,
        });
    }
    for b in &file.bridges {
        let (Some(from), Some(to), Some(allowed)) = (
            naming.used(&b.transition),
            abs.region_id(&b.to),
            naming.ids(&b.allowed),
        ) else {
            continue;
        };
        let result = match (&b.funnel, &b.failure) {
            (Some(f), None) => Ok(f.clone()),
            (None, Some(e)) => Err(e.clone()),
            _ => continue,
        };
        memo.bridges.push(BridgeAttempt {
            switch: Switch { from, to },
            index: b.index,
            start: b.start.clone(),
            goal: b.goal.clone(),
            allowed,
            result,
        });
    }
    for a in &file.takeovers {
        let (Some(from), Some(to)) = (naming.used(&a.transition), abs.region_id(&a.to)) else {
            continue;
        };
        memo.takeovers.push(TakeoverAttempt {
            switch: Switch { from, to },
            index: a.index,
            start: a.start.clone(),
            goal: a.goal.clone(),
            mc: a.mc.clone(),
        });
    }
    memo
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
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let file: FunnelFile = serde_json::from_str(&text)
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
