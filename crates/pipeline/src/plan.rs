//! Algorithm 1 on a mission: the proposition layout of the encoded spec, the funnel
//! implementer with its re-validated cache (the output folder's `funnels.json`, the shared
//! journal), and the controller library written back at the end.

use crate::compose::Composing;
use crate::error::Error;
use crate::funnel_file;
use crate::journal::{self, Journal};
use crate::mission::Mission;
use crate::output::OutDir;
use abstraction::{ControlledAbstraction, Layout};
use funnels::{Funnel, FunnelBuilder, Settings as FunnelSettings};
use planner::algorithm::{run as algorithm1, Outcome, Settings};
use planner::funnel_impl::FunnelImplementer;
use std::path::{Path, PathBuf};

/// Where the pipeline's messages go (warnings, one line per iteration of Algorithm 1): the
/// binary prints them on stderr.
pub type Log<'l> = &'l (dyn Fn(&str) + Sync);

/// How Algorithm 1 runs.
#[derive(Clone, Debug)]
pub struct PlanOptions<'p> {
    /// The synthesis options (semantics, limits, deadline).
    pub synthesis: gr1::symbolic::Options,
    /// Whether and where cached funnels are reused.
    pub cache: Cache<'p>,
    /// Called with (settled, total) as the funnels of a batch settle (a progress bar).
    pub progress: Option<fn(usize, usize)>,
}

/// Every file `dynabs run` writes into its output folder.
pub const RUN_OUTPUTS: &[&str] = &[
    "funnels.json",
    "funnels.journal",
    "abstraction.slugsin",
    "strategy.json",
    "strategy.dot",
    "counterstrategy.json",
    "map.svg",
    "funnels.svg",
    "run.svg",
    "report.json",
];

/// The files a mission is read from: no output may replace one of them.
pub fn mission_inputs(mission: &Mission) -> [PathBuf; 3] {
    [
        mission.dir.join("mission.toml"),
        mission.map_file.clone(),
        mission.spec_file.clone(),
    ]
}

/// Opens (creates and locks) the output folder of a command on `mission` that writes `names`.
pub fn open_out(mission: &Mission, out: &Path, names: &[&str]) -> Result<OutDir, Error> {
    let inputs = mission_inputs(mission);
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    OutDir::open(out, &inputs, names)
}

impl PlanOptions<'_> {
    /// The synthesis options for `mission`: its initial-state semantics, these limits.
    pub fn synthesis_for(&self, mission: &Mission) -> gr1::symbolic::Options {
        gr1::symbolic::Options {
            semantics: mission.init,
            ..self.synthesis.clone()
        }
    }
}

/// Runs Algorithm 1 on a mission, reusing the funnels cached in `out` unless `no_cache`
/// (re-validated, see `FunnelImplementer::preload`), saving each new one at once in the
/// journal, and writing the controller library back to the cache at the end.
pub fn plan<'m>(
    mission: &'m Mission,
    robot: &funnels::Unicycle,
    out: &OutDir,
    options: &PlanOptions<'_>,
    log: Log<'_>,
) -> Result<(Outcome<Funnel>, FunnelImplementer<'m>), Error> {
    let cache = options.cache;
    let builder = FunnelBuilder::new(&mission.map, robot, FunnelSettings::default());
    let mut implementer =
        FunnelImplementer::new(builder, &mission.map, mission.abstraction.regions())
            .map_err(Error::BadInput)?;
    if let Some(progress) = options.progress {
        implementer.on_progress(progress);
    }
    let cache_path = out.path("funnels.json");
    let fingerprint = implementer.fingerprint();
    let local = out.path("funnels.journal");
    let shared =
        journal::cache_folder(cache.folder).map(|d| journal::shared_path(&d, &fingerprint));
    if cache.reuse {
        let journals: Vec<&Path> = std::iter::once(local.as_path())
            .chain(shared.as_deref())
            .collect();
        let (memo, warnings) =
            funnel_file::load_memo(&cache_path, &journals, &fingerprint, &mission.abstraction);
        for w in warnings {
            log(&format!("warning: {w}"));
        }
        let cached = !memo.attempts.is_empty() || !memo.minimal.is_empty();
        if cached {
            log(&format!(
                "cache: {} funnel attempts and {} minimal funnels (re-validating)",
                memo.attempts.len(),
                memo.minimal.len(),
            ));
        }
        let t0 = std::time::Instant::now();
        for w in implementer.preload(memo) {
            log(&format!(
                "warning: {}: {w}; recomputing",
                cache_path.display()
            ));
        }
        if cached {
            log(&format!(
                "cache: re-validated in {:.1} s (every proof, every Monte Carlo check)",
                t0.elapsed().as_secs_f64()
            ));
        }
    }
    let journal = open_journal(shared.as_deref(), &local, &fingerprint, mission, log);
    if let Some(j) = &journal {
        let recorder = j.clone();
        implementer.on_record(move |r| recorder.record(r));
    }
    let encode = |abs: &ControlledAbstraction| -> Result<(gr1::Spec, Layout), String> {
        let spec = mission.encode(abs).map_err(|e| e.to_string())?;
        let layout = Layout::of(&spec, abs.regions())?;
        Ok((spec, layout))
    };
    let settings = Settings {
        synthesis: options.synthesis_for(mission),
        ..Settings::default()
    };
    let mut composing = Composing::new(&mut implementer, mission, options.progress, log);
    let outcome = algorithm1(
        mission.abstraction.clone(),
        &encode,
        &mut composing,
        &settings,
        &mut |i, it| log_iteration(mission, i, it, log),
    )?;
    implementer.adopt_cover(&outcome.controllers);
    // The controller library, and the memo that is the cache of the next run.
    let record = funnel_file::StoredMission {
        map: mission.map.to_toml_string(),
        robot: *robot,
        settings: FunnelSettings::default(),
        regions: outcome.abstraction.regions().to_vec(),
        init: match mission.init {
            gr1::spec::InitSemantics::Default => "default",
            gr1::spec::InitSemantics::Robotics => "robotics",
        }
        .to_string(),
    };
    let text = funnel_file::to_json(
        &implementer.fingerprint(),
        record,
        &outcome.abstraction,
        &outcome.controllers,
        implementer.memo(),
    );
    out.write("funnels.json", text.as_bytes())?;
    if let Some(j) = journal {
        j.finish();
    }
    // A journal a killed run left in the output folder: replayed above, in funnels.json now.
    let _ = std::fs::remove_file(&local);
    Ok((outcome, implementer))
}

/// The log lines of one iteration of Algorithm 1.
fn log_iteration(mission: &Mission, i: usize, it: &planner::algorithm::Iteration, log: Log<'_>) {
    log(&format!(
        "iteration {}: synthesis {:.3} s, {} strategy states, {} transitions, funnels computed {} / from the cache {} / reused {}, P_fail {}, mid-flight switches {} (failed composition {}), adaptations {}",
        i + 1,
        it.synthesis_time.as_secs_f64(),
        it.strategy_states,
        it.transitions,
        it.funnels_computed,
        it.funnels_cached,
        it.funnels_reused,
        it.p_fail.len(),
        it.switches,
        it.p_compose.len(),
        it.adaptations.len()
    ));
    for a in &it.adaptations {
        log(&format!("  adapted: {a}"));
    }
    let name = |r| mission.abstraction.name(r);
    for s in &it.required {
        log(&format!(
            "  needed: the switch {} → {} (with a wait for the completion the specification is unrealizable; the executor defers it)",
            s.from.named(name),
            name(s.to)
        ));
    }
    for t in &it.repaired {
        log(&format!(
            "  repaired: {} by problem (5)'s funnel inside its invariant (no adaptation)",
            t.named(|r| mission.abstraction.name(r))
        ));
    }
}

/// Whether and where a run reuses cached funnels.
#[derive(Clone, Copy, Debug)]
pub struct Cache<'p> {
    /// Reuse cached funnels (re-validated); new ones are saved either way.
    pub reuse: bool,
    /// `--cache DIR`.
    pub folder: Option<&'p Path>,
}

/// The journal new funnels go to: the shared one, or (without a cache folder, or when it
/// cannot be written) one in the output folder.
fn open_journal<'m>(
    shared: Option<&Path>,
    local: &Path,
    fingerprint: &str,
    mission: &'m Mission,
    log: Log<'_>,
) -> Option<std::sync::Arc<Journal<'m>>> {
    let abs = &mission.abstraction;
    let opened = match shared.map(|p| (p, Journal::open(p, fingerprint, abs, false))) {
        Some((_, Ok(j))) => Ok(j),
        Some((p, Err(e))) => {
            log(&format!(
                "warning: {}: the shared funnel cache cannot be written ({e}); using {}",
                p.display(),
                local.display()
            ));
            Journal::open(local, fingerprint, abs, true)
        }
        None => Journal::open(local, fingerprint, abs, true),
    };
    match opened {
        Ok(j) => Some(std::sync::Arc::new(j)),
        Err(e) => {
            log(&format!(
                "warning: {}: cannot open the funnel journal ({e}); funnels are saved only when the run ends",
                local.display()
            ));
            None
        }
    }
}
