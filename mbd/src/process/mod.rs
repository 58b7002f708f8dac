//! The `process` model: an MBD unit served by the `hpgr-mbd` executable over stdin/stdout.
//!
//! - [`serve`] (in [`server`]) answers the [`protocol`]'s requests for any
//!   [`CoSimulationUnit`] over a byte stream; the `hpgr-mbd` executable
//!   (`hpgr-mbd --model NAME`) runs it for one of the in-process models over its stdin/stdout.
//! - [`ProcessUnit`] (in [`client`]) is a [`CoSimulationUnit`] that
//!   spawns such a server and forwards every call to it, so a model can live in another process
//!   (or, speaking the same protocol, another language). Contract errors come back as the same
//!   [`MbdError`] the in-process unit would return; a server that crashes, hangs or writes
//!   garbage gives [`MbdError::Process`] (with its exit status and the end of its stderr), never a
//!   hang or a panic.
//! - [`measure_exchange`] times the round trips, for the benchmark command.
//!
//! The messages are prost structs, framed with a varint length prefix; see [`protocol`] for the
//! stream layout and the exchanges.

pub mod client;
pub mod protocol;
pub mod server;

use std::path::Path;
use std::process::ExitStatus;
use std::time::Instant;

pub use client::{default_server_path, ProcessOptions, ProcessUnit};
pub use server::{serve, ServeError};

use crate::contract::{Causality, CoSimulationUnit, MbdError};

/// What went wrong with the process behind a [`ProcessUnit`] (in [`MbdError::Process`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ProcessProblem {
    /// The program could not be started.
    #[error("it could not be started: {0}")]
    Spawn(String),
    /// The process ended (it closed its output and exited).
    #[error("it exited with {}", describe_exit(.0))]
    Exited(ExitStatus),
    /// The process closed its output but did not exit within `waited_s`; it was killed.
    #[error("it closed its output but was still running {waited_s} s later; it was killed")]
    ClosedOutput {
        /// How long it was given to exit, s.
        waited_s: f64,
    },
    /// No answer within the time-out; the process was killed.
    #[error("no answer within {limit_s} s; it was killed")]
    TimedOut {
        /// The time-out, s.
        limit_s: f64,
    },
    /// The process wrote something that is not the protocol (its bytes, escaped); it was killed.
    #[error("unexpected bytes on its stdout (not the hpgr-mbd protocol): {0}; it was killed")]
    UnexpectedBytes(String),
    /// The process broke the protocol (a malformed frame, a wrong answer, another protocol
    /// version); it was killed.
    #[error("protocol error: {0}; it was killed")]
    Protocol(String),
    /// The server reported a fatal error and exited.
    #[error("it reported a fatal error: {message} (then {})", exit_text(.status))]
    Fatal {
        /// The server's message.
        message: String,
        /// Its exit status, if it exited in time (else it was killed).
        status: Option<ExitStatus>,
    },
    /// Reading from or writing to its pipes failed.
    #[error("I/O error on its pipes: {0}")]
    Io(String),
}

/// `exit status 3`, `signal: 9 (SIGKILL)`, ….
fn describe_exit(status: &ExitStatus) -> String {
    match status.code() {
        Some(code) => format!("exit status {code}"),
        None => status.to_string(),
    }
}

fn exit_text(status: &Option<ExitStatus>) -> String {
    match status {
        Some(s) => format!("it exited with {}", describe_exit(s)),
        None => "it was killed".to_string(),
    }
}

/// Round-trip times of a [`ProcessUnit`] against its server, from [`measure_exchange`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExchangeTiming {
    /// Number of timed round trips of each kind.
    pub round_trips: usize,
    /// Median of one `do_step` round trip (request, model step, answer), µs.
    pub do_step_median_us: f64,
    /// 90th percentile of one `do_step` round trip, µs.
    pub do_step_p90_us: f64,
    /// Number of outputs read by each timed `get_real`.
    pub get_real_values: usize,
    /// Median of one `get_real` round trip of `get_real_values` outputs, µs.
    pub get_real_median_us: f64,
    /// 90th percentile of one `get_real` round trip, µs.
    pub get_real_p90_us: f64,
}

/// The `p`-quantile (0 < p ≤ 1, nearest rank) of `sorted`, which is sorted and not empty.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Spawns the server `program args` (e.g. `hpgr-mbd --model analytic`), takes it to step mode
/// and times `round_trips` `do_step` round trips (steps of 1 µs, inputs at their start values) and
/// `round_trips` `get_real` round trips of up to four outputs, after a short warm-up. Returns the
/// median and 90th percentile of each, in µs.
pub fn measure_exchange(
    program: &Path,
    args: &[String],
    round_trips: usize,
) -> Result<ExchangeTiming, MbdError> {
    if round_trips == 0 {
        return Err(MbdError::InvalidValue {
            name: "round_trips".into(),
            value: 0.0,
            reason: "must be at least 1".into(),
        });
    }
    let mut unit = ProcessUnit::spawn(program, args, ProcessOptions::default())?;
    let outputs: Vec<u32> = unit
        .model_description()
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.value_reference)
        .take(4)
        .collect();
    let h_s = 1e-6;
    unit.setup(0.0, None, None)?;
    unit.enter_initialization()?;
    unit.exit_initialization()?;
    let mut t_s = 0.0;
    let mut values = vec![0.0; outputs.len()];
    let warm_up = round_trips.clamp(10, 100);
    for _ in 0..warm_up {
        unit.do_step(t_s, h_s)?;
        t_s += h_s;
        unit.get_real(&outputs, &mut values)?;
    }
    let mut step_us = Vec::with_capacity(round_trips);
    let mut get_us = Vec::with_capacity(round_trips);
    for _ in 0..round_trips {
        let start = Instant::now();
        unit.do_step(t_s, h_s)?;
        step_us.push(start.elapsed().as_secs_f64() * 1e6);
        t_s += h_s;
        let start = Instant::now();
        unit.get_real(&outputs, &mut values)?;
        get_us.push(start.elapsed().as_secs_f64() * 1e6);
    }
    unit.terminate()?;
    step_us.sort_by(f64::total_cmp);
    get_us.sort_by(f64::total_cmp);
    Ok(ExchangeTiming {
        round_trips,
        do_step_median_us: quantile(&step_us, 0.5),
        do_step_p90_us: quantile(&step_us, 0.9),
        get_real_values: outputs.len(),
        get_real_median_us: quantile(&get_us, 0.5),
        get_real_p90_us: quantile(&get_us, 0.9),
    })
}

#[cfg(test)]
mod tests {
    use super::quantile;

    #[test]
    fn nearest_rank_quantiles() {
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), 5.0);
        assert_eq!(quantile(&v, 0.9), 9.0);
        assert_eq!(quantile(&[3.0], 0.9), 3.0);
    }
}
