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
//! One file, a little over 600 lines: the settings with which each side opens a service must
//! agree (iceoryx2 refuses a mismatch), so both sides' ports are written here together.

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
/// reader wants the newest data, and sequence numbers tell it what it missed.
pub mod settings {
    /// Clients served at once: each may hold a control connection, a state subscription and a
    /// notifier. The state service has `CLIENTS + 8` subscriber slots (the daemon's own
    /// monitors, a recorder), the control event `CLIENTS + 8` notifiers, every service
    /// `MAX_NODES` nodes. The daemon creates the services with these limits; a client beyond
    /// them gets [`IpcError::Full`](super::IpcError::Full).
    pub const CLIENTS: usize = 64;
    /// Nodes (processes' iceoryx2 nodes) per service: the clients, the daemon, the bus, tools.
    pub const MAX_NODES: usize = CLIENTS + 16;
    /// Bus feedback: one bus; the daemon, a recorder and monitors may read. No history: a
    /// late reader must not act on an old cycle.
    pub const BUS_FEEDBACK: (usize, usize, usize, usize) = (1, 4, 4, 0);
    /// Bus command: one daemon commands; the bus and monitors read.
    pub const BUS_COMMAND: (usize, usize, usize, usize) = (1, 4, 4, 0);
    /// Hand state: one daemon; the clients and a few monitors; history 1 so a new client sees
    /// the latest.
    pub const STATE: (usize, usize, usize, usize) = (1, CLIENTS + 8, 2, 1);
    /// Simulator truth: one simulator; tests read the latest.
    pub const SIM_TRUTH: (usize, usize, usize, usize) = (1, 8, 2, 1);
    /// Control: `CLIENTS` clients, one server.
    pub const CONTROL_CLIENTS: usize = CLIENTS;
    /// Requests a client may have in flight.
    pub const CONTROL_ACTIVE_PER_CLIENT: usize = 2;
    /// Notifiers per event service (the bus events have one writer; control has one per client).
    pub const EVENT_NOTIFIERS: usize = CLIENTS + 8;
    /// Listeners per event service.
    pub const EVENT_LISTENERS: usize = 4;
}

/// What can go wrong with shared memory (never a frame's content: see [`FrameError`]).
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// Every slot of this kind of port is taken: too many clients (or readers) at once.
    #[error(
        "service {service}: all its {port} slots are taken (the control and state services serve {} clients at once, ffipc::settings::CLIENTS; docs/security.md)",
        settings::CLIENTS
    )]
    Full {
        /// Service name.
        service: String,
        /// The kind of port.
        port: &'static str,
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
        })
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
        .map_err(|e| IpcError::Node(format!("{e:?}")))?;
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

pub(crate) fn port_error(
    name: &str,
    port: &'static str,
    e: impl crate::open_error::PortFailure,
) -> IpcError {
    if e.is_full() {
        IpcError::Full {
            service: name.to_string(),
            port,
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

/// Opens (or creates) a publish-subscribe service with the given settings.
pub(crate) fn pubsub<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<Transport>,
    name: &str,
    (max_publishers, max_subscribers, buffer, history): (usize, usize, usize, usize),
) -> Result<publish_subscribe::PortFactory<Transport, T, ()>, IpcError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_nodes(settings::MAX_NODES)
        .max_publishers(max_publishers)
        .max_subscribers(max_subscribers)
        .subscriber_max_buffer_size(buffer)
        .history_size(history)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| open_error(name, &e, None))
}

/// Opens (or creates) an event service.
pub(crate) fn event_service(
    node: &Node<Transport>,
    name: &str,
) -> Result<event::PortFactory<Transport>, IpcError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_nodes(settings::MAX_NODES)
        .max_notifiers(settings::EVENT_NOTIFIERS)
        .max_listeners(settings::EVENT_LISTENERS)
        .open_or_create()
        .map_err(|e| open_error(name, &e, None))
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
        settings: (usize, usize, usize, usize),
        with_event: bool,
    ) -> Result<Self, IpcError> {
        let service = pubsub::<T>(node, &name, settings)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| port_error(&name, "publisher", e))?;
        let (event, notifier) = if with_event {
            let event = event_service(node, &name)?;
            let notifier = event
                .notifier_builder()
                .create()
                .map_err(|e| port_error(&name, "notifier", e))?;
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
        settings: (usize, usize, usize, usize),
        with_event: bool,
        validate: fn(&T) -> Result<(), FrameError>,
    ) -> Result<Self, IpcError> {
        let service = pubsub::<T>(node, &name, settings)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| port_error(&name, "subscriber", e))?;
        let (event, listener) = if with_event {
            let event = event_service(node, &name)?;
            let listener = event
                .listener_builder()
                .create()
                .map_err(|e| port_error(&name, "listener", e))?;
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
            feedback: Writer::new(node, names.bus_feedback(), settings::BUS_FEEDBACK, true)?,
            command: Reader::new(
                node,
                names.bus_command(),
                settings::BUS_COMMAND,
                true,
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
                settings::BUS_FEEDBACK,
                true,
                BusFeedback::validate,
            )?,
            command: Writer::new(node, names.bus_command(), settings::BUS_COMMAND, true)?,
        })
    }

    /// The next feedback frame, waiting up to `timeout` (the bus deadline).
    pub fn wait_feedback(
        &self,
        timeout: Duration,
    ) -> Result<Option<Received<BusFeedback>>, IpcError> {
        self.feedback.wait(timeout)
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
        Ok(Self(Writer::new(
            node,
            names.state(),
            settings::STATE,
            false,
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
            settings::STATE,
            false,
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
            settings::SIM_TRUTH,
            false,
        )?))
    }

    /// Publishes one cycle's truth.
    pub fn publish(&self, truth: &SimTruth) -> Result<(), IpcError> {
        self.0.send(truth)
    }
}

/// A reader of `<prefix>/sim/truth` (tests and the demo; never the daemon).
pub struct TruthSubscriber(Reader<SimTruth>);

impl TruthSubscriber {
    /// Opens `<prefix>/sim/truth`.
    pub fn new(node: &Node<Transport>, names: &ServiceNames) -> Result<Self, IpcError> {
        Ok(Self(Reader::new(
            node,
            names.sim_truth(),
            settings::SIM_TRUTH,
            false,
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
