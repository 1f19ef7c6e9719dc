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
use toml::Spanned;

/// The default limit on the events of a script (`--max-events`).
pub const DEFAULT_MAX_EVENTS: usize = 100_000;

/// A bad event script (the message names the file and, where known, the line).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct ScriptError {
    /// The file.
    pub file: String,
    /// The line (1-based).
    pub line: usize,
    /// What is wrong.
    pub message: String,
    /// The script has more events than the limit (exit code 3, not 2).
    pub limit: bool,
}

/// One scripted change of sensor values.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// When (seconds from the start).
    pub t: f64,
    /// The sensors it sets.
    pub set: BTreeMap<String, bool>,
    /// Its line in the script (1-based).
    pub line: usize,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEvent {
    t: Spanned<f64>,
    set: Spanned<BTreeMap<String, bool>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    event: Vec<RawEvent>,
}

/// Events sorted by time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Script {
    /// The events, earliest first.
    pub events: Vec<Event>,
    /// Per sensor, the (time, value) of each event that sets it, earliest first.
    changes: BTreeMap<String, Vec<(f64, bool)>>,
}

/// 1-based line of a byte offset.
fn line_of(text: &str, byte: usize) -> usize {
    text.as_bytes()[..byte.min(text.len())]
        .iter()
        .filter(|&&c| c == b'\n')
        .count()
        + 1
}

/// An upper bound on the events of a TOML script, found without parsing it: every event has
/// exactly one `t` key, and this counts the `t` keys (and anything that looks like one).
fn events_at_most(text: &str) -> usize {
    let b = text.as_bytes();
    (0..b.len())
        .filter(|&i| {
            b[i] == b't'
                && (i == 0 || matches!(b[i - 1], b' ' | b'\t' | b'\n' | b'{' | b','))
                && b[i + 1..]
                    .iter()
                    .find(|c| !matches!(c, b' ' | b'\t'))
                    .is_some_and(|&c| c == b'=')
        })
        .count()
}

impl Script {
    /// Parses a TOML script of at most [`DEFAULT_MAX_EVENTS`] events; `file` names it in errors.
    pub fn parse(file: &str, text: &str) -> Result<Script, ScriptError> {
        Script::parse_limited(file, text, DEFAULT_MAX_EVENTS)
    }

    /// Parses a TOML script of at most `max_events` events (counted before the TOML parser
    /// runs, so a huge script costs no memory); `file` names it in errors.
    pub fn parse_limited(file: &str, text: &str, max_events: usize) -> Result<Script, ScriptError> {
        let error = |line: usize, message: String| ScriptError {
            file: file.into(),
            line,
            message,
            limit: false,
        };
        if events_at_most(text) > max_events {
            return Err(ScriptError {
                limit: true,
                ..error(
                    1,
                    format!("more than {max_events} events (raise --max-events)"),
                )
            });
        }
        let parsed: File = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(1, |s| line_of(text, s.start));
            error(line, e.message().to_string())
        })?;
        let mut events = Vec::with_capacity(parsed.event.len());
        for e in parsed.event {
            let t = *e.t.get_ref();
            if !(t.is_finite() && t >= 0.0) {
                return Err(error(
                    line_of(text, e.t.span().start),
                    format!("event time {t} must be a finite number ≥ 0"),
                ));
            }
            events.push(Event {
                t,
                line: line_of(text, e.set.span().start),
                set: e.set.into_inner(),
            });
        }
        events.sort_by(|a, b| a.t.total_cmp(&b.t));
        let mut changes: BTreeMap<String, Vec<(f64, bool)>> = BTreeMap::new();
        for e in &events {
            for (name, &v) in &e.set {
                changes.entry(name.clone()).or_default().push((e.t, v));
            }
        }
        Ok(Script { events, changes })
    }

    /// Checks that every sensor the script sets is one of `sensors` (the error names the line
    /// of the first event that sets another).
    pub fn check_names(&self, file: &str, sensors: &[String]) -> Result<(), ScriptError> {
        let unknown = self
            .events
            .iter()
            .filter_map(|e| Some((e.line, e.set.keys().find(|n| !sensors.contains(n))?)))
            .min();
        match unknown {
            None => Ok(()),
            Some((line, name)) => Err(ScriptError {
                file: file.into(),
                line,
                message: format!(
                    "unknown sensor `{name}` (the mission's sensors: {})",
                    sensors.join(", ")
                ),
                limit: false,
            }),
        }
    }

    /// The value the script last gave `sensor` at or before time `t`.
    pub fn value_at(&self, sensor: &str, t: f64) -> Option<bool> {
        let changes = self.changes.get(sensor)?;
        let k = changes.partition_point(|&(at, _)| at <= t);
        k.checked_sub(1).map(|k| changes[k].1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_line() {
        let text =
            "[[event]]\nt = 1.0\nset = { a = true }\n\n[[event]]\nt = -2.0\nset = { a = false }\n";
        let e = Script::parse("e.toml", text).unwrap_err();
        assert_eq!((e.line, e.limit), (6, false), "{e}");
        let text =
            "[[event]]\nt = 1.0\nset = { a = true }\n[[event]]\nt = 2.0\nset = { b = true }\n";
        let s = Script::parse("e.toml", text).unwrap();
        let e = s.check_names("e.toml", &["a".into()]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "e.toml:6: unknown sensor `b` (the mission's sensors: a)"
        );
        let e = Script::parse("e.toml", "[[event]]\nt = 1.0\nsett = 3\n").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
    }

    #[test]
    fn counts_events_before_parsing() {
        let one = "[[event]]\nt = 1.0\nset = { a = true }\n";
        let text = one.repeat(11);
        let e = Script::parse_limited("e.toml", &text, 10).unwrap_err();
        assert!(e.limit && e.message.contains("--max-events"), "{e}");
        let s = Script::parse_limited("e.toml", &text, 11).unwrap();
        assert_eq!(s.events.len(), 11);
        // inline tables count too
        let inline = "event = [{ t = 1, set = { a = true } }, {t=2, set = { a = false }}]\n";
        assert!(Script::parse_limited("e.toml", inline, 1).is_err());
        let s = Script::parse_limited("e.toml", inline, 2).unwrap();
        assert_eq!(s.value_at("a", 1.5), Some(true));
        assert_eq!(s.value_at("a", 2.0), Some(false));
        assert_eq!(s.value_at("a", 0.5), None);
    }
}
