//! The files a command writes are checked before it does any work: an output that is an input
//! or another output, one that cannot be written (a folder, a missing folder, a folder that is a
//! file), and one that exists without `--force` are refused, naming the flag and the file, and
//! nothing is written.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const TWO_SPHERES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/two-spheres.toml");

/// A fresh folder for one test's files.
fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hpgr-outputs-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `hpgr ARGS…`.
fn hpgr(args: &[&OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hpgr"))
        .args(args)
        .output()
        .unwrap()
}

/// `hpgr run SCENE` (a short run of two spheres) with `args`: its stderr, and whether it
/// succeeded.
fn run(scene: &Path, args: &[&OsStr]) -> (bool, String) {
    let mut all: Vec<&OsStr> = vec!["run".as_ref(), scene.as_os_str()];
    all.extend(["--threads", "1", "--set", "simulation.duration_s=0.002"].map(OsStr::new));
    all.extend(args);
    let output = hpgr(&all);
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (output.status.success(), stderr)
}

/// `run`, which must fail before it writes anything into `dir` (whose files are `before`): its
/// error.
fn refused(scene: &Path, args: &[&OsStr], dir: &Path, before: &[(PathBuf, Vec<u8>)]) -> String {
    let (ok, stderr) = run(scene, args);
    assert!(!ok, "{args:?} was not refused");
    assert_eq!(files_in(dir), before, "{args:?} wrote files: {stderr}");
    stderr
}

/// Every file in `dir` with its bytes, by name.
fn files_in(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
    files.sort();
    files
}

#[test]
fn outputs_that_are_inputs_or_each_other_are_refused_before_the_run() {
    let dir = test_dir("same");
    let scene = dir.join("scene.toml");
    std::fs::copy(TWO_SPHERES, &scene).unwrap();
    let before = files_in(&dir);
    let x = dir.join("x.mcap");
    // The same file spelled another way is the same file.
    let x_again = dir.join(".").join("x.mcap");
    for flag in ["--summary", "--final-particles", "--checkpoint"] {
        let args = [
            "--out".as_ref(),
            x.as_os_str(),
            flag.as_ref(),
            x_again.as_os_str(),
        ];
        let e = refused(&scene, &args, &dir, &before);
        assert!(
            e.contains(flag) && e.contains("x.mcap") && e.contains("same file as --out"),
            "{e}"
        );
    }
    for flag in ["--out", "--summary", "--final-particles", "--checkpoint"] {
        let e = refused(
            &scene,
            &[flag.as_ref(), scene.as_os_str(), "--force".as_ref()],
            &dir,
            &before,
        );
        assert!(
            e.contains(flag) && e.contains("same file as the scene"),
            "{e}"
        );
    }

    // A file the scene reads is an input too.
    let bed = dir.join("bed.csv");
    std::fs::write(&bed, "x_m,y_m,z_m,radius_m\n0,0.5,0,0.001\n").unwrap();
    let with_bed = dir.join("with-bed.toml");
    let text = std::fs::read_to_string(&scene).unwrap()
        + "\n[[particle_files]]\nfile = \"bed.csv\"\nmaterial = \"glass\"\n";
    std::fs::write(&with_bed, text).unwrap();
    let before_bed = files_in(&dir);
    let args = [
        "--final-particles".as_ref(),
        bed.as_os_str(),
        "--force".as_ref(),
    ];
    let e = refused(&with_bed, &args, &dir, &before_bed);
    assert!(e.contains("same file as particle_files[0].file"), "{e}");
    std::fs::remove_file(&with_bed).unwrap();
    std::fs::remove_file(&bed).unwrap();

    // A checkpoint to resume from, and a recording for `hpgr summary`.
    let checkpoint = dir.join("c.ckpt");
    let recording = dir.join("r.mcap");
    let (ok, e) = run(
        &scene,
        &[
            "--checkpoint".as_ref(),
            checkpoint.as_os_str(),
            "--out".as_ref(),
            recording.as_os_str(),
        ],
    );
    assert!(ok, "{e}");
    let before = files_in(&dir);
    let e = refused(
        &scene,
        &[
            "--resume".as_ref(),
            checkpoint.as_os_str(),
            "--summary".as_ref(),
            checkpoint.as_os_str(),
            "--force".as_ref(),
        ],
        &dir,
        &before,
    );
    assert!(
        e.contains("--summary") && e.contains("same file as --resume"),
        "{e}"
    );
    let summary = hpgr(&[
        "summary".as_ref(),
        recording.as_os_str(),
        "--from-s".as_ref(),
        "0".as_ref(),
        "--summary".as_ref(),
        recording.as_os_str(),
        "--force".as_ref(),
    ]);
    let e = String::from_utf8_lossy(&summary.stderr);
    assert!(!summary.status.success());
    assert!(e.contains("same file as the recording"), "{e}");
    assert_eq!(files_in(&dir), before);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn outputs_that_exist_are_replaced_only_with_force() {
    let dir = test_dir("force");
    let (out, summary) = (dir.join("x.mcap"), dir.join("x.json"));
    let args = [
        "--out".as_ref(),
        out.as_os_str(),
        "--summary".as_ref(),
        summary.as_os_str(),
    ];
    let (ok, e) = run(TWO_SPHERES.as_ref(), &args);
    assert!(ok, "{e}");
    let before = files_in(&dir);
    let e = refused(TWO_SPHERES.as_ref(), &args, &dir, &before);
    assert!(
        e.contains("--out") && e.contains("x.mcap") && e.contains("exists; pass --force"),
        "{e}"
    );
    std::fs::remove_file(&out).unwrap();
    let before = files_in(&dir);
    let e = refused(TWO_SPHERES.as_ref(), &args, &dir, &before);
    assert!(e.contains("--summary") && e.contains("x.json"), "{e}");
    let mut forced = args.to_vec();
    forced.push("--force".as_ref());
    let (ok, e) = run(TWO_SPHERES.as_ref(), &forced);
    assert!(ok, "{e}");
    assert!(out.is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn outputs_that_cannot_be_written_are_refused_before_the_run() {
    let dir = test_dir("unusable");
    let file = dir.join("file");
    std::fs::write(&file, "").unwrap();
    let before = files_in(&dir);
    let out = dir.join("x.mcap");
    for flag in ["--summary", "--final-particles", "--checkpoint"] {
        let unusable = [
            (dir.clone(), "is a folder"),
            (dir.join("missing").join("s"), "does not exist"),
            (file.join("s"), "is not a folder"),
        ];
        for (path, why) in unusable {
            let args = [
                "--out".as_ref(),
                out.as_os_str(),
                flag.as_ref(),
                path.as_os_str(),
            ];
            let e = refused(TWO_SPHERES.as_ref(), &args, &dir, &before);
            assert!(e.contains(flag) && e.contains(why), "{flag} {path:?}: {e}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
