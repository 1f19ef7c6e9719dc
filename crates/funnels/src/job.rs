//! Funnel construction as a pure, serializable job: a [`JobContext`] (map, robot, settings —
//! the same for every job of a mission, sent once to each worker) and a [`FunnelJob`] (where
//! the funnel starts, the contract it must end in, its target and invariant) go in; a verified
//! funnel or the reason there is none comes out ([`JobOutcome`]). A job reads nothing else and
//! writes nothing, so the same jobs run on rayon's threads (`planner::funnel_impl` runs each
//! wave of Algorithm 1's jobs so) or on many machines: both halves and the outcome are JSON
//! (`serde`), and the Python module exposes [`JobContext::run_json`] (`dynabs.run_funnel_job`)
//! for Ray or Dask workers. A funnel that comes back from elsewhere is re-checked like any
//! funnel read from a file (`Funnel::prove`), never trusted.

use crate::builder::{Funnel, FunnelBuilder, RegionIdx, Settings, Start};
use crate::dynamics::Unicycle;
use crate::funnel::Ellipsoid;
use serde::{Deserialize, Serialize};
use workspace::{Map, RegionSet};

/// What every job of a mission shares: the map (as its TOML text), the robot, the settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobContext {
    /// The map, `Map::to_toml_string`.
    pub map: String,
    /// The robot model (with its disturbance bound).
    pub robot: Unicycle,
    /// The funnel settings.
    pub settings: Settings,
}

/// One funnel to build: a funnel tree (`FunnelBuilder::build_tree_to`) from `start` into
/// region `target` (map indices), inside `allowed`, ending inside `goal` when given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FunnelJob {
    /// Where the funnel starts (a region, or the predecessor's outlet contract).
    pub start: Start,
    /// The contract the outlet must lie in (None: a free end).
    pub goal: Option<Ellipsoid>,
    /// The target region.
    pub target: RegionIdx,
    /// The invariant: the regions every slice must lie in (the target is added).
    pub allowed: Vec<RegionIdx>,
}

/// What a job gives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum JobOutcome {
    /// A verified funnel (proved and checked by Monte Carlo where it was built).
    Funnel(Box<Funnel>),
    /// Why there is none.
    Failure(String),
}

impl FunnelJob {
    /// Runs the job with a builder for its context.
    pub fn run(&self, builder: &FunnelBuilder<'_>) -> Result<Funnel, String> {
        let allowed = RegionSet::from_indices(self.allowed.iter().copied());
        builder
            .build_tree_to(&self.start, self.goal.as_ref(), self.target, &allowed)
            .map_err(|e| e.to_string())
    }
}

impl JobContext {
    /// The context of a builder's jobs.
    pub fn of(builder: &FunnelBuilder<'_>) -> JobContext {
        JobContext {
            map: builder.map().to_toml_string(),
            robot: *builder.robot(),
            settings: builder.settings().clone(),
        }
    }

    /// Runs `job` in this context (the map is parsed and the builder set up per call).
    pub fn run(&self, job: &FunnelJob) -> Result<JobOutcome, String> {
        let map = Map::from_toml_str(&self.map, "the job's map").map_err(|e| e.to_string())?;
        let builder = FunnelBuilder::new(&map, &self.robot, self.settings.clone());
        Ok(match job.run(&builder) {
            Ok(f) => JobOutcome::Funnel(Box::new(f)),
            Err(why) => JobOutcome::Failure(why),
        })
    }

    /// [`JobContext::run`] on JSON: the context and the job in, the outcome out; a malformed
    /// input is an error naming what could not be read.
    pub fn run_json(context: &str, job: &str) -> Result<String, String> {
        let context: JobContext =
            serde_json::from_str(context).map_err(|e| format!("the job context: {e}"))?;
        let job: FunnelJob = serde_json::from_str(job).map_err(|e| format!("the job: {e}"))?;
        let outcome = context.run(&job)?;
        serde_json::to_string(&outcome).map_err(|e| format!("the outcome: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_through_json_builds_the_same_funnel() {
        let map = Map::from_toml_str(
            r#"
            [[regions]]
            name = "a"
            points = [[0, 0], [6, 0], [6, 6], [0, 6]]
            [[regions]]
            name = "b"
            points = [[6, 0], [12, 0], [12, 6], [6, 6]]
            "#,
            "two rooms",
        )
        .expect("map");
        let robot = Unicycle::new(0.5, 1.0);
        let builder = FunnelBuilder::new(&map, &robot, Settings::default());
        let job = FunnelJob {
            start: Start::Region(0),
            goal: None,
            target: 1,
            allowed: vec![0],
        };
        let direct = job.run(&builder).expect("a funnel from a into b");
        let context = serde_json::to_string(&JobContext::of(&builder)).expect("json");
        let text = serde_json::to_string(&job).expect("json");
        let out = JobContext::run_json(&context, &text).expect("runs");
        let JobOutcome::Funnel(remote) = serde_json::from_str(&out).expect("an outcome") else {
            panic!("no funnel: {out}");
        };
        // The same funnel, but for the wall times of its own build.
        let timed = |f: &Funnel| Funnel {
            sdp_time: 0.0,
            build_time: 0.0,
            ..f.clone()
        };
        assert_eq!(timed(&remote), timed(&direct));
        assert!(JobContext::run_json("{}", &text)
            .unwrap_err()
            .contains("context"));
    }
}
