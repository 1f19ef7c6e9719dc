//! Where an encoded abstraction's propositions sit in a strategy state: the one layout the
//! planner walks strategies with, the executor reads sensors and completions by, and `verify`
//! re-reads a stored strategy with.

use crate::encode::activation_name;
use crate::model::RegionId;
use gr1::Spec;

/// Positions of the propositions in a strategy state (inputs first, then outputs, in the
/// spec's [`Spec::state_order`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    /// State index of the completion π_r of each region (indexed by [`RegionId::index`]).
    pub completion: Vec<usize>,
    /// State index of the activation π_ar of each region (`None`: no action leads there;
    /// indexed by [`RegionId::index`]).
    pub activation: Vec<Option<usize>>,
    /// Sensor names and their state indices (the inputs that are not completions).
    pub sensors: Vec<(String, usize)>,
    /// Number of inputs of a state (inputs come first).
    pub num_inputs: usize,
}

impl Layout {
    /// The layout of `spec`, an encoding of an abstraction with these region names (in the
    /// abstraction's order: region ids index them). Fails when a region has no completion
    /// proposition in the spec.
    pub fn of(spec: &Spec, regions: &[String]) -> Result<Layout, String> {
        let order = spec.state_order();
        let index = |name: &str| order.iter().position(|&v| spec.variables[v].name == name);
        let completion = regions
            .iter()
            .map(|r| {
                index(r).ok_or_else(|| {
                    format!("the encoded spec has no completion proposition for `{r}`")
                })
            })
            .collect::<Result<Vec<usize>, String>>()?;
        let activation = regions.iter().map(|r| index(&activation_name(r))).collect();
        let num_inputs = spec.inputs().len();
        let sensors = (0..num_inputs)
            .filter(|k| !completion.contains(k))
            .map(|k| (spec.variables[order[k]].name.clone(), k))
            .collect();
        Ok(Layout {
            completion,
            activation,
            sensors,
            num_inputs,
        })
    }

    /// The region a strategy state has completed.
    pub fn region_of(&self, s: &[bool]) -> Option<RegionId> {
        self.completion
            .iter()
            .position(|&k| s[k])
            .map(RegionId::new)
    }

    /// The region a strategy state activates the controller for.
    pub fn action_of(&self, s: &[bool]) -> Option<RegionId> {
        self.activation
            .iter()
            .position(|k| k.is_some_and(|k| s[k]))
            .map(RegionId::new)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ControlledAbstraction, MissionSpec};

    #[test]
    fn completions_activations_and_sensors_by_name() {
        let r = RegionId::new;
        let abs = ControlledAbstraction::topology(["r1", "r2"], &[(r(0), r(1))]).unwrap();
        let text = "sensors: alarm\nguarantees:\n  always eventually r1\n  always eventually r2\n";
        let mission = MissionSpec::parse("m.spec", text, &abs).unwrap();
        let spec = abs.encode(&mission).unwrap();
        let layout = Layout::of(&spec, abs.regions()).unwrap();
        assert_eq!(layout.sensors.len(), 1);
        assert_eq!(layout.sensors[0].0, "alarm");
        let order = spec.state_order();
        let name = |k: usize| spec.variables[order[k]].name.as_str();
        assert_eq!(name(layout.completion[1]), "r2");
        assert_eq!(layout.activation[1].map(name), Some("a_r2"));
        let mut state = vec![false; order.len()];
        state[layout.completion[0]] = true;
        state[layout.activation[1].unwrap()] = true;
        assert_eq!(layout.region_of(&state), Some(r(0)));
        assert_eq!(layout.action_of(&state), Some(r(1)));
        assert!(Layout::of(&spec, &["r3".to_string()]).is_err());
    }
}
