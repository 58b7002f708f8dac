//! The machine's result over its steady window: the figures of docs/physics.md §7 averaged, in SI
//! (as in the summary JSON), and the table in the field's units that `hpgr run` prints and
//! `hpgr report` writes.

use serde::{Deserialize, Serialize};

/// Seconds per hour.
const S_PER_H: f64 = 3600.0;

/// Averages of the machine sensors over the steady window, SI units.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct MachineSummary {
    /// Start of the window the averages are over, s.
    pub steady_start_s: f64,
    /// End of that window, s.
    pub steady_end_s: f64,
    /// Whether the window was detected as steady (false: the run ended before the gap, the
    /// power and the throughput settled, or the scene set the window; see `steady_note`).
    pub steady_detected: bool,
    /// How the window was chosen.
    pub steady_note: String,
    /// Roll diameter D (to the stud tips), m.
    pub roll_diameter_m: f64,
    /// Roll length L simulated (the slice width in a periodic slice), m.
    pub roll_length_m: f64,
    /// The machine's roll length L, m: `roll_length_m` unless the run is a periodic slice (0 in
    /// summaries written before this field, read as `roll_length_m`).
    #[serde(default)]
    pub machine_length_m: f64,
    /// Peripheral speed U of the fixed roll, m/s.
    pub speed_m_per_s: f64,
    /// Mass rate through the "rolls" sensor (as wide as the rolls), kg/s.
    pub throughput_rolls_kg_per_s: f64,
    /// Mass rate outside the rolls' width (through the "total" sensor, 1.25 L wide, less the
    /// rolls' part), kg/s.
    pub throughput_bypass_kg_per_s: f64,
    /// Mass rate through the "total" sensor, kg/s.
    pub throughput_total_kg_per_s: f64,
    /// Power of the fixed roll (torque about its axis × spin, rolling resistance excluded), W.
    pub power_fixed_w: f64,
    /// Power of the floating roll, W.
    pub power_floating_w: f64,
    /// Both rolls, W.
    pub power_w: f64,
    /// Working gap at the drive-side end, m.
    pub gap_ds_m: f64,
    /// Working gap at the non-drive-side end, m.
    pub gap_nds_m: f64,
    /// Mean working gap, m.
    pub gap_m: f64,
    /// Mean total cylinder force, N.
    pub cylinder_force_n: f64,
    /// Specific throughput Q/(D L U) with Q the total throughput, kg/m³ (the field's
    /// t·s/(h·m³) is this × 3.6).
    pub specific_throughput_kg_per_m3: f64,
    /// Specific energy P/Q (total throughput), J/kg (kWh/t is this / 3600); NaN without
    /// throughput (`null` in JSON).
    #[serde(deserialize_with = "nan_if_null")]
    pub specific_energy_j_per_kg: f64,
    /// Centres of the axial profile bins, m (y along the roll axis).
    pub profile_bin_centres_m: Vec<f64>,
    /// Compressive force per bin from the gap to 100 mm above it, N.
    pub force_profile_n: Vec<f64>,
    /// Compressive force per bin 100–200 mm above the gap, N.
    pub force_profile_upper_n: Vec<f64>,
    /// Mass flow per bin just below the gap, kg/s.
    pub flow_profile_kg_per_s: Vec<f64>,
    /// Mass fed into the machine over the whole run, kg (this and the three masses below are
    /// NaN, `null` in JSON, in a summary made from the recording of a run that did not finish).
    #[serde(deserialize_with = "nan_if_null")]
    pub fed_kg: f64,
    /// Mass discharged (removed below the rolls) over the whole run, kg.
    #[serde(deserialize_with = "nan_if_null")]
    pub discharged_kg: f64,
    /// Mass held in the machine at the end, kg.
    #[serde(deserialize_with = "nan_if_null")]
    pub held_kg: f64,
    /// Mass the breakage events sent to the fines ledger over the whole run, kg (part of the
    /// discharge: fines leave with the flow).
    #[serde(default, deserialize_with = "nan_if_null")]
    pub fines_kg: f64,
    /// Would-be breakages over the whole run under the source's Dmin rule (`[breakage]
    /// d_min_rule = "unbreakable"`, docs/breakage.md): particles predicted to break that stayed
    /// whole and became unbreakable, recorded on `/breakage/unbreakable` for post-processing. A
    /// count, kept as a float so that it can be NaN (`null` in JSON) where it is unknown; 0
    /// without breakage, with the fines ledger, and in summaries written before this field.
    #[serde(default, deserialize_with = "nan_if_null")]
    pub unbreakable_events: f64,
    /// Their mass, kg (it stayed in the DEM, so it is part of `held_kg` or `discharged_kg`).
    #[serde(default, deserialize_with = "nan_if_null")]
    pub unbreakable_kg: f64,
    /// Sieves of the product's size distribution, mm (empty without breakage).
    #[serde(default)]
    pub product_sieves_mm: Vec<f64>,
    /// The product's cumulative % passing each sieve over the steady window (particles below the
    /// gap and the ledger's fines).
    #[serde(default)]
    pub product_passing_percent: Vec<f64>,
    /// The product's % passing 45 µm (none without breakage).
    #[serde(default)]
    pub product_passing_45um_percent: Option<f64>,
    /// The product's % passing 45 µm per profile bin (none where nothing passed).
    #[serde(default)]
    pub product_passing_45um_percent_by_bin: Vec<Option<f64>>,
}

impl MachineSummary {
    /// Sets the specific throughput Q/(D L U) and the specific energy P/Q (NaN without
    /// throughput) from the total throughput, the power and the machine.
    pub fn set_specific_figures(&mut self) {
        let q = self.throughput_total_kg_per_s;
        self.specific_throughput_kg_per_m3 =
            q / (self.roll_diameter_m * self.roll_length_m * self.speed_m_per_s);
        self.specific_energy_j_per_kg = if q > 0.0 { self.power_w / q } else { f64::NAN };
    }

    /// `fed − held − discharged − fines` relative to `fed` (0 when nothing was fed, NaN when the
    /// masses are unknown).
    pub fn mass_balance_error(&self) -> f64 {
        if self.fed_kg > 0.0 || self.fed_kg.is_nan() {
            (self.fed_kg - self.held_kg - self.discharged_kg - self.fines_kg) / self.fed_kg
        } else {
            0.0
        }
    }

    /// The factor from the simulated roll length to the machine's, L / slice width (1 at full
    /// length).
    pub fn machine_scale(&self) -> f64 {
        if self.machine_length_m > 0.0 && self.roll_length_m > 0.0 {
            self.machine_length_m / self.roll_length_m
        } else {
            1.0
        }
    }

    /// The summary table in the field's units (t/h, kW, mm, kWh/t, t·s/(h·m³)), Markdown. A
    /// periodic slice's table has a second column: its throughputs, powers and cylinder force
    /// scaled to the machine's roll length (the gap and the specific figures are the same).
    pub fn table_markdown(&self) -> String {
        let scale = self.machine_scale();
        let sliced = (scale - 1.0).abs() > 1e-9;
        let t_per_h = |kg_per_s: f64| kg_per_s * S_PER_H / 1000.0;
        // (quantity, value in the field's unit, whether it scales with the roll length, decimals)
        let rows: [(&str, f64, bool, usize); 11] = [
            (
                "throughput between the rolls (t/h)",
                t_per_h(self.throughput_rolls_kg_per_s),
                true,
                2,
            ),
            (
                "throughput bypass (t/h)",
                t_per_h(self.throughput_bypass_kg_per_s),
                true,
                2,
            ),
            (
                "throughput total (t/h)",
                t_per_h(self.throughput_total_kg_per_s),
                true,
                2,
            ),
            (
                "power, fixed roll (kW)",
                self.power_fixed_w / 1000.0,
                true,
                2,
            ),
            (
                "power, floating roll (kW)",
                self.power_floating_w / 1000.0,
                true,
                2,
            ),
            ("power, total (kW)", self.power_w / 1000.0, true, 2),
            ("working gap, mean (mm)", self.gap_m * 1000.0, false, 2),
            (
                "cylinder force (kN)",
                self.cylinder_force_n / 1000.0,
                true,
                1,
            ),
            (
                "specific throughput (t·s/(h·m³))",
                self.specific_throughput_kg_per_m3 * 3.6,
                false,
                1,
            ),
            (
                "specific energy (kWh/t)",
                self.specific_energy_j_per_kg / S_PER_H,
                false,
                3,
            ),
            (
                "product passing 45 µm, DEM and fines ledger (%)",
                self.product_passing_45um_percent.unwrap_or(f64::NAN),
                false,
                1,
            ),
        ];
        let gap_ends = format!(
            "{} / {}",
            fmt(self.gap_ds_m * 1000.0, 2),
            fmt(self.gap_nds_m * 1000.0, 2)
        );
        let balance = match self.mass_balance_error() {
            e if e.is_finite() => format!("{e:.2e}"),
            _ => "–".to_string(),
        };
        let mut out = format!(
            "steady window {:.3}–{:.3} s ({}); D = {} mm, L = {} mm, U = {} m/s\n\n",
            self.steady_start_s,
            self.steady_end_s,
            self.steady_note,
            fmt(self.roll_diameter_m * 1000.0, 1),
            fmt(self.roll_length_m * 1000.0, 1),
            fmt(self.speed_m_per_s, 3),
        );
        let machine_mm = fmt(self.machine_length_m * 1000.0, 1);
        if sliced {
            out.push_str(&format!(
                "| quantity | this slice | scaled to L = {machine_mm} mm |\n|---|---|---|\n"
            ));
        } else {
            out.push_str("| quantity | value |\n|---|---|\n");
        }
        let mut push = |name: &str, own: String, scaled: String| {
            if sliced {
                out.push_str(&format!("| {name} | {own} | {scaled} |\n"));
            } else {
                out.push_str(&format!("| {name} | {own} |\n"));
            }
        };
        for (k, (name, value, extensive, digits)) in rows.into_iter().enumerate() {
            let factor = if extensive { scale } else { 1.0 };
            push(name, fmt(value, digits), fmt(value * factor, digits));
            if k == 6 {
                push(
                    "working gap, DS / NDS (mm)",
                    gap_ends.clone(),
                    gap_ends.clone(),
                );
            }
        }
        push(
            "mass balance (fed − held − discharged − fines) / fed",
            balance.clone(),
            balance,
        );
        // Only where the source's Dmin rule recorded some: they are the DEM's whole answer on
        // breakage then (the product's fineness is the hybrid PBM's to predict from them).
        if self.unbreakable_events > 0.0 {
            push(
                "would-be breakages, whole run (count / kg)",
                format!(
                    "{} / {}",
                    fmt(self.unbreakable_events, 0),
                    fmt(self.unbreakable_kg, 3)
                ),
                format!(
                    "{} / {}",
                    fmt(self.unbreakable_events * scale, 0),
                    fmt(self.unbreakable_kg * scale, 3)
                ),
            );
            // Under the source's rule the DEM's product is the feed's sizes: say where the
            // product's fineness comes from rather than leave its 0 % to be read as the answer.
            let pbm = format!("{PBM_COMMAND} (docs/pbm.md)");
            push("product passing 45 µm, hybrid PBM (%)", pbm.clone(), pbm);
        }
        out
    }
}

/// The command that predicts a run's product fineness with the hybrid PBM (docs/pbm.md), which a
/// summary under the source's Dmin rule names in place of the DEM's (the feed's) sizes.
pub const PBM_COMMAND: &str = "`hpgr pbm SUMMARY.json --feed data/pellet-feed.csv`";

/// A number, or NaN for `null`: serde_json writes a NaN as `null`.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// `x` with `digits` decimals, or `–` when it is not a number.
fn fmt(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "–".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(roll_length_m: f64, machine_length_m: f64) -> MachineSummary {
        let mut s = MachineSummary {
            roll_diameter_m: 1.0,
            roll_length_m,
            machine_length_m,
            speed_m_per_s: 0.5,
            throughput_total_kg_per_s: 1.0,
            throughput_rolls_kg_per_s: 1.0,
            power_fixed_w: 3000.0,
            power_floating_w: 1000.0,
            power_w: 4000.0,
            gap_m: 0.0074,
            gap_ds_m: 0.0074,
            gap_nds_m: 0.0074,
            cylinder_force_n: 84_000.0,
            ..MachineSummary::default()
        };
        s.set_specific_figures();
        s
    }

    /// The row of `table` that starts with `| name |`, split into its cells.
    fn row<'a>(table: &'a str, name: &str) -> Vec<&'a str> {
        let line = table
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap_or_else(|| panic!("no row {name} in\n{table}"));
        line.trim_matches('|').split('|').map(str::trim).collect()
    }

    #[test]
    fn a_slice_table_shows_the_machine_scaled_beside_the_slice() {
        let table = summary(0.024, 0.32).table_markdown();
        assert!(table.contains("scaled to L = 320.0 mm"), "{table}");
        // 1 kg/s = 3.6 t/h; × 320/24 = 48 t/h.
        assert_eq!(
            row(&table, "throughput total (t/h)")[1..],
            ["3.60", "48.00"]
        );
        assert_eq!(row(&table, "power, total (kW)")[1..], ["4.00", "53.33"]);
        assert_eq!(row(&table, "cylinder force (kN)")[1..], ["84.0", "1120.0"]);
        // Intensive figures are the same in both columns.
        assert_eq!(row(&table, "working gap, mean (mm)")[1..], ["7.40", "7.40"]);
        let specific = row(&table, "specific energy (kWh/t)");
        assert_eq!(specific[1], specific[2]);
    }

    #[test]
    fn the_table_counts_would_be_breakages_only_where_there_are_some() {
        let name = "would-be breakages, whole run (count / kg)";
        let table = summary(0.024, 0.32).table_markdown();
        assert!(!table.contains(name), "{table}");
        let mut s = summary(0.024, 0.32);
        s.unbreakable_events = 3.0;
        s.unbreakable_kg = 0.0015;
        // A count and a mass of the run: × 320/24 in the scaled column.
        assert_eq!(
            row(&s.table_markdown(), name)[1..],
            ["3 / 0.002", "40 / 0.020"]
        );
        // And where the product's fineness comes from then.
        let with_records = s.table_markdown();
        let pbm = row(&with_records, "product passing 45 µm, hybrid PBM (%)");
        assert!(pbm[1].contains("hpgr pbm") && pbm[2] == pbm[1], "{pbm:?}");
        assert!(!table.contains("hybrid PBM"), "{table}");
    }

    #[test]
    fn a_full_length_table_has_one_column() {
        for machine_length_m in [0.32, 0.0] {
            let table = summary(0.32, machine_length_m).table_markdown();
            assert!(table.contains("| quantity | value |"), "{table}");
            assert_eq!(row(&table, "throughput total (t/h)")[1..], ["3.60"]);
        }
    }
}
