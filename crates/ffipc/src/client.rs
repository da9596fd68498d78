//! The client API: what an arm controller, a vision pipeline or the CLI uses to talk to `ffd`.
//!
//! ```no_run
//! use std::time::Duration;
//! use ffipc::{Client, PlanRequest};
//!
//! # fn main() -> Result<(), ffipc::ClientError> {
//! let client = Client::builder().prefix("ffhand").connect()?;
//! client.ping()?;
//! client.acquire_lease()?;
//! let plan = client.plan(&PlanRequest::named("door_mirror")?)?;
//! println!("plan {}: d_min {:.2} N, xi {:.1} N", plan.plan_id, plan.d_min, plan.xi);
//! client.grasp(plan.plan_id)?;
//! let state = client.wait_state(Duration::from_secs(1))?;
//! println!("phase {}, least margin {:.2} N", state.phase, state.margin_min);
//! client.release()?;
//! client.release_lease()?;
//! # Ok(())
//! # }
//! ```

use core::cell::Cell;
use std::time::{Duration, Instant};

use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client as Port;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event;

use crate::control::{ControlService, control_service, status_name};
use crate::frames::*;
use crate::services::{
    DEFAULT_PREFIX, IpcError, Open, ServiceNames, Signals, StateSubscriber, Transport,
    event_service, node, port_error, transfer_error,
};
use crate::validate::{ClientRequest, FrameError, ObjectName, ObjectPoseHand};

/// What a client call can fail with.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// Shared memory failed (the daemon is not running, settings differ, ...).
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// No answer in time.
    #[error("{request}: no response within {after:?}")]
    Timeout {
        /// The request's name.
        request: &'static str,
        /// The timeout.
        after: Duration,
    },
    /// The daemon answered with an error.
    #[error("{request}: {} — {message}", status_name(*status))]
    Rejected {
        /// The request's name.
        request: &'static str,
        /// [`response_status`] code.
        status: u32,
        /// The daemon's explanation.
        message: String,
    },
    /// The response frame failed validation.
    #[error("{request}: bad response: {error}")]
    BadResponse {
        /// The request's name.
        request: &'static str,
        /// What was wrong.
        error: FrameError,
    },
    /// An argument the client refused before sending.
    #[error("invalid argument: {0}")]
    InvalidArgument(&'static str),
}

/// A plan request.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanRequest {
    /// Library object.
    pub object: ObjectName,
    /// Starting pose in Σh; `None`: the model's initial pose.
    pub pose: Option<ObjectPoseHand>,
    /// Optimise the full pose.
    pub full_pose: bool,
}

impl PlanRequest {
    /// Plan for `object` from its model's initial pose.
    pub fn named(object: &str) -> Result<Self, ClientError> {
        Ok(Self {
            object: ObjectName::new(object).ok_or(ClientError::InvalidArgument(
                "object name: 1..=64 bytes of [A-Za-z0-9_-]",
            ))?,
            pose: None,
            full_pose: false,
        })
    }
}

/// Builder of a [`Client`].
#[derive(Clone, Debug)]
pub struct ClientBuilder {
    prefix: String,
    timeout: Duration,
    plan_timeout: Duration,
    client_id: Option<u64>,
}

impl Default for ClientBuilder {
    fn default() -> Self {
        Self {
            prefix: DEFAULT_PREFIX.to_string(),
            timeout: Duration::from_secs(1),
            plan_timeout: Duration::from_secs(30),
            client_id: None,
        }
    }
}

impl ClientBuilder {
    /// Service prefix (default `ffhand`).
    pub fn prefix(mut self, prefix: &str) -> Self {
        self.prefix = prefix.to_string();
        self
    }

    /// Timeout of every request but PLAN (default 1 s).
    pub fn timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout;
        self
    }

    /// Timeout of PLAN (default 30 s).
    pub fn plan_timeout(mut self, timeout: Duration) -> Self {
        self.plan_timeout = timeout;
        self
    }

    /// A fixed client id (non-zero) instead of one made from the process id and the clock.
    pub fn client_id(mut self, id: u64) -> Self {
        self.client_id = Some(id);
        self
    }

    /// Connects, retrying every 50 ms while the daemon is not up yet (a daemon that was just
    /// started); the last error once `wait` has passed.
    pub fn connect_within(self, wait: std::time::Duration) -> Result<Client, ClientError> {
        let start = std::time::Instant::now();
        loop {
            match self.clone().connect() {
                Ok(c) => return Ok(c),
                Err(e) if start.elapsed() >= wait => return Err(e),
                Err(_) => std::thread::sleep(std::time::Duration::from_millis(50)),
            }
        }
    }

    /// Connects: fails with [`IpcError::NotRunning`] if no daemon serves the prefix.
    pub fn connect(self) -> Result<Client, ClientError> {
        let names = ServiceNames::new(&self.prefix)?;
        let client_id = match self.client_id {
            Some(0) => return Err(ClientError::InvalidArgument("client id must not be zero")),
            Some(id) => id,
            None => fresh_client_id(),
        };
        let (node, _) = node(&format!("ffhand-client-{client_id:016x}"), Signals::Leave)?;
        let service = control_service(&node, &names, false)?;
        let port = service.client_builder().create().map_err(|e| {
            port_error(
                &names.control(),
                "client",
                service.static_config().max_clients(),
                e,
            )
        })?;
        let event = event_service(
            &node,
            &names.control(),
            Open::Existing("daemon (ffd serve)"),
        )?;
        let notifier = event.notifier_builder().create().map_err(|e| {
            port_error(
                &names.control(),
                "notifier",
                event.static_config().max_notifiers(),
                e,
            )
        })?;
        let state = StateSubscriber::new(&node, &names)?;
        Ok(Client {
            names,
            client_id,
            timeout: self.timeout,
            plan_timeout: self.plan_timeout,
            next_request_id: Cell::new(1),
            bad_states: Cell::new(0),
            port,
            notifier,
            state,
            _event: event,
            service,
            _node: node,
        })
    }
}

fn fresh_client_id() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    ((std::process::id() as u64) << 40 ^ nanos) | 1
}

/// A connection to the daemon. Not shared between threads (make one per thread).
pub struct Client {
    names: ServiceNames,
    client_id: u64,
    timeout: Duration,
    plan_timeout: Duration,
    next_request_id: Cell<u64>,
    bad_states: Cell<u64>,
    port: Port<Transport, ControlRequest, (), ControlResponse, ()>,
    notifier: Notifier<Transport>,
    state: StateSubscriber,
    _event: event::PortFactory<Transport>,
    service: ControlService,
    _node: Node<Transport>,
}

/// Waits up to `timeout` for the response to `pending`: spins briefly (a daemon answers most
/// requests in microseconds), then sleeps in 50 µs steps.
pub(crate) fn wait_response<Req, Resp>(
    pending: &PendingResponse<Transport, Req, (), Resp, ()>,
    service: &str,
    request: &'static str,
    timeout: Duration,
) -> Result<Resp, ClientError>
where
    Req: core::fmt::Debug + ZeroCopySend + Copy,
    Resp: core::fmt::Debug + ZeroCopySend + Copy,
{
    let start = Instant::now();
    let mut spins = 0u32;
    loop {
        if let Some(response) = pending
            .receive()
            .map_err(|e| transfer_error(service, "receive", e))?
        {
            return Ok(*response);
        }
        if start.elapsed() >= timeout {
            return Err(ClientError::Timeout {
                request,
                after: timeout,
            });
        }
        if spins < 2000 {
            spins += 1;
            core::hint::spin_loop();
        } else {
            std::thread::sleep(Duration::from_micros(50));
        }
    }
}

fn request_name(code: u32) -> &'static str {
    match code {
        request_code::PING => "ping",
        request_code::PLAN => "plan",
        request_code::GRASP => "grasp",
        request_code::RELEASE => "release",
        request_code::ABORT => "abort",
        request_code::SET_ORIENTATION => "set orientation",
        request_code::ACQUIRE_LEASE => "acquire lease",
        request_code::RELEASE_LEASE => "release lease",
        request_code::GET_STATISTICS => "get statistics",
        request_code::RESET_FAULT => "reset fault",
        _ => "request",
    }
}

impl Client {
    /// A builder (prefix, timeouts, client id).
    pub fn builder() -> ClientBuilder {
        ClientBuilder::default()
    }

    /// This client's id (the lease is held by it).
    pub fn id(&self) -> u64 {
        self.client_id
    }

    /// The service names this client uses.
    pub fn names(&self) -> &ServiceNames {
        &self.names
    }

    /// The limits the daemon created its control service with (its `[ipc]` configuration),
    /// as the service reports them.
    pub fn limits(&self) -> crate::Limits {
        use iceoryx2::service::port_factory::PortFactory;
        let c = self.service.static_config();
        crate::Limits {
            clients: c.max_clients(),
            requests_in_flight: c.max_active_requests_per_client(),
        }
    }

    /// Sends a raw request frame and waits for its response (validated, any status). For
    /// tools and tests that need to send what the typed calls would refuse.
    pub fn send_frame(
        &self,
        frame: &ControlRequest,
        timeout: Duration,
    ) -> Result<ControlResponse, ClientError> {
        let request = request_name(frame.code);
        let pending = self
            .port
            .send_copy(*frame)
            .map_err(|e| transfer_error(&self.names.control(), "send", e))?;
        self.notifier
            .notify()
            .map_err(|e| transfer_error(&self.names.control(), "notify", e))?;
        let response: ControlResponse =
            wait_response(&pending, &self.names.control(), request, timeout)?;
        response
            .validate()
            .map_err(|error| ClientError::BadResponse { request, error })?;
        Ok(response)
    }

    fn call(&self, request: ClientRequest) -> Result<ControlResponse, ClientError> {
        let id = self.next_request_id.get();
        self.next_request_id.set(id + 1);
        let frame = request.to_frame(self.client_id, id);
        let timeout = if matches!(request, ClientRequest::Plan { .. }) {
            self.plan_timeout
        } else {
            self.timeout
        };
        let response = self.send_frame(&frame, timeout)?;
        if response.status != response_status::OK {
            return Err(ClientError::Rejected {
                request: request_name(frame.code),
                status: response.status,
                message: response.message().to_string(),
            });
        }
        Ok(response)
    }

    /// Liveness: phase, reason and lease holder in the response.
    pub fn ping(&self) -> Result<ControlResponse, ClientError> {
        self.call(ClientRequest::Ping)
    }

    /// Plans a grasp; the response carries the plan id and its figures.
    pub fn plan(&self, plan: &PlanRequest) -> Result<ControlResponse, ClientError> {
        self.call(ClientRequest::Plan {
            object: plan.object,
            pose: plan.pose,
            full_pose: plan.full_pose,
        })
    }

    /// Executes plan `plan_id` (needs the lease).
    pub fn grasp(&self, plan_id: u32) -> Result<ControlResponse, ClientError> {
        if plan_id == 0 {
            return Err(ClientError::InvalidArgument("plan id must not be zero"));
        }
        self.call(ClientRequest::Grasp { plan_id })
    }

    /// Releases the part (needs the lease).
    pub fn release(&self) -> Result<ControlResponse, ClientError> {
        self.call(ClientRequest::Release)
    }

    /// Stops into the safe state (anyone may).
    pub fn abort(&self) -> Result<ControlResponse, ClientError> {
        self.call(ClientRequest::Abort)
    }

    /// Leaves Fault for Idle (needs the lease).
    pub fn reset_fault(&self) -> Result<ControlResponse, ClientError> {
        self.call(ClientRequest::ResetFault)
    }

    /// The hand's orientation, as gravity minus the hand's acceleration in Σh, m/s²
    /// (needs the lease).
    pub fn set_orientation(
        &self,
        gravity_hand_mps2: [f64; 3],
    ) -> Result<ControlResponse, ClientError> {
        if !gravity_hand_mps2.iter().all(|v| v.is_finite()) {
            return Err(ClientError::InvalidArgument("gravity must be finite"));
        }
        self.call(ClientRequest::SetOrientation { gravity_hand_mps2 })
    }

    /// Takes the control lease.
    pub fn acquire_lease(&self) -> Result<ControlResponse, ClientError> {
        self.call(ClientRequest::AcquireLease)
    }

    /// Gives the lease back.
    pub fn release_lease(&self) -> Result<ControlResponse, ClientError> {
        self.call(ClientRequest::ReleaseLease)
    }

    /// The daemon's loop statistics.
    pub fn statistics(&self) -> Result<LoopStats, ClientError> {
        Ok(self.call(ClientRequest::GetStatistics)?.stats)
    }

    /// The service prefix this client talks under.
    pub fn prefix(&self) -> &str {
        self.names.prefix()
    }

    /// The newest hand state received since the last call, if any.
    pub fn state(&self) -> Result<Option<HandState>, ClientError> {
        let mut bad = self.bad_states.get();
        let s = self.state.latest(&mut bad)?;
        self.bad_states.set(bad);
        Ok(s)
    }

    /// Waits up to `timeout` for a hand state newer than the last one returned.
    pub fn wait_state(&self, timeout: Duration) -> Result<HandState, ClientError> {
        let start = Instant::now();
        loop {
            if let Some(s) = self.state()? {
                return Ok(s);
            }
            if start.elapsed() >= timeout {
                return Err(ClientError::Timeout {
                    request: "state",
                    after: timeout,
                });
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    /// State frames dropped because they failed validation.
    pub fn bad_states(&self) -> u64 {
        self.bad_states.get()
    }
}
