//! Shared by the DDS tests: a network namespace of the test's own (DDS never leaves it), and
//! child processes that are killed when the test ends, however it ends.

#![allow(dead_code)]
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::ffi::OsStr;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};

/// Domain the tests use: not 0, so a participant that ignored ROS_DOMAIN_ID would not match.
pub const DOMAIN_ID: &str = "17";

/// A network namespace with only `lo`, up and multicast-capable; deleted on drop.
pub struct Netns {
    pub name: String,
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().unwrap_or_else(|e| {
        panic!(
            "cannot run `ip {}`: {e} (iproute2 is needed)",
            args.join(" ")
        )
    });
    assert!(
        out.status.success(),
        "`ip {}` failed ({}): {} (the DDS tests need root to create network namespaces)",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stderr).trim()
    );
}

impl Netns {
    pub fn new(tag: &str) -> Self {
        static N: AtomicU32 = AtomicU32::new(0);
        let name = format!(
            "skytrack-test-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        );
        ip(&["netns", "add", &name]);
        let ns = Self { name };
        ns.exec_ip(&["link", "set", "lo", "up"]);
        ns.exec_ip(&["link", "set", "lo", "multicast", "on"]);
        ns.exec_ip(&["route", "add", "224.0.0.0/4", "dev", "lo"]);
        ns
    }

    fn exec_ip(&self, args: &[&str]) {
        let mut all = vec!["netns", "exec", &self.name, "ip"];
        all.extend_from_slice(args);
        ip(&all);
    }

    /// `program` inside the namespace, with the DDS environment of the tests.
    pub fn command(&self, program: impl AsRef<OsStr>) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.name])
            .arg(program)
            .env("ROS_LOCALHOST_ONLY", "1")
            .env("ROS_DOMAIN_ID", DOMAIN_ID)
            .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
            .env_remove("CYCLONEDDS_URI")
            .env("PYTHONUNBUFFERED", "1")
            .stdin(Stdio::null());
        c
    }

    /// A Python peer from tests/python inside the namespace.
    pub fn python(&self, script: &str) -> Command {
        let mut c = self.command(skytrack_pypeer::python());
        c.arg(skytrack_pypeer::script(script));
        c
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "del", &self.name])
            .status();
    }
}

/// A child that is killed (SIGKILL) and reaped when dropped; stderr goes to a log file.
pub struct Proc {
    pub child: Child,
    pub what: String,
    pub log: PathBuf,
}

impl Proc {
    pub fn spawn(mut cmd: Command, what: &str, log: &Path) -> Self {
        let file = std::fs::File::create(log)
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", log.display()));
        cmd.stdout(Stdio::piped()).stderr(file);
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
        Self {
            child,
            what: what.into(),
            log: log.to_path_buf(),
        }
    }

    /// Its stdout, line by line, from a thread (so a test can wait with a timeout).
    pub fn lines(&mut self) -> Receiver<String> {
        let stdout: ChildStdout = self.child.stdout.take().expect("stdout taken once");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        rx
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// SIGTERM, as Ctrl-C or a service manager would stop it.
    pub fn terminate(&self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
    }

    pub fn wait_timeout(&mut self, limit: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + limit;
        while Instant::now() < end {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        None
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// Next line that satisfies `want`, or a panic naming `what` and the log of `proc`.
pub fn wait_line(
    rx: &Receiver<String>,
    limit: Duration,
    what: &str,
    logs: &[&Proc],
    want: impl Fn(&str) -> bool,
) -> String {
    let end = Instant::now() + limit;
    loop {
        let left = end.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) if want(&line) => return line,
            Ok(_) => continue,
            Err(_) => {
                let logs: Vec<String> = logs
                    .iter()
                    .map(|p| format!("--- {} ---\n{}", p.what, p.log_text()))
                    .collect();
                panic!("{what} did not come within {limit:?}\n{}", logs.join("\n"));
            }
        }
    }
}
