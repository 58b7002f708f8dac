//! The files a command writes, checked before it does any work ([`check_outputs`]): each must be
//! a file that can be written (its folder exists, it is not itself a folder), none may be one of
//! the command's inputs or another of its outputs, and none may exist already unless `--force`
//! says to replace it. Two names are the same file when their canonical paths are (for a file not
//! yet there: its folder's canonical path joined with its name), so `x.mcap`, `./x.mcap` and a
//! link to it are one file.

use std::path::{Path, PathBuf};

/// A file a command reads or writes, with the flag or argument that names it.
#[derive(Clone, Copy, Debug)]
pub struct NamedFile<'a> {
    /// The flag or argument that names it, e.g. `--summary` or `SCENE`.
    pub name: &'a str,
    /// The path as given.
    pub path: &'a Path,
}

impl<'a> NamedFile<'a> {
    /// The file at `path`, named by the flag or argument `name`.
    pub fn new(name: &'a str, path: &'a Path) -> Self {
        Self { name, path }
    }
}

/// Why an output file was refused. Each variant names the flag and the file.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The path is a folder.
    #[error("{name} `{}` is a folder; it must name a file", path.display())]
    Folder {
        /// The flag.
        name: String,
        /// The path as given.
        path: PathBuf,
    },
    /// The folder the file would be in does not exist, or is not a folder.
    #[error("{name} `{}`: {}", path.display(), reason)]
    NoFolder {
        /// The flag.
        name: String,
        /// The path as given.
        path: PathBuf,
        /// What is wrong with its folder, naming it.
        reason: String,
    },
    /// Two of the command's files are one.
    #[error(
        "{name} `{}` is the same file as {other} `{}`; give each output a file of its own, \
         apart from the inputs",
        path.display(),
        other_path.display()
    )]
    Same {
        /// The output's flag.
        name: String,
        /// The output as given.
        path: PathBuf,
        /// The flag or argument of the input or output it is.
        other: String,
        /// That file as given.
        other_path: PathBuf,
    },
    /// The file exists and `--force` was not given.
    #[error("{name} `{}` exists; pass --force to replace it", path.display())]
    Exists {
        /// The flag.
        name: String,
        /// The path as given.
        path: PathBuf,
    },
}

/// Checks `outputs`, the files a command will write, against its `inputs` and each other, before
/// it does any work: see the module's documentation. With `force`, an output that exists is
/// replaced; without it, it is refused.
pub fn check_outputs(
    inputs: &[NamedFile],
    outputs: &[NamedFile],
    force: bool,
) -> Result<(), OutputError> {
    let mut seen: Vec<(NamedFile, PathBuf)> = inputs
        .iter()
        // An input that cannot be read is that input's error, later.
        .filter_map(|f| f.path.canonicalize().ok().map(|key| (*f, key)))
        .collect();
    for output in outputs {
        let key = writable_key(output)?;
        if let Some((other, _)) = seen.iter().find(|(_, k)| *k == key) {
            return Err(OutputError::Same {
                name: output.name.to_string(),
                path: output.path.to_path_buf(),
                other: other.name.to_string(),
                other_path: other.path.to_path_buf(),
            });
        }
        seen.push((*output, key));
    }
    if !force {
        if let Some(output) = outputs.iter().find(|f| f.path.exists()) {
            return Err(OutputError::Exists {
                name: output.name.to_string(),
                path: output.path.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Whether `a` and `b` name one file (as [`check_outputs`] compares them); `false` where either
/// cannot be resolved.
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (file_key(a), file_key(b)) {
        (Some(a), Some(b)) => a == b,
        _ => false,
    }
}

/// The canonical path of `path`, or for a file not yet there its folder's joined with its name.
fn file_key(path: &Path) -> Option<PathBuf> {
    if let Ok(key) = path.canonicalize() {
        return Some(key);
    }
    let name = path.file_name()?;
    Some(folder_of(path).canonicalize().ok()?.join(name))
}

/// The folder `path` is in (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The key of `output` ([`file_key`]) once it is known to be a file that can be written: not a
/// folder, in a folder that exists.
fn writable_key(output: &NamedFile) -> Result<PathBuf, OutputError> {
    let (name, path) = (output.name.to_string(), output.path.to_path_buf());
    // `x/..` and `/` name folders even when `is_dir` cannot say (a missing `x`).
    if output.path.is_dir() || output.path.file_name().is_none() {
        return Err(OutputError::Folder { name, path });
    }
    let folder = folder_of(output.path);
    let reason = match std::fs::metadata(folder) {
        Ok(m) if m.is_dir() => None,
        Ok(_) => Some(format!("`{}` is not a folder", folder.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Some(format!("its folder `{}` does not exist", folder.display()))
        }
        Err(e) => Some(format!("its folder `{}`: {e}", folder.display())),
    };
    if let Some(reason) = reason {
        return Err(OutputError::NoFolder { name, path, reason });
    }
    file_key(output.path).ok_or_else(|| OutputError::NoFolder {
        name,
        path,
        reason: format!("its folder `{}` cannot be resolved", folder.display()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder for one test.
    fn test_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("hpgr-output-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn one_file_named_twice_is_refused_however_it_is_spelled() {
        let dir = test_dir("same");
        let scene = dir.join("scene.toml");
        std::fs::write(&scene, "").unwrap();
        let out = dir.join("x.mcap");
        let dotted = dir.join(".").join("x.mcap");
        let e = check_outputs(
            &[NamedFile::new("SCENE", &scene)],
            &[
                NamedFile::new("--out", &out),
                NamedFile::new("--summary", &dotted),
            ],
            false,
        )
        .unwrap_err();
        assert!(
            matches!(&e, OutputError::Same { name, other, .. } if name == "--summary" && other == "--out"),
            "{e}"
        );
        let scene_again = dir.join("sub").join("..").join("scene.toml");
        std::fs::create_dir(dir.join("sub")).unwrap();
        let e = check_outputs(
            &[NamedFile::new("SCENE", &scene)],
            &[NamedFile::new("--summary", &scene_again)],
            true,
        )
        .unwrap_err();
        assert!(e.to_string().contains("same file as SCENE"), "{e}");
        assert!(same_file(&scene, &scene_again) && !same_file(&scene, &out));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_output_that_cannot_be_written_or_exists_is_refused() {
        let dir = test_dir("unusable");
        let file = dir.join("file");
        std::fs::write(&file, "").unwrap();
        let check = |p: &Path, force: bool| check_outputs(&[], &[NamedFile::new("--x", p)], force);
        let e = check(&dir, true).unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        let e = check(&dir.join("missing").join("s.json"), true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing") && e.contains("does not exist"), "{e}");
        let e = check(&file.join("s.json"), true).unwrap_err().to_string();
        assert!(e.contains("is not a folder"), "{e}");
        let e = check(&file, false).unwrap_err().to_string();
        assert!(
            e.contains("--x") && e.contains("exists") && e.contains("--force"),
            "{e}"
        );
        check(&file, true).unwrap();
        check(&dir.join("new.json"), false).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
