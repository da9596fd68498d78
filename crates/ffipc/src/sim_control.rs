//! The simulator's control service `<prefix>/sim/control` (request-response): what a test or
//! the demo uses to play the arm (start the scenario's motion) and to inject faults at run
//! time. A real bus has no such service; the daemon never uses it.

use core::time::Duration;

use iceoryx2::port::client::Client as Port;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::request_response;

use crate::client::{ClientError, wait_response};
use crate::control::{Incoming, receive};
use crate::frames::*;
use crate::services::{
    IpcError, ServiceNames, Transport, port_error, service_name, transfer_error,
};
use crate::validate::FrameError;

type SimService = request_response::PortFactory<Transport, SimRequest, (), SimResponse, ()>;

fn sim_service(
    node: &Node<Transport>,
    names: &ServiceNames,
    create: bool,
) -> Result<SimService, IpcError> {
    let name = names.sim_control();
    let builder = node
        .service_builder(&service_name(&name)?)
        .request_response::<SimRequest, SimResponse>()
        .max_nodes(crate::services::settings::BUS_NODES)
        .max_clients(8)
        .max_servers(1)
        .max_active_requests_per_client(2)
        .max_response_buffer_size(2);
    if create {
        builder
            .open_or_create()
            .map_err(|e| crate::open_error::open_error(&name, &e, Some("simulator")))
    } else {
        builder
            .open()
            .map_err(|e| crate::open_error::open_error(&name, &e, Some("simulator (ffsim)")))
    }
}

/// The simulator's side.
pub struct SimControlServer {
    _service: SimService,
    server: Server<Transport, SimRequest, (), SimResponse, ()>,
}

/// A received simulator request and its validation.
pub type SimIncoming = Incoming<SimRequest, SimResponse, Result<(), FrameError>>;

impl SimControlServer {
    /// Creates the service.
    pub fn new(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        let name = names.sim_control();
        let service = sim_service(node, names, true)?;
        let server = service
            .server_builder()
            .create()
            .map_err(|e| port_error(&name, "server", service.static_config().max_servers(), e))?;
        Ok(Self {
            _service: service,
            server,
        })
    }

    /// The next request, without waiting (the simulator polls once per cycle).
    pub fn try_receive(&self) -> Result<Option<SimIncoming>, IpcError> {
        receive(&self.server, "sim/control", SimRequest::validate)
    }
}

/// A tester's or the demo's handle on the simulator.
pub struct SimControl {
    name: String,
    _service: SimService,
    port: Port<Transport, SimRequest, (), SimResponse, ()>,
    timeout: Duration,
}

impl SimControl {
    /// Opens the simulator's control service (the simulator must be running).
    pub fn connect(
        node: &Node<Transport>,
        names: &ServiceNames,
        timeout: Duration,
    ) -> Result<Self, IpcError> {
        let name = names.sim_control();
        let service = sim_service(node, names, false)?;
        let port = service
            .client_builder()
            .create()
            .map_err(|e| port_error(&name, "client", service.static_config().max_clients(), e))?;
        Ok(Self {
            name,
            _service: service,
            port,
            timeout,
        })
    }

    /// As [`SimControl::connect`], retrying for up to `within` while the simulator starts.
    pub fn connect_within(
        node: &Node<Transport>,
        names: &ServiceNames,
        timeout: Duration,
        within: Duration,
    ) -> Result<Self, IpcError> {
        let start = std::time::Instant::now();
        loop {
            match Self::connect(node, names, timeout) {
                Ok(s) => return Ok(s),
                Err(e) if start.elapsed() >= within => return Err(e),
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }

    /// Sends a request and waits for the answer (the simulator answers once per bus cycle;
    /// in lockstep only while the bus advances).
    pub fn request(&self, request: &SimRequest) -> Result<SimResponse, ClientError> {
        let pending = self
            .port
            .send_copy(*request)
            .map_err(|e| transfer_error(&self.name, "send", e))?;
        let response: SimResponse =
            wait_response(&pending, &self.name, "sim request", self.timeout)?;
        response
            .validate()
            .map_err(|error| ClientError::BadResponse {
                request: "sim request",
                error,
            })?;
        if response.status != response_status::OK {
            return Err(ClientError::Rejected {
                request: "sim request",
                status: response.status,
                message: text(&response.message).unwrap_or("").to_string(),
            });
        }
        Ok(response)
    }

    /// Starts the scenario's motion.
    pub fn start_scenario(&self) -> Result<SimResponse, ClientError> {
        self.request(&SimRequest {
            version: WIRE_VERSION,
            code: sim_request_code::START_SCENARIO,
            ..SimRequest::default()
        })
    }

    /// Injects a fault.
    pub fn inject_fault(
        &self,
        kind: u32,
        axis: u32,
        duration_s: f64,
        value: f64,
    ) -> Result<SimResponse, ClientError> {
        self.request(&SimRequest {
            version: WIRE_VERSION,
            code: sim_request_code::INJECT_FAULT,
            fault_kind: kind,
            axis,
            duration_s,
            value,
            ..SimRequest::default()
        })
    }

    /// Clears every injected fault.
    pub fn clear_faults(&self) -> Result<SimResponse, ClientError> {
        self.request(&SimRequest {
            version: WIRE_VERSION,
            code: sim_request_code::CLEAR_FAULTS,
            ..SimRequest::default()
        })
    }

    /// Seats the part at its planned pose in Σh (the simulator adds its world's seat error).
    pub fn seat(
        &self,
        position_mm: [f64; 3],
        rotation_wxyz: [f64; 4],
    ) -> Result<SimResponse, ClientError> {
        self.request(&SimRequest {
            version: WIRE_VERSION,
            code: sim_request_code::SEAT,
            position_mm,
            rotation_wxyz,
            ..SimRequest::default()
        })
    }

    /// Lockstep: lets the bus run up to bus time `until_s` and hold there.
    pub fn run_until(&self, until_s: f64) -> Result<SimResponse, ClientError> {
        self.request(&SimRequest {
            version: WIRE_VERSION,
            code: sim_request_code::RUN_UNTIL,
            value: until_s,
            ..SimRequest::default()
        })
    }

    /// The simulator's times.
    pub fn status(&self) -> Result<SimResponse, ClientError> {
        self.request(&SimRequest {
            version: WIRE_VERSION,
            code: sim_request_code::STATUS,
            ..SimRequest::default()
        })
    }
}
