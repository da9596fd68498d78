//! The control service `<prefix>/control`: request-response, plus an event of the same name
//! that wakes the server when a request was sent. The daemon is the [`ControlServer`]; every
//! client uses [`crate::Client`].

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, request_response};

use crate::frames::*;
use crate::services::{
    IpcError, Open, ServiceNames, Transport, event_service, port_error, service_name,
    transfer_error, wait_for,
};
use crate::validate::{FrameError, ValidRequest};

pub(crate) type ControlService =
    request_response::PortFactory<Transport, ControlRequest, (), ControlResponse, ()>;

/// Opens (`create == false`, a client: the daemon must be running) or creates the
/// request-response service.
pub(crate) fn control_service(
    node: &Node<Transport>,
    names: &ServiceNames,
    create: bool,
) -> Result<ControlService, IpcError> {
    let name = names.control();
    let builder = node
        .service_builder(&service_name(&name)?)
        .request_response::<ControlRequest, ControlResponse>();
    if create {
        let limits = names.limits();
        builder
            .max_nodes(limits.nodes())
            .max_clients(limits.clients)
            .max_servers(1)
            .max_active_requests_per_client(limits.requests_in_flight)
            .max_response_buffer_size(limits.requests_in_flight)
            .open_or_create()
            .map_err(|e| crate::open_error::open_error(&name, &e, Some("daemon")))
    } else {
        // A client asks nothing of the service but its types: the daemon sized it.
        builder
            .open()
            .map_err(|e| crate::open_error::open_error(&name, &e, Some("daemon (ffd serve)")))
    }
}

/// Names of the [`response_status`] codes.
pub fn status_name(status: u32) -> &'static str {
    match status {
        response_status::OK => "ok",
        response_status::BAD_REQUEST => "bad request",
        response_status::LEASE_HELD => "lease held by another client",
        response_status::UNKNOWN_OBJECT => "unknown object",
        response_status::UNKNOWN_PLAN => "unknown plan",
        response_status::PLAN_FAILED => "plan failed",
        response_status::REFUSED => "refused in this phase",
        response_status::BUSY => "busy",
        response_status::INTERNAL => "internal error",
        _ => "unknown status",
    }
}

impl ControlResponse {
    /// A response to `request` with status OK (code and request id echoed).
    pub fn answering(request: &ControlRequest) -> Self {
        Self {
            code: request.code,
            request_id: request.request_id,
            ..Self::default()
        }
    }

    /// The same response with an error status and message.
    pub fn with_error(mut self, status: u32, message: &str) -> Self {
        self.status = status;
        self.message = fixed_str_lossy(message);
        self
    }
}

/// The daemon's side of the control service.
pub struct ControlServer {
    name: String,
    _service: ControlService,
    _event: event::PortFactory<Transport>,
    server: Server<Transport, ControlRequest, (), ControlResponse, ()>,
    listener: Listener<Transport>,
}

/// The client port a request came from, as iceoryx2 identifies it (not a field of the
/// frame: a client cannot choose it by writing a request). Two ports, even of one process,
/// are two origins.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ClientOrigin(u128);

/// A received request with its validation, to be answered once with [`Incoming::respond`].
pub struct Incoming<Req: Debug + ZeroCopySend + Copy, Resp: Debug + ZeroCopySend + Copy, V> {
    active: ActiveRequest<Transport, Req, (), Resp, ()>,
    service: &'static str,
    /// The client port it came from.
    pub origin: ClientOrigin,
    /// The frame as received.
    pub frame: Req,
    /// Its validation.
    pub request: V,
}

/// A control request: the frame and its [`ValidRequest`] or the reason it is bad.
pub type ControlIncoming =
    Incoming<ControlRequest, ControlResponse, Result<ValidRequest, FrameError>>;

impl<Req: Debug + ZeroCopySend + Copy, Resp: Debug + ZeroCopySend + Copy, V>
    Incoming<Req, Resp, V>
{
    /// Sends the response (the client may have gone: that is not an error of the server's).
    pub fn respond(self, response: &Resp) -> Result<(), IpcError> {
        if !self.active.is_connected() {
            return Ok(());
        }
        self.active
            .send_copy(*response)
            .map_err(|e| transfer_error(self.service, "respond", e))
    }
}

/// The next request of `server`, validated by `validate`, without waiting.
pub(crate) fn receive<Req, Resp, V>(
    server: &Server<Transport, Req, (), Resp, ()>,
    service: &'static str,
    validate: impl Fn(&Req) -> V,
) -> Result<Option<Incoming<Req, Resp, V>>, IpcError>
where
    Req: Debug + ZeroCopySend + Copy,
    Resp: Debug + ZeroCopySend + Copy,
{
    let active = server
        .receive()
        .map_err(|e| transfer_error(service, "receive", e))?;
    Ok(active.map(|active| {
        let frame = *active;
        Incoming {
            request: validate(&frame),
            origin: ClientOrigin(active.origin().value()),
            frame,
            active,
            service,
        }
    }))
}

impl ControlServer {
    /// Creates the control service; fails if another daemon serves this prefix.
    pub fn new(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        let name = names.control();
        let service = control_service(node, names, true)?;
        let server = service
            .server_builder()
            .create()
            .map_err(|e| port_error(&name, "server", service.static_config().max_servers(), e))?;
        let limits = names.limits();
        let event = event_service(
            node,
            &name,
            Open::OrCreate(limits.notifiers(), limits.nodes()),
        )?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| port_error(&name, "listener", event.static_config().max_listeners(), e))?;
        Ok(Self {
            name,
            _service: service,
            _event: event,
            server,
            listener,
        })
    }

    /// True while the client port `origin` is connected to the service (a process that
    /// exited, or dropped its client, is not).
    pub fn is_connected(&self, origin: ClientOrigin) -> bool {
        use iceoryx2::prelude::CallbackProgression;
        use iceoryx2::service::port_factory::PortFactory;
        let mut found = false;
        self._service.dynamic_config().list_clients(|c| {
            if c.client_id.value() == origin.0 {
                found = true;
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        found
    }

    /// The next request, without waiting.
    pub fn try_receive(&self) -> Result<Option<ControlIncoming>, IpcError> {
        receive(&self.server, "control", ControlRequest::validate)
    }

    /// The next request, waiting up to `timeout` for a client's notification (a stale
    /// notification does not end the wait early).
    pub fn wait(&self, timeout: Duration) -> Result<Option<ControlIncoming>, IpcError> {
        wait_for(&self.name, Some(&self.listener), timeout, || {
            self.try_receive()
        })
    }
}
