//! What a run shows of its progress on stderr: a bar on a terminal; elsewhere (a batch job's
//! log, `nohup`, a redirect) a plain line every [`LINE_INTERVAL`] of wall time, so that a run of
//! hours says how far it is without a terminal.

use std::time::{Duration, Instant};

use hpgr_dem::Dem;
use indicatif::{ProgressBar, ProgressStyle};

/// Wall time between two progress lines when stderr is not a terminal.
pub const LINE_INTERVAL: Duration = Duration::from_secs(60);

/// The progress of one run from its start to `end_s`.
pub struct Progress {
    bar: ProgressBar,
    /// The plain lines, when progress is asked for and stderr is not a terminal.
    lines: Option<Lines>,
    steps_start: u64,
    end_s: f64,
}

/// When the last progress line was written, and the simulated time then, s.
struct Lines {
    at: Instant,
    time_s: f64,
}

impl Progress {
    /// Progress of a run of `total_steps` steps from `time_s` (s), the DEM at step `steps`, to
    /// `end_s` (s); `show`: show it at all.
    pub fn new(show: bool, time_s: f64, steps: u64, total_steps: u64, end_s: f64) -> Self {
        let bar = if show {
            ProgressBar::new(total_steps)
        } else {
            ProgressBar::hidden()
        };
        let lines = (show && bar.is_hidden()).then(|| Lines {
            at: Instant::now(),
            time_s,
        });
        if !bar.is_hidden() {
            bar.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} {bar:30} {pos}/{len} steps {per_sec} ETA {eta} {msg}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.enable_steady_tick(Duration::from_millis(500));
        }
        Self {
            bar,
            lines,
            steps_start: steps,
            end_s,
        }
    }

    /// Shows where `dem` is; `extra` follows the particle count (e.g. `, gap 6.160 mm`).
    pub fn update(&mut self, dem: &Dem, extra: &str) {
        let steps = dem.step_count() - self.steps_start;
        let now = format!(
            "t = {:.4} / {:.4} s, {} particles{extra}",
            dem.time_s(),
            self.end_s,
            dem.particles().len()
        );
        if let Some(lines) = self.lines.as_mut() {
            let wall_s = lines.at.elapsed().as_secs_f64();
            if wall_s >= LINE_INTERVAL.as_secs_f64() {
                let simulated_s = dem.time_s() - lines.time_s;
                let rest = if simulated_s > 0.0 {
                    let rest_s = (self.end_s - dem.time_s()).max(0.0) * wall_s / simulated_s;
                    format!(", the rest at this pace {}", hours_minutes(rest_s))
                } else {
                    String::new()
                };
                eprintln!(
                    "progress: {now}, {steps} steps; {:.3} ms simulated in the last {wall_s:.0} s{rest}",
                    1e3 * simulated_s
                );
                *lines = Lines {
                    at: Instant::now(),
                    time_s: dem.time_s(),
                };
            }
        }
        self.bar.set_position(steps);
        self.bar.set_message(now);
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// `s` seconds as `2 h 05 min` (or `7 min`).
fn hours_minutes(s: f64) -> String {
    let minutes = (s / 60.0).round() as u64;
    match minutes / 60 {
        0 => format!("{minutes} min"),
        h => format!("{h} h {:02} min", minutes % 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rest_reads_in_hours_and_minutes() {
        assert_eq!(hours_minutes(420.0), "7 min");
        assert_eq!(hours_minutes(2.0 * 3600.0 + 5.0 * 60.0), "2 h 05 min");
        assert_eq!(hours_minutes(29.0), "0 min");
    }
}
