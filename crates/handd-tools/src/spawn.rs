//! A `handd` started for a measurement: on `127.0.0.1:0` with a fresh
//! temporary data directory, `RUST_LOG=warn`, its base URL read from its
//! `handd listening on URL` line. Dropping it stops the daemon (SIGTERM,
//! then SIGKILL after 5 s) and removes the directory.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};

/// Where the daemon's log (stderr) goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DaemonLog {
    /// To `handd.log` in the temporary directory (see
    /// [`SpawnedDaemon::log_tail`]).
    File,
    /// To this process's stderr.
    Inherit,
}

/// A daemon this process started, stopped on drop.
#[derive(Debug)]
pub struct SpawnedDaemon {
    child: Child,
    dir: tempfile::TempDir,
    /// `http://127.0.0.1:PORT`.
    pub base: String,
}

impl SpawnedDaemon {
    /// Starts `handd` with `extra` arguments besides the listener and the
    /// data directory; waits (30 s at most) until it listens.
    pub fn start(handd: &Path, extra: &[&str], log: DaemonLog) -> Result<SpawnedDaemon> {
        let dir = tempfile::Builder::new()
            .prefix("handd-tools-")
            .tempdir()
            .context("creating a temporary directory")?;
        let mut cmd = Command::new(handd);
        cmd.args(["--listen", "127.0.0.1:0", "--data-dir"])
            .arg(dir.path().join("data"))
            .args(extra)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped());
        match log {
            DaemonLog::File => {
                let file = std::fs::File::create(dir.path().join("handd.log"))
                    .context("creating the daemon log")?;
                cmd.stderr(file);
            }
            DaemonLog::Inherit => {
                cmd.stderr(Stdio::inherit());
            }
        }
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting {}", handd.display()))?;
        let stdout = child.stdout.take().context("the daemon's stdout")?;
        let mut daemon = SpawnedDaemon {
            child,
            dir,
            base: String::new(),
        };
        daemon.base = wait_listening(stdout).with_context(|| {
            format!(
                "{} did not start (log: {})",
                handd.display(),
                daemon.log_tail()
            )
        })?;
        Ok(daemon)
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The last 10 lines of the daemon's log file (empty with
    /// [`DaemonLog::Inherit`]).
    pub fn log_tail(&self) -> String {
        let text = std::fs::read_to_string(self.dir.path().join("handd.log")).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(10)..].join("\n")
    }

    /// Whether the daemon is still running.
    pub fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// Stops the daemon: SIGTERM (it leaves the hand safe and exits), then
    /// SIGKILL after 5 s.
    pub fn stop(&mut self) {
        if !self.alive() {
            return;
        }
        let _ = Command::new("kill")
            .args(["-TERM", &self.pid().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline && self.alive() {
            std::thread::sleep(Duration::from_millis(50));
        }
        if self.alive() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

impl Drop for SpawnedDaemon {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Reads the daemon's stdout until "handd listening on URL" (30 s at most),
/// then keeps draining it on a thread.
fn wait_listening(stdout: std::process::ChildStdout) -> Result<String> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut sent = false;
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if !sent && let Some(url) = line.strip_prefix("handd listening on ") {
                let _ = tx.send(url.trim().to_string());
                sent = true;
            }
        }
    });
    rx.recv_timeout(Duration::from_secs(30))
        .map_err(|_| anyhow!("no \"handd listening on\" line within 30 s"))
}

/// `handd` beside the running program (the tools are built into the same
/// target directory as the daemon), else `target/release/handd`.
pub fn default_handd() -> PathBuf {
    let beside = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join("handd")));
    match beside {
        Some(p) if p.is_file() => p,
        _ => PathBuf::from("target/release/handd"),
    }
}
