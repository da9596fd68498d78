//! The RT thread: waits for each `BusFeedback` (the bus timeout by the daemon's own clock),
//! validates it, ticks ffctl through [`wire_map::step`], publishes the `BusCommand` and the
//! `HandState`, hands its state to the control and planner threads and its tick to the
//! recorder. Nothing in its loop allocates, locks or logs; it talks to the others through
//! lock-free rings (rtrb) and atomics.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ffctl::{Controller, Phase, Request};
use ffipc::{
    BusCommand, BusFeedback, BusMaster, HandState, LoopStats, Received, StatePublisher, bus_status,
};
use ffkin::Vec3;

use crate::record::{RequestRecord, StateSnapshot, TickFlags, TickRecord};

use super::DaemonError;
use super::timing::LoopTiming;
use super::{SharedCounters, config, wall_ns, wire_map};

/// What the control and planner threads send the RT thread.
// A grasp target is a few kilobytes held inline: boxing it would allocate per request.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum RtMessage {
    /// A request for the controller (applied at the next tick that has none).
    Request(Request),
    /// New gravity in Σh, m/s².
    Gravity([f64; 3]),
    /// The lease holder (for the state).
    Lease(u64),
    /// ξ of the active plan at the current gravity, N.
    Xi(f64),
}

/// SCHED_FIFO and CPU affinity for the RT thread, when configured and permitted (one
/// warning otherwise); the SCHED_FIFO priority it got, 0 for the normal scheduler.
pub(super) fn rt_setup(rt: &config::RtSection) -> u32 {
    ffipc::sched::setup_rt_thread("ffd", rt.priority, usize::try_from(rt.cpu).ok())
}

pub(super) struct Rt {
    pub(super) controller: Controller,
    pub(super) bus: BusMaster,
    pub(super) state_pub: StatePublisher,
    /// Each cycle's state for the control and planner threads (in process: they need not
    /// read the daemon's own state service back over shared memory).
    pub(super) status_out: [rtrb::Producer<HandState>; 2],
    pub(super) inbox: [rtrb::Consumer<RtMessage>; 2],
    pub(super) ticks: Option<rtrb::Producer<TickRecord>>,
    pub(super) requests: Option<rtrb::Producer<RequestRecord>>,
    /// The live view's ring and its decimation: every N-th tick goes to it.
    pub(super) live: Option<(rtrb::Producer<TickRecord>, u64)>,
    /// The controller's state for the recorder at a file boundary (asked for through
    /// `SharedCounters::snapshot_wanted`).
    pub(super) snapshots: Option<rtrb::Producer<StateSnapshot>>,
    pub(super) counters: Arc<SharedCounters>,
    pub(super) gravity: [f64; 3],
    pub(super) lease: u64,
    pub(super) xi: f64,
    pub(super) stats: LoopStats,
    pub(super) timing: LoopTiming,
    pub(super) period_ns: u64,
    pub(super) timeout: Duration,
    pub(super) deadline_ns: u64,
    pub(super) initial: Option<ffctl::ControllerState>,
    /// The last real frame ticked on.
    pub(super) last: Option<BusFeedback>,
    /// When it was received (daemon's monotonic clock).
    pub(super) last_received: Option<Instant>,
    /// When the bus last showed life or was last declared silent: the next silent tick is
    /// due a bus timeout after it.
    pub(super) last_event: Option<Instant>,
    /// The last command published (sent again for a repeated frame).
    pub(super) last_command: Option<BusCommand>,
    pub(super) command_sequence: u64,
    pub(super) pending: Option<Request>,
    /// Lockstep: the planner's ring of cycles whose force re-solve is due.
    pub(super) lockstep_due: rtrb::Producer<HandState>,
    /// Lockstep: bus time between two re-solves, ns (`[planner] replan_hz`).
    pub(super) resolve_period_ns: u64,
    /// Lockstep: the bus stamp from which the next re-solve is due, ns.
    pub(super) next_resolve_ns: u64,
    /// Lockstep: the planner's answer awaited before the next tick
    /// (`SharedCounters::resolved_stamp` at least this).
    pub(super) awaiting_resolve: Option<u64>,
    /// The daemon's stop (the planner stops with it: no answer is awaited then).
    pub(super) stop: Arc<AtomicBool>,
}

/// How long the RT thread looks for a lockstep bus's next frame before it sleeps on the event
/// (the simulator's step and publish: about 100 µs for the door mirror).
const LOCKSTEP_POLL: Duration = Duration::from_micros(300);

/// The longest a lockstep tick waits for the planner's re-solve (a planner busy with a long
/// PLAN of another client's): then it goes on without, as a real-time bus would.
const LOCKSTEP_RESOLVE_WAIT: Duration = Duration::from_secs(10);

impl Rt {
    pub(super) fn run(&mut self, stop: &AtomicBool) -> Result<(), DaemonError> {
        self.initial = Some(self.controller.snapshot());
        let mut stopping_since: Option<u64> = None;
        loop {
            if stop.load(Ordering::Acquire) && stopping_since.is_none() {
                stopping_since = Some(self.stats.cycles);
                // The safe state first: the last commands the bus gets hold the hand.
                let phase = self.controller.status().phase;
                if !matches!(phase, Phase::Idle | Phase::Fault) {
                    self.force_request(Request::Abort);
                }
            }
            if let Some(since) = stopping_since {
                // The planner stops too: a lockstep tick waits for it no more.
                self.awaiting_resolve = None;
                // 100 more cycles carry the safe state to the drives; a bus that never spoke,
                // or is silent once the safe state's tick ran, has nobody to carry it to.
                let ran = self.stats.cycles > since;
                let silent = self
                    .last_received
                    .is_none_or(|t| t.elapsed() >= self.timeout);
                if self.last.is_none() || self.stats.cycles >= since + 100 || ran && silent {
                    return Ok(());
                }
            }
            // The bus timeout runs from the last sign of life (or the last silent tick), by
            // the daemon's own clock: bad frames and repeats do not reset it.
            let wait = self
                .last_event
                .map_or(self.timeout, |t| self.timeout.saturating_sub(t.elapsed()));
            // A lockstep bus answers within the simulator's step: looked for, not slept on.
            let lockstep = self
                .last
                .is_some_and(|f| f.bus_status & bus_status::LOCKSTEP != 0);
            let next = if lockstep {
                self.bus.poll_feedback(LOCKSTEP_POLL, wait)
            } else {
                self.bus.wait_feedback(wait)
            };
            match next {
                Ok(Some(Received::Frame(fb))) => self.on_frame(&fb, Instant::now()),
                Ok(Some(Received::Bad(_))) => self.stats.bad_frames += 1,
                Ok(None) => self.silent_bus(),
                // A signal woke the wait — SIGCONT after SIGSTOP as well as SIGTERM: the main
                // thread's check of the termination request is what stops the loop.
                Err(ffipc::IpcError::Interrupted) => {}
                Err(e) => return Err(DaemonError::Bus(e)),
            }
        }
    }

    /// Puts a request at the front of the next tick (the stop's Abort).
    fn force_request(&mut self, r: Request) {
        self.pending = Some(r);
    }

    /// No frame for the bus timeout by the daemon's clock: a tick on the last frame with
    /// `bus_silent`, so the controller declares stale feedback, integrates nothing and
    /// commands its safe state (recorded like any tick, with its flag). Repeated every bus
    /// timeout while the silence lasts, so the state stream goes on.
    fn silent_bus(&mut self) {
        // Before the first frame there is no bus to be late.
        let Some(fb) = self.last else {
            return;
        };
        let now = Instant::now();
        self.last_event = Some(now);
        self.stats.stale_frames += 1;
        self.stats.deadline_misses += 1;
        self.cycle(
            &fb,
            now,
            TickFlags {
                restarted: false,
                bus_silent: true,
            },
        );
    }

    /// A frame from the bus: a repeat of the last one is answered with the last command; a
    /// count that went backwards is a new bus session; anything else is the next cycle.
    fn on_frame(&mut self, frame: &BusFeedback, received: Instant) {
        self.last_event = Some(received);
        let mut flags = TickFlags::default();
        if let Some(last) = &self.last {
            if frame.sequence == last.sequence {
                // A lockstep bus re-sends its last frame while our command is late (or was
                // lost): the cycle was ticked already, so the answer is the same command.
                self.stats.duplicate_frames += 1;
                if let Some(cmd) = &self.last_command {
                    if self.bus.publish(cmd).is_err() {
                        self.stats.publish_failures += 1;
                    }
                }
                return;
            }
            if frame.sequence < last.sequence {
                // One publisher and a FIFO transport cannot reorder: a count that went
                // backwards is a restarted simulator or driver, and the controller starts
                // from its initial state.
                if let Some(init) = self.initial {
                    self.controller.restore(init);
                }
                flags.restarted = true;
            } else if frame.sequence == last.sequence + 1
                && frame.bus_status & bus_status::LOCKSTEP == 0
            {
                if let Some(t) = self.last_received {
                    let period = received.duration_since(t).as_nanos() as u64;
                    let error = period.abs_diff(self.period_ns);
                    self.timing.period_error.record(error);
                    self.stats.max_jitter_ns = self.stats.max_jitter_ns.max(error);
                }
            }
        }
        self.last_received = Some(received);
        self.cycle(frame, received, flags);
        self.last = Some(*frame);
    }
}

impl Rt {
    /// Takes what the other threads sent: gravity, lease and ξ at once, at most one
    /// controller request per tick (the rest wait in the rings, in order).
    fn drain_inbox(&mut self) {
        for k in 0..self.inbox.len() {
            while let Ok(m) = self.inbox[k].peek() {
                if matches!(m, RtMessage::Request(_)) && self.pending.is_some() {
                    break;
                }
                let Ok(m) = self.inbox[k].pop() else {
                    break;
                };
                match m {
                    RtMessage::Request(r) => {
                        if matches!(r, Request::UpdateForces(_)) {
                            self.stats.replans += 1;
                        }
                        self.pending = Some(r);
                    }
                    RtMessage::Gravity(g) => self.gravity = g,
                    RtMessage::Lease(l) => self.lease = l,
                    RtMessage::Xi(x) => self.xi = x,
                }
            }
        }
    }

    /// Lockstep: waits (sleeping) for the planner's answer to the last due re-solve, so that
    /// its forces reach the controller on the same tick every run.
    fn await_resolve(&mut self) {
        let Some(want) = self.awaiting_resolve.take() else {
            return;
        };
        let start = Instant::now();
        while self.counters.resolved_stamp.load(Ordering::Acquire) < want
            && start.elapsed() < LOCKSTEP_RESOLVE_WAIT
            && !self.stop.load(Ordering::Acquire)
        {
            std::thread::sleep(Duration::from_micros(20));
        }
        // The wait was the daemon's, not the bus's silence: the bus timeout runs from now.
        self.last_event = Some(Instant::now());
    }

    /// One control cycle on `frame`.
    fn cycle(&mut self, frame: &BusFeedback, received: Instant, flags: TickFlags) {
        if self.counters.restart_timing.load(Ordering::Relaxed)
            && self.counters.restart_timing.swap(false, Ordering::AcqRel)
        {
            self.timing.clear();
        }
        self.await_resolve();
        self.drain_inbox();
        let request = self.pending.take().unwrap_or(Request::None);
        let inputs = ffctl::Inputs {
            request,
            gravity_hand: Vec3::from(self.gravity),
            bus_silent: flags.bus_silent,
        };
        let cycle = self.stats.cycles;
        if self.counters.snapshot_wanted.load(Ordering::Relaxed)
            && self.counters.snapshot_wanted.swap(false, Ordering::AcqRel)
        {
            if let (Some(out), Some(initial)) = (&mut self.snapshots, self.initial) {
                // A copy into a preallocated ring: no allocation on this thread.
                let _ = out.push(StateSnapshot {
                    before_cycle: cycle,
                    command_sequence: self.command_sequence,
                    initial,
                    current: self.controller.snapshot(),
                });
            }
        }
        self.command_sequence += 1;
        let bus_cmd = wire_map::step(&mut self.controller, frame, &inputs, self.command_sequence);
        if self.bus.publish(&bus_cmd).is_err() {
            self.stats.publish_failures += 1;
        }
        self.last_command = Some(bus_cmd);
        let latency = received.elapsed().as_nanos() as u64;
        self.stats.cycles += 1;
        if !flags.bus_silent {
            self.timing.latency.record(latency);
            self.stats.last_cycle_ns = latency;
            self.stats.max_cycle_ns = self.stats.max_cycle_ns.max(latency);
            // A lockstep bus waits for its command: it has no deadline.
            if frame.bus_status & bus_status::LOCKSTEP == 0 && latency > self.deadline_ns {
                self.stats.deadline_misses += 1;
            }
        }
        let status = *self.controller.status();
        self.stats.sequence_gaps = status.counters.sequence_gaps;
        self.stats.bad_requests =
            self.counters.bad_requests.load(Ordering::Relaxed) + status.counters.requests_refused;
        self.counters
            .controller_refused
            .store(status.counters.requests_refused, Ordering::Relaxed);
        let state = wire_map::hand_state(
            frame,
            &status,
            &self.gravity,
            self.xi,
            self.lease,
            &self.stats,
        );
        if self.state_pub.publish(&state).is_err() {
            self.stats.publish_failures += 1;
        }
        for out in &mut self.status_out {
            // A full ring: that thread has not looked for a while; it reads the newest it
            // finds when it does (a few cycles old at worst, as over shared memory).
            let _ = out.push(state);
        }
        // Only while a grasp is squeezed or held: the planner re-solves nothing else, and a
        // PLAN in flight then does not stall the bus.
        if !flags.bus_silent
            && frame.bus_status & bus_status::LOCKSTEP != 0
            && matches!(status.phase, Phase::Squeeze | Phase::Hold)
            && frame.stamp_ns >= self.next_resolve_ns
        {
            // A lockstep bus: the re-solve for gravity is due by bus time; its forces apply
            // from the next tick, which waits for them.
            self.next_resolve_ns =
                (frame.stamp_ns / self.resolve_period_ns + 1) * self.resolve_period_ns;
            if self.lockstep_due.push(state).is_ok() {
                self.awaiting_resolve = Some(frame.stamp_ns + 1);
            }
        }
        self.counters
            .cycles
            .store(self.stats.cycles, Ordering::Relaxed);
        self.counters.phase.store(
            u64::from(wire_map::phase_code(status.phase)),
            Ordering::Relaxed,
        );
        let live_due = self
            .live
            .as_ref()
            .is_some_and(|(_, every)| cycle % every == 0);
        if self.ticks.is_none() && !live_due {
            return;
        }
        let has_request = self.ticks.is_some()
            && !matches!(request, Request::None)
            && self.requests.as_mut().is_some_and(|r| {
                r.push(RequestRecord {
                    sequence: frame.sequence,
                    request,
                })
                .is_ok()
            });
        let record = TickRecord {
            feedback: *frame,
            command: bus_cmd,
            state,
            gravity: self.gravity,
            has_request,
            flags,
            wall_ns: wall_ns(),
            cycle,
        };
        if let Some(ticks) = &mut self.ticks {
            if ticks.push(record).is_err() {
                self.stats.recorder_drops += 1;
            }
        }
        if let Some((live, _)) = self.live.as_mut().filter(|_| live_due) {
            if live.push(record).is_err() {
                self.counters.live_drops.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}
