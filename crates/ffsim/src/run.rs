//! The simulator process: the bus loop over iceoryx2 in real time or lockstep.

use std::time::{Duration, Instant};

use ffipc::{
    BusDrive, IpcError, Received, ServiceNames, SimControlServer, SimResponse, TruthPublisher,
    WIRE_VERSION, fixed_str_lossy, response_status, sim_request_code,
};

use crate::config::{BusConfig, BusMode};
use crate::mujoco::MujocoError;
use crate::sim::{Fate, Simulator};

/// Why a run ended early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Shared memory.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The MuJoCo physics failed (its process ended, or its step diverged).
    #[error(transparent)]
    Physics(#[from] MujocoError),
}

/// How long a lockstep bus looks for its command before it sleeps on the event: the daemon
/// answers in tens of microseconds, a wake-up through the kernel costs as much again.
const LOCKSTEP_POLL: Duration = Duration::from_micros(300);

/// How often a held lockstep bus looks for requests.
const HELD_POLL: Duration = Duration::from_micros(20);

/// Counters of one run (printed at exit).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunStats {
    /// Bus cycles run.
    pub cycles: u64,
    /// Feedback frames published.
    pub published: u64,
    /// Frames dropped or withheld by faults.
    pub withheld: u64,
    /// Commands applied.
    pub commands: u64,
    /// Command frames that failed validation.
    pub bad_commands: u64,
    /// Cycles without a fresh command (real time) or re-sent feedback (lockstep).
    pub missed_commands: u64,
    /// Real time: cycles that started late by more than a period.
    pub overruns: u64,
    /// Real time: the longest a cycle's work took (requests, commands, physics, publish), µs.
    pub longest_cycle_us: u64,
    /// Real time: the latest a cycle started after its due time, µs.
    pub latest_start_us: u64,
}

/// The ports of a running simulator.
pub struct Ports {
    node: ffipc::IpcNode,
    bus: BusDrive,
    truth: TruthPublisher,
    control: SimControlServer,
}

impl Ports {
    /// Opens the bus, truth and sim-control services under `prefix` (after cleaning what dead
    /// processes left).
    pub fn open(prefix: &str) -> Result<(Self, u64), IpcError> {
        let names = ServiceNames::new(prefix)?;
        let (node, cleaned) = ffipc::node("ffsim", ffipc::Signals::Handle)?;
        // The single feedback writer's place may still be held by a killed predecessor that
        // another process is cleaning up: retry for a second before giving up.
        let mut tries = 0;
        let bus = loop {
            match BusDrive::new(&node, &names) {
                Err(IpcError::Port { .. }) if tries < 10 => {
                    tries += 1;
                    std::thread::sleep(Duration::from_millis(100));
                    node.blocking_cleanup_dead_nodes(Duration::from_millis(100));
                }
                other => break other?,
            }
        };
        let truth = TruthPublisher::new(&node, &names)?;
        let control = SimControlServer::new(&node, &names)?;
        Ok((
            Self {
                node,
                bus,
                truth,
                control,
            },
            cleaned,
        ))
    }
}

fn publish(
    ports: &Ports,
    sim: &mut Simulator,
    stats: &mut RunStats,
    realtime: bool,
) -> Result<bool, IpcError> {
    let fb = sim.feedback();
    match sim.fate() {
        Fate::Publish { delay_ms } => {
            if realtime && delay_ms > 0.0 {
                std::thread::sleep(Duration::from_secs_f64(delay_ms * 1e-3));
            }
            ports.bus.publish(&fb)?;
            stats.published += 1;
            ports.truth.publish(&sim.truth())?;
            Ok(true)
        }
        Fate::Dropped | Fate::Stalled => {
            stats.withheld += 1;
            ports.truth.publish(&sim.truth())?;
            Ok(false)
        }
    }
}

fn serve_requests(ports: &Ports, sim: &mut Simulator) -> Result<(), IpcError> {
    while let Some(req) = ports.control.try_receive()? {
        let mut resp = SimResponse {
            version: WIRE_VERSION,
            code: req.frame.code,
            ..SimResponse::default()
        };
        match req.request {
            Err(e) => {
                resp.status = response_status::BAD_REQUEST;
                resp.message = fixed_str_lossy(&e.to_string());
            }
            Ok(()) => match req.frame.code {
                sim_request_code::START_SCENARIO => sim.start_scenario(),
                sim_request_code::INJECT_FAULT => {
                    let f = &req.frame;
                    if let Err(e) = sim.inject(f.fault_kind, f.axis, f.duration_s, f.value) {
                        resp.status = response_status::BAD_REQUEST;
                        resp.message = fixed_str_lossy(&e);
                    }
                }
                sim_request_code::CLEAR_FAULTS => sim.clear_faults(),
                sim_request_code::SEAT => {
                    let f = &req.frame;
                    let [w, x, y, z] = f.rotation_wxyz;
                    let rotation = nalgebra::UnitQuaternion::from_quaternion(
                        nalgebra::Quaternion::new(w, x, y, z),
                    );
                    if let Err(e) = sim.seat((ffkin::Vec3::from(f.position_mm), rotation)) {
                        resp.status = response_status::BAD_REQUEST;
                        resp.message = fixed_str_lossy(&e.to_string());
                    }
                }
                sim_request_code::RUN_UNTIL => {
                    if let Err(e) = sim.run_until(req.frame.value) {
                        resp.status = response_status::BAD_REQUEST;
                        resp.message = fixed_str_lossy(&e.to_string());
                    }
                }
                _ => {}
            },
        }
        resp.held = u32::from(sim.held());
        resp.seated = u32::from(sim.seated());
        resp.sim_time_s = sim.time_s();
        resp.scenario_running = u32::from(sim.scenario_time_s().is_some());
        resp.scenario_time_s = sim.scenario_time_s().unwrap_or(0.0);
        resp.scenario_length_s = sim.scenario_length_s();
        req.respond(&resp)?;
    }
    Ok(())
}

/// Runs the bus until SIGINT/SIGTERM or `duration_s` of bus time (0: no limit).
pub fn run(
    ports: &Ports,
    sim: &mut Simulator,
    bus: &BusConfig,
    duration_s: f64,
) -> Result<RunStats, RunError> {
    let resend_s = bus.resend_s;
    let mut stats = RunStats::default();
    let period = Duration::from_nanos(sim.period_ns());
    let done = |sim: &Simulator| duration_s > 0.0 && sim.time_s() >= duration_s;
    match bus.mode {
        BusMode::Lockstep => {
            let mut published = publish(ports, sim, &mut stats, false)?;
            let mut last_sent = Instant::now();
            let wall_start = Instant::now();
            while !done(sim) && !ffipc::termination_requested(&ports.node) {
                serve_requests(ports, sim)?;
                if published {
                    // Wait for the command that answers this feedback; re-send if it is slow.
                    let seq = sim.sequence();
                    match ports
                        .bus
                        .poll_command(LOCKSTEP_POLL, Duration::from_millis(10))
                    {
                        Ok(Some(Received::Frame(c))) if c.answers_sequence == seq => {
                            sim.apply(&c);
                            stats.commands += 1;
                        }
                        Ok(Some(Received::Frame(_))) => continue, // an older cycle's answer
                        Ok(Some(Received::Bad(_))) => {
                            stats.bad_commands += 1;
                            continue;
                        }
                        Ok(None) => {
                            if last_sent.elapsed().as_secs_f64() >= resend_s {
                                let truth = sim.truth();
                                ports.bus.publish(&sim.last_feedback())?;
                                ports.truth.publish(&truth)?;
                                stats.missed_commands += 1;
                                last_sent = Instant::now();
                            }
                            continue;
                        }
                        // A signal woke the wait (SIGCONT after SIGSTOP, too): the loop's
                        // own check of the termination request decides whether to stop.
                        Err(IpcError::Interrupted) => continue,
                        Err(e) => return Err(e.into()),
                    }
                } else {
                    sim.command_missed();
                }
                // Held at a RUN_UNTIL time: serve requests (the next RUN_UNTIL among them)
                // and keep the daemon's bus timeout fed with the last frame.
                // The next RUN_UNTIL comes within the demo's sample: looked for, then slept for.
                let held_since = Instant::now();
                while sim.held() && !ffipc::termination_requested(&ports.node) {
                    serve_requests(ports, sim)?;
                    if last_sent.elapsed().as_secs_f64() >= resend_s {
                        ports.bus.publish(&sim.last_feedback())?;
                        ports.truth.publish(&sim.truth())?;
                        last_sent = Instant::now();
                    }
                    if held_since.elapsed() < LOCKSTEP_POLL {
                        std::thread::yield_now();
                    } else {
                        std::thread::sleep(HELD_POLL);
                    }
                }
                if sim.held() {
                    break;
                }
                sim.advance()?;
                stats.cycles += 1;
                if bus.max_speed > 0.0 {
                    // No faster than max_speed × the wall clock.
                    let due = Duration::from_secs_f64(sim.time_s() / bus.max_speed);
                    if let Some(ahead) = due.checked_sub(wall_start.elapsed()) {
                        std::thread::sleep(ahead);
                    }
                }
                published = publish(ports, sim, &mut stats, false)?;
                last_sent = Instant::now();
            }
        }
        BusMode::Realtime => {
            let start = Instant::now();
            let mut next = start;
            let mut fresh = false;
            publish(ports, sim, &mut stats, true)?;
            while !done(sim) && !ffipc::termination_requested(&ports.node) {
                next += period;
                let due = next;
                let now = Instant::now();
                if now < next {
                    std::thread::sleep(next - now);
                } else if now - next > period {
                    stats.overruns += 1;
                    next = now; // do not try to catch up a burst of cycles
                }
                let work = Instant::now();
                stats.latest_start_us = stats
                    .latest_start_us
                    .max(work.saturating_duration_since(due).as_micros() as u64);
                serve_requests(ports, sim)?;
                while let Some(r) = ports.bus.try_command()? {
                    match r {
                        Received::Frame(c) => {
                            sim.apply(&c);
                            stats.commands += 1;
                            fresh = true;
                        }
                        Received::Bad(_) => stats.bad_commands += 1,
                    }
                }
                if !fresh {
                    sim.command_missed();
                    stats.missed_commands += 1;
                }
                fresh = false;
                sim.advance()?;
                stats.cycles += 1;
                publish(ports, sim, &mut stats, true)?;
                stats.longest_cycle_us = stats
                    .longest_cycle_us
                    .max(work.elapsed().as_micros() as u64);
            }
        }
    }
    Ok(stats)
}
