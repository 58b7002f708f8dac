//! The report `hpgr compare` prints: what was compared, one line per channel (its worst field
//! and the first time a value leaves its band), the channels and fields not comparable, and a
//! summary line.

use std::fmt;

use super::tolerance::{Band, Mode};
use super::{ChannelReport, Comparison, FieldReport, NotComparable, Point, Side};

/// A time in ns as seconds with all nine decimals.
fn seconds(time_ns: u64) -> String {
    format!("{} s", crate::record::info::seconds(time_ns))
}

/// A band as the report writes it: `exact`, or `±allowed (abs A + rel R·|reference|)`.
fn band_text(band: Band, allowed: f64) -> String {
    if band.is_exact() {
        "exact band".into()
    } else {
        format!(
            "band ±{allowed:.3e} (abs {:e} + rel {:e}·|reference|)",
            band.abs_tol, band.rel_tol
        )
    }
}

/// Where a point is: at a message time, or in the block that starts there.
fn place(mode: Mode, point: &Point) -> String {
    match mode {
        Mode::Pointwise => format!("at {}", seconds(point.time_ns)),
        Mode::BlockMean { block_s } => format!(
            "in the {block_s} s block from {} (block means)",
            seconds(point.time_ns)
        ),
    }
}

/// A value, or what its absence means.
fn value(v: f64, whose: &str) -> String {
    if v.is_nan() {
        format!("no {whose} messages")
    } else {
        format!("{whose} {v:e}")
    }
}

/// `field` at its worst `point`: where, both values, the difference and its band.
fn worst_text(field: &FieldReport, point: &Point) -> String {
    let ratio = if point.ratio.is_finite() {
        format!("{:.3} of its", point.ratio)
    } else {
        "out of its".into()
    };
    format!(
        "worst {} {}: {}, {}, run − reference {:.3e}, {ratio} {}",
        field.field,
        place(field.mode, point),
        value(point.run, "run"),
        value(point.reference, "reference"),
        point.difference,
        band_text(field.band, point.allowed)
    )
}

/// The channel's line.
fn channel_line(channel: &ChannelReport) -> String {
    let n = channel.fields.len();
    let failed: Vec<&FieldReport> = channel.fields.iter().filter(|f| !f.passed).collect();
    let verdict = if failed.is_empty() { "PASS" } else { "FAIL" };
    let mut line = match failed.len() {
        0 => format!("{verdict} {}: {n} fields in band", channel.topic),
        k => format!("{verdict} {}: {k} of {n} fields fail", channel.topic),
    };
    let worst = channel
        .fields
        .iter()
        .filter_map(|f| f.worst.as_ref().map(|w| (f, w)))
        .reduce(|a, b| if b.1.is_worse_than(a.1) { b } else { a });
    match worst {
        Some((_, w)) if w.ratio == 0.0 => line += ", identical",
        Some((f, w)) => line += &format!("; {}", worst_text(f, w)),
        None if channel.fields.iter().all(|f| f.refused.is_none()) => {
            line += ", no messages in the window"
        }
        None => {}
    }
    let first = channel
        .fields
        .iter()
        .filter_map(|f| f.first_out_of_band.as_ref().map(|p| (f, p)))
        .min_by_key(|(_, p)| p.time_ns);
    if let Some((f, p)) = first {
        line += &format!("; first out of band {} ({})", place(f.mode, p), f.field);
    }
    let refused = channel
        .fields
        .iter()
        .filter(|f| f.refused.is_some())
        .count();
    if let (Some(why), true) = (&channel.time_mismatch, refused > 0) {
        line += &format!(
            "; {why}: {refused} fields not compared pointwise (compare by block means, --blocks)"
        );
    }
    line
}

/// A channel or field not comparable.
fn not_comparable_text(item: &NotComparable) -> String {
    let side = match item.only_in {
        Side::Run => "only in the run",
        Side::Reference => "only in the reference",
    };
    match &item.field {
        Some(field) => format!("{}.{field} ({side})", item.topic),
        None => format!("{} ({side})", item.topic),
    }
}

impl Comparison {
    /// The line saying which tolerances were used.
    fn tolerances_line(&self) -> String {
        let mut parts = Vec::new();
        if let Some(file) = &self.tolerance_file {
            let how = if self.tolerance_file_beside_reference {
                "found beside the reference"
            } else {
                "--tolerances"
            };
            parts.push(format!("{file} ({how})"));
        }
        parts.extend(self.tol.iter().map(|t| format!("--tol {t}")));
        if let Some(s) = self.blocks_s {
            parts.push(format!("--blocks {s} s"));
        }
        if parts.is_empty() {
            "tolerances: none given, every field exact (bit for bit)".into()
        } else {
            format!(
                "tolerances: {}; a field no rule names is exact",
                parts.join(", ")
            )
        }
    }

    /// The window's line.
    fn window_line(&self) -> String {
        let to = self
            .report
            .to_s
            .map_or("the end".into(), |_| seconds(self.report.window.to_ns));
        format!("window: {} to {to}", seconds(self.report.window.from_ns))
    }
}

impl fmt::Display for Comparison {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let report = &self.report;
        writeln!(f, "run       {}", self.run)?;
        writeln!(f, "reference {}", self.reference)?;
        writeln!(f, "{}", self.tolerances_line())?;
        writeln!(f, "{}", self.window_line())?;
        for channel in &report.channels {
            writeln!(f, "{}", channel_line(channel))?;
        }
        if !report.not_comparable.is_empty() {
            let items: Vec<String> = report
                .not_comparable
                .iter()
                .map(not_comparable_text)
                .collect();
            let effect = if report.require_all {
                "they fail (--require-all)"
            } else {
                "not compared, they do not fail without --require-all"
            };
            writeln!(f, "NOT COMPARABLE ({effect}): {}", items.join(", "))?;
        }
        let s = &report.summary;
        write!(
            f,
            "{}: {} channels compared, {} fields compared, {} failed, {} not comparable",
            if report.passed { "PASS" } else { "FAIL" },
            s.channels_compared,
            s.fields_compared,
            s.fields_failed,
            s.not_comparable
        )
    }
}
