//! Shared by the replay tests: the `skytrack` binary run to success.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::process::Command;

/// Runs `skytrack ARGS`, fails the test with both outputs when it fails, returns its stdout.
pub fn skytrack(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_skytrack"))
        .args(args)
        .output()
        .expect("cannot start skytrack");
    assert!(
        out.status.success(),
        "skytrack {args:?} failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}
