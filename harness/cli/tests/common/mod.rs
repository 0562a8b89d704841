//! Helpers shared by the `hil` end-to-end tests (each test file is its own
//! crate and takes this module with `mod common;`).

#![allow(dead_code)]

use std::io::BufRead;
use std::process::{Child, Command, Stdio};

/// Starts `hil sim <args>` (the args include `--pty`) and reads the
/// pseudo-terminal path it prints first: the virtual board and where to
/// reach it.
pub fn sim_pty(args: &[&str]) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_hil"))
        .arg("sim")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("hil sim");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().expect("piped stdout")).read_line(&mut line).expect("hil sim's output");
    let path = line.trim().to_string();
    assert!(path.starts_with("/dev/"), "hil sim printed {line:?}");
    (child, path)
}

/// Runs `hil <args>` with these environment variables set (and
/// `HIL_PROGRESS` unset unless given), and waits for it.
pub fn hil_env(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hil"));
    c.args(args).env_remove("HIL_PROGRESS");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run hil")
}

/// Runs `tests/support/<script>` with python3 and `args`, and reads the
/// JSON it prints (fails naming the packages `ci/setup` installs for it).
pub fn python_json(script: &str, args: &[&std::ffi::OsStr], packages: &str) -> serde_json::Value {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/support").join(script);
    let out = Command::new("python3").arg(&script).args(args).output().unwrap_or_else(|e| {
        panic!("python3 is needed to run {} ({e}): install Python 3, then run ci/setup", script.display())
    });
    assert!(
        out.status.success(),
        "{} failed (the Python packages {packages} come from ci/setup):\n{}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the script prints JSON")
}

/// The official Python `mcap` reader's view of `files` (foxglove_read.py).
pub fn python_read(files: &[std::path::PathBuf]) -> serde_json::Value {
    let args: Vec<&std::ffi::OsStr> = files.iter().map(|f| f.as_os_str()).collect();
    python_json("foxglove_read.py", &args, "`mcap` and `mcap-protobuf-support`")
}
