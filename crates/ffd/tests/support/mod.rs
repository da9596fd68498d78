//! What the daemon's end-to-end tests share: child processes killed on drop, private service
//! prefixes, the daemon on the shipped configuration, a client, waits on the state stream.
// Each test file uses its own part of this module.
#![allow(dead_code, unused_imports)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use ffipc::Client;

pub const FFD: &str = env!("CARGO_BIN_EXE_ffd");

pub use ffipc::phase::{FAULT, HOLD, IDLE, PRESHAPE};

/// A file of the repository, absolute (the tests run their children from elsewhere).
pub fn shipped(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(p)
        .canonicalize()
        .unwrap()
}

/// A service prefix (and name) no other test or run uses.
pub fn unique(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    format!("ffd_{tag}_{}_{nanos}", std::process::id())
}

pub fn tempdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(unique(tag));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `ffd ARGS` run to its end.
pub fn ffd(args: &[&str]) -> Output {
    Command::new(FFD).args(args).output().unwrap()
}

/// `ffd ARGS` run to its end from `/` (nothing found relative to the repository).
pub fn ffd_from_root(args: &[&str]) -> Output {
    Command::new(FFD)
        .current_dir("/")
        .args(args)
        .output()
        .unwrap()
}

/// `ffd sim --lockstep` on `prefix`, from `/`.
pub fn lockstep_sim(prefix: &str) -> Proc {
    Proc::spawn_in("/", &["sim", "--lockstep", "--prefix", prefix])
}

/// `ffd serve --config CONFIG` on `prefix`, from `/`.
pub fn serve_config(prefix: &str, config: &Path) -> Proc {
    Proc::spawn_in(
        "/",
        &[
            "serve",
            "--config",
            config.to_str().unwrap(),
            "--prefix",
            prefix,
        ],
    )
}

/// With the lease: the door mirror planned, grasped and held (panics on a fault).
pub fn grasp_to_hold(client: &Client) {
    let s = grasp_to(client, HOLD);
    assert_eq!(s.phase, HOLD, "reason {}", reason(s.reason));
}

/// With the lease: the door mirror planned and grasped until the sequencer reaches `phase`
/// or faults; the state it stopped at.
pub fn grasp_to(client: &Client, phase: u32) -> ffipc::HandState {
    client.acquire_lease().unwrap();
    let plan = client
        .plan(&ffipc::PlanRequest::named("door_mirror").unwrap())
        .unwrap();
    seat(client.prefix(), &plan);
    client.grasp(plan.plan_id).unwrap();
    state_where(client, Duration::from_secs(120), "the phase", |s| {
        s.phase >= phase || s.phase == FAULT
    })
}

/// The arm's part of a pick on the simulator under `prefix`: the part seated where PLAN's
/// answer `plan` puts it (the simulator adds its world's seat error).
pub fn seat(prefix: &str, plan: &ffipc::ControlResponse) {
    let (node, _) = ffipc::node(&unique("seat"), ffipc::Signals::Leave).unwrap();
    let names = ffipc::ServiceNames::new(prefix).unwrap();
    let sim = ffipc::SimControl::connect_within(
        &node,
        &names,
        Duration::from_secs(5),
        Duration::from_secs(30),
    )
    .unwrap();
    sim.seat(plan.object_position_mm, plan.object_rotation_wxyz)
        .unwrap();
}

/// The fault a stall of this shared 2-core machine causes, not the fault a test is about:
/// stale feedback (nothing from the bus for the shipped 0.1 s), or the drives' command
/// watchdog after the daemon lost at least half that timeout's frames. The safe state is the
/// right answer to a stall; a test whose set-up met one starts again.
pub fn stall_fault(s: &ffipc::HandState) -> bool {
    let why = reason(s.reason);
    s.phase == FAULT
        && (why == "stale feedback" || (why == "drive fault" && s.stats.sequence_gaps >= 50))
}

/// The name of a reason code, as the daemon's tools print it.
pub fn reason(code: u32) -> String {
    ffipc::reason::name(code).to_string()
}

/// A child stopped with SIGKILL when dropped (unless already reaped).
pub struct Proc(Option<Child>);

impl Proc {
    /// `ffd ARGS` from the current directory.
    pub fn spawn(args: &[&str]) -> Self {
        Self::spawn_in(".", args)
    }

    /// `ffd ARGS` with `dir` as its working directory.
    pub fn spawn_in(dir: &str, args: &[&str]) -> Self {
        Proc(Some(
            Command::new(FFD)
                .args(args)
                .current_dir(dir)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap(),
        ))
    }

    /// A child started elsewhere, killed on drop like the others.
    pub fn from_child(child: Child) -> Self {
        Proc(Some(child))
    }

    pub fn pid(&self) -> i32 {
        self.0.as_ref().unwrap().id() as i32
    }

    pub fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.pid(), sig) };
    }

    pub fn wait(mut self, timeout: Duration) -> Output {
        let mut child = self.0.take().unwrap();
        let start = Instant::now();
        while child.try_wait().unwrap().is_none() {
            if start.elapsed() > timeout {
                let _ = child.kill();
                panic!("child did not stop within {timeout:?}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        child.wait_with_output().unwrap()
    }

    pub fn kill(mut self) {
        let mut c = self.0.take().unwrap();
        let _ = c.kill();
        let _ = c.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// `ffd serve` on `config/ffd.toml` as shipped, from `/`: only the prefix (and the recording's
/// path, if given) on the command line.
pub fn serve_shipped(prefix: &str, recording: Option<&Path>) -> Proc {
    let config = shipped("config/ffd.toml");
    let mut args = vec![
        "serve".to_string(),
        "--config".into(),
        config.display().to_string(),
        "--prefix".into(),
        prefix.into(),
    ];
    if let Some(r) = recording {
        args.extend(["--recording".into(), r.display().to_string()]);
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    Proc::spawn_in("/", &args)
}

pub fn connect(prefix: &str, id: u64) -> Client {
    Client::builder()
        .prefix(prefix)
        .client_id(id)
        .timeout(Duration::from_secs(10))
        .plan_timeout(Duration::from_secs(120))
        .connect_within(Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("no daemon: {e}"))
}

/// The first state that `pred` accepts, within `timeout`.
pub fn state_where(
    c: &Client,
    timeout: Duration,
    what: &str,
    pred: impl Fn(&ffipc::HandState) -> bool,
) -> ffipc::HandState {
    let start = Instant::now();
    loop {
        if let Ok(s) = c.wait_state(Duration::from_secs(1)) {
            if pred(&s) {
                return s;
            }
        }
        assert!(start.elapsed() < timeout, "never saw {what}");
    }
}

/// The JSON a successful `ffd` run printed last on stdout (panics, with stdout and stderr,
/// if it failed).
pub fn success_json(out: &Output, what: &str) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{what}: {text} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let last = text.lines().last().unwrap_or("");
    serde_json::from_str(last).unwrap_or_else(|e| panic!("{what}: not JSON ({e}): {text}"))
}

/// `ffd replay --json FILE`: it must succeed; its JSON (`identical`, `ticks`, `truncated`).
pub fn replay_json(recording: &Path, what: &str) -> serde_json::Value {
    success_json(
        &ffd(&["replay", "--json", recording.to_str().unwrap()]),
        what,
    )
}

/// `ffd demo --json --lockstep --max-speed 0 --no-recording EXTRA`, run from `/`: its summary
/// (a failed pick too; its exit status must agree with `success`).
pub fn lockstep_demo(extra: &[&str]) -> serde_json::Value {
    let out = Command::new(FFD)
        .current_dir("/")
        .args([
            "demo",
            "--json",
            "--lockstep",
            "--max-speed",
            "0",
            "--no-recording",
        ])
        .args(extra)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let j: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or(""))
        .unwrap_or_else(|e| {
            panic!(
                "not JSON ({e}): {stdout}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    assert_eq!(out.status.success(), j["success"] == true);
    j
}

/// A pose of the demo's JSON (`{position_mm, rotation_wxyz}`).
pub fn pose_of(j: &serde_json::Value) -> (nalgebra::Vector3<f64>, nalgebra::UnitQuaternion<f64>) {
    let v = |k: usize| j["position_mm"][k].as_f64().unwrap();
    let q = |k: usize| j["rotation_wxyz"][k].as_f64().unwrap();
    (
        nalgebra::Vector3::new(v(0), v(1), v(2)),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q(0),
            q(1),
            q(2),
            q(3),
        )),
    )
}
