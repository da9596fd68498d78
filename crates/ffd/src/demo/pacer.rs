//! How the demo takes its samples of the pick. On a real-time bus: the daemon's newest state
//! and the simulator's newest truth, as they come. On a lockstep bus: the bus is held every
//! [`LOCKSTEP_STEP_S`] of bus time (the simulator's RUN_UNTIL) and the demo reads the state
//! and the truth of exactly that cycle, then acts as the arm (orientation, start, release)
//! before it lets the bus go on. Every sample, every request and every figure then falls on
//! the same cycle each run, however loaded the machine: a lockstep pick is deterministic at
//! any speed. The bus also stands still while PLAN is in flight, so planning and physics do
//! not compete for the cores.

use std::time::{Duration, Instant};

use ffipc::{Client, HandState, SimControl, SimTruth, TruthSubscriber};

/// Bus time between two samples of a lockstep pick, s.
pub(super) const LOCKSTEP_STEP_S: f64 = 0.01;

/// The longest the demo waits for the state or truth of a cycle, s.
const SAMPLE_WAIT: Duration = Duration::from_secs(10);

/// Where the next sample comes from.
pub(super) enum Pacer {
    /// Real time: the newest state and truth.
    Free,
    /// Lockstep: the bus held at each multiple of [`LOCKSTEP_STEP_S`].
    Lockstep {
        /// The next hold, in steps of bus time.
        next_step: u64,
    },
}

impl Pacer {
    /// The next sample: the daemon's state and the simulator's truth of its cycle (the
    /// newest truth on a real-time bus, `None` before the first).
    pub(super) fn next(
        &mut self,
        client: &Client,
        sim: &SimControl,
        truth: &TruthSubscriber,
        last_truth: Option<SimTruth>,
        bad: &mut u64,
    ) -> Result<(HandState, Option<SimTruth>), String> {
        match self {
            Pacer::Free => {
                let s = client
                    .wait_state(Duration::from_secs(5))
                    .map_err(|_| "the daemon stopped publishing its state".to_string())?;
                let t = truth.latest(bad).map_err(|e| e.to_string())?;
                Ok((s, t.or(last_truth)))
            }
            Pacer::Lockstep { next_step } => {
                *next_step += 1;
                let until_ns = *next_step * (LOCKSTEP_STEP_S * 1e9).round() as u64;
                sim.run_until(until_ns as f64 * 1e-9)
                    .map_err(|e| format!("the simulator refused to run on: {e}"))?;
                let s = wait_stamp(until_ns, || {
                    client.state().ok().flatten().map(|s| (s.stamp_ns, s))
                })
                .ok_or("the daemon stopped publishing its state")?;
                let before = *bad;
                let t = wait_stamp(until_ns, || {
                    truth.latest(bad).ok().flatten().map(|t| (t.stamp_ns, t))
                })
                .ok_or_else(|| {
                    if *bad > before {
                        "the simulator's truth failed validation: its physics diverged".to_string()
                    } else {
                        "the simulator stopped publishing its truth".to_string()
                    }
                })?;
                Ok((s, Some(t)))
            }
        }
    }

    /// Before the first sample of a lockstep pick: the state of the first hold, where the
    /// bus stands while the demo plans (`None` on a real-time bus: nothing to wait for). The
    /// state of bus time 0, where the paused bus starts, may have reached the client before it
    /// subscribed: the first hold is one step on.
    pub(super) fn first(
        &mut self,
        client: &Client,
        sim: &SimControl,
        truth: &TruthSubscriber,
        bad: &mut u64,
    ) -> Result<Option<HandState>, String> {
        match self {
            Pacer::Free => Ok(None),
            Pacer::Lockstep { .. } => self
                .next(client, sim, truth, None, bad)
                .map(|(s, _)| Some(s)),
        }
    }
}

/// Polls `read` until it gives a value stamped `stamp_ns` or later (a held bus gives no later
/// one), for at most [`SAMPLE_WAIT`].
fn wait_stamp<T>(stamp_ns: u64, mut read: impl FnMut() -> Option<(u64, T)>) -> Option<T> {
    let start = Instant::now();
    loop {
        if let Some((stamp, v)) = read() {
            if stamp >= stamp_ns {
                return Some(v);
            }
        }
        let waited = start.elapsed();
        if waited > SAMPLE_WAIT {
            return None;
        }
        // The cycle is tens of microseconds away: looked for (yielding the core), then slept for.
        if waited < Duration::from_micros(300) {
            std::thread::yield_now();
        } else {
            std::thread::sleep(Duration::from_micros(10));
        }
    }
}
