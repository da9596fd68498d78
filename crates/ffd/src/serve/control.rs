//! The control thread: the client API of docs/wire.md over iceoryx2 request-response, the
//! control lease, PLAN handed to the planner thread, motion requests to the RT thread.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use ffctl::Request;
use ffipc::{ClientOrigin, ControlResponse, ControlServer, HandState, response_status};

use super::config::AbortFrom;
use super::planner::{ExecutablePlan, PlanDone, PlannerJob};
use super::recorder::PlanLog;
use super::rt::RtMessage;
use super::{DaemonConfig, SharedCounters, wire_map};
use crate::foxglove::PlanScene;

/// The control lease. It belongs to the client *port* that took it — iceoryx2's identity
/// of the connection, which a client cannot write into a request — not to the `client_id`
/// field, which any client may copy: a request with the holder's id from another port is
/// refused. A lease ends when its holder gives it back, sends nothing for the timeout, or its
/// port is gone (the process exited or dropped its client).
struct Lease {
    held: Option<Holder>,
    timeout: Duration,
}

#[derive(Clone, Copy)]
struct Holder {
    origin: ClientOrigin,
    /// The holder's own id, reported to everyone as `lease_holder`.
    client_id: u64,
    renewed: Instant,
}

impl Lease {
    /// The holder's client id, 0 for none.
    fn holder(&self) -> u64 {
        self.held.map_or(0, |h| h.client_id)
    }

    /// True if the lease is the request's port's.
    fn held_by(&self, origin: ClientOrigin) -> bool {
        self.held.is_some_and(|h| h.origin == origin)
    }

    /// Drops a lease whose holder sent nothing for the timeout or whose port is gone; true
    /// if it just ended.
    fn expire(&mut self, connected: impl Fn(ClientOrigin) -> bool) -> bool {
        let ended = self
            .held
            .is_some_and(|h| h.renewed.elapsed() > self.timeout || !connected(h.origin));
        if ended {
            self.held = None;
        }
        ended
    }

    /// Any request of the holder's port renews it.
    fn renew(&mut self, origin: ClientOrigin) {
        if let Some(h) = &mut self.held {
            if h.origin == origin {
                h.renewed = Instant::now();
            }
        }
    }

    /// Taken if free or already this port's.
    fn acquire(&mut self, origin: ClientOrigin, client_id: u64) -> bool {
        let free = self.held.is_none() || self.held_by(origin);
        if free {
            self.held = Some(Holder {
                origin,
                client_id,
                renewed: Instant::now(),
            });
        }
        free
    }

    /// Given back by its holder's port only.
    fn release(&mut self, origin: ClientOrigin) -> bool {
        let mine = self.held_by(origin);
        if mine {
            self.held = None;
        }
        mine
    }
}

/// Answers requests, and counts each refusal once, here and nowhere else: a refusal — the
/// request was bad or not allowed now (BAD_REQUEST, LEASE_HELD, UNKNOWN_OBJECT, UNKNOWN_PLAN,
/// REFUSED, BUSY) — goes into `LoopStats.bad_requests` and into the per-kind
/// [`ffipc::Refusals`] every response carries. PLAN_FAILED (a well-formed question whose
/// answer is no grasp) and INTERNAL are not refusals.
struct Answers<'a> {
    counters: &'a SharedCounters,
    refusals: ffipc::Refusals,
}

impl Answers<'_> {
    fn answer(&mut self, incoming: ffipc::ControlIncoming, resp: &ControlResponse) {
        if ffipc::Refusals::is_refusal(resp.status) {
            self.counters.bad_requests.fetch_add(1, Ordering::Relaxed);
            self.refusals
                .count(incoming.frame.code, resp.status, incoming.frame.client_id);
        }
        self.refusals.by_controller = self.counters.controller_refused.load(Ordering::Relaxed);
        let resp = ControlResponse {
            refusals: self.refusals,
            ..*resp
        };
        // The client may have gone; that is not the server's error.
        let _ = incoming.respond(&resp);
    }
}

/// The control thread: the request-response server of docs/wire.md with the lease. PLAN
/// goes to the planner and is answered when done; motion requests go to the RT ring.
pub(super) struct ControlThread<'a> {
    pub server: &'a ControlServer,
    /// The RT thread's latest state, in process.
    pub status: rtrb::Consumer<HandState>,
    pub to_rt: rtrb::Producer<RtMessage>,
    pub jobs: mpsc::Sender<PlannerJob>,
    pub done: mpsc::Receiver<PlanDone>,
    pub plan_log: mpsc::Sender<PlanLog>,
    /// Plans for the live view, when it runs.
    pub live_plans: Option<mpsc::Sender<Arc<PlanScene>>>,
    pub counters: &'a SharedCounters,
    pub cfg: &'a DaemonConfig,
}

/// The newest state in `ring`, or `latest` if nothing came.
pub(super) fn newest(ring: &mut rtrb::Consumer<HandState>, latest: &mut HandState) {
    while let Ok(s) = ring.pop() {
        *latest = s;
    }
}

impl ControlThread<'_> {
    /// Serves until `stop`.
    pub fn run(self, stop: &AtomicBool) {
        use ffipc::ClientRequest as R;
        let ControlThread {
            server,
            mut status,
            mut to_rt,
            jobs,
            done,
            plan_log,
            live_plans,
            counters,
            cfg,
        } = self;
        let mut answers = Answers {
            counters,
            refusals: ffipc::Refusals::default(),
        };
        let mut latest = HandState::default();
        let mut lease = Lease {
            held: None,
            timeout: Duration::from_secs_f64(cfg.lease_timeout_s),
        };
        let mut plans: HashMap<u32, Arc<ExecutablePlan>> = HashMap::new();
        let mut next_plan_id = 1u32;
        let mut waiting: Vec<(u32, ffipc::ControlIncoming, ControlResponse)> = Vec::new();
        // A planner answer taken while waiting for one (below), handled first.
        let mut early: Option<PlanDone> = None;
        while !stop.load(Ordering::Acquire) {
            let answers_in = early
                .take()
                .into_iter()
                .chain(std::iter::from_fn(|| done.try_recv().ok()));
            for d in answers_in {
                if let Some(pos) = waiting.iter().position(|(id, _, _)| *id == d.plan_id) {
                    let (_, incoming, base) = waiting.swap_remove(pos);
                    let resp = match d.result {
                        Ok(plan) => {
                            let _ = plan_log.send(PlanLog {
                                json: plan.json.clone(),
                                scene: plan.scene.clone(),
                            });
                            if let Some(live) = &live_plans {
                                let _ = live.send(plan.scene.clone());
                            }
                            let r = ControlResponse {
                                code: base.code,
                                request_id: base.request_id,
                                phase: latest.phase,
                                reason: latest.reason,
                                lease_holder: base.lease_holder,
                                stats: latest.stats,
                                ..plan.response
                            };
                            plans.insert(plan.plan_id, plan);
                            r
                        }
                        Err((status, msg)) => base.with_error(status, &msg),
                    };
                    answers.answer(incoming, &resp);
                }
            }
            newest(&mut status, &mut latest);
            if lease.expire(|o| server.is_connected(o)) {
                let _ = to_rt.push(RtMessage::Lease(0));
            }
            // While a PLAN is out, wait on the planner's answer (one from the cache or the
            // database comes within a millisecond) and look for requests between: the
            // listener's wait, measured, oversleeps a short timeout by milliseconds.
            let next = if waiting.is_empty() {
                server.wait(Duration::from_millis(5))
            } else {
                match server.try_receive() {
                    Ok(None) => {
                        match done.recv_timeout(Duration::from_millis(1)) {
                            Ok(d) => early = Some(d),
                            Err(mpsc::RecvTimeoutError::Timeout) => {}
                            // The planner is gone (the daemon is stopping): no busy loop.
                            Err(mpsc::RecvTimeoutError::Disconnected) => {
                                std::thread::sleep(Duration::from_millis(1));
                            }
                        }
                        continue;
                    }
                    other => other,
                }
            };
            let incoming = match next {
                Ok(Some(i)) => i,
                Ok(None) => continue,
                Err(_) => {
                    std::thread::sleep(Duration::from_millis(5));
                    continue;
                }
            };
            // The state as of now: a client may have seen a newer one than the loop's last look.
            newest(&mut status, &mut latest);
            let mut resp = ControlResponse::answering(&incoming.frame);
            let holder = lease.holder();
            resp.phase = latest.phase;
            resp.reason = latest.reason;
            resp.stats = latest.stats;
            resp.lease_holder = holder;
            let v = match incoming.request {
                Ok(v) => v,
                Err(e) => {
                    let resp = resp.with_error(response_status::BAD_REQUEST, &e.to_string());
                    answers.answer(incoming, &resp);
                    continue;
                }
            };
            lease.renew(incoming.origin);
            // ABORT from anyone is the emergency stop, unless the site says holder only.
            let needs_lease = v.request.needs_lease()
                || (matches!(v.request, R::Abort) && cfg.abort_from == AbortFrom::Holder);
            if needs_lease && !lease.held_by(incoming.origin) {
                let why = if holder == 0 {
                    "acquire the control lease first"
                } else {
                    "another client holds the control lease"
                };
                answers.answer(incoming, &resp.with_error(response_status::LEASE_HELD, why));
                continue;
            }
            let phase = latest.phase;
            // The controller's own rule for what each phase takes (its gate is the final one).
            let accepts = |r: &Request| wire_map::phase_of(phase).is_some_and(|p| r.accepted_in(p));
            let mut send = |m: RtMessage, resp: ControlResponse| -> ControlResponse {
                if to_rt.push(m).is_ok() {
                    resp
                } else {
                    resp.with_error(response_status::INTERNAL, "the controller's queue is full")
                }
            };
            let resp = match v.request {
                R::Ping | R::GetStatistics => resp,
                R::Plan {
                    object,
                    pose,
                    full_pose,
                } => {
                    if waiting.len() >= 4 {
                        resp.with_error(response_status::BUSY, "four plans are already being made")
                    } else {
                        let plan_id = next_plan_id;
                        next_plan_id = next_plan_id.wrapping_add(1).max(1);
                        let _ = jobs.send(PlannerJob::Plan {
                            plan_id,
                            object: object.as_str().to_string(),
                            pose,
                            full_pose,
                        });
                        waiting.push((plan_id, incoming, resp));
                        continue;
                    }
                }
                R::Grasp { plan_id } => match plans.get(&plan_id) {
                    None => resp
                        .with_error(response_status::UNKNOWN_PLAN, &format!("no plan {plan_id}")),
                    Some(plan) if !accepts(&Request::Grasp(plan.target)) => resp.with_error(
                        response_status::REFUSED,
                        &format!(
                            "the hand is in {}; grasp from idle",
                            ffipc::phase::name(phase)
                        ),
                    ),
                    Some(plan) => {
                        let _ = jobs.send(PlannerJob::Activate(Some(plan.clone())));
                        let mut r = send(RtMessage::Request(Request::Grasp(plan.target)), resp);
                        r.plan_id = plan_id;
                        r
                    }
                },
                R::Release => {
                    if accepts(&Request::Release) {
                        send(RtMessage::Request(Request::Release), resp)
                    } else {
                        resp.with_error(
                            response_status::REFUSED,
                            &format!("nothing to release in {}", ffipc::phase::name(phase)),
                        )
                    }
                }
                R::Abort => send(RtMessage::Request(Request::Abort), resp),
                R::ResetFault => {
                    if accepts(&Request::ResetFault) {
                        send(RtMessage::Request(Request::ResetFault), resp)
                    } else {
                        resp.with_error(response_status::REFUSED, "no fault to reset")
                    }
                }
                R::SetOrientation { gravity_hand_mps2 } => {
                    let _ = jobs.send(PlannerJob::Gravity(gravity_hand_mps2));
                    send(RtMessage::Gravity(gravity_hand_mps2), resp)
                }
                R::AcquireLease => {
                    if lease.acquire(incoming.origin, v.client_id) {
                        let mut r = send(RtMessage::Lease(v.client_id), resp);
                        r.lease_holder = v.client_id;
                        r
                    } else {
                        resp.with_error(
                            response_status::LEASE_HELD,
                            "another client holds the control lease",
                        )
                    }
                }
                R::ReleaseLease => {
                    if lease.release(incoming.origin) {
                        let mut r = send(RtMessage::Lease(0), resp);
                        r.lease_holder = 0;
                        r
                    } else {
                        resp.with_error(
                            response_status::LEASE_HELD,
                            "this client does not hold the lease",
                        )
                    }
                }
            };
            answers.answer(incoming, &resp);
        }
    }
}
