//! The tolerances of `hpgr compare`: for each channel and field, the band a value passes in and
//! how it is compared (pointwise, or by means over time blocks), given on the command line
//! ([`parse_tol`], `--tol PATTERN=KEY:VALUE,…`) or in a TOML file ([`read_tolerance_file`]).
//!
//! A rule is for every field (`*`), a channel's fields (`/mbd/outputs` or `/mbd/outputs.*`) or
//! one field (`/mbd/outputs.gap_ds_m`); its keys are `abs` (in the field's units), `rel` (a
//! fraction of |reference|), `mode` (`pointwise` or `block_mean`) and `block_s` (the blocks'
//! length, s). A field takes the most specific rule that names it; between rules as specific,
//! the command line's over the file's, and a later `--tol` over an earlier one. A field that no
//! rule names is compared exactly.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::record::compare::same_value;

/// The band a value passes in: |run − reference| ≤ `abs_tol` + `rel_tol`·|reference|. A band of
/// zero width (both 0) is exact: the values must be equal bit for bit, as
/// [`first_difference`](crate::record::first_difference) compares them (`-0.0 ≠ 0.0`, a NaN
/// equals the same NaN).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Band {
    /// The absolute tolerance, in the field's units (≥ 0).
    pub abs_tol: f64,
    /// The relative tolerance, a fraction of |reference| (≥ 0).
    pub rel_tol: f64,
}

impl Band {
    /// The exact band: bit for bit.
    pub const EXACT: Band = Band {
        abs_tol: 0.0,
        rel_tol: 0.0,
    };

    /// Whether the band is exact (both tolerances 0).
    pub fn is_exact(&self) -> bool {
        self.abs_tol == 0.0 && self.rel_tol == 0.0
    }

    /// The largest |run − reference| allowed around `reference`, in the field's units.
    pub fn allowed(&self, reference: f64) -> f64 {
        self.abs_tol + self.rel_tol * reference.abs()
    }

    /// Whether `run` passes against `reference`.
    pub fn passes(&self, reference: f64, run: f64) -> bool {
        same_value(reference, run)
            || (!self.is_exact() && (run - reference).abs() <= self.allowed(reference))
    }

    /// |run − reference| over the allowed difference (0 when the values are the same, ≤ 1 when
    /// `run` passes; infinite out of a band of zero width, or when a value is NaN).
    pub fn ratio(&self, reference: f64, run: f64) -> f64 {
        if same_value(reference, run) {
            return 0.0;
        }
        let difference = (run - reference).abs();
        let allowed = self.allowed(reference);
        if self.is_exact() || difference.is_nan() {
            f64::INFINITY
        } else if allowed > 0.0 {
            difference / allowed
        } else if difference == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }
}

/// How a field is compared.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "mode", rename_all = "snake_case")]
pub enum Mode {
    /// Value by value, at the same message times.
    Pointwise,
    /// The means over blocks of `block_s` seconds from the window's start.
    BlockMean {
        /// The blocks' length, s.
        block_s: f64,
    },
}

/// Which fields a rule is for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Pattern {
    /// Every field (`*`).
    All,
    /// Every field of a channel (`/mbd/outputs` or `/mbd/outputs.*`).
    Channel(String),
    /// One field (`/mbd/outputs.gap_ds_m`).
    Field {
        /// The channel's topic.
        topic: String,
        /// The field's name.
        field: String,
    },
}

impl Pattern {
    /// Parses `*`, `TOPIC`, `TOPIC.*` or `TOPIC.FIELD` (the field follows the last `.` after the
    /// topic's last `/`); the error says what a pattern is.
    pub fn parse(text: &str) -> Result<Pattern, String> {
        if text == "*" {
            return Ok(Pattern::All);
        }
        let what = "a pattern is `*`, a topic (`/mbd/outputs`, `/mbd/outputs.*`) or a topic and \
                    a field (`/mbd/outputs.gap_ds_m`)";
        if !text.starts_with('/') {
            return Err(format!("`{text}` is not a pattern: {what}"));
        }
        let last_slash = text.rfind('/').unwrap_or(0);
        let (topic, field) = match text.rfind('.').filter(|&dot| dot > last_slash) {
            Some(dot) => (&text[..dot], Some(&text[dot + 1..])),
            None => (text, None),
        };
        if topic.contains('*')
            || field.is_some_and(|f| f.is_empty() || (f != "*" && f.contains('*')))
        {
            return Err(format!("`{text}` is not a pattern: {what}"));
        }
        Ok(match field {
            None | Some("*") => Pattern::Channel(topic.to_string()),
            Some(field) => Pattern::Field {
                topic: topic.to_string(),
                field: field.to_string(),
            },
        })
    }

    /// Whether the rule is for field `field` of channel `topic`.
    fn matches(&self, topic: &str, field: &str) -> bool {
        match self {
            Pattern::All => true,
            Pattern::Channel(t) => t == topic,
            Pattern::Field { topic: t, field: f } => t == topic && f == field,
        }
    }

    /// How specific the pattern is: 0 for every field, 1 for a channel, 2 for a field.
    fn specificity(&self) -> u8 {
        match self {
            Pattern::All => 0,
            Pattern::Channel(_) => 1,
            Pattern::Field { .. } => 2,
        }
    }
}

/// The mode a rule asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RuleMode {
    /// No `mode` nor `block_s`: the default (`--blocks`, else pointwise).
    Default,
    /// `mode = "pointwise"`.
    Pointwise,
    /// `mode = "block_mean"` and/or `block_s`; without `block_s` the blocks of `--blocks`.
    BlockMean(Option<f64>),
}

/// One rule: a pattern, its band and its mode, and where it was given (for errors).
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    /// The fields it is for.
    pub pattern: Pattern,
    /// Its band.
    pub band: Band,
    mode: RuleMode,
    /// Where it was given: the tolerance file or the `--tol` argument.
    pub origin: String,
}

/// A bad tolerance: each names the file or the `--tol` argument, and the key and value.
#[derive(Debug, thiserror::Error)]
pub enum ToleranceError {
    /// The tolerance file cannot be read, or is not TOML.
    #[error("tolerance file `{}`: {reason}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// Why, with the line where there is one.
        reason: String,
    },
    /// A key has a wrong value, or is unknown.
    #[error("{origin}: {key} = {value}: {reason}")]
    Setting {
        /// The tolerance file or the `--tol` argument.
        origin: String,
        /// The key, as written there.
        key: String,
        /// Its value, as written there.
        value: String,
        /// What is wrong.
        reason: String,
    },
    /// A `--tol` argument that is not `PATTERN=KEY:VALUE,…`, or a pattern that is not one.
    #[error("{origin}: {reason}")]
    Malformed {
        /// The tolerance file or the `--tol` argument.
        origin: String,
        /// What is wrong.
        reason: String,
    },
}

/// A value given for a key: a number or a word.
#[derive(Debug, Clone, Copy)]
enum Setting<'a> {
    Number(f64),
    Text(&'a str),
}

/// The keys a rule takes.
const KEYS: &str = "abs, rel, mode, block_s";

/// Builds a rule for `pattern` from its `settings` (key, value, the value as written), given at
/// `origin`; `key_name` writes a key as the origin spells it in an error.
fn rule_from_settings<'a>(
    pattern: Pattern,
    settings: impl IntoIterator<Item = (&'a str, Setting<'a>, String)>,
    origin: &str,
    key_name: impl Fn(&str) -> String,
) -> Result<Rule, ToleranceError> {
    let mut rule = Rule {
        pattern,
        band: Band::EXACT,
        mode: RuleMode::Default,
        origin: origin.to_string(),
    };
    let mut block_s = None;
    for (key, setting, written) in settings {
        let error = |reason: &str| ToleranceError::Setting {
            origin: origin.to_string(),
            key: key_name(key),
            value: written.clone(),
            reason: reason.to_string(),
        };
        match (key, setting) {
            ("abs", Setting::Number(v)) if v.is_finite() && v >= 0.0 => rule.band.abs_tol = v,
            ("abs", _) => return Err(error("abs must be a number ≥ 0, in the field's units")),
            ("rel", Setting::Number(v)) if v.is_finite() && v >= 0.0 => rule.band.rel_tol = v,
            ("rel", _) => return Err(error("rel must be a number ≥ 0, a fraction of |reference|")),
            ("mode", Setting::Text("pointwise")) => rule.mode = RuleMode::Pointwise,
            ("mode", Setting::Text("block_mean")) => rule.mode = RuleMode::BlockMean(None),
            ("mode", _) => return Err(error("mode must be pointwise or block_mean")),
            ("block_s", Setting::Number(v)) if v.is_finite() && v > 0.0 => block_s = Some(v),
            ("block_s", _) => return Err(error("block_s must be a time > 0, s")),
            _ => return Err(error(&format!("unknown key; the keys are {KEYS}"))),
        }
    }
    if let Some(s) = block_s {
        if rule.mode == RuleMode::Pointwise {
            return Err(ToleranceError::Setting {
                origin: origin.to_string(),
                key: key_name("block_s"),
                value: s.to_string(),
                reason: "block_s is for mode block_mean, and mode is pointwise".into(),
            });
        }
        rule.mode = RuleMode::BlockMean(Some(s));
    }
    Ok(rule)
}

/// Parses one `--tol` argument, `PATTERN=KEY:VALUE,…` (e.g.
/// `/mbd/outputs.gap_ds_m=abs:1e-6,rel:1e-3`; keys not given are 0, or pointwise).
pub fn parse_tol(text: &str) -> Result<Rule, ToleranceError> {
    let origin = format!("--tol `{text}`");
    let malformed = |reason: String| ToleranceError::Malformed {
        origin: origin.clone(),
        reason,
    };
    let Some((pattern, settings)) = text.split_once('=') else {
        return Err(malformed(
            "a tolerance is PATTERN=KEY:VALUE,… (e.g. `/mbd/outputs.gap_ds_m=abs:1e-6,rel:1e-3`)"
                .into(),
        ));
    };
    let pattern = Pattern::parse(pattern).map_err(malformed)?;
    let mut parsed = Vec::new();
    for item in settings.split(',') {
        let Some((key, value)) = item.split_once(':') else {
            return Err(malformed(format!(
                "`{item}` is not KEY:VALUE (the keys are {KEYS})"
            )));
        };
        let setting = value
            .trim()
            .parse::<f64>()
            .map_or(Setting::Text(value.trim()), Setting::Number);
        parsed.push((key.trim(), setting, value.to_string()));
    }
    rule_from_settings(pattern, parsed, &origin, str::to_string)
}

/// Reads the rules of the tolerance file at `path`: one table `[tolerances]` whose keys are
/// patterns and whose values are tables of a rule's keys, e.g.
/// `"/mbd/outputs.gap_ds_m" = { abs = 1e-6, rel = 1e-3 }`.
pub fn read_tolerance_file(path: &Path) -> Result<Vec<Rule>, ToleranceError> {
    let file_error = |reason: String| ToleranceError::File {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| file_error(e.to_string()))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| {
        let line = e
            .span()
            .map(|s| format!("line {}: ", text[..s.start].lines().count().max(1)));
        file_error(format!("{}{}", line.unwrap_or_default(), e.message()))
    })?;
    let origin = format!("tolerance file `{}`", path.display());
    let mut rules: Vec<Rule> = Vec::new();
    for (key, value) in &table {
        for (pattern_text, settings) in rules_table(key, value, &origin)? {
            let rule = rule_of_entry(pattern_text, settings, &origin)?;
            if rules.iter().any(|r| r.pattern == rule.pattern) {
                return Err(ToleranceError::Malformed {
                    origin,
                    reason: format!(
                        "tolerances.\"{pattern_text}\" names the same fields as another key"
                    ),
                });
            }
            rules.push(rule);
        }
    }
    Ok(rules)
}

/// The file's top-level `key` with its `value`: it must be the table `[tolerances]`.
fn rules_table<'t>(
    key: &str,
    value: &'t toml::Value,
    origin: &str,
) -> Result<&'t toml::Table, ToleranceError> {
    let reason = match (key, value) {
        ("tolerances", toml::Value::Table(rules)) => return Ok(rules),
        ("tolerances", _) => "must be a table of rules, [tolerances]",
        _ => "unknown key; the file has one table, [tolerances]",
    };
    Err(ToleranceError::Setting {
        origin: origin.to_string(),
        key: key.to_string(),
        value: value.to_string(),
        reason: reason.into(),
    })
}

/// The rule of the file's entry `tolerances."PATTERN" = { … }`.
fn rule_of_entry(
    pattern_text: &str,
    settings: &toml::Value,
    origin: &str,
) -> Result<Rule, ToleranceError> {
    let key_name = |key: &str| format!("tolerances.\"{pattern_text}\".{key}");
    let pattern = Pattern::parse(pattern_text).map_err(|reason| ToleranceError::Malformed {
        origin: origin.to_string(),
        reason: format!("tolerances.\"{pattern_text}\": {reason}"),
    })?;
    let toml::Value::Table(settings) = settings else {
        return Err(ToleranceError::Setting {
            origin: origin.to_string(),
            key: format!("tolerances.\"{pattern_text}\""),
            value: settings.to_string(),
            reason: format!("must be a table of the keys {KEYS}"),
        });
    };
    let parsed = settings.iter().map(|(key, value)| {
        let setting = match value {
            toml::Value::Float(v) => Setting::Number(*v),
            toml::Value::Integer(v) => Setting::Number(*v as f64),
            toml::Value::String(s) => Setting::Text(s),
            _ => Setting::Text(""),
        };
        (key.as_str(), setting, value.to_string())
    });
    rule_from_settings(pattern, parsed, origin, key_name)
}

/// Where `hpgr compare` looks for the tolerances of `reference` when `--tolerances` is not
/// given: `NAME.tolerances.toml` beside `NAME.mcap`.
pub fn tolerance_file_beside(reference: &Path) -> PathBuf {
    let stem = reference
        .file_stem()
        .map_or("reference".into(), |s| s.to_string_lossy().into_owned());
    reference.with_file_name(format!("{stem}.tolerances.toml"))
}

/// Every field's band and mode: the rules of a file and of the command line, and the default
/// block length (`--blocks`, s).
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerances {
    /// The rules, the file's first, then the command line's in order.
    rules: Vec<Rule>,
    /// `--blocks`: the block length of the fields whose rule sets no mode, s.
    blocks_s: Option<f64>,
}

impl Tolerances {
    /// Every field exact, pointwise.
    pub fn exact() -> Tolerances {
        Tolerances {
            rules: Vec::new(),
            blocks_s: None,
        }
    }

    /// The rules `file_rules` then `cli_rules`, with `--blocks` `blocks_s` (s); refused when
    /// `blocks_s` is not a time > 0, or a rule asks for block means without a length and there
    /// is no `--blocks`.
    pub fn new(
        file_rules: Vec<Rule>,
        cli_rules: Vec<Rule>,
        blocks_s: Option<f64>,
    ) -> Result<Tolerances, ToleranceError> {
        if let Some(s) = blocks_s.filter(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(ToleranceError::Setting {
                origin: "the command line".into(),
                key: "--blocks".into(),
                value: s.to_string(),
                reason: "the blocks' length must be a time > 0, s".into(),
            });
        }
        let rules: Vec<Rule> = file_rules.into_iter().chain(cli_rules).collect();
        if blocks_s.is_none() {
            if let Some(r) = rules.iter().find(|r| r.mode == RuleMode::BlockMean(None)) {
                return Err(ToleranceError::Setting {
                    origin: r.origin.clone(),
                    key: "mode".into(),
                    value: "block_mean".into(),
                    reason: "block means need their length: block_s, or --blocks".into(),
                });
            }
        }
        Ok(Tolerances { rules, blocks_s })
    }

    /// The band and mode of field `field` of channel `topic`.
    pub fn for_field(&self, topic: &str, field: &str) -> (Band, Mode) {
        let default_mode = self
            .blocks_s
            .map_or(Mode::Pointwise, |block_s| Mode::BlockMean { block_s });
        // The most specific; of those, the last given.
        let rule = self
            .rules
            .iter()
            .filter(|r| r.pattern.matches(topic, field))
            .max_by_key(|r| r.pattern.specificity());
        let Some(rule) = rule else {
            return (Band::EXACT, default_mode);
        };
        let mode = match rule.mode {
            RuleMode::Default => default_mode,
            RuleMode::Pointwise => Mode::Pointwise,
            RuleMode::BlockMean(s) => Mode::BlockMean {
                block_s: s.or(self.blocks_s).expect("checked in Tolerances::new"),
            },
        };
        (rule.band, mode)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands() {
        let exact = Band::EXACT;
        assert!(exact.passes(1.0, 1.0) && exact.passes(f64::NAN, f64::NAN));
        assert!(!exact.passes(0.0, -0.0) && !exact.passes(1.0, 1.0 + f64::EPSILON));
        assert_eq!(exact.ratio(1.0, 2.0), f64::INFINITY);
        let band = Band {
            abs_tol: 1e-6,
            rel_tol: 1e-3,
        };
        assert_eq!(band.allowed(-2.0), 1e-6 + 2e-3);
        assert!(band.passes(-2.0, -2.002) && !band.passes(-2.0, -2.0021));
        assert!(band.passes(0.0, -0.0) && !band.passes(1.0, f64::NAN));
        assert!((band.ratio(-2.0, -2.001) - 1e-3 / 2.001e-3).abs() < 1e-12);
        assert_eq!(band.ratio(1.0, f64::NAN), f64::INFINITY);
    }

    #[test]
    fn patterns() {
        assert_eq!(Pattern::parse("*"), Ok(Pattern::All));
        let channel = Pattern::Channel("/mbd/outputs".into());
        assert_eq!(Pattern::parse("/mbd/outputs").as_ref(), Ok(&channel));
        assert_eq!(Pattern::parse("/mbd/outputs.*").as_ref(), Ok(&channel));
        assert_eq!(
            Pattern::parse("/mbd/outputs.gap_ds_m"),
            Ok(Pattern::Field {
                topic: "/mbd/outputs".into(),
                field: "gap_ds_m".into()
            })
        );
        for bad in [
            "gap_ds_m",
            "/mbd/*",
            "/mbd/outputs.",
            "/mbd/outputs.gap*",
            "",
        ] {
            assert!(Pattern::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_most_specific_rule_wins_then_the_last() {
        let file = vec![
            parse_tol("*=rel:0.1").unwrap(),
            parse_tol("/a=abs:2").unwrap(),
            parse_tol("/a.x=abs:3,block_s:0.5").unwrap(),
        ];
        let cli = vec![parse_tol("/a=abs:4").unwrap()];
        let tolerances = Tolerances::new(file, cli, Some(0.05)).unwrap();
        let band = |abs_tol, rel_tol| Band { abs_tol, rel_tol };
        let blocks = |block_s| Mode::BlockMean { block_s };
        assert_eq!(
            tolerances.for_field("/a", "x"),
            (band(3.0, 0.0), blocks(0.5))
        );
        assert_eq!(
            tolerances.for_field("/a", "y"),
            (band(4.0, 0.0), blocks(0.05))
        );
        assert_eq!(
            tolerances.for_field("/b", "y"),
            (band(0.0, 0.1), blocks(0.05))
        );
        let exact = Tolerances::exact();
        assert_eq!(exact.for_field("/b", "y"), (Band::EXACT, Mode::Pointwise));
    }

    fn error_of(text: &str) -> String {
        parse_tol(text).unwrap_err().to_string()
    }

    #[test]
    fn bad_tol_arguments_name_the_key_and_value() {
        let e = error_of("/a.x=abs:-1e-6");
        assert!(e.contains("--tol `/a.x=abs:-1e-6`: abs = -1e-6: abs must be a number ≥ 0"));
        assert!(error_of("/a.x=abs:1e-6,rell:1").contains("rell = 1: unknown key"));
        assert!(error_of("/a.x").contains("a tolerance is PATTERN=KEY:VALUE"));
        assert!(error_of("/a.x=abs").contains("`abs` is not KEY:VALUE"));
        assert!(error_of("a.x=abs:1").contains("`a.x` is not a pattern"));
        assert!(error_of("*=mode:blocks").contains("mode = blocks: mode must be"));
        assert!(error_of("*=block_s:0").contains("block_s = 0: block_s must be a time > 0"));
        assert!(error_of("*=rel:nan").contains("rel = nan"));
        let e = error_of("*=mode:pointwise,block_s:1");
        assert!(e.contains("block_s is for mode block_mean"), "{e}");
        let lengthless = vec![parse_tol("*=mode:block_mean").unwrap()];
        let e = Tolerances::new(lengthless, vec![], None).unwrap_err();
        assert!(
            e.to_string().contains("block means need their length"),
            "{e}"
        );
        let e = Tolerances::new(vec![], vec![], Some(-1.0)).unwrap_err();
        assert!(e.to_string().contains("--blocks = -1"), "{e}");
    }

    fn file_with(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("hpgr-tolerance-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn tolerance_files() {
        let path = file_with(
            "good.toml",
            "[tolerances]\n\"*\" = { rel = 0 }\n\"/dem\" = { mode = \"block_mean\", block_s = \
             0.05, rel = 0.02 }\n\"/mbd/outputs.gap_ds_m\" = { abs = 1e-6, rel = 1e-3 }\n",
        );
        let rules = read_tolerance_file(&path).unwrap();
        let tolerances = Tolerances::new(rules, vec![], None).unwrap();
        let (band, mode) = tolerances.for_field("/dem", "kinetic_energy_j");
        assert_eq!(band.rel_tol, 0.02);
        assert_eq!(mode, Mode::BlockMean { block_s: 0.05 });
        assert_eq!(
            tolerances.for_field("/mbd/outputs", "gap_ds_m").0.abs_tol,
            1e-6
        );
        let bad = [
            (
                "[tolerances]\n\"/a\" = { abs = -1 }\n",
                "tolerances.\"/a\".abs = -1",
            ),
            (
                "[tolerances]\n\"/a\" = { absolute = 1 }\n",
                "absolute = 1: unknown key",
            ),
            ("[tolerance]\n\"/a\" = { abs = 1 }\n", "tolerance = "),
            (
                "[tolerances]\n\"/a\" = 1\n",
                "tolerances.\"/a\" = 1: must be a table",
            ),
            ("[tolerances]\n\"/a\" = { abs = \"x\" }\n", "abs = \"x\""),
            (
                "[tolerances]\n\"/a\" = {}\n\"/a.*\" = {}\n",
                "the same fields",
            ),
            ("[tolerances]\n\"/a\" = { abs = 1 \n", "line 2: "),
        ];
        for (i, (text, expected)) in bad.iter().enumerate() {
            let path = file_with(&format!("bad-{i}.toml"), text);
            let e = read_tolerance_file(&path).unwrap_err().to_string();
            assert!(e.contains(&format!("bad-{i}.toml")), "{e}");
            assert!(e.contains(expected), "{text}: {e}");
        }
        let missing = read_tolerance_file(Path::new("no-such.toml")).unwrap_err();
        assert!(missing
            .to_string()
            .contains("tolerance file `no-such.toml`"));
        let beside = tolerance_file_beside(Path::new("recordings/press-bed/press-bed.mcap"));
        assert_eq!(
            beside,
            Path::new("recordings/press-bed/press-bed.tolerances.toml")
        );
    }
}
