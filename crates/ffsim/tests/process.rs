//! The `ffsim` process over shared memory: lockstep is deterministic across runs, SIGTERM
//! stops it cleanly, a SIGKILLed run's shared memory is cleaned by the next, the sim control
//! service injects faults and starts the scenario, and bad configurations get one clear line.
//! Every test uses its own service prefix and stops its children on every exit path.

use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use ffipc::{
    AxisCommand, BusCommand, BusMaster, Frame, Received, ServiceNames, SimControl, TruthSubscriber,
    WIRE_VERSION, axis_mode, axis_status, fault_kind,
};

fn root(p: &str) -> String {
    format!("{}/../../{p}", env!("CARGO_MANIFEST_DIR"))
}

fn prefix(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    format!("ffsim_{tag}_{}_{nanos}", std::process::id())
}

/// A child process stopped (SIGKILL) when dropped.
struct Sim(Option<Child>);

impl Sim {
    fn start(prefix: &str, extra: &[&str]) -> Self {
        let object = root("config/objects/door_mirror.toml");
        let child = Command::new(env!("CARGO_BIN_EXE_ffsim"))
            .args(["--prefix", prefix, "--object", &object])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Sim(Some(child))
    }

    fn signal(&self, sig: i32) {
        let pid = self.0.as_ref().unwrap().id() as i32;
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(pid, sig) };
    }

    /// SIGTERM, then the exit status and output.
    fn terminate(mut self) -> Output {
        self.signal(libc::SIGTERM);
        let child = self.0.take().unwrap();
        wait_output(child, Duration::from_secs(20))
    }

    fn kill(mut self) {
        let mut child = self.0.take().unwrap();
        let _ = child.kill();
        let _ = child.wait();
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn wait_output(mut child: Child, timeout: Duration) -> Output {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("ffsim did not stop within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

fn master(prefix: &str) -> (ffipc::IpcNode, BusMaster) {
    let (node, _) = ffipc::node("ffsim-test-master", ffipc::Signals::Leave).unwrap();
    let bus = BusMaster::new(&node, &ServiceNames::new(prefix).unwrap()).unwrap();
    (node, bus)
}

/// The next feedback with a sequence above `after`, within 10 s.
fn next_feedback(bus: &BusMaster, after: u64) -> ffipc::BusFeedback {
    feedback_where(bus, |f| f.sequence > after, "a newer sequence")
}

/// The first feedback that `pred` accepts, within 10 s.
fn feedback_where(
    bus: &BusMaster,
    pred: impl Fn(&ffipc::BusFeedback) -> bool,
    what: &str,
) -> ffipc::BusFeedback {
    let start = Instant::now();
    loop {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no feedback with {what}"
        );
        // A child's SIGCHLD (a simulator killed or exiting) interrupts the wait: wait again.
        match bus.wait_feedback(Duration::from_millis(50)) {
            Ok(Some(Received::Frame(f))) if pred(&f) => return f,
            Ok(_) | Err(ffipc::IpcError::Interrupted) => {}
            Err(e) => panic!("waiting for feedback: {e}"),
        }
    }
}

fn command_for(fb: &ffipc::BusFeedback, n: u64) -> BusCommand {
    let mut c = BusCommand {
        version: WIRE_VERSION,
        sequence: n,
        answers_sequence: fb.sequence,
        ..BusCommand::default()
    };
    for (a, axis) in c.axes.iter_mut().enumerate() {
        *axis = AxisCommand {
            mode: axis_mode::TORQUE,
            effort: 30.0 * ((n as f64) * 0.02 + a as f64).sin(),
            ..AxisCommand::default()
        };
    }
    c
}

/// Drives a lockstep simulator for `cycles` and returns its feedback stream.
fn lockstep_stream(tag: &str, cycles: u64) -> (Vec<u8>, Output) {
    let p = prefix(tag);
    let sim = Sim::start(&p, &["--lockstep", "--seed", "5"]);
    let (_node, bus) = master(&p);
    let mut stream = Vec::new();
    let mut last = 0;
    let mut previous_stamp = None;
    for n in 1..=cycles {
        let fb = next_feedback(&bus, last);
        assert_eq!(
            fb.sequence,
            last + 1,
            "lockstep advances one cycle per command"
        );
        if let Some(s) = previous_stamp {
            assert_eq!(fb.stamp_ns, s + 1_000_000);
        }
        previous_stamp = Some(fb.stamp_ns);
        last = fb.sequence;
        stream.extend_from_slice(fb.as_bytes());
        bus.publish(&command_for(&fb, n)).unwrap();
    }
    (stream, sim.terminate())
}

#[test]
fn lockstep_runs_are_identical_and_sigterm_stops_cleanly() {
    let (a, out_a) = lockstep_stream("det_a", 300);
    let (b, _) = lockstep_stream("det_b", 300);
    assert_eq!(a.len(), b.len());
    assert!(
        a == b,
        "two lockstep runs with the same seed and commands differ"
    );
    assert!(
        out_a.status.success(),
        "exit {:?}: {}",
        out_a.status,
        String::from_utf8_lossy(&out_a.stderr)
    );
    let err = String::from_utf8_lossy(&out_a.stderr);
    assert!(
        err.contains("lockstep bus") && err.contains("stopped at"),
        "{err}"
    );
}

#[test]
fn a_killed_simulators_shared_memory_is_cleaned_by_the_next() {
    let p = prefix("stale");
    let first = Sim::start(&p, &[]);
    let (_node, bus) = master(&p);
    feedback_where(&bus, |f| f.sequence >= 300, "sequence 300")
        .validate()
        .unwrap();
    first.kill();
    // Same prefix: the single publisher's place is freed by the dead-node cleanup, and the new
    // bus counts from 1 again.
    let second = Sim::start(&p, &[]);
    feedback_where(&bus, |f| f.sequence < 100, "a restarted count");
    let out = second.terminate();
    assert!(
        out.status.success(),
        "{:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn sim_control_injects_faults_and_starts_the_scenario() {
    let p = prefix("ctl");
    let sim = Sim::start(&p, &[]);
    let (node, bus) = master(&p);
    let names = ServiceNames::new(&p).unwrap();
    next_feedback(&bus, 0);
    let ctl = SimControl::connect(&node, &names, Duration::from_secs(5)).unwrap();
    let truth = TruthSubscriber::new(&node, &names).unwrap();
    let status = ctl.status().unwrap();
    assert_eq!(status.scenario_running, 0);
    assert_eq!(status.scenario_length_s, 18.0);
    ctl.inject_fault(fault_kind::DEAD_MOTOR, 7, 0.0, 0.0)
        .unwrap();
    let fb = feedback_where(
        &bus,
        |f| f.axes[7].status == axis_status::FAULT,
        "axis 7 dead",
    );
    assert_eq!(fb.axes[7].effort, 0.0);
    assert_eq!(fb.axes[6].status & axis_status::FAULT, 0);
    let r = ctl.inject_fault(fault_kind::DROP_FEEDBACK, 0, 0.0, 5.0);
    assert!(r.is_err(), "a probability of 5 is refused");
    assert!(ctl.start_scenario().unwrap().scenario_running == 1);
    ctl.clear_faults().unwrap();
    let mut bad = 0;
    let t = loop {
        if let Some(t) = truth.latest(&mut bad).unwrap() {
            break t;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!((t.on_seat, t.contact_mask, bad), (1, 0, 0));
    drop(ctl);
    let out = sim.terminate();
    assert!(out.status.success());
}

fn ffsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ffsim"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn help_and_bad_configurations() {
    let out = ffsim(&["--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--lockstep",
        "--fault",
        "--scenario",
        "--prefix",
        "--rate-hz",
        "--paused",
        "--seat-position-mm",
        "--seat-error-mm",
        "--seat-error-deg",
        "--mu-scale",
        "--friction-scale",
        "--mass-scale",
        "--com-error-mm",
    ] {
        assert!(help.contains(flag), "--help lacks {flag}");
    }
    let dir = std::env::temp_dir().join(format!("ffsim_bad_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, "[contact]\npad_sampels = [3, 3]\n").unwrap();
    // The pad's size is the URDF's now: the old key says where it went, and a hand without a
    // pad box is refused by name.
    let old_pad = dir.join("old_pad.toml");
    std::fs::write(&old_pad, "[contact]\npad_half_size_mm = [10.0, 6.0]\n").unwrap();
    let padless = dir.join("padless.urdf");
    std::fs::write(
        &padless,
        ffkin::DEFAULT_URDF.replace("_pad_box\">", "_shell\">"),
    )
    .unwrap();
    let padless_cfg = dir.join("padless.toml");
    std::fs::write(
        &padless_cfg,
        format!("hand = {:?}\n", padless.to_str().unwrap()),
    )
    .unwrap();
    for (args, needle) in [
        (vec!["--config", cfg.to_str().unwrap()], "pad_sampels"),
        (
            vec!["--config", old_pad.to_str().unwrap()],
            "moved to the hand URDF",
        ),
        (
            vec!["--config", padless_cfg.to_str().unwrap()],
            "no pad box on finger 0",
        ),
        (vec!["--rate-hz", "99999"], "rate_hz"),
        (vec!["--fault", "dead_motor,axis=40"], "0..18"),
        // The true world's deviations: each refused with its key.
        (vec!["--mu-scale", "-1"], "world.mu_scale"),
        (vec!["--mass-scale", "0"], "world.mass_scale"),
        (vec!["--friction-scale", "NaN"], "world.friction_scale"),
        (vec!["--seat-error-deg", "0,1e9,0"], "world.seat_error_deg"),
        (
            vec![
                "--seat-position-mm",
                "0,300,50",
                "--seat-rotation-wxyz",
                "1,1,0,0",
            ],
            "unit quaternion",
        ),
        (
            vec!["--object", "/nonexistent/part.toml"],
            "/nonexistent/part.toml",
        ),
        (
            vec![
                "--prefix",
                "bad prefix",
                "--object",
                &root("config/objects/door_mirror.toml"),
            ],
            "prefix",
        ),
    ] {
        let out = ffsim(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The first feedback `pred` accepts, within `within` (the MuJoCo physics builds its model
/// before the bus opens: seconds, more on a loaded machine).
fn feedback_within(
    bus: &BusMaster,
    within: Duration,
    pred: impl Fn(&ffipc::BusFeedback) -> bool,
) -> ffipc::BusFeedback {
    let start = Instant::now();
    loop {
        assert!(start.elapsed() < within, "no feedback within {within:?}");
        match bus.wait_feedback(Duration::from_millis(50)) {
            Ok(Some(Received::Frame(f))) if pred(&f) => return f,
            Ok(_) | Err(ffipc::IpcError::Interrupted) => {}
            Err(e) => panic!("waiting for feedback: {e}"),
        }
    }
}

/// A command holding every drive where it is (position mode).
fn hold_command(fb: &ffipc::BusFeedback, n: u64) -> BusCommand {
    let mut c = BusCommand {
        version: WIRE_VERSION,
        sequence: n,
        answers_sequence: fb.sequence,
        ..BusCommand::default()
    };
    for (axis, a) in c.axes.iter_mut().zip(&fb.axes) {
        *axis = AxisCommand {
            mode: axis_mode::POSITION,
            position: a.position,
            ..AxisCommand::default()
        };
    }
    c
}

/// The child processes of `pid` (Linux: /proc/PID/task/PID/children).
fn children_of(pid: u32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|s| s.parse().ok())
        .collect()
}

/// True once `pid` has ended (gone, or a zombie nobody reaped yet).
fn ended(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(stat) => stat
            .rsplit(')')
            .next()
            .is_some_and(|rest| rest.trim_start().starts_with('Z')),
    }
}

/// Waits until `pred` or panics after `within`.
fn eventually(within: Duration, what: &str, pred: impl Fn() -> bool) {
    let start = Instant::now();
    while !pred() {
        assert!(start.elapsed() < within, "{what} within {within:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The MuJoCo physics under the same bus (`--physics mujoco`): it refuses a malformed command
/// as ffsim's own does, seats the part exactly at its planned pose composed with the seat
/// error, and cleans up its shared memory and its Python process on every way out — SIGTERM,
/// its physics process dying, and ffsim SIGKILLed.
#[test]
fn mujoco_bus_refuses_bad_commands_seats_exactly_and_cleans_up() {
    let p = prefix("mj");
    let names = ServiceNames::new(&p).unwrap();
    let sim = Sim::start(
        &p,
        &[
            "--physics",
            "mujoco",
            "--lockstep",
            "--seat-position-mm=0,80,68",
            "--seat-error-mm=1.5,-2,0.5",
            "--seat-error-deg=1,-2,3",
        ],
    );
    let (node, bus) = master(&p);
    let fb = feedback_within(&bus, Duration::from_secs(120), |_| true);
    // A malformed command (a future wire version) is counted and ignored: the bus waits for
    // a good answer to the same feedback and the drives keep their set-points.
    let mut bad = hold_command(&fb, 1);
    bad.version = WIRE_VERSION + 1;
    bus.publish(&bad).unwrap();
    let mut nan = hold_command(&fb, 2);
    nan.axes[3].position = f64::NAN;
    bus.publish(&nan).unwrap();
    let mut last = fb;
    for n in 3..53 {
        bus.publish(&hold_command(&last, n)).unwrap();
        last = feedback_within(&bus, Duration::from_secs(10), |f| {
            f.sequence > last.sequence
        });
    }
    assert_eq!(
        last.sequence,
        fb.sequence + 50,
        "one cycle per good command"
    );
    {
        let truth = TruthSubscriber::new(&node, &names).unwrap();
        bus.publish(&hold_command(&last, 60)).unwrap();
        let mut bad_frames = 0;
        let t = loop {
            if let Some(t) = truth.latest(&mut bad_frames).unwrap() {
                break t;
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        // The true pose: the planned one rotated about its origin (X, Y, Z) and offset.
        let error = nalgebra::UnitQuaternion::from_euler_angles(
            1f64.to_radians(),
            (-2f64).to_radians(),
            3f64.to_radians(),
        );
        let [w, x, y, z] = t.object_rotation_wxyz;
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let position = nalgebra::Vector3::from(t.object_position_mm);
        assert!(
            (position - nalgebra::Vector3::new(1.5, 78.0, 68.5)).norm() < 1e-3,
            "{position:?}"
        );
        assert!(r.angle_to(&error) < 1e-5, "{r:?}");
        assert_eq!((t.on_seat, t.contact_mask, bad_frames), (1, 0, 0));
    }
    let pid = sim.0.as_ref().unwrap().id();
    let python = children_of(pid);
    assert_eq!(python.len(), 1, "one physics process");
    let out = sim.terminate();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {err}", out.status);
    assert!(err.contains("MuJoCo") && err.contains("(2 bad)"), "{err}");
    eventually(Duration::from_secs(5), "the physics process ends", || {
        ended(python[0])
    });
    assert!(
        SimControl::connect(&node, &names, Duration::from_millis(100)).is_err(),
        "the simulator's services outlive it"
    );

    // Its physics process dies: one line naming it, exit 1, the services gone.
    let mut sim = Sim::start(&p, &["--physics", "mujoco", "--lockstep"]);
    let fb = feedback_within(&bus, Duration::from_secs(120), |f| f.sequence == 1);
    let pid = sim.0.as_ref().unwrap().id();
    let python = children_of(pid);
    assert_eq!(python.len(), 1);
    // SAFETY: kill(2) on our grandchild.
    unsafe { libc::kill(python[0] as i32, libc::SIGKILL) };
    bus.publish(&hold_command(&fb, 1)).unwrap();
    let out = wait_output(sim.0.take().unwrap(), Duration::from_secs(20));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("MuJoCo physics process ended"), "{err}");
    assert!(SimControl::connect(&node, &names, Duration::from_millis(100)).is_err());

    // ffsim SIGKILLed: its physics process sees its pipe close and ends.
    let sim = Sim::start(&p, &["--physics", "mujoco", "--lockstep"]);
    feedback_within(&bus, Duration::from_secs(120), |f| f.sequence == 1);
    let python = children_of(sim.0.as_ref().unwrap().id());
    assert_eq!(python.len(), 1);
    sim.kill();
    eventually(
        Duration::from_secs(10),
        "the orphaned physics process ends",
        || ended(python[0]),
    );
}
