//! Where an encoded abstraction's propositions sit in a strategy state: the one layout the
//! planner walks strategies with, the executor reads sensors and completions by, and `verify`
//! re-reads a stored strategy with. Both encodings ([`crate::Encoding`]) decode here: one
//! proposition per region, or the bits of a region code.

use crate::encode::{activation_name, code_bit_names, HEADING_BITS, REGION_BITS};
use crate::model::RegionId;
use gr1::Spec;
use std::collections::HashMap;

/// Where one region-valued quantity (the completion, the activation) sits in a state.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Slots {
    /// One proposition per region: its state index (`None`: the region has none, e.g. no
    /// action leads there). Indexed by [`RegionId::index`].
    OneHot(Vec<Option<usize>>),
    /// The state indices of the bits of a code, least significant first: code k is region k
    /// (codes from `regions` on name no region). No bits: the one region.
    Binary {
        /// State index of each bit.
        bits: Vec<usize>,
        /// The number of regions.
        regions: usize,
    },
}

impl Slots {
    /// The region `s` holds (the first one, should several propositions hold).
    pub fn read(&self, s: &[bool]) -> Option<RegionId> {
        match self {
            Slots::OneHot(at) => at
                .iter()
                .position(|k| k.is_some_and(|k| s[k]))
                .map(RegionId::new),
            Slots::Binary { bits, regions } => {
                let code = bits
                    .iter()
                    .enumerate()
                    .fold(0usize, |c, (i, &k)| c | (usize::from(s[k]) << i));
                (code < *regions).then_some(RegionId::new(code))
            }
        }
    }

    /// Whether `s` holds region `r`.
    pub fn holds(&self, s: &[bool], r: RegionId) -> bool {
        self.read(s) == Some(r)
    }

    /// Sets `s` to hold region `r` (and no other).
    pub fn write(&self, s: &mut [bool], r: RegionId) {
        match self {
            Slots::OneHot(at) => {
                for (i, k) in at.iter().enumerate() {
                    if let Some(k) = *k {
                        s[k] = i == r.index();
                    }
                }
            }
            Slots::Binary { bits, .. } => {
                for (i, &k) in bits.iter().enumerate() {
                    s[k] = r.index() >> i & 1 == 1;
                }
            }
        }
    }

    /// Every state index it uses.
    fn indices(&self) -> Vec<usize> {
        match self {
            Slots::OneHot(at) => at.iter().flatten().copied().collect(),
            Slots::Binary { bits, .. } => bits.clone(),
        }
    }
}

/// Positions of the propositions in a strategy state (inputs first, then outputs, in the
/// spec's [`Spec::state_order`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Where the completion (the region the robot is in) sits.
    pub completion: Slots,
    /// Where the activation (the region the active controller heads for) sits.
    pub activation: Slots,
    /// Sensor names and their state indices (the inputs that are not completions).
    pub sensors: Vec<(String, usize)>,
    /// Number of inputs of a state (inputs come first).
    pub num_inputs: usize,
}

impl Layout {
    /// The layout of `spec`, an encoding of an abstraction with these region names (in the
    /// abstraction's order: region ids index them), in either encoding: one-hot when the
    /// spec has a proposition named after each region, binary when it has the bits
    /// [`REGION_BITS`] of a code for that many regions. Fails when a region has no
    /// completion in the spec.
    pub fn of(spec: &Spec, regions: &[String]) -> Result<Layout, String> {
        let order = spec.state_order();
        let position: HashMap<&str, usize> = order
            .iter()
            .enumerate()
            .map(|(k, &v)| (spec.variables[v].name.as_str(), k))
            .collect();
        let index = |name: &str| position.get(name).copied();
        let n = regions.len();
        let has_bits = |base: &str| {
            let prefix = format!("{base}@");
            position.keys().any(|k| k.starts_with(&prefix))
        };
        let one_hot = regions.iter().all(|r| index(r).is_some());
        let (completion, activation) = if !one_hot && has_bits(REGION_BITS) {
            let bits = |base: &str| {
                code_bit_names(base, n)
                    .iter()
                    .map(|b| index(b))
                    .collect::<Option<Vec<usize>>>()
            };
            let completion = bits(REGION_BITS).ok_or_else(|| {
                format!(
                    "the encoded spec's region bits ({REGION_BITS}@…) do not encode {n} regions"
                )
            })?;
            // No activation bits: no action leads anywhere.
            let activation = match bits(HEADING_BITS) {
                Some(bits) => Slots::Binary { bits, regions: n },
                None if !has_bits(HEADING_BITS) => Slots::OneHot(vec![None; n]),
                None => {
                    return Err(format!(
                        "the encoded spec's activation bits ({HEADING_BITS}@…) do not encode {n} regions"
                    ))
                }
            };
            (
                Slots::Binary {
                    bits: completion,
                    regions: n,
                },
                activation,
            )
        } else {
            let completion = regions
                .iter()
                .map(|r| {
                    index(r).map(Some).ok_or_else(|| {
                        format!("the encoded spec has no completion proposition for `{r}`")
                    })
                })
                .collect::<Result<Vec<_>, String>>()?;
            let activation = regions.iter().map(|r| index(&activation_name(r))).collect();
            (Slots::OneHot(completion), Slots::OneHot(activation))
        };
        let num_inputs = spec.inputs().len();
        let used = completion.indices();
        let sensors = (0..num_inputs)
            .filter(|k| !used.contains(k))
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
        self.completion.read(s)
    }

    /// The region a strategy state activates the controller for.
    pub fn action_of(&self, s: &[bool]) -> Option<RegionId> {
        self.activation.read(s)
    }

    /// Sets the completion of `s` to region `r`.
    pub fn set_region(&self, s: &mut [bool], r: RegionId) {
        self.completion.write(s, r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ControlledAbstraction, Encoding, MissionSpec};

    fn spec_of(encoding: Encoding) -> (ControlledAbstraction, Spec) {
        let r = RegionId::new;
        let edges = [(r(0), r(1)), (r(1), r(2))];
        let abs = ControlledAbstraction::topology(["r1", "r2", "r3"], &edges)
            .unwrap()
            .with_encoding(encoding);
        let text = "sensors: alarm\nguarantees:\n  always eventually r1\n  always eventually r3\n";
        let mission = MissionSpec::parse("m.spec", text, &abs).unwrap();
        (abs.clone(), abs.encode(&mission).unwrap())
    }

    #[test]
    fn completions_activations_and_sensors_by_name() {
        let r = RegionId::new;
        let (abs, spec) = spec_of(Encoding::OneHot);
        let layout = Layout::of(&spec, abs.regions()).unwrap();
        assert_eq!(layout.sensors.len(), 1);
        assert_eq!(layout.sensors[0].0, "alarm");
        let order = spec.state_order();
        let name = |k: usize| spec.variables[order[k]].name.as_str();
        let (Slots::OneHot(at), Slots::OneHot(go)) = (&layout.completion, &layout.activation)
        else {
            panic!("one-hot layout expected: {layout:?}");
        };
        assert_eq!(at[1].map(name), Some("r2"));
        assert_eq!(go[1].map(name), Some("a_r2"));
        let mut state = vec![false; order.len()];
        state[at[0].unwrap()] = true;
        state[go[1].unwrap()] = true;
        assert_eq!(layout.region_of(&state), Some(r(0)));
        assert_eq!(layout.action_of(&state), Some(r(1)));
        layout.set_region(&mut state, r(2));
        assert_eq!(layout.region_of(&state), Some(r(2)));
        assert!(!state[at[0].unwrap()]);
        assert!(Layout::of(&spec, &["r4".to_string()]).is_err());
    }

    #[test]
    fn binary_codes_decode_to_regions() {
        let (abs, spec) = spec_of(Encoding::Binary);
        let layout = Layout::of(&spec, abs.regions()).unwrap();
        let order = spec.state_order();
        let name = |k: usize| spec.variables[order[k]].name.clone();
        assert_eq!(layout.sensors, vec![("alarm".to_string(), 0)]);
        let Slots::Binary { bits, regions: 3 } = &layout.completion else {
            panic!("binary layout expected: {layout:?}");
        };
        let names: Vec<String> = bits.iter().map(|&k| name(k)).collect();
        assert_eq!(names, ["robot.region@0.0.2", "robot.region@1"]);
        let mut state = vec![false; order.len()];
        for r in abs.region_ids() {
            layout.set_region(&mut state, r);
            assert_eq!(layout.region_of(&state), Some(r));
            layout.activation.write(&mut state, r);
            assert_eq!(layout.action_of(&state), Some(r));
            let label = abs.state_label(
                &order
                    .iter()
                    .map(|&v| spec.variables[v].name.clone())
                    .collect::<Vec<_>>(),
                &state,
            );
            let n = abs.name(r);
            assert_eq!(label, format!("in {n}, heading {n}"));
        }
        // Code 3 names no region.
        for &k in bits {
            state[k] = true;
        }
        assert_eq!(layout.region_of(&state), None);
        // Another number of regions is another code.
        let four: Vec<String> = ["r1", "r2", "r3", "r4"].map(String::from).to_vec();
        let err = Layout::of(&spec, &four).unwrap_err();
        assert!(
            err.contains("region bits (robot.region@…) do not encode 4 regions"),
            "{err}"
        );
        // Activation bits that are not those of the regions' code.
        let mut odd = spec.clone();
        let v = odd.variable("robot.heading@1").unwrap();
        odd.variables[v].name = "robot.heading@5".into();
        let err = Layout::of(&odd, abs.regions()).unwrap_err();
        assert!(
            err.contains("activation bits (robot.heading@…) do not encode 3 regions"),
            "{err}"
        );
    }
}
