//! The fault paths on the configuration as shipped: `ffd serve --config config/ffd.toml`
//! (only the service prefix and, where a recording is checked, its path given on the command
//! line) and `ffd sim` on its built-in defaults in real time, both started from `/`, not from
//! the repository. Each test asserts the reason code, the time from the fault's beginning to
//! the safe state, and — where the simulator lives on — the effort bound of the safe state in
//! the simulator's truth (what the drives apply).
//!
//! The tests of this file run one at a time (a lock): each runs a real-time bus at 1 kHz, and
//! the shipped bus timeout must hold on a 2-core machine that also runs the test
//! process. Every test has its own service prefix and kills its children on every exit path.

mod support;

use std::time::{Duration, Instant};

use ffipc::{Client, PlanRequest, ServiceNames, SimControl, SimTruth, TruthSubscriber, fault_kind};
use support::{FAULT, HOLD, IDLE, Proc, reason, shipped, state_where, tempdir, unique};

/// The shipped configuration's numbers the tests judge against.
struct Shipped {
    bus_timeout: Duration,
    safe_effort_fraction: f64,
    /// The simulated drives' command watchdog (config/ffsim.toml).
    drive_watchdog: Duration,
}

fn shipped_numbers() -> Shipped {
    let text = std::fs::read_to_string(shipped("config/ffd.toml")).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    let sim_text = std::fs::read_to_string(shipped("config/ffsim.toml")).unwrap();
    let sim: toml::Value = toml::from_str(&sim_text).unwrap();
    Shipped {
        bus_timeout: Duration::from_secs_f64(v["bus"]["timeout_s"].as_float().unwrap()),
        safe_effort_fraction: v["controller"]["safe_effort_fraction"].as_float().unwrap(),
        drive_watchdog: Duration::from_secs_f64(
            sim["drives"]["command_timeout_s"].as_float().unwrap(),
        ),
    }
}

/// One real-time bus at a time (see the module's comment).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// The simulator's ports for a test: its control service and its truth.
struct SimPorts {
    _node: ffipc::IpcNode,
    control: SimControl,
    truth: TruthSubscriber,
}

fn sim_ports(prefix: &str) -> SimPorts {
    let names = ServiceNames::new(prefix).unwrap();
    let (node, _) = ffipc::node("fftest", ffipc::Signals::Leave).unwrap();
    let start = Instant::now();
    let control = loop {
        match SimControl::connect(&node, &names, Duration::from_secs(5)) {
            Ok(c) => break c,
            Err(e) => {
                assert!(
                    start.elapsed() < Duration::from_secs(30),
                    "no simulator: {e}"
                );
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    };
    let truth = TruthSubscriber::new(&node, &names).unwrap();
    SimPorts {
        _node: node,
        control,
        truth,
    }
}

impl SimPorts {
    /// Truth frames over `span` (the latest of each poll).
    fn truth_for(&self, span: Duration) -> Vec<SimTruth> {
        let mut out = Vec::new();
        let mut bad = 0;
        let end = Instant::now() + span;
        while Instant::now() < end {
            if let Ok(Some(t)) = self.truth.latest(&mut bad) {
                out.push(t);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        out
    }
}

/// Every torque the drives apply is within the safe state's bound (q1 is position-held).
fn assert_effort_bound(truth: &[SimTruth], fraction: f64) {
    assert!(!truth.is_empty(), "no truth frames");
    let hand = ffkin::HandModel::default_hand();
    for t in truth {
        for a in 0..ffipc::AXES {
            let Some((i, joint)) = ffipc::axis_joint(a) else {
                continue;
            };
            if joint == 1 {
                continue;
            }
            let bound = hand.finger(i).tau_max()[joint - 2] * fraction;
            assert!(
                t.applied_effort[a].abs() <= bound * 1.001 + 1e-9,
                "axis {a} (finger {i}, q{joint}) applies {} beyond the safe bound {bound} at sequence {}",
                t.applied_effort[a],
                t.sequence
            );
        }
    }
}

/// A daemon on the shipped configuration and a real-time simulator, from `/`, holding the
/// door mirror.
struct Holding {
    prefix: String,
    sim: Option<Proc>,
    daemon: Option<Proc>,
    client: Client,
    ports: SimPorts,
}

fn holding(tag: &str, recording: Option<&std::path::Path>) -> Holding {
    again_after_stalls(|| {
        let prefix = unique(tag);
        let sim = Proc::spawn_in("/", &["sim", "--prefix", &prefix]);
        let daemon = support::serve_shipped(&prefix, recording);
        let ports = sim_ports(&prefix);
        let client = support::connect(&prefix, 11);
        let s = support::grasp_to(&client, HOLD);
        Holding {
            prefix,
            sim: Some(sim),
            daemon: Some(daemon),
            client,
            ports,
        }
        .reached(s, HOLD)
    })
}

/// A set-up on the real-time bus, run again (at most twice, on a new prefix; the failed
/// one's processes are killed as it is dropped) when a stall of the machine faulted it
/// before the fault under test (`support::stall_fault`). Any other outcome than the phase
/// the set-up wanted fails the test at once.
fn again_after_stalls<T>(mut set_up: impl FnMut() -> Result<T, Box<ffipc::HandState>>) -> T {
    for _ in 0..2 {
        match set_up() {
            Ok(t) => return t,
            Err(s) => eprintln!(
                "the set-up met a stall of the machine and faulted safely ({}, {:?}); again",
                reason(s.reason),
                s.stats
            ),
        }
    }
    set_up().unwrap_or_else(|s| panic!("three set-ups met stalls; the last: {:?}", s.stats))
}

/// What a set-up hands on: the value when `s` is in `want`, the state when a stall faulted
/// it; it panics on any other phase.
trait Reached: Sized {
    fn reached(self, s: ffipc::HandState, want: u32) -> Result<Self, Box<ffipc::HandState>> {
        if s.phase == want {
            Ok(self)
        } else if support::stall_fault(&s) {
            Err(Box::new(s))
        } else {
            panic!(
                "phase {} (wanted {want}), reason {}",
                s.phase,
                reason(s.reason)
            )
        }
    }
}

impl<T> Reached for T {}

/// The first state in Fault after `t0`, and when it arrived.
fn fault_after(c: &Client, t0: Instant) -> (ffipc::HandState, Duration) {
    let s = state_where(c, Duration::from_secs(10), "the fault", |s| {
        s.phase == FAULT
    });
    (s, t0.elapsed())
}

#[test]
fn a_killed_simulator_is_stale_feedback_within_the_bus_timeout() {
    let _one = serial();
    let shipped = shipped_numbers();
    let mut h = holding("kill_sim", None);
    // Drain the state stream so that the first Fault seen is the one this kill causes.
    while h.client.wait_state(Duration::from_millis(1)).is_ok() {}
    let t0 = Instant::now();
    h.sim.take().unwrap().kill();
    let (s, dt) = fault_after(&h.client, t0);
    assert_eq!(reason(s.reason), "stale feedback");
    assert!(
        dt <= shipped.bus_timeout + Duration::from_millis(50),
        "safe state {dt:?} after the simulator died (bus timeout {:?})",
        shipped.bus_timeout
    );
    assert!(s.stats.stale_frames >= 1, "{:?}", s.stats);
    // The daemon keeps running and answering.
    h.client.ping().unwrap();
    let _ = h.prefix;
}

#[test]
fn a_stalled_bus_is_stale_feedback_and_the_drives_get_the_bounded_safe_state() {
    let _one = serial();
    let shipped = shipped_numbers();
    let h = holding("stall", None);
    while h.client.wait_state(Duration::from_millis(1)).is_ok() {}
    // The simulator withholds every feedback frame for 0.5 s but keeps applying commands.
    let t0 = Instant::now();
    h.ports
        .control
        .inject_fault(fault_kind::STALLED_BUS, 0, 0.5, 0.0)
        .unwrap();
    let (s, dt) = fault_after(&h.client, t0);
    assert_eq!(reason(s.reason), "stale feedback");
    assert!(
        dt <= shipped.bus_timeout + Duration::from_millis(50),
        "safe state {dt:?} after the stall began"
    );
    // What the drives apply from now on is the safe state's bounded torque, during the
    // stall and after the bus comes back (the hand stays in Fault until reset).
    std::thread::sleep(Duration::from_millis(20));
    let truth = h.ports.truth_for(Duration::from_millis(800));
    assert_effort_bound(&truth, shipped.safe_effort_fraction);
    let s = state_where(&h.client, Duration::from_secs(5), "the bus back", |s| {
        s.stats.cycles > 0
    });
    assert_eq!(s.phase, FAULT);
    // A reset brings the hand back to Idle on the living bus.
    h.client.reset_fault().unwrap();
    state_where(&h.client, Duration::from_secs(10), "idle", |s| {
        s.phase == IDLE
    });
}

#[test]
fn a_frozen_encoder_is_a_tracking_error_when_the_joint_must_move() {
    let _one = serial();
    let shipped = shipped_numbers();
    let h = holding("frozen", None);
    // Every finger's encoders of q3 and q4 freeze during Hold: a joint at rest reads the same,
    // so the supervisor cannot tell yet. Release moves the joints back to their stand-offs
    // (each as far as its approach came, up to 15 mm, q3 + q4 held): q3 and q4 swing the
    // most, and their readings do not follow. (With the door mirror's shipped plan q5's move
    // stays within its tracking tolerance, so q5 alone frozen ended in a release timeout; q2
    // frozen while held winds its PID up to an actuator saturation first.)
    for axis in
        (0..ffipc::AXES).filter(|&a| ffipc::axis_joint(a).is_some_and(|(_, j)| j == 3 || j == 4))
    {
        h.ports
            .control
            .inject_fault(fault_kind::FROZEN_ENCODER, axis as u32, 0.0, 0.0)
            .unwrap();
    }
    std::thread::sleep(Duration::from_millis(200));
    let t0 = Instant::now();
    h.client.release().unwrap();
    let (s, dt) = fault_after(&h.client, t0);
    assert_eq!(reason(s.reason), "tracking error");
    // The force ramp down (0.5 s), the reference leaving the frozen reading by the tolerance,
    // then the tracking timeout (0.2 s).
    assert!(dt < Duration::from_secs(2), "tracking error after {dt:?}");
    std::thread::sleep(Duration::from_millis(20));
    let truth = h.ports.truth_for(Duration::from_millis(300));
    assert_effort_bound(&truth, shipped.safe_effort_fraction);
}

#[test]
fn a_killed_daemon_leaves_the_drives_bounded_and_a_restarted_one_starts_in_fault() {
    let _one = serial();
    let shipped = shipped_numbers();
    let mut h = holding("kill_ffd", None);
    // Loaded once, before the clock starts: a poll must be much shorter than the watchdog
    // it times (a load of the model takes milliseconds).
    let hand = ffkin::HandModel::default_hand();
    let t0 = Instant::now();
    h.daemon.take().unwrap().kill();
    // The drives' command watchdog (config/ffsim.toml) bounds every torque.
    let within_bound = |t: &SimTruth| {
        (0..ffipc::AXES).all(|a| {
            ffipc::axis_joint(a).is_none_or(|(i, j)| {
                j == 1
                    || t.applied_effort[a].abs()
                        <= hand.finger(i).tau_max()[j - 2] * shipped.safe_effort_fraction * 1.001
            })
        })
    };
    let mut bad = 0;
    let bounded = loop {
        if let Ok(Some(t)) = h.ports.truth.latest(&mut bad) {
            if within_bound(&t) {
                break t0.elapsed();
            }
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "the drives never bounded"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    assert!(
        bounded <= shipped.drive_watchdog + Duration::from_millis(50),
        "the drives bounded their torques {bounded:?} after the daemon died (watchdog {:?})",
        shipped.drive_watchdog
    );
    assert_effort_bound(
        &h.ports.truth_for(Duration::from_millis(300)),
        shipped.safe_effort_fraction,
    );
    // A new daemon cleans the dead one's shared memory and serves; the drives report their
    // watchdog (FAULT), so the new controller starts in Fault, not in a hold at full torque.
    let _daemon = support::serve_shipped(&h.prefix, None);
    let c = support::connect(&h.prefix, 12);
    let s = state_where(&c, Duration::from_secs(30), "the new daemon's state", |s| {
        s.stats.cycles > 10
    });
    assert_eq!(s.phase, FAULT, "reason {}", reason(s.reason));
    assert_eq!(reason(s.reason), "drive fault");
    assert_effort_bound(
        &h.ports.truth_for(Duration::from_millis(300)),
        shipped.safe_effort_fraction,
    );
    c.acquire_lease().unwrap();
    c.reset_fault().unwrap();
    state_where(&c, Duration::from_secs(10), "idle", |s| s.phase == IDLE);
}

#[test]
fn sigterm_in_every_phase_reaches_the_bounded_safe_state_and_exits_cleanly() {
    let _one = serial();
    let shipped = shipped_numbers();
    let dir = tempdir("term");
    // Idle, Preshape, Approach, Squeeze, Hold, Release: the daemon is stopped in each.
    for phase in 0..=5u32 {
        let rec = dir.join(format!("{phase}.mcap"));
        let (_sim, daemon, ports, _c) = again_after_stalls(|| {
            let prefix = unique(&format!("term{phase}"));
            let sim = Proc::spawn_in("/", &["sim", "--prefix", &prefix]);
            let daemon = support::serve_shipped(&prefix, Some(&rec));
            let ports = sim_ports(&prefix);
            let c = support::connect(&prefix, 13);
            c.acquire_lease().unwrap();
            let mut s = state_where(&c, Duration::from_secs(30), "a state", |s| {
                s.stats.cycles > 0
            });
            if phase > 0 {
                s = support::grasp_to(&c, if phase == 5 { HOLD } else { phase });
                if phase == 5 && s.phase == HOLD {
                    c.release().unwrap();
                    s = state_where(&c, Duration::from_secs(10), "release", |s| s.phase >= 5);
                }
            }
            (sim, daemon, ports, c).reached(s, phase)
        });
        daemon.signal(libc::SIGTERM);
        let out = daemon.wait(Duration::from_secs(30));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "phase {phase}: {err}");
        assert!(err.contains("finished"), "phase {phase}: {err}");
        // The last commands the drives got are the safe state's (or Idle's hold, which is
        // not a grasp): in a grasp phase every torque is within the bound.
        let truth = ports.truth_for(Duration::from_millis(40));
        if phase > 0 {
            assert_effort_bound(&truth, shipped.safe_effort_fraction);
        }
        // The recording replays bit for bit.
        let j = support::replay_json(&rec, &format!("phase {phase}"));
        assert_eq!(j["identical"], true, "phase {phase}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_daemon_stalled_longer_than_the_resend_interval_does_not_fault_on_the_resent_frame() {
    let _one = serial();
    let prefix = unique("sigstop");
    let _sim = Proc::spawn_in("/", &["sim", "--lockstep", "--prefix", &prefix]);
    let daemon = support::serve_shipped(&prefix, None);
    let c = support::connect(&prefix, 14);
    c.acquire_lease().unwrap();
    let plan = c.plan(&PlanRequest::named("door_mirror").unwrap()).unwrap();
    support::seat(&prefix, &plan);
    c.grasp(plan.plan_id).unwrap();
    let s = state_where(&c, Duration::from_secs(60), "Hold", |s| {
        s.phase == HOLD || s.phase == FAULT
    });
    assert_eq!(s.phase, HOLD, "reason {}", reason(s.reason));
    // 0.3 s stopped: the lockstep bus re-sends its last frame every 0.1 s meanwhile.
    daemon.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(300));
    daemon.signal(libc::SIGCONT);
    let t0 = Instant::now();
    let mut last = s;
    while t0.elapsed() < Duration::from_secs(1) {
        if let Ok(s) = c.wait_state(Duration::from_millis(100)) {
            assert_eq!(s.phase, HOLD, "reason {}: {:?}", reason(s.reason), s.stats);
            last = s;
        }
    }
    assert!(last.stats.duplicate_frames >= 1, "{:?}", last.stats);
    assert_eq!(last.stats.stale_frames, 0, "{:?}", last.stats);
    assert!(last.sequence > s.sequence + 100, "the bus went on");
}

/// A small deterministic generator for the campaign (SplitMix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

#[test]
fn a_fault_campaign_of_random_kills_leaves_a_defined_state_and_replayable_recordings() {
    let _one = serial();
    let seed = 0x5eed_2026_u64;
    let rounds = 6;
    let mut rng = Rng(seed);
    let dir = tempdir("campaign");
    let started = Instant::now();
    for round in 0..rounds {
        // Bounded in time: the campaign stops early rather than overrun CI.
        assert!(
            started.elapsed() < Duration::from_secs(600),
            "campaign too slow"
        );
        let victim = ["sim", "daemon", "client"][rng.below(3) as usize];
        let delay = Duration::from_millis(rng.below(2500));
        let what =
            format!("round {round} (seed {seed:#x}): {victim} killed {delay:?} into the grasp");
        let prefix = unique(&format!("camp{round}"));
        let rec = dir.join(format!("{round}.mcap"));
        let mut sim = Some(Proc::spawn_in("/", &["sim", "--prefix", &prefix]));
        let mut daemon = Some(support::serve_shipped(&prefix, Some(&rec)));
        let c = support::connect(&prefix, 20 + round);
        c.acquire_lease().unwrap();
        let plan = c.plan(&PlanRequest::named("door_mirror").unwrap()).unwrap();
        // A second client, in its own process, watching.
        let mut watcher = Some(Proc::spawn_in(
            "/",
            &["client", "--prefix", &prefix, "watch", "--seconds", "30"],
        ));
        support::seat(&prefix, &plan);
        c.grasp(plan.plan_id).unwrap();
        std::thread::sleep(delay);
        match victim {
            "sim" => sim.take().unwrap().kill(),
            "daemon" => daemon.take().unwrap().kill(),
            _ => watcher.take().unwrap().kill(),
        }
        // The survivors and a replacement: a defined state, no shared memory in the way.
        match victim {
            "sim" => {
                let s = state_where(&c, Duration::from_secs(10), "the fault", |s| {
                    s.phase == FAULT
                });
                assert_eq!(reason(s.reason), "stale feedback", "{what}");
                let _sim = Proc::spawn_in("/", &["sim", "--prefix", &prefix]);
                state_where(&c, Duration::from_secs(30), "idle on the new bus", |s| {
                    s.phase == IDLE
                });
            }
            "daemon" => {
                daemon = Some(support::serve_shipped(&prefix, None));
                let c2 = support::connect(&prefix, 40 + round);
                let s = state_where(&c2, Duration::from_secs(30), "the new daemon", |s| {
                    s.stats.cycles > 10
                });
                // Killed mid-grasp, the drives' watchdog bounded them: the new controller
                // starts in Fault (drive fault); killed before it commanded anything, Idle.
                assert!(
                    s.phase == FAULT && reason(s.reason) == "drive fault" || s.phase == IDLE,
                    "{what}: phase {} reason {}",
                    s.phase,
                    reason(s.reason)
                );
                c2.ping().unwrap();
            }
            _ => {
                // The hand goes on with the grasp: no fault from a client's death.
                let s = state_where(&c, Duration::from_secs(30), "the grasp", |s| {
                    s.phase == HOLD || s.phase == FAULT
                });
                assert_eq!(s.phase, HOLD, "{what}: reason {}", reason(s.reason));
            }
        }
        // Every process left stops on SIGTERM.
        for p in [daemon.take(), watcher.take()].into_iter().flatten() {
            p.signal(libc::SIGTERM);
            let _ = p.wait(Duration::from_secs(30));
        }
        drop(sim);
        // The recording replays, up to its last complete chunk when the daemon was killed.
        let j = support::replay_json(&rec, &what);
        assert_eq!(j["identical"], true, "{what}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_loop_prints_the_percentiles_of_a_held_grasp() {
    let _one = serial();
    let j = support::success_json(
        &support::ffd_from_root(&["bench-loop", "--seconds", "1", "--json"]),
        "bench-loop",
    );
    for h in ["latency", "period_error"] {
        let s = &j[h];
        // About 1000 frames in a second of Hold at 1 kHz; ordered percentiles.
        assert!(s["samples"].as_u64().unwrap() > 500, "{j:#}");
        let p: Vec<f64> = ["p50_us", "p99_us", "p99_9_us", "max_us"]
            .iter()
            .map(|k| s[k].as_f64().unwrap())
            .collect();
        assert!(p.windows(2).all(|w| w[0] <= w[1]), "{h}: {p:?}");
        let bins: u64 = j["histogram"][h]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_u64().unwrap())
            .sum();
        assert_eq!(
            bins,
            s["samples"].as_u64().unwrap(),
            "{h}: the histogram counts every sample"
        );
    }
}

#[test]
fn bench_loop_under_client_load_holds_and_answers_every_request() {
    let _one = serial();
    // 16 clients reading every state and 4 sending PINGs back to back for a second, while
    // the grasp holds, the RT thread on SCHED_FIFO (as a line runs it): the grasp holds and
    // every request gets its answer. This 2-vCPU VM stalls the loop for ~100 ms now and
    // then, more often under client load (BENCHMARKS.md); such a run ends in the safe state
    // (drive fault or stale feedback, with the lost frames reported) and is retried, at most
    // twice. Any other failure fails at once.
    let run = || {
        support::ffd_from_root(&[
            "bench-loop",
            "--seconds",
            "1",
            "--priority",
            "50",
            "--subscribers",
            "16",
            "--flooders",
            "4",
            "--json",
        ])
    };
    let stalled = |err: &str| {
        let gaps = err
            .split("sequence gaps ")
            .nth(1)
            .and_then(|t| t.split(',').next())
            .and_then(|n| n.trim().parse::<u64>().ok())
            .unwrap_or(0);
        (err.contains("(drive fault)") || err.contains("(stale feedback)")) && gaps >= 50
    };
    let mut out = run();
    for _ in 0..2 {
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        if out.status.success() || !stalled(&err) {
            break;
        }
        eprintln!("the loop met a stall of the machine and faulted safely ({err}); again");
        out = run();
    }
    let j = support::success_json(&out, "bench-loop under client load");
    let c = &j["clients"];
    assert_eq!(c["subscribers"], 16, "{j:#}");
    assert_eq!(c["failed_requests"], 0, "{j:#}");
    assert!(c["requests"].as_u64().unwrap() > 100, "{j:#}");
    assert!(c["states_read"].as_u64().unwrap() > 500, "{j:#}");
    assert_eq!(j["silent_bus_ticks"], 0, "{j:#}");
}
