//! Value parsers of numeric options: every value is checked (finite, in range, representable)
//! when the command line is parsed, so a bad one is a clear usage error (exit code 2), never
//! a panic or an abort later.

/// The longest duration an option accepts: about 31 years.
pub const MAX_SECONDS: f64 = 1e9;

/// The default limit on the states of an explicit strategy or counter-strategy.
pub const DEFAULT_MAX_STRATEGY_STATES: usize = 1_000_000;

/// The most live BDD nodes the engine can index (31-bit node ids).
pub const MAX_NODES: usize = (u32::MAX >> 1) as usize;

fn number(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("`{s}` is not a finite number"))
    }
}

/// Seconds > 0 and ≤ [`MAX_SECONDS`] (`--timeout`, `--seconds`, `--mean-interval`).
pub fn positive_seconds(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if x > 0.0 && x <= MAX_SECONDS {
        Ok(x)
    } else {
        Err(format!("must be in (0, {MAX_SECONDS:e}] seconds"))
    }
}

/// Seconds ≥ 0 and ≤ [`MAX_SECONDS`] (`--sim-time`).
pub fn seconds(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if (0.0..=MAX_SECONDS).contains(&x) {
        Ok(x)
    } else {
        Err(format!("must be in [0, {MAX_SECONDS:e}] seconds"))
    }
}

/// A whole number in `lo..=hi`.
fn count_in(s: &str, lo: usize, hi: usize) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    if (lo..=hi).contains(&n) {
        Ok(n)
    } else {
        Err(format!("must be between {lo} and {hi}"))
    }
}

/// A positive count (`--runs`, `--max-strategy-states`, `--max-events`).
pub fn positive_count(s: &str) -> Result<usize, String> {
    count_in(s, 1, usize::MAX)
}

/// `--max-nodes`: at least 1024, at most [`MAX_NODES`].
pub fn max_nodes(s: &str) -> Result<usize, String> {
    count_in(s, 1 << 10, MAX_NODES)
}

/// `--max-input-mb`: 1 MiB to 1 TiB.
pub fn megabytes(s: &str) -> Result<u64, String> {
    count_in(s, 1, 1 << 20).map(|n| n as u64)
}

/// The limits of every command that synthesizes: time, BDD nodes, explicit strategy size.
#[derive(clap::Args, Debug, Clone)]
pub struct Limits {
    /// Give up after this many seconds (exit code 3). Outputs in progress are completed and
    /// the funnels proved so far stay in the cache.
    #[arg(long, value_name = "SECONDS", value_parser = positive_seconds)]
    pub timeout: Option<f64>,
    /// Upper bound on live BDD nodes (exit code 3 when reached).
    #[arg(long, value_name = "N", default_value_t = 1 << 26, value_parser = max_nodes)]
    pub max_nodes: usize,
    /// Upper bound on the states of an explicit strategy or counter-strategy (exit code 3
    /// when exceeded).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_STRATEGY_STATES, value_parser = positive_count)]
    pub max_strategy_states: usize,
}

impl Limits {
    /// Synthesis options with these limits (the engine's deadline is `--timeout` from now).
    pub fn options(&self, semantics: gr1::InitSemantics) -> gr1::symbolic::Options {
        gr1::symbolic::Options {
            semantics,
            max_nodes: self.max_nodes,
            max_strategy_states: self.max_strategy_states,
            deadline: self
                .timeout
                .and_then(pipeline::output::interrupt::instant_after),
            ..Default::default()
        }
    }

    /// Starts the `--timeout` watchdog, `grace` after the deadline: it ends the process with
    /// exit code 3 (completing a write in progress) if the work has not stopped by itself.
    pub fn watch(&self, grace: std::time::Duration) {
        let Some(t) = self.timeout else {
            return;
        };
        let at = pipeline::output::interrupt::instant_after(t).and_then(|d| d.checked_add(grace));
        if let Some(at) = at {
            pipeline::output::interrupt::deadline(
                at,
                crate::exit::LIMIT.into(),
                format!("the time limit of {t} s was reached (raise --timeout)"),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_what_cannot_be_represented() {
        for bad in ["1e300", "1e19", "inf", "NaN", "-1", "0", "x", ""] {
            assert!(positive_seconds(bad).is_err(), "{bad}");
        }
        assert_eq!(positive_seconds("2.5"), Ok(2.5));
        assert_eq!(seconds("0"), Ok(0.0));
        assert!(max_nodes("2147483648").is_err());
        assert_eq!(max_nodes("2147483647"), Ok(MAX_NODES));
        assert!(positive_count("0").is_err());
        assert!(positive_count("-3").is_err());
        assert!(megabytes("0").is_err());
    }
}
