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

/// 1-based lines of byte offsets: the offsets where lines start, searched in O(log n).
struct Lines(Vec<usize>);

impl Lines {
    fn of(text: &str) -> Lines {
        let starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Lines(starts)
    }

    fn line(&self, byte: usize) -> usize {
        self.0.partition_point(|&start| start <= byte)
    }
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

/// The events of a script written as `[[event]]` blocks, each parsed on its own (the TOML
/// parser's tree of a whole 100,000-event script takes 350 MB; block by block, memory is that
/// of the events), with the byte offset of its block; `None` when the script has another
/// shape or a block does not parse alone (then the whole text is parsed, and its errors are
/// the parser's).
fn by_blocks(text: &str) -> Option<Vec<(usize, RawEvent)>> {
    // (where the header line starts, where the block's body starts)
    let mut blocks: Vec<(usize, usize)> = Vec::new();
    let mut at = 0;
    for line in text.split_inclusive('\n') {
        let bare = line.split('#').next().unwrap_or("").trim();
        if bare == "[[event]]" {
            blocks.push((at, at + line.len()));
        } else if bare.starts_with('[') || (blocks.is_empty() && !bare.is_empty()) {
            return None; // a sub-table such as [event.set], or keys before the first block
        }
        at += line.len();
    }
    let ends = blocks.iter().skip(1).map(|b| b.0).chain([text.len()]);
    blocks
        .iter()
        .zip(ends)
        .map(|(&(_, body), end)| Some((body, toml::from_str::<RawEvent>(&text[body..end]).ok()?)))
        .collect()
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
        let lines = Lines::of(text);
        let raw = match by_blocks(text) {
            Some(raw) => raw,
            None => {
                let parsed: File = toml::from_str(text).map_err(|e| {
                    let line = e.span().map_or(1, |s| lines.line(s.start));
                    error(line, e.message().to_string())
                })?;
                parsed.event.into_iter().map(|e| (0, e)).collect()
            }
        };
        let mut events = Vec::with_capacity(raw.len());
        for (offset, e) in raw {
            let t = *e.t.get_ref();
            if !(t.is_finite() && t >= 0.0) {
                return Err(error(
                    lines.line(offset + e.t.span().start),
                    format!("event time {t} must be a finite number ≥ 0"),
                ));
            }
            events.push(Event {
                t,
                line: lines.line(offset + e.set.span().start),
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
    fn blocks_and_whole_documents_agree() {
        let blocks = "# a script\n\n[[event]]\nt = 2.0 # late\nset = { a = true, b = false }\n[[event]]\nt = 1.0\nset = { a = false }\n";
        let whole = "[[event]]\nt = 2.0\n[event.set]\na = true\nb = false\n[[event]]\nt = 1.0\nset = { a = false }\n";
        let (x, y) = (
            Script::parse("b.toml", blocks).unwrap(),
            Script::parse("w.toml", whole).unwrap(),
        );
        assert!(by_blocks(blocks).is_some() && by_blocks(whole).is_none());
        let strip = |s: &Script| {
            s.events
                .iter()
                .map(|e| (e.t, e.set.clone()))
                .collect::<Vec<_>>()
        };
        assert_eq!(strip(&x), strip(&y));
        assert_eq!(x.events.iter().map(|e| e.line).collect::<Vec<_>>(), [8, 5]);
        // An error inside a block is the parser's, on the right line.
        let bad = "[[event]]\nt = 1.0\nset = { a = true }\n[[event]]\nt = 2.0\nset = { a = 3 }\n";
        let e = Script::parse("bad.toml", bad).unwrap_err();
        assert_eq!(e.line, 6, "{e}");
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
