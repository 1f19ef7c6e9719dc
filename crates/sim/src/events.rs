//! Environment event scripts: at time `t`, sensors take the given values.
//!
//! ```toml
//! [[event]]
//! t = 40.0
//! set = { defect2 = true }
//! ```
//!
//! ```
//! let script = sim::events::Script::parse("e.toml", "[[event]]\nt = 4.0\nset = { person = true }\n").unwrap();
//! assert_eq!(script.value_at("person", 3.9), None);
//! assert_eq!(script.value_at("person", 4.0), Some(true));
//! ```

use serde::Deserialize;
use std::collections::BTreeMap;

/// A bad event script (the message names the file and, where known, the line).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct ScriptError {
    /// The file.
    pub file: String,
    /// The line (1-based; 0 when unknown).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// One scripted change of sensor values.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Event {
    /// When (seconds from the start).
    pub t: f64,
    /// The sensors it sets.
    pub set: BTreeMap<String, bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    event: Vec<Event>,
}

/// Events sorted by time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Script {
    /// The events, earliest first.
    pub events: Vec<Event>,
}

impl Script {
    /// Parses a TOML script; `file` names it in errors.
    pub fn parse(file: &str, text: &str) -> Result<Script, ScriptError> {
        let parsed: File = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
                .unwrap_or(0);
            ScriptError {
                file: file.into(),
                line,
                message: e.message().to_string(),
            }
        })?;
        let mut events = parsed.event;
        for e in &events {
            if !(e.t.is_finite() && e.t >= 0.0) {
                return Err(ScriptError {
                    file: file.into(),
                    line: 0,
                    message: format!("event time {} must be a finite number ≥ 0", e.t),
                });
            }
        }
        events.sort_by(|a, b| a.t.total_cmp(&b.t));
        Ok(Script { events })
    }

    /// Checks that every sensor the script sets is one of `sensors`.
    pub fn check_names(&self, file: &str, sensors: &[String]) -> Result<(), ScriptError> {
        for e in &self.events {
            for name in e.set.keys() {
                if !sensors.contains(name) {
                    return Err(ScriptError {
                        file: file.into(),
                        line: 0,
                        message: format!(
                            "unknown sensor `{name}` (the mission's sensors: {})",
                            sensors.join(", ")
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// The value the script last gave `sensor` at or before time `t`.
    pub fn value_at(&self, sensor: &str, t: f64) -> Option<bool> {
        self.events
            .iter()
            .take_while(|e| e.t <= t)
            .filter_map(|e| e.set.get(sensor).copied())
            .last()
    }
}
