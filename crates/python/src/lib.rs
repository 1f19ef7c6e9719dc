//! The Python module `dynabs`: GR(1) synthesis, missions planned by Algorithm 1 with verified
//! funnels, and the executor a robot's control loop steps. A thin layer over the `pipeline`
//! crate: every long computation runs with the interpreter detached (other Python threads go
//! on), and every error is a Python exception carrying the message the binary prints.

mod executor;

use pipeline::Error;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;

create_exception!(dynabs, DynabsError, PyException, "Any error of dynabs.");
create_exception!(
    dynabs,
    BadInputError,
    DynabsError,
    "The input is wrong: the message names the file, the line and the cause."
);
create_exception!(
    dynabs,
    LimitError,
    DynabsError,
    "A time or memory limit was reached (the message names the option that raises it)."
);
create_exception!(
    dynabs,
    InternalError,
    DynabsError,
    "An independent check of dynabs's own result failed: a bug, please report it."
);
create_exception!(
    dynabs,
    UncoveredError,
    DynabsError,
    "A start pose in no inlet of an initial funnel: no guarantee holds from there."
);
create_exception!(
    dynabs,
    AssumptionViolated,
    DynabsError,
    "The sensed inputs break the mission's assumptions: the strategy has no move for them (the executor has stopped)."
);

/// The Python exception of a pipeline error, with the same message.
pub(crate) fn to_py(e: Error) -> PyErr {
    let message = e.to_string();
    match e {
        Error::BadInput(_) => BadInputError::new_err(message),
        Error::Limit(_) => LimitError::new_err(message),
        Error::Internal(_) => InternalError::new_err(message),
        Error::Uncovered(_) => UncoveredError::new_err(message),
    }
}

/// The verdict of GR(1) synthesis on a spec, with its strategy when realizable.
#[pyclass(module = "dynabs", frozen)]
struct Gr1Result {
    /// Whether the system wins.
    #[pyo3(get)]
    realizable: bool,
    strategy: Option<String>,
}

#[pymethods]
impl Gr1Result {
    /// The winning strategy in slugs' JSON layout (checked by the independent explicit-state
    /// checker), or None when unrealizable.
    fn strategy_json(&self) -> Option<String> {
        self.strategy.clone()
    }

    fn __repr__(&self) -> String {
        format!("Gr1Result(realizable={})", self.realizable)
    }
}

/// Synthesis on a `.slugsin` or `.structuredslugs` file; the strategy of a realizable spec
/// is extracted and checked.
fn synthesize(path: &std::path::Path, robotics_init: bool) -> Result<Gr1Result, Error> {
    let spec = gr1::parse::parse_file(path)?;
    let semantics = if robotics_init {
        gr1::InitSemantics::Robotics
    } else {
        gr1::InitSemantics::Default
    };
    let options = gr1::symbolic::Options {
        semantics,
        ..Default::default()
    };
    let solver = gr1::symbolic::Solver::new(&spec, &options)?;
    let realizable = solver.realizable();
    let strategy = match realizable {
        false => None,
        true => {
            let strategy = solver
                .strategy(&spec)?
                .ok_or_else(|| Error::Internal("a realizable spec without a strategy".into()))?;
            pipeline::checked(&spec, &strategy, semantics)?;
            Some(strategy.to_json())
        }
    };
    Ok(Gr1Result {
        realizable,
        strategy,
    })
}

/// gr1(path, robotics_init=False) -> Gr1Result: GR(1) synthesis on a spec file (slugs's
/// formats); robotics_init selects slugs' --robotics initial-state semantics.
#[pyfunction(name = "gr1")]
#[pyo3(signature = (path, robotics_init = false))]
fn synthesize_file(py: Python<'_>, path: PathBuf, robotics_init: bool) -> PyResult<Gr1Result> {
    py.detach(|| synthesize(&path, robotics_init))
        .map_err(to_py)
}

/// run_funnel_job(context_json, job_json) -> str: one funnel construction as a pure job
/// (`funnels::job`): the context (map, robot, settings) and the job (start, goal contract,
/// target, invariant) as JSON in, the outcome (`{"Funnel": ...}` or `{"Failure": "..."}`) as
/// JSON out; for running a mission's jobs on a cluster (Ray, Dask). A funnel that comes back
/// is re-validated by the run that reads it, like any funnel read from a file.
#[pyfunction]
fn run_funnel_job(py: Python<'_>, context_json: String, job_json: String) -> PyResult<String> {
    py.detach(|| funnels::JobContext::run_json(&context_json, &job_json))
        .map_err(BadInputError::new_err)
}

/// A mission folder: mission.toml, its map and its spec, loaded and checked.
#[pyclass(module = "dynabs", frozen)]
struct Mission {
    mission: pipeline::Mission,
}

#[pymethods]
impl Mission {
    /// Mission.load(dir) -> Mission.
    #[staticmethod]
    fn load(py: Python<'_>, dir: PathBuf) -> PyResult<Mission> {
        let mission = py
            .detach(|| pipeline::Mission::load(&dir).map_err(Error::from))
            .map_err(to_py)?;
        Ok(Mission { mission })
    }

    /// The mission's name.
    #[getter]
    fn name(&self) -> String {
        self.mission.name.clone()
    }

    /// The map's region names.
    #[getter]
    fn regions(&self) -> Vec<String> {
        self.mission.abstraction.regions().to_vec()
    }

    /// funnel_context() -> str: the JSON context of this mission's funnel jobs (map, robot,
    /// default settings), for `run_funnel_job`.
    fn funnel_context(&self) -> String {
        let robot = self.mission.robot;
        let builder =
            funnels::FunnelBuilder::new(&self.mission.map, &robot, funnels::Settings::default());
        serde_json::to_string(&funnels::JobContext::of(&builder)).expect("a context prints")
    }

    /// run(out=None, sim_time=120.0, use_cache=True, cache=None) -> Plan: the main job
    /// (`dynabs run`): Algorithm 1 with verified funnels, a simulated run, report.json and
    /// pictures in `out` (default: the mission folder's `out`).
    #[pyo3(signature = (out = None, sim_time = 120.0, use_cache = true, cache = None))]
    fn run(
        &self,
        py: Python<'_>,
        out: Option<PathBuf>,
        sim_time: f64,
        use_cache: bool,
        cache: Option<PathBuf>,
    ) -> PyResult<Plan> {
        if !(sim_time.is_finite() && (0.0..=86_400.0).contains(&sim_time)) {
            return Err(BadInputError::new_err(format!(
                "sim_time {sim_time}: expected seconds in [0, 86400]"
            )));
        }
        let mission = self.mission.clone();
        let plan = py.detach(|| {
            let options = pipeline::RunOptions {
                out,
                plan: pipeline::PlanOptions {
                    synthesis: gr1::symbolic::Options::default(),
                    cache: pipeline::Cache {
                        reuse: use_cache,
                        folder: cache.as_deref(),
                    },
                    progress: None,
                },
                sim_time,
            };
            pipeline::run::run(mission, &options, &|_| {})
        });
        let plan = plan.map_err(to_py)?;
        let report = serde_json::to_string(&plan.report).expect("a JSON value prints");
        let report = py
            .import("json")?
            .call_method1("loads", (report,))?
            .unbind();
        Ok(Plan {
            plan: Arc::new(plan),
            report,
        })
    }
}

/// A planned mission: the verdict, report.json as a dict, and executors of its controller.
#[pyclass(module = "dynabs", frozen)]
struct Plan {
    plan: Arc<pipeline::Plan>,
    report: Py<PyAny>,
}

#[pymethods]
impl Plan {
    /// Whether every transition the strategy uses has a verified funnel.
    #[getter]
    fn implementable(&self) -> bool {
        self.plan.implementable()
    }

    /// The content of report.json.
    #[getter]
    fn report(&self, py: Python<'_>) -> Py<PyAny> {
        self.report.clone_ref(py)
    }

    /// The summary `dynabs run` prints.
    #[getter]
    fn summary(&self) -> String {
        self.plan.summary.clone()
    }

    /// The output folder.
    #[getter]
    fn out(&self) -> PathBuf {
        self.plan.out.clone()
    }

    /// executor(start=None) -> Executor: the controller, ready to be stepped from `start`
    /// (x, y, theta), or from the nominal start pose of an initial funnel (Executor.pose).
    #[pyo3(signature = (start = None))]
    fn executor(&self, start: Option<(f64, f64, f64)>) -> PyResult<executor::Executor> {
        executor::Executor::new(self.plan.clone(), start.map(|(x, y, t)| [x, y, t]))
    }
}

/// The module.
#[pymodule]
fn dynabs(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(synthesize_file, m)?)?;
    m.add_function(wrap_pyfunction!(run_funnel_job, m)?)?;
    m.add_class::<Gr1Result>()?;
    m.add_class::<Mission>()?;
    m.add_class::<Plan>()?;
    m.add_class::<executor::Executor>()?;
    let py = m.py();
    m.add("DynabsError", py.get_type::<DynabsError>())?;
    m.add("BadInputError", py.get_type::<BadInputError>())?;
    m.add("LimitError", py.get_type::<LimitError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add("UncoveredError", py.get_type::<UncoveredError>())?;
    m.add("AssumptionViolated", py.get_type::<AssumptionViolated>())?;
    Ok(())
}
