//! `--set KEY=VALUE`: one scene key changed on the command line, for sensitivity studies
//! without a copy of the scene file.
//!
//! An override is applied to the file's TOML before it is parsed, so the scene is checked exactly
//! as if the file said it, and the text that ran (the file with its overrides) is what a run
//! records.

use std::str::FromStr;

use toml::{Table, Value};

/// One override: the key's path in the scene (`machine.press.specific_force_n_per_mm2`,
/// `materials[0].youngs_modulus_pa`) and its new value.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneOverride {
    /// The key's path: table names separated by dots, an array element as `name[i]`.
    pub key: String,
    /// The new value: a TOML value (`2.5`, `true`, `[0, 0, -9.81]`, `"ore"`); a bare word that
    /// is not one is taken as a string (`ore`).
    pub value: Value,
}

/// One step of a key's path: a table's key, with an array index when it names an element.
struct PathStep<'a> {
    name: &'a str,
    index: Option<usize>,
}

impl FromStr for SceneOverride {
    type Err = String;

    /// Parses `KEY=VALUE`.
    fn from_str(s: &str) -> Result<Self, String> {
        let Some((key, value)) = s.split_once('=') else {
            return Err(format!("`{s}` is not KEY=VALUE"));
        };
        let key = key.trim();
        path_steps(key)?;
        let value = value.trim();
        let value = match value.parse::<Value>() {
            Ok(v) => v,
            // TOML refuses a number beyond f64's range; without this it would pass as a word.
            Err(_) if value.parse::<f64>().is_ok_and(|x| x.is_infinite()) => {
                return Err(format!(
                    "{key}: `{value}` is beyond the range of a number (about ±1.8e308)"
                ))
            }
            Err(_) if is_bare_word(value) => Value::String(value.to_string()),
            Err(e) => {
                return Err(format!(
                    "{key}: `{value}` is not a TOML value ({})",
                    e.message().trim_end()
                ))
            }
        };
        Ok(Self {
            key: key.to_string(),
            value,
        })
    }
}

impl std::fmt::Display for SceneOverride {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}", self.key, self.value)
    }
}

/// Whether `s` can stand for a string without quotes: letters, digits, `_`, `-`, `.` and `/`.
fn is_bare_word(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
}

/// Splits a key's path into its steps, checking its form.
fn path_steps(key: &str) -> Result<Vec<PathStep<'_>>, String> {
    let bad = |why: &str| format!("`{key}` is not a key path ({why}), e.g. machine.press.mass_kg");
    if key.is_empty() {
        return Err(bad("empty"));
    }
    key.split('.')
        .map(|part| {
            let (name, index) = match part.split_once('[') {
                None => (part, None),
                Some((name, rest)) => {
                    let digits = rest
                        .strip_suffix(']')
                        .ok_or_else(|| bad("no closing `]`"))?;
                    let i = digits
                        .parse::<usize>()
                        .map_err(|_| bad("an index is a whole number"))?;
                    (name, Some(i))
                }
            };
            let bare = !name.is_empty()
                && name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if !bare {
                return Err(bad("each part is a bare key"));
            }
            Ok(PathStep { name, index })
        })
        .collect()
}

/// Sets every override in `table`, in order. Missing tables on the way are made, so a key of a
/// section the file leaves out can be set; a key the scene does not know is then refused when
/// the result is parsed. Fails with the override's key and why where the path runs through a
/// value that is not a table or past the end of an array.
pub fn apply(table: &mut Table, overrides: &[SceneOverride]) -> Result<(), (String, String)> {
    for o in overrides {
        set(table, o).map_err(|why| (o.key.clone(), format!("--set: {why}")))?;
    }
    Ok(())
}

/// Sets one override in `root`; fails with why the path cannot hold it.
fn set(root: &mut Table, o: &SceneOverride) -> Result<(), String> {
    let steps = path_steps(&o.key)?;
    let (last, parents) = steps.split_last().expect("a key path has a step");
    let mut table = root;
    let mut walked = String::new();
    for step in parents {
        walked = join(&walked, step);
        if step.index.is_some() && !table.contains_key(step.name) {
            return Err(format!("there is no array `{}`", step.name));
        }
        let entry = table
            .entry(step.name)
            .or_insert_with(|| Value::Table(Table::new()));
        let is_array = entry.is_array();
        table = element(entry, step.index, &walked)?
            .as_table_mut()
            .ok_or_else(|| {
                if is_array {
                    format!("`{walked}` is an array: name an element, `{walked}[0]`")
                } else {
                    format!("`{walked}` is not a table")
                }
            })?;
    }
    match last.index {
        None => {
            table.insert(last.name.to_string(), o.value.clone());
        }
        Some(_) => {
            let entry = table
                .get_mut(last.name)
                .ok_or_else(|| format!("there is no array `{}`", join(&walked, last)))?;
            *element(entry, last.index, &join(&walked, last))? = o.value.clone();
        }
    }
    Ok(())
}

/// `value` itself, or its element `index` when the path step names one.
fn element<'v>(
    value: &'v mut Value,
    index: Option<usize>,
    path: &str,
) -> Result<&'v mut Value, String> {
    let Some(i) = index else {
        return Ok(value);
    };
    let array = value
        .as_array_mut()
        .ok_or_else(|| format!("`{path}` indexes a value that is not an array"))?;
    let n = array.len();
    array
        .get_mut(i)
        .ok_or_else(|| format!("`{path}` is past the end of an array of {n}"))
}

/// The path walked so far with one more step.
fn join(walked: &str, step: &PathStep) -> String {
    let dot = if walked.is_empty() { "" } else { "." };
    match step.index {
        None => format!("{walked}{dot}{}", step.name),
        Some(i) => format!("{walked}{dot}{}[{i}]", step.name),
    }
}
