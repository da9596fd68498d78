//! The demo's child processes (the simulator and the daemon): started with their stderr to a
//! log, stopped (SIGTERM, then SIGKILL after 10 s) on every exit path.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::CliError;

/// Child processes, stopped (SIGTERM, then SIGKILL after 10 s) on every exit path.
pub(super) struct Children(pub(super) Vec<(&'static str, Child)>);

impl Children {
    /// The first child that has exited, and how.
    pub(super) fn exited(&mut self) -> Option<(&'static str, std::process::ExitStatus)> {
        self.0
            .iter_mut()
            .find_map(|(n, c)| c.try_wait().ok().flatten().map(|s| (*n, s)))
    }

    /// Tries `connect` (each try bounded by itself) until it succeeds or `within` has passed,
    /// and fails at once when a child has exited: a simulator or daemon that died at start-up
    /// (a bad config, no MuJoCo) is not waited for.
    pub(super) fn connect<T, E: std::fmt::Display>(
        &mut self,
        what: &str,
        within: Duration,
        mut connect: impl FnMut() -> Result<T, E>,
    ) -> Result<T, CliError> {
        let start = Instant::now();
        loop {
            let e = match connect() {
                Ok(v) => return Ok(v),
                Err(e) => e,
            };
            if let Some((name, status)) = self.exited() {
                return Err(CliError::domain(format!(
                    "{what} did not come up: the {name} process exited ({status}); its log's last lines are above"
                )));
            }
            if start.elapsed() >= within {
                return Err(CliError::domain(format!("{what} did not come up: {e}")));
            }
        }
    }
    pub(super) fn stop(&mut self, name: &str) -> Option<std::process::ExitStatus> {
        let pos = self.0.iter().position(|(n, _)| *n == name)?;
        let (_, mut child) = self.0.remove(pos);
        terminate(&mut child)
    }
}

fn terminate(child: &mut Child) -> Option<std::process::ExitStatus> {
    if let Ok(Some(s)) = child.try_wait() {
        return Some(s);
    }
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(10) {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    child.wait().ok()
}

impl Drop for Children {
    fn drop(&mut self) {
        for (_, c) in self.0.iter_mut().rev() {
            terminate(c);
        }
    }
}

pub(super) fn spawn(exe: &Path, args: &[String], log: &Path) -> Result<Child, CliError> {
    let file = std::fs::File::create(log)
        .map_err(|e| CliError::input(format!("{}: {e}", log.display())))?;
    Command::new(exe)
        .args(args)
        .stdout(Stdio::null())
        .stderr(file)
        .spawn()
        .map_err(|e| CliError::input(format!("cannot start {}: {e}", exe.display())))
}
