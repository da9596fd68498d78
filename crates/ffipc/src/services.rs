//! Service names, service settings and the ports of each side, over iceoryx2.
//!
//! | service | pattern | payload | writer → reader |
//! |---|---|---|---|
//! | `<prefix>/bus/feedback` | publish-subscribe + event | [`BusFeedback`] | bus → daemon |
//! | `<prefix>/bus/command` | publish-subscribe + event | [`BusCommand`] | daemon → bus |
//! | `<prefix>/state` | publish-subscribe | [`HandState`] | daemon → clients |
//! | `<prefix>/control` | request-response + event | [`ControlRequest`] / [`ControlResponse`] | client ↔ daemon |
//! | `<prefix>/sim/truth` | publish-subscribe | [`SimTruth`] | simulator → tests |
//! | `<prefix>/sim/control` | request-response | [`SimRequest`] / [`SimResponse`] | tests → simulator |
//!
//! Every received frame is validated before it is handed out; a frame that fails is counted by
//! the caller and dropped.
//!
//! One file, over 700 lines: the processes that make a service (daemon, bus, simulator) open
//! it with settings that must agree (iceoryx2 refuses a mismatch), and a client opens it asking
//! for nothing but its payload type (`Open`), so both sides' ports are written here together.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::frames::*;
use crate::open_error::open_error;
use crate::validate::FrameError;

/// The iceoryx2 service type of every ffhand port: inter-process, and thread-safe so that one
/// node can serve a daemon's threads.
pub type Transport = ipc_threadsafe::Service;

/// An iceoryx2 node of ffhand's transport.
pub type IpcNode = Node<Transport>;

/// The default service prefix.
pub const DEFAULT_PREFIX: &str = "ffhand";

/// Settings of the publish-subscribe services: `(max_publishers, max_subscribers,
/// subscriber_buffer, history)`. Buffers overflow safely (the oldest sample goes): every
/// reader wants the newest data, and sequence numbers tell it what it missed. The services
/// the clients use (state, control) are sized by [`Limits`] instead.
pub mod settings {
    /// Nodes per bus and simulator service: the bus, the daemon, monitors and tools (the
    /// clients never open these).
    pub const BUS_NODES: usize = 16;
    /// Bus feedback: one bus; the daemon, a recorder and monitors may read. No history: a
    /// late reader must not act on an old cycle.
    pub const BUS_FEEDBACK: (usize, usize, usize, usize) = (1, 4, 4, 0);
    /// Bus command: one daemon commands; the bus and monitors read.
    pub const BUS_COMMAND: (usize, usize, usize, usize) = (1, 4, 4, 0);
    /// Hand state, all but the subscribers ([`super::Limits::state_subscribers`]): one
    /// daemon, a buffer of 2, history 1 so that a new client sees the latest.
    pub const STATE_PUBLISHERS_BUFFER_HISTORY: (usize, usize, usize) = (1, 2, 1);
    /// Simulator truth: one simulator; tests read the latest.
    pub const SIM_TRUTH: (usize, usize, usize, usize) = (1, 8, 2, 1);
    /// Listeners per event service.
    pub const EVENT_LISTENERS: usize = 4;
}

/// How many clients the daemon's services serve at once (`[ipc]` of `ffd.toml`). The
/// daemon creates the state and control services with these limits; a client opens them
/// asking for nothing more than their payload types, so one build serves any site's limits.
/// A client beyond a limit gets [`IpcError::Full`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Clients at once: each may hold a control connection, a state subscription and a
    /// notifier (`[ipc] max_clients`).
    pub clients: usize,
    /// Requests one client may have in flight (`[ipc] requests_in_flight`).
    pub requests_in_flight: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            clients: 64,
            requests_in_flight: 2,
        }
    }
}

impl Limits {
    /// The largest `clients` accepted (iceoryx2 sizes every slot up front).
    pub const MAX_CLIENTS: usize = 1024;
    /// The largest `requests_in_flight` accepted.
    pub const MAX_REQUESTS_IN_FLIGHT: usize = 16;

    /// Checks the ranges: 1..=[`Self::MAX_CLIENTS`] clients, 1..=[`Self::MAX_REQUESTS_IN_FLIGHT`]
    /// requests in flight; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        if !(1..=Self::MAX_CLIENTS).contains(&self.clients) {
            return Err(format!(
                "ipc.max_clients = {} is outside 1..={}",
                self.clients,
                Self::MAX_CLIENTS
            ));
        }
        if !(1..=Self::MAX_REQUESTS_IN_FLIGHT).contains(&self.requests_in_flight) {
            return Err(format!(
                "ipc.requests_in_flight = {} is outside 1..={}",
                self.requests_in_flight,
                Self::MAX_REQUESTS_IN_FLIGHT
            ));
        }
        Ok(())
    }

    /// Nodes per client service: the clients, the daemon, the bus and tools.
    pub fn nodes(&self) -> usize {
        self.clients + 16
    }

    /// State subscribers: the clients and a few monitors.
    pub fn state_subscribers(&self) -> usize {
        self.clients + 8
    }

    /// Notifiers of the control event: one per client and a few tools.
    pub fn notifiers(&self) -> usize {
        self.clients + 8
    }
}

/// What can go wrong with shared memory (never a frame's content: see [`FrameError`]).
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// Every slot of this kind of port is taken: too many clients (or readers) at once.
    #[error(
        "service {service}: all its {} slots are taken (the state and control services are sized by the daemon's `[ipc] max_clients`: see ffd.toml and docs/security.md)",
        slots_text(.port, *.slots)
    )]
    Full {
        /// Service name.
        service: String,
        /// The kind of port.
        port: &'static str,
        /// How many there are, when the service says.
        slots: Option<usize>,
    },
    /// The service prefix is not a valid service name part.
    #[error("invalid service prefix {prefix:?}: {why}")]
    BadPrefix {
        /// The prefix.
        prefix: String,
        /// What is wrong.
        why: &'static str,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create the iceoryx2 node: {0}")]
    Node(String),
    /// A service that must already exist does not.
    #[error("service {service} does not exist: is the {owner} running with this prefix?")]
    NotRunning {
        /// Service name.
        service: String,
        /// Who creates it.
        owner: &'static str,
    },
    /// The service exists with settings or types that this build cannot use.
    #[error(
        "service {service} exists with incompatible settings ({detail}): another ffhand version or program uses this prefix"
    )]
    Incompatible {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// The service could not be opened or created for another reason.
    #[error("service {service}: cannot open or create: {detail}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A port (publisher, subscriber, ...) could not be created: often another process
    /// already holds the single writer's place.
    #[error("service {service}: cannot create a {port}: {detail}")]
    Port {
        /// Service name.
        service: String,
        /// Port kind.
        port: &'static str,
        /// iceoryx2's reason.
        detail: String,
    },
    /// Sending or receiving failed.
    #[error("service {service}: {what} failed: {detail}")]
    Transfer {
        /// Service name.
        service: String,
        /// "send", "receive", "notify", "wait".
        what: &'static str,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A signal interrupted the wait: SIGINT or SIGTERM, but also SIGCONT after SIGSTOP.
    /// Whether to stop is [`termination_requested`]'s to say.
    #[error("interrupted by a signal")]
    Interrupted,
}

/// The names of every service under one prefix.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
    limits: Limits,
}

impl ServiceNames {
    /// Names under `prefix` (`[A-Za-z0-9_-]` segments joined by `/`, at most 64 bytes).
    pub fn new(prefix: &str) -> Result<Self, IpcError> {
        let bad = |why| IpcError::BadPrefix {
            prefix: prefix.to_string(),
            why,
        };
        if prefix.is_empty() || prefix.len() > 64 {
            return Err(bad("must be 1 to 64 bytes"));
        }
        if prefix.split('/').any(|seg| {
            seg.is_empty()
                || !seg
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        }) {
            return Err(bad("segments of [A-Za-z0-9_-] separated by single '/'"));
        }
        Ok(Self {
            prefix: prefix.to_string(),
            limits: Limits::default(),
        })
    }

    /// The same names, with the limits their services are created with (the daemon's
    /// `[ipc]`; a client's limits are never asked of a service, see [`Limits`]).
    pub fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }

    /// The limits the services are created with.
    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// The prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// `<prefix>/bus/feedback`.
    pub fn bus_feedback(&self) -> String {
        format!("{}/bus/feedback", self.prefix)
    }
    /// `<prefix>/bus/command`.
    pub fn bus_command(&self) -> String {
        format!("{}/bus/command", self.prefix)
    }
    /// `<prefix>/state`.
    pub fn state(&self) -> String {
        format!("{}/state", self.prefix)
    }
    /// `<prefix>/control`.
    pub fn control(&self) -> String {
        format!("{}/control", self.prefix)
    }
    /// `<prefix>/sim/truth`.
    pub fn sim_truth(&self) -> String {
        format!("{}/sim/truth", self.prefix)
    }
    /// `<prefix>/sim/control`.
    pub fn sim_control(&self) -> String {
        format!("{}/sim/control", self.prefix)
    }
}

/// Who handles SIGINT and SIGTERM in a process with a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signals {
    /// iceoryx2 catches them and [`termination_requested`] reports them: for the daemon and
    /// the simulator, which must finish their work and files before they exit.
    Handle,
    /// The application keeps its own handling (a client library must not take Ctrl-C away).
    Leave,
}

/// An iceoryx2 node for one process (or one daemon), after removing the resources that dead
/// processes (killed with SIGKILL) left behind. Returns the node and the number of dead nodes
/// cleaned.
pub fn node(name: &str, signals: Signals) -> Result<(Node<Transport>, u64), IpcError> {
    // iceoryx2 warns on stderr when it runs on its default configuration, which ffhand does
    // on purpose; errors still show.
    set_log_level(LogLevel::Error);
    let node_name = NodeName::new(name).map_err(|e| IpcError::Node(format!("{name:?}: {e:?}")))?;
    let mode = match signals {
        Signals::Handle => SignalHandlingMode::HandleTerminationRequests,
        Signals::Leave => SignalHandlingMode::Disabled,
    };
    let node = NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(mode)
        .create::<Transport>()
        .map_err(|e| IpcError::Node(format!("{e:?}{}", other_users_directory())))?;
    if signals == Signals::Handle {
        // iceoryx2 installs its handlers on the first query: do it now, so that a SIGTERM
        // that arrives before the first loop turn is caught, not fatal.
        let _ = termination_requested(&node);
    }
    // Blocking (bounded): another process may be cleaning the same dead node right now, and
    // a skipped node would keep a single writer's place (max_publishers 1) taken.
    let cleaned = node.blocking_cleanup_dead_nodes(Duration::from_millis(500));
    Ok((node, cleaned.cleanups))
}

/// iceoryx2's directory of nodes and event sockets (its default configuration).
const ICEORYX2_DIR: &str = "/tmp/iceoryx2";

/// Why a node may not be created, when the reason is the permission model of
/// docs/security.md: iceoryx2's directory belongs to another user (the daemon's), and this
/// process runs as someone else. Empty otherwise.
fn other_users_directory() -> String {
    use std::os::unix::fs::MetadataExt;
    // SAFETY: geteuid(2) cannot fail.
    let me = unsafe { libc::geteuid() };
    match std::fs::metadata(ICEORYX2_DIR) {
        Ok(m) if m.uid() != me && me != 0 => format!(
            " — {ICEORYX2_DIR} belongs to uid {} and this process runs as uid {me}: only the daemon's user may open its services (docs/security.md)",
            m.uid()
        ),
        _ => String::new(),
    }
}

/// True (and no error) if a SIGINT or SIGTERM has arrived (iceoryx2's signal handling).
pub fn termination_requested(node: &Node<Transport>) -> bool {
    node.wait(Duration::ZERO).is_err()
}

pub(crate) fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| IpcError::Service {
        service: name.to_string(),
        detail: format!("{e:?}"),
    })
}

/// "64 client" or "node".
fn slots_text(port: &str, slots: Option<usize>) -> String {
    match slots {
        Some(n) => format!("{n} {port}"),
        None => port.to_string(),
    }
}

/// A port that could not be created on `name`, which has `slots` ports of its kind.
pub(crate) fn port_error(
    name: &str,
    port: &'static str,
    slots: usize,
    e: impl crate::open_error::PortFailure,
) -> IpcError {
    if e.is_full() {
        IpcError::Full {
            service: name.to_string(),
            port,
            slots: Some(slots),
        }
    } else {
        IpcError::Port {
            service: name.to_string(),
            port,
            detail: format!("{e:?}"),
        }
    }
}

pub(crate) fn transfer_error(name: &str, what: &'static str, e: impl Debug) -> IpcError {
    IpcError::Transfer {
        service: name.to_string(),
        what,
        detail: format!("{e:?}"),
    }
}

/// How a port comes to its service.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Open<S> {
    /// Open it, or create it, with these settings and `nodes` nodes, and require them of
    /// one that exists (the processes that make the services: daemon, bus, simulator).
    OrCreate(S, usize),
    /// Open the one that exists, asking nothing of it but its payload type (a client: the
    /// daemon's configuration sizes the service). `owner` is named if it does not exist.
    Existing(&'static str),
}

/// A publish-subscribe service.
pub(crate) fn pubsub<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<Transport>,
    name: &str,
    open: Open<(usize, usize, usize, usize)>,
) -> Result<publish_subscribe::PortFactory<Transport, T, ()>, IpcError> {
    let builder = node
        .service_builder(&service_name(name)?)
        .publish_subscribe::<T>();
    match open {
        Open::OrCreate((max_publishers, max_subscribers, buffer, history), nodes) => builder
            .max_nodes(nodes)
            .max_publishers(max_publishers)
            .max_subscribers(max_subscribers)
            .subscriber_max_buffer_size(buffer)
            .history_size(history)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| open_error(name, &e, None)),
        Open::Existing(owner) => builder
            .open()
            .map_err(|e| open_error(name, &e, Some(owner))),
    }
}

/// An event service: `notifiers` notifiers when it is created.
pub(crate) fn event_service(
    node: &Node<Transport>,
    name: &str,
    open: Open<usize>,
) -> Result<event::PortFactory<Transport>, IpcError> {
    let builder = node.service_builder(&service_name(name)?).event();
    match open {
        Open::OrCreate(notifiers, nodes) => builder
            .max_nodes(nodes)
            .max_notifiers(notifiers)
            .max_listeners(settings::EVENT_LISTENERS)
            .open_or_create()
            .map_err(|e| open_error(name, &e, None)),
        Open::Existing(owner) => builder
            .open()
            .map_err(|e| open_error(name, &e, Some(owner))),
    }
}

/// One side's end of a publish-subscribe service plus its event: a publisher that notifies.
struct Writer<T: Debug + ZeroCopySend + Copy + 'static> {
    name: String,
    _service: publish_subscribe::PortFactory<Transport, T, ()>,
    _event: Option<event::PortFactory<Transport>>,
    publisher: Publisher<Transport, T, ()>,
    notifier: Option<Notifier<Transport>>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Writer<T> {
    fn new(
        node: &Node<Transport>,
        name: String,
        open: Open<(usize, usize, usize, usize)>,
        event: Option<Open<usize>>,
    ) -> Result<Self, IpcError> {
        let service = pubsub::<T>(node, &name, open)?;
        let publisher = service.publisher_builder().create().map_err(|e| {
            port_error(
                &name,
                "publisher",
                service.static_config().max_publishers(),
                e,
            )
        })?;
        let (event, notifier) = if let Some(open) = event {
            let event = event_service(node, &name, open)?;
            let notifier = event.notifier_builder().create().map_err(|e| {
                port_error(&name, "notifier", event.static_config().max_notifiers(), e)
            })?;
            (Some(event), Some(notifier))
        } else {
            (None, None)
        };
        Ok(Self {
            name,
            _service: service,
            _event: event,
            publisher,
            notifier,
        })
    }

    /// Publishes a copy of `frame` and notifies the listeners.
    fn send(&self, frame: &T) -> Result<(), IpcError> {
        self.publisher
            .send_copy(*frame)
            .map_err(|e| transfer_error(&self.name, "send", e))?;
        if let Some(n) = &self.notifier {
            n.notify()
                .map_err(|e| transfer_error(&self.name, "notify", e))?;
        }
        Ok(())
    }
}

/// What a reader got.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Received<T> {
    /// A frame that passed validation.
    Frame(T),
    /// A frame that failed: count it and go on.
    Bad(FrameError),
}

/// One side's end of a publish-subscribe service plus its event: a subscriber that can wait.
struct Reader<T: Debug + ZeroCopySend + Copy + 'static> {
    name: String,
    _service: publish_subscribe::PortFactory<Transport, T, ()>,
    _event: Option<event::PortFactory<Transport>>,
    subscriber: Subscriber<Transport, T, ()>,
    listener: Option<Listener<Transport>>,
    validate: fn(&T) -> Result<(), FrameError>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Reader<T> {
    fn new(
        node: &Node<Transport>,
        name: String,
        open: Open<(usize, usize, usize, usize)>,
        event: Option<Open<usize>>,
        validate: fn(&T) -> Result<(), FrameError>,
    ) -> Result<Self, IpcError> {
        let service = pubsub::<T>(node, &name, open)?;
        let subscriber = service.subscriber_builder().create().map_err(|e| {
            port_error(
                &name,
                "subscriber",
                service.static_config().max_subscribers(),
                e,
            )
        })?;
        let (event, listener) = if let Some(open) = event {
            let event = event_service(node, &name, open)?;
            let listener = event.listener_builder().create().map_err(|e| {
                port_error(&name, "listener", event.static_config().max_listeners(), e)
            })?;
            (Some(event), Some(listener))
        } else {
            (None, None)
        };
        Ok(Self {
            name,
            _service: service,
            _event: event,
            subscriber,
            listener,
            validate,
        })
    }

    /// The next buffered frame, if any (validated).
    fn try_receive(&self) -> Result<Option<Received<T>>, IpcError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| transfer_error(&self.name, "receive", e))?;
        Ok(sample.map(|s| {
            let frame = *s;
            match (self.validate)(&frame) {
                Ok(()) => Received::Frame(frame),
                Err(e) => Received::Bad(e),
            }
        }))
    }

    /// The newest buffered frame, skipping older ones; bad frames among them are counted in
    /// `bad` and skipped.
    fn latest(&self, bad: &mut u64) -> Result<Option<T>, IpcError> {
        let mut last = None;
        while let Some(r) = self.try_receive()? {
            match r {
                Received::Frame(f) => last = Some(f),
                Received::Bad(_) => *bad += 1,
            }
        }
        Ok(last)
    }

    /// The next frame: looked for again and again for up to `poll`, the core yielded between
    /// looks, then waited for on the event for the rest of `timeout`. A frame found by looking
    /// leaves its notification pending: the pending ones are taken, so that they neither fill
    /// the event's buffer nor wake a later wait for nothing.
    fn poll_then_wait(
        &self,
        poll: Duration,
        timeout: Duration,
    ) -> Result<Option<Received<T>>, IpcError> {
        let start = std::time::Instant::now();
        loop {
            if let Some(r) = self.try_receive()? {
                if let Some(l) = &self.listener {
                    l.try_wait(|_| {}).map_err(|e| wait_error(&self.name, e))?;
                }
                return Ok(Some(r));
            }
            let elapsed = start.elapsed();
            if elapsed >= poll.min(timeout) {
                return self.wait(timeout.saturating_sub(elapsed));
            }
            std::thread::yield_now();
        }
    }

    /// The next frame, waiting up to `timeout` for it ([`wait_for`]).
    fn wait(&self, timeout: Duration) -> Result<Option<Received<T>>, IpcError> {
        wait_for(&self.name, self.listener.as_ref(), timeout, || {
            self.try_receive()
        })
    }
}

/// Polls `poll` until it yields, sleeping on `listener`'s notifications (or 1 ms steps
/// without one) for at most `timeout`. A notification can be older than what it announced
/// (the item was taken before its notification was), so a wake-up without an item waits on
/// for the rest of the timeout: `None` means `timeout` passed.
pub(crate) fn wait_for<T>(
    name: &str,
    listener: Option<&Listener<Transport>>,
    timeout: Duration,
    mut poll: impl FnMut() -> Result<Option<T>, IpcError>,
) -> Result<Option<T>, IpcError> {
    let deadline = std::time::Instant::now() + timeout;
    loop {
        if let Some(r) = poll()? {
            return Ok(Some(r));
        }
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        if left.is_zero() {
            return Ok(None);
        }
        match listener {
            Some(l) => {
                l.timed_wait(|_| {}, left)
                    .map_err(|e| wait_error(name, e))?;
            }
            None => std::thread::sleep(left.min(Duration::from_millis(1))),
        }
    }
}

fn wait_error(name: &str, e: iceoryx2::port::listener::ListenerWaitError) -> IpcError {
    use iceoryx2::port::listener::ListenerWaitError as E;
    match e {
        E::InterruptSignal => IpcError::Interrupted,
        E::ContractViolation | E::InternalFailure => transfer_error(name, "wait", e),
    }
}

/// A bus or simulator service's settings (opened or created by either side).
fn bus(settings: (usize, usize, usize, usize)) -> Open<(usize, usize, usize, usize)> {
    Open::OrCreate(settings, settings::BUS_NODES)
}

/// A bus service's event: one notifier per side and a monitor or two.
fn bus_event() -> Open<usize> {
    Open::OrCreate(4, settings::BUS_NODES)
}

/// The drives' side of the bus (a simulator or a bus driver): publishes feedback, reads
/// commands.
pub struct BusDrive {
    feedback: Writer<BusFeedback>,
    command: Reader<BusCommand>,
}

impl BusDrive {
    /// Opens both bus services; fails if another drive already publishes feedback.
    pub fn new(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        Ok(Self {
            feedback: Writer::new(
                node,
                names.bus_feedback(),
                bus(settings::BUS_FEEDBACK),
                Some(bus_event()),
            )?,
            command: Reader::new(
                node,
                names.bus_command(),
                bus(settings::BUS_COMMAND),
                Some(bus_event()),
                BusCommand::validate,
            )?,
        })
    }

    /// Publishes one cycle's feedback and notifies.
    pub fn publish(&self, feedback: &BusFeedback) -> Result<(), IpcError> {
        self.feedback.send(feedback)
    }

    /// The next command frame, without waiting.
    pub fn try_command(&self) -> Result<Option<Received<BusCommand>>, IpcError> {
        self.command.try_receive()
    }

    /// The next command frame, waiting up to `timeout`.
    pub fn wait_command(
        &self,
        timeout: Duration,
    ) -> Result<Option<Received<BusCommand>>, IpcError> {
        self.command.wait(timeout)
    }

    /// The next command frame, looked for (yielding the core) for up to `poll` and then
    /// waited for up to `timeout` in all: a lockstep bus, whose master answers within
    /// microseconds, is met without a wake-up through the kernel each cycle.
    pub fn poll_command(
        &self,
        poll: Duration,
        timeout: Duration,
    ) -> Result<Option<Received<BusCommand>>, IpcError> {
        self.command.poll_then_wait(poll, timeout)
    }
}

/// The controller's side of the bus: reads feedback, publishes commands.
pub struct BusMaster {
    feedback: Reader<BusFeedback>,
    command: Writer<BusCommand>,
}

impl BusMaster {
    /// Opens both bus services; fails if another controller already publishes commands.
    pub fn new(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        Ok(Self {
            feedback: Reader::new(
                node,
                names.bus_feedback(),
                bus(settings::BUS_FEEDBACK),
                Some(bus_event()),
                BusFeedback::validate,
            )?,
            command: Writer::new(
                node,
                names.bus_command(),
                bus(settings::BUS_COMMAND),
                Some(bus_event()),
            )?,
        })
    }

    /// The next feedback frame, waiting up to `timeout` (the bus deadline).
    pub fn wait_feedback(
        &self,
        timeout: Duration,
    ) -> Result<Option<Received<BusFeedback>>, IpcError> {
        self.feedback.wait(timeout)
    }

    /// The next feedback frame, looked for (yielding the core) for up to `poll` and then
    /// waited for up to `timeout` in all (a lockstep bus: [`BusDrive::poll_command`]).
    pub fn poll_feedback(
        &self,
        poll: Duration,
        timeout: Duration,
    ) -> Result<Option<Received<BusFeedback>>, IpcError> {
        self.feedback.poll_then_wait(poll, timeout)
    }

    /// The next feedback frame, without waiting.
    pub fn try_feedback(&self) -> Result<Option<Received<BusFeedback>>, IpcError> {
        self.feedback.try_receive()
    }

    /// Publishes a command and notifies the bus.
    pub fn publish(&self, command: &BusCommand) -> Result<(), IpcError> {
        self.command.send(command)
    }
}

/// The daemon's state publisher.
pub struct StatePublisher(Writer<HandState>);

impl StatePublisher {
    /// Opens `<prefix>/state`; fails if another daemon publishes it.
    pub fn new(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        let limits = names.limits();
        let (publishers, buffer, history) = settings::STATE_PUBLISHERS_BUFFER_HISTORY;
        let state = (publishers, limits.state_subscribers(), buffer, history);
        Ok(Self(Writer::new(
            node,
            names.state(),
            Open::OrCreate(state, limits.nodes()),
            None,
        )?))
    }

    /// Publishes one state.
    pub fn publish(&self, state: &HandState) -> Result<(), IpcError> {
        self.0.send(state)
    }
}

/// A reader of `<prefix>/state`.
pub struct StateSubscriber(Reader<HandState>);

impl StateSubscriber {
    /// Opens `<prefix>/state`.
    pub fn new(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        Ok(Self(Reader::new(
            node,
            names.state(),
            Open::Existing("daemon (ffd serve)"),
            None,
            HandState::validate,
        )?))
    }

    /// The newest state received since the last call; bad frames are counted in `bad`.
    pub fn latest(&self, bad: &mut u64) -> Result<Option<HandState>, IpcError> {
        self.0.latest(bad)
    }
}

/// The simulator's truth publisher.
pub struct TruthPublisher(Writer<SimTruth>);

impl TruthPublisher {
    /// Opens `<prefix>/sim/truth`.
    pub fn new(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        Ok(Self(Writer::new(
            node,
            names.sim_truth(),
            bus(settings::SIM_TRUTH),
            None,
        )?))
    }

    /// Publishes one cycle's truth.
    pub fn publish(&self, truth: &SimTruth) -> Result<(), IpcError> {
        self.0.send(truth)
    }
}

/// A reader of `<prefix>/sim/truth` (tests and the demo; in the daemon only its 3D view's, for
/// people: the controller never reads it).
pub struct TruthSubscriber(Reader<SimTruth>);

impl TruthSubscriber {
    /// Opens `<prefix>/sim/truth`.
    pub fn new(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        Self::open(node, names, bus(settings::SIM_TRUTH))
    }

    /// Opens `<prefix>/sim/truth` only if a simulator has made it (the daemon's 3D view, which
    /// must not create a simulator's service on a real hand).
    pub fn existing(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        Self::open(node, names, Open::Existing("simulator (ffd sim)"))
    }

    fn open(
        node: &Node<Transport>,
        names: &ServiceNames,
        open: Open<(usize, usize, usize, usize)>,
    ) -> Result<Self, IpcError> {
        Ok(Self(Reader::new(
            node,
            names.sim_truth(),
            open,
            None,
            SimTruth::validate,
        )?))
    }

    /// The next buffered truth frame.
    pub fn try_receive(&self) -> Result<Option<Received<SimTruth>>, IpcError> {
        self.0.try_receive()
    }

    /// The newest truth since the last call.
    pub fn latest(&self, bad: &mut u64) -> Result<Option<SimTruth>, IpcError> {
        self.0.latest(bad)
    }
}
