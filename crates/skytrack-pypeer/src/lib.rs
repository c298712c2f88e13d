//! Test-only: locates the project's Python venv (made by `scripts/test.sh`) and runs the peer
//! scripts in `tests/python/`. Interop tests compare our output with independent implementations
//! (rosbags, mcap, OpenCV, the AprilTag C library's Python binding); they must fail loudly, never
//! skip, when the peer is missing.

#![warn(missing_docs)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root (two levels above this crate).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap_or_else(|_| PathBuf::from("../.."))
}

/// The Python interpreter of the test venv: `$SKYTRACK_PYTHON`, else `<root>/.venv/bin/python`.
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("SKYTRACK_PYTHON") {
        return PathBuf::from(p);
    }
    let p = workspace_root().join(".venv/bin/python");
    assert!(
        p.exists(),
        "no Python venv at {}: run scripts/test.sh once to create it (or set SKYTRACK_PYTHON)",
        p.display()
    );
    p
}

/// Path of a peer script in `tests/python/`.
pub fn script(name: &str) -> PathBuf {
    workspace_root().join("tests/python").join(name)
}

/// Runs `tests/python/<name>` with `args`; panics with its stderr if it fails.
pub fn run(name: &str, args: &[&str]) -> Output {
    let out = Command::new(python())
        .arg(script(name))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot start {} {}: {e}", python().display(), name));
    assert!(
        out.status.success(),
        "peer {name} {args:?} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Like [`run`], returning stdout as text.
pub fn run_stdout(name: &str, args: &[&str]) -> String {
    String::from_utf8_lossy(&run(name, args).stdout).into_owned()
}
