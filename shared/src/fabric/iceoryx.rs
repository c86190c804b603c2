//! The iceoryx2 transport, both ends: how the coordinator hands islands to worker processes on
//! its host and gets them back, over iceoryx2 zero-copy shared memory. The coordinator's end is
//! [`Iceoryx2Link`] (a [`Link`]), the worker's end is [`WorkerFabric`] (an [`Endpoint`]).
//! Apart from the signal latch ([`crate::fabric::signal`], iceoryx2's signal handler) and the
//! `ZeroCopySend` derive on [`crate::fabric::wire::IslandMsg`], this is the only module that
//! touches iceoryx2: the run claims ([`crate::fabric::claim`]) and the clean-up of what runs
//! leave ([`crate::fabric::leftovers`]) ask it about nodes through the functions here.
//!
//! # Topology
//!
//! * one publish-subscribe + event service pair `ridega/w{k}` per worker `k`: the coordinator
//!   publishes, worker `k` subscribes;
//! * one pair `ridega/coordinator` shared by all workers: every worker publishes, the coordinator
//!   subscribes.
//!
//! Every pair carries the single wire type [`IslandMsg`]; a sender publishes the sample and then
//! notifies the event service of the same name, and a receiver blocks on a [`WaitSet`] with its
//! listener attached. Waiting is therefore event-driven (no core burnt spinning), and the
//! coordinator needs one wait for all workers.
//!
//! # Why it is built like this
//!
//! * **Nothing may be dropped silently.** iceoryx2's defaults (2-sample subscriber buffer, safe
//!   overflow that discards the oldest sample, 2 publishers) lose messages. The coordinator
//!   creates every service up front with safe overflow off, history 0 and buffers deeper than
//!   the protocol can ever fill ([`CoordinatorFabric::create`] lists the numbers). Publishers use
//!   `RetryUntilDelivered` with a backpressure handler that gives up after
//!   [`SEND_RETRY_LIMIT`] and turns the failure into a `SendError` (so a stuck or dead
//!   receiver cannot hang the sender forever), a degradation handler that fails instead of
//!   warning, and a send that reached no subscriber at all is an error too.
//! * **Notifications can be lost, samples cannot.** A notification sent before the listener
//!   exists is gone, and several publishes may be covered by one wake-up. So `receive` always
//!   drains the subscriber before it waits and after every wake-up, and a worker creates its
//!   subscriber and listener inside [`WorkerFabric::open`], before it says hello.
//! * **A publisher's samples outlive it only once the subscriber has connected.** A subscriber
//!   maps a publisher's data segment lazily, in its next `receive`. Samples of a publisher that
//!   is dropped (or whose process exits) *before* the subscriber ever connected to it are lost;
//!   once connected, samples already sent stay receivable after the publisher is gone (also
//!   after SIGKILL). The protocol covers this: a worker says hello and waits for a request, and
//!   the coordinator's receipt of the hello is the connection. A worker must therefore not send
//!   and exit before it has heard from the coordinator (e.g. an early ERROR should wait for the
//!   SHUTDOWN, or linger).
//! * **Senders are named by the transport.** Anyone of the same user can open a run's services,
//!   so `receive` returns a [`Received`]: the message and the process id of its sender, found
//!   from the sample's origin (`Sample::origin`, the publisher id of the subscriber's
//!   connection, not a field of the sample) through the service's publisher list (publisher ->
//!   node id -> `UniqueNodeId::pid`), cached per publisher. The receivers decide whom to
//!   believe (the coordinator: its unreaped children; a worker: its parent); [`Injector`]
//!   publishes like a foreign process, for the tests that forge messages.
//! * **Runs are isolated by a prefix.** Every file iceoryx2 creates (in `/dev/shm` and under
//!   `/tmp/iceoryx2/`) starts with `config.global.prefix`; [`run_prefix`] makes one per run, and
//!   the config is built from `Config::default()`, never `Config::global_config()` (which reads
//!   config files from the working directory and home).
//! * **Termination.** Nodes and wait sets use the default `SignalHandlingMode::
//!   HandleTerminationRequests`: iceoryx2 installs a capturing handler for SIGINT, SIGTERM (and
//!   the other non-fatal fetchable signals, e.g. SIGQUIT, SIGTSTP, SIGUSR1) the first time its
//!   global `SignalHandler` is touched, and `WaitSet::wait_and_process_once_with_timeout` /
//!   `Node::wait` report a pending SIGINT/SIGTERM as `TerminationRequest`. Both constructors
//!   call `Node::wait(0)` so the handler is installed right away (otherwise a SIGTERM before the
//!   first wait would kill the process with the default action). iceoryx2's check *consumes* the
//!   signal, so this module latches it ([`crate::fabric::signal`]): once seen, every `receive` still
//!   hands out already-buffered messages but returns [`FabricError::Terminated`] instead of
//!   waiting. An `EINTR` wake-up (`WaitSetRunResult::Interrupt`) just loops: the next wait call
//!   checks for a pending termination first.
//! * **Cleanup.** A process killed with SIGKILL leaves its node behind; the coordinator finds and
//!   removes it with [`CoordinatorFabric::cleanup_dead_nodes`]. Each prefix also leaves a
//!   `<prefix>…global_mgmt` (and similar) file in `/dev/shm` by design;
//!   [`crate::fabric::leftovers::remove_shm_files`] deletes what is left once every process of
//!   the run has exited.
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{
    BackpressureAction, BackpressureInfo, DegradationAction, DegradationCause, DegradationInfo,
};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::waitset::WaitSetRunResult;
use tracing::{debug, info, trace, warn};

use crate::config::ValidConfig;
use crate::fabric::endpoint::{Endpoint, Incoming, Refusal};
use crate::fabric::error::FabricError;
use crate::fabric::link::{Heard, Link, Origin};
use crate::fabric::serve::{hex, serve, Loaded, ServeError};
use crate::fabric::signal;
use crate::fabric::wire::IslandMsg;

/// A received message and who sent it, as the transport says (not as the message says).
#[derive(Debug, Clone, Copy)]
pub struct Received {
    /// The message, not yet validated.
    pub msg: IslandMsg,
    /// The process id of the sender: of the node that created the publisher the sample came
    /// from (`Sample::origin`, the subscriber's connection, then the service's publisher list).
    /// `None` when the publisher is no longer listed and was never seen before.
    pub sender_pid: Option<u32>,
}

/// Service name of the coordinator's inbound channel.
pub const COORDINATOR_SERVICE: &str = "ridega/coordinator";

/// How long a publish keeps retrying into a full receive buffer before it fails. Buffers are
/// sized so that this never happens in the protocol; a full buffer means the receiver is stuck
/// or dead (e.g. a dead worker's subscriber not yet cleaned up).
pub const SEND_RETRY_LIMIT: Duration = Duration::from_secs(2);

fn ierr(
    what: impl std::fmt::Display,
    e: impl std::error::Error + Send + Sync + 'static,
) -> FabricError {
    FabricError::iceoryx(what, e)
}

/// The per-run prefix of every iceoryx2 resource: a valid file name (no '/', 24 bytes).
pub fn run_prefix(run_id: u64) -> String {
    format!("ridega_{run_id:016x}_")
}

/// The iceoryx2 config of a run: defaults, the run's prefix, a 10 s creation timeout (a loaded
/// 2-core machine can take longer than the default 1 s to open a service being created).
pub fn iceoryx_config(prefix: &str) -> Result<Config, FabricError> {
    // iceoryx2 logs warnings to stderr (e.g. a fallback to its global config while removing a
    // dead node's resources); our own errors say what failed, so keep its log to real errors.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|e| ierr(format!("prefix {prefix:?} is not a valid file name"), e))?;
    cfg.global.creation_timeout = Duration::from_secs(10);
    Ok(cfg)
}

/// Sizes of every service of a run. Both sides compute them from the same numbers; only the
/// coordinator creates, so only its values count.
#[derive(Debug, Clone, Copy)]
struct Sizing {
    /// Subscriber buffer of the inbound channel (results, hellos, errors of every worker).
    inbound_depth: usize,
    /// Subscriber buffer of each worker channel.
    outbound_depth: usize,
    /// Publishers on the inbound channel / notifiers on its event.
    inbound_publishers: usize,
    /// Subscribers / listeners on the inbound channel.
    inbound_subscribers: usize,
    /// Publishers / notifiers on a worker channel.
    outbound_publishers: usize,
    /// Subscribers / listeners on a worker channel.
    outbound_subscribers: usize,
    /// Nodes that may open any one service.
    nodes: usize,
}

impl Sizing {
    fn new(workers: usize, islands: usize) -> Sizing {
        Sizing {
            // one result per island in flight + one hello/error per worker + slack; doubled
            // islands so a resend after a crash cannot overflow it either
            inbound_depth: 2 * islands + workers + 8,
            // every island queued at one worker twice over (the coordinator may assign all
            // islands to one worker, plus resends) + slack
            outbound_depth: 2 * islands + workers + 8,
            // a respawned worker's publisher may coexist with its dead predecessor's
            inbound_publishers: 2 * workers + 2,
            inbound_subscribers: 2,
            outbound_publishers: 2,
            // the live worker, a dead predecessor not yet cleaned up, one spare
            outbound_subscribers: 3,
            nodes: 2 * workers + 4,
        }
    }
}

type PubSub = PubSubFactory<ipc::Service, IslandMsg, ()>;
type Event = EventFactory<ipc::Service>;

fn service_name(name: &str) -> Result<ServiceName, FabricError> {
    ServiceName::new(name).map_err(|e| ierr(format!("service name {name}"), e))
}

/// Creates the pub-sub + event pair `name` (coordinator side).
fn create_pair(
    node: &Node<ipc::Service>,
    name: &str,
    depth: usize,
    publishers: usize,
    subscribers: usize,
    nodes: usize,
) -> Result<(PubSub, Event), FabricError> {
    let sname = service_name(name)?;
    let ps = node
        .service_builder(&sname)
        .publish_subscribe::<IslandMsg>()
        .enable_safe_overflow(false)
        .history_size(0)
        .subscriber_max_buffer_size(depth)
        .subscriber_max_borrowed_samples(2)
        .max_publishers(publishers)
        .max_subscribers(subscribers)
        .max_nodes(nodes)
        .create()
        .map_err(|e| ierr(format!("create service {name}"), e))?;
    let ev = node
        .service_builder(&sname)
        .event()
        .max_notifiers(publishers)
        .max_listeners(subscribers)
        .max_nodes(nodes)
        .create()
        .map_err(|e| ierr(format!("create event {name}"), e))?;
    Ok((ps, ev))
}

/// Opens the pair `name` the coordinator created (worker side). Sizes are the creator's; only
/// "no safe overflow" is required, so a service that could drop messages is refused.
fn open_pair(node: &Node<ipc::Service>, name: &str) -> Result<(PubSub, Event), FabricError> {
    let sname = service_name(name)?;
    let ps = node
        .service_builder(&sname)
        .publish_subscribe::<IslandMsg>()
        .enable_safe_overflow(false)
        .open()
        .map_err(|e| ierr(format!("open service {name}"), e))?;
    let ev = node
        .service_builder(&sname)
        .event()
        .open()
        .map_err(|e| ierr(format!("open event {name}"), e))?;
    Ok((ps, ev))
}

fn make_node(cfg: &Config, name: &str) -> Result<Node<ipc::Service>, FabricError> {
    let node_name = NodeName::new(name).map_err(|e| ierr(format!("node name {name}"), e))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(cfg)
        .create::<ipc::Service>()
        .map_err(|e| ierr(format!("create node {name}"), e))?;
    // Touch iceoryx2's signal handler now so SIGINT/SIGTERM are captured from here on.
    install_signal_capture(&node)?;
    Ok(node)
}

fn install_signal_capture(node: &Node<ipc::Service>) -> Result<(), FabricError> {
    match node.wait(Duration::ZERO) {
        Ok(()) => Ok(()),
        Err(NodeWaitFailure::TerminationRequest) => {
            info!("termination requested (SIGINT/SIGTERM)");
            signal::latch();
            Err(FabricError::Terminated)
        }
        // EINTR of the zero sleep: a pending termination shows up at the next wait.
        Err(NodeWaitFailure::Interrupt) => Ok(()),
    }
}

/// The sending half of a channel.
struct Outbox {
    publisher: Publisher<ipc::Service, IslandMsg, ()>,
    notifier: Notifier<ipc::Service>,
    name: String,
}

impl Outbox {
    fn new(ps: &PubSub, ev: &Event, name: &str) -> Result<Outbox, FabricError> {
        let (full, degraded) = (name.to_string(), name.to_string());
        let publisher = ps
            .publisher_builder()
            .max_loaned_samples(2)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &BackpressureInfo| {
                if info.elapsed_time < SEND_RETRY_LIMIT {
                    BackpressureAction::Retry
                } else {
                    warn!(
                        service = %full,
                        waited = ?info.elapsed_time,
                        "a receive buffer stayed full; the send fails"
                    );
                    BackpressureAction::DiscardDataAndFail
                }
            })
            .set_degradation_handler(move |_cause: DegradationCause, _: &DegradationInfo| {
                warn!(service = %degraded, "delivery degraded; the send fails");
                DegradationAction::DegradeAndFail
            })
            .create()
            .map_err(|e| ierr(format!("create publisher on {name}"), e))?;
        let notifier = ev
            .notifier_builder()
            .create()
            .map_err(|e| ierr(format!("create notifier on {name}"), e))?;
        Ok(Outbox {
            publisher,
            notifier,
            name: name.to_string(),
        })
    }

    fn send(&self, msg: &IslandMsg) -> Result<(), FabricError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| ierr(format!("loan on {}", self.name), e))?;
        let delivered = sample
            .write_payload(*msg)
            .send()
            .map_err(|e| ierr(format!("publish on {}", self.name), e))?;
        if delivered == 0 {
            return Err(FabricError::Iceoryx {
                what: format!(
                    "publish on {}: no subscriber connected, message not delivered",
                    self.name
                ),
                source: None,
            });
        }
        // The sample is already in the receiver's buffer; a receiver drains before waiting, so
        // a notification that reaches nobody loses nothing.
        self.notifier
            .notify()
            .map_err(|e| ierr(format!("notify on {}", self.name), e))?;
        Ok(())
    }
}

/// The receiving half of a channel.
struct Inbox {
    subscriber: Subscriber<ipc::Service, IslandMsg, ()>,
    listener: Listener<ipc::Service>,
    waitset: WaitSet<ipc::Service>,
    name: String,
    /// Publisher id -> process id of its node, for publishers seen so far.
    senders: RefCell<HashMap<u128, Option<u32>>>,
}

impl Inbox {
    fn new(ps: &PubSub, ev: &Event, name: &str, depth: usize) -> Result<Inbox, FabricError> {
        let subscriber = ps
            .subscriber_builder()
            .buffer_size(depth)
            .create()
            .map_err(|e| ierr(format!("create subscriber on {name}"), e))?;
        let listener = ev
            .listener_builder()
            .create()
            .map_err(|e| ierr(format!("create listener on {name}"), e))?;
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| ierr(format!("create waitset for {name}"), e))?;
        Ok(Inbox {
            subscriber,
            listener,
            waitset,
            name: name.to_string(),
            senders: RefCell::new(HashMap::new()),
        })
    }

    fn try_take(&self, service: &PubSub) -> Result<Option<Received>, FabricError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => {
                let origin = sample.origin();
                let msg = *sample;
                drop(sample);
                Ok(Some(Received {
                    msg,
                    sender_pid: self.pid_of(service, origin),
                }))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(ierr(format!("receive on {}", self.name), e)),
        }
    }

    /// The process id of the node that created publisher `origin` on `service`: looked up in
    /// the service's publisher list the first time, remembered afterwards (a publisher id is
    /// never reused, and a publisher that is gone has left the list).
    fn pid_of(&self, service: &PubSub, origin: UniquePublisherId) -> Option<u32> {
        let key = origin.value();
        if let Some(pid) = self.senders.borrow().get(&key) {
            return *pid;
        }
        let mut pid = None;
        service.dynamic_config().list_publishers(|d| {
            if d.publisher_id.value() == key {
                pid = d
                    .node_id
                    .pid::<ipc::Service>()
                    .ok()
                    .and_then(|p| u32::try_from(p.value()).ok());
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        });
        if pid.is_some() {
            self.senders.borrow_mut().insert(key, pid);
        }
        pid
    }

    fn receive(
        &self,
        service: &PubSub,
        timeout: Duration,
    ) -> Result<Option<Received>, FabricError> {
        let deadline = Instant::now().checked_add(timeout);
        let guard = self
            .waitset
            .attach_notification(&self.listener)
            .map_err(|e| ierr(format!("attach listener of {} to waitset", self.name), e))?;
        loop {
            if let Some(msg) = self.try_take(service)? {
                return Ok(Some(msg));
            }
            if signal::terminated() {
                return Err(FabricError::Terminated);
            }
            let remaining = match deadline {
                Some(d) => {
                    let now = Instant::now();
                    if now >= d {
                        trace!(service = %self.name, ?timeout, "receive timed out");
                        return Ok(None);
                    }
                    d - now
                }
                None => Duration::MAX,
            };
            let mut drain_err = None;
            let run = self
                .waitset
                .wait_and_process_once_with_timeout(
                    |id| {
                        if id.has_event_from(&guard) {
                            if let Err(e) = self.listener.try_wait(|_| {}) {
                                drain_err = Some(e);
                            }
                        }
                        CallbackProgression::Continue
                    },
                    remaining,
                )
                .map_err(|e| ierr(format!("wait on {}", self.name), e))?;
            if let Some(e) = drain_err {
                return Err(ierr(format!("drain listener of {}", self.name), e));
            }
            match run {
                WaitSetRunResult::TerminationRequest => {
                    info!(service = %self.name, "termination requested (SIGINT/SIGTERM)");
                    signal::latch();
                    // hand out what is already buffered first
                    return match self.try_take(service)? {
                        Some(msg) => Ok(Some(msg)),
                        None => Err(FabricError::Terminated),
                    };
                }
                // EINTR or an event or the timeout: re-check the buffer and the deadline
                WaitSetRunResult::Interrupt
                | WaitSetRunResult::AllEventsHandled
                | WaitSetRunResult::StopRequest => {}
            }
        }
    }
}

/// Coordinator side: owns one outbound channel per worker (service `ridega/w{k}`) and the
/// inbound channel `ridega/coordinator` shared by all workers.
pub struct CoordinatorFabric {
    // ports before the services and the node they live in
    outboxes: Vec<Outbox>,
    inbox: Inbox,
    worker_services: Vec<(PubSub, Event)>,
    _inbound_service: (PubSub, Event),
    config: Config,
    _node: Node<ipc::Service>,
}

impl std::fmt::Debug for CoordinatorFabric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CoordinatorFabric")
            .field("prefix", &self.config.global.prefix)
            .field("workers", &self.outboxes.len())
            .finish_non_exhaustive()
    }
}

impl CoordinatorFabric {
    /// Creates every service of the run (call before spawning workers). Sizing, for `W`
    /// workers and `I` islands: subscriber buffers `2I + W + 8` on every channel, safe overflow
    /// off, history 0; inbound: `2W + 2` publishers/notifiers, 2 subscribers/listeners; per
    /// worker channel: 2 publishers/notifiers, 3 subscribers/listeners (live worker, a dead
    /// predecessor not yet cleaned up, a spare); `2W + 4` nodes per service.
    pub fn create(prefix: &str, workers: usize, islands: usize) -> Result<Self, FabricError> {
        let config = iceoryx_config(prefix)?;
        let node = make_node(&config, "ridega-coordinator")?;
        let s = Sizing::new(workers, islands);
        let inbound = create_pair(
            &node,
            COORDINATOR_SERVICE,
            s.inbound_depth,
            s.inbound_publishers,
            s.inbound_subscribers,
            s.nodes,
        )?;
        let inbox = Inbox::new(&inbound.0, &inbound.1, COORDINATOR_SERVICE, s.inbound_depth)?;
        let mut worker_services = Vec::with_capacity(workers);
        let mut outboxes = Vec::with_capacity(workers);
        for k in 0..workers {
            let name = worker_service(k);
            let svc = create_pair(
                &node,
                &name,
                s.outbound_depth,
                s.outbound_publishers,
                s.outbound_subscribers,
                s.nodes,
            )?;
            outboxes.push(Outbox::new(&svc.0, &svc.1, &name)?);
            worker_services.push(svc);
        }
        debug!(prefix, workers, islands, "created the run's services");
        Ok(CoordinatorFabric {
            outboxes,
            inbox,
            worker_services,
            _inbound_service: inbound,
            config,
            _node: node,
        })
    }

    /// Publishes `msg` to worker `worker` and notifies it. A message that reaches no subscriber
    /// (worker not connected) or cannot be put into its buffer is an error.
    pub fn send(&self, worker: usize, msg: &IslandMsg) -> Result<(), FabricError> {
        let outbox = self
            .outboxes
            .get(worker)
            .ok_or_else(|| FabricError::Iceoryx {
                what: format!(
                    "send to worker {worker}: no such worker (have {})",
                    self.outboxes.len()
                ),
                source: None,
            })?;
        outbox.send(msg)
    }

    /// The next message from any worker: buffered ones first, otherwise waits event-driven up
    /// to `timeout`. `Ok(None)` on timeout, `Err(Terminated)` on SIGINT/SIGTERM.
    pub fn receive(&self, timeout: Duration) -> Result<Option<Received>, FabricError> {
        self.inbox.receive(&self._inbound_service.0, timeout)
    }

    /// Whether worker `worker`'s subscriber and listener exist on its channel.
    pub fn worker_connected(&self, worker: usize) -> bool {
        self.worker_services.get(worker).is_some_and(|(ps, ev)| {
            ps.dynamic_config().number_of_subscribers() >= 1
                && ev.dynamic_config().number_of_listeners() >= 1
        })
    }

    /// Removes the stale resources of every dead node of this run (e.g. a SIGKILLed worker);
    /// returns how many nodes were cleaned up.
    pub fn cleanup_dead_nodes(&self) -> usize {
        let (found, cleaned) = remove_dead_nodes(&self.config);
        if found > 0 {
            info!(
                prefix = %self.config.global.prefix,
                dead = found,
                cleaned,
                "removed the stale resources of dead nodes"
            );
        }
        cleaned
    }
}

/// Removes the stale resources of every dead node under `cfg`'s prefix: how many dead nodes
/// were found and how many of them were cleaned up.
fn remove_dead_nodes(cfg: &Config) -> (usize, usize) {
    let mut dead = Vec::new();
    // collect first, clean afterwards: don't modify the node directory while listing it
    let _ = Node::<ipc::Service>::list(cfg, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    let found = dead.len();
    let cleaned = dead
        .into_iter()
        .map(|view| view.try_remove_stale_resources())
        .filter(Result::is_ok)
        .count();
    (found, cleaned)
}

/// iceoryx2's own clean-up of the dead nodes of the run with this prefix (what a SIGKILLed
/// process left); a prefix that makes no config removes nothing.
pub(crate) fn remove_dead_nodes_of(prefix: &str) {
    if let Ok(cfg) = iceoryx_config(prefix) {
        remove_dead_nodes(&cfg);
    }
}

/// Worker side: subscribes to `ridega/w{k}`, publishes to `ridega/coordinator`.
pub struct WorkerFabric {
    inbox: Inbox,
    outbox: Outbox,
    _services: [(PubSub, Event); 2],
    _node: Node<ipc::Service>,
}

impl std::fmt::Debug for WorkerFabric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkerFabric")
            .field("inbox", &self.inbox.name)
            .finish_non_exhaustive()
    }
}

impl WorkerFabric {
    /// Opens the services the coordinator created and creates this worker's subscriber and
    /// listener before returning, so nothing sent after `open` returns can be missed.
    pub fn open(prefix: &str, worker: usize) -> Result<Self, FabricError> {
        let config = iceoryx_config(prefix)?;
        let node = make_node(&config, &format!("ridega-worker-{worker}"))?;
        let name = worker_service(worker);
        let mine = open_pair(&node, &name)?;
        let depth = mine.0.static_config().subscriber_max_buffer_size();
        let inbox = Inbox::new(&mine.0, &mine.1, &name, depth)?;
        let inbound = open_pair(&node, COORDINATOR_SERVICE)?;
        let outbox = Outbox::new(&inbound.0, &inbound.1, COORDINATOR_SERVICE)?;
        debug!(prefix, worker, "opened the run's services");
        Ok(WorkerFabric {
            inbox,
            outbox,
            _services: [mine, inbound],
            _node: node,
        })
    }

    /// Publishes `msg` to the coordinator and notifies it.
    pub fn send(&self, msg: &IslandMsg) -> Result<(), FabricError> {
        self.outbox.send(msg)
    }

    /// The next message from the coordinator, as [`CoordinatorFabric::receive`].
    pub fn receive(&self, timeout: Duration) -> Result<Option<Received>, FabricError> {
        self.inbox.receive(&self._services[0].0, timeout)
    }
}

/// The worker's end over iceoryx2: its services, and whom it believes. A message counts only
/// when the transport says it comes from the coordinator's process (see
/// [`Received::sender_pid`]); its answers go to the coordinator, in this worker's name.
#[derive(Debug)]
pub struct WorkerEndpoint {
    fabric: WorkerFabric,
    worker: usize,
    /// The coordinator's process id: the one sender believed.
    coordinator: u32,
    /// The coordinator's process id as given (`None`: the parent, whoever it is).
    parent_pid: Option<u32>,
    hello: IslandMsg,
}

impl WorkerEndpoint {
    /// Opens worker `a.worker`'s services of the run (see [`WorkerFabric::open`]).
    pub fn open(a: &Assignment, loaded: &Loaded) -> Result<WorkerEndpoint, FabricError> {
        Ok(WorkerEndpoint {
            fabric: WorkerFabric::open(&a.prefix, a.worker)?,
            worker: a.worker,
            coordinator: a
                .parent_pid
                .unwrap_or_else(std::os::unix::process::parent_id),
            parent_pid: a.parent_pid,
            hello: loaded.hello(a.worker),
        })
    }

    /// How a message not from the coordinator is reported.
    fn refusal(&self, r: &Received) -> Refusal {
        let who = r
            .sender_pid
            .map_or("an unknown process".to_string(), |p| format!("process {p}"));
        Refusal {
            report: format!(
                "ridega-worker {}: ignored a message (kind {}) from {who}, not the coordinator (pid {})",
                self.worker, r.msg.kind, self.coordinator
            ),
        }
    }
}

impl Endpoint for WorkerEndpoint {
    type Ticket = ();
    const POLL: Duration = Duration::from_millis(500);
    const ANSWERS_SHUTDOWN: bool = false;

    fn hello(&mut self) -> Result<(), FabricError> {
        self.fabric.send(&self.hello)?;
        debug!(worker = self.worker, "said hello");
        Ok(())
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<Incoming<()>>, FabricError> {
        Ok(self.fabric.receive(timeout)?.map(|r| {
            if r.sender_pid == Some(self.coordinator) {
                Incoming::Request {
                    ticket: (),
                    msg: Box::new(r.msg),
                }
            } else {
                Incoming::Refused(self.refusal(&r))
            }
        }))
    }

    fn answer(&mut self, (): (), mut reply: IslandMsg) -> Result<(), FabricError> {
        reply.worker = self.worker as u32;
        self.fabric.send(&reply)
    }

    fn coordinator_gone(&mut self) -> bool {
        // The coordinator is our parent; if it is gone we are orphaned.
        crate::fabric::lifetime::parent_gone(self.parent_pid)
    }
}

/// What a worker is told on its command line.
#[derive(Debug, Clone)]
pub struct Assignment {
    /// The run's iceoryx2 prefix.
    pub prefix: String,
    /// This worker's index.
    pub worker: usize,
    /// Number of workers of the run.
    pub workers: usize,
    /// The run id (hex).
    pub run_id: String,
    /// The resolved config of the run.
    pub config: PathBuf,
    /// The hash the config must have (hex).
    pub config_hash: String,
    /// The coordinator's process id (the worker dies with it); the parent when `None`.
    pub parent_pid: Option<u32>,
}

/// Loads and verifies the config; every failure here is [`ServeError::Load`].
pub fn load(a: &Assignment) -> Result<Loaded, ServeError> {
    let cfg = ValidConfig::load(&a.config, &[])?;
    let hash = cfg.hash();
    if hash != a.config_hash {
        return Err(ServeError::load(format!(
            "config {} hashes to {hash}, the coordinator expects {}",
            a.config.display(),
            a.config_hash
        )));
    }
    let run_id = hex("--run-id", &a.run_id)?;
    hex("--config-hash", &a.config_hash)?;
    info!(
        worker = a.worker,
        config = %a.config.display(),
        config_hash = %hash,
        "config loaded and verified"
    );
    Loaded::new(cfg, run_id, a.workers)
}

/// A worker the coordinator started over iceoryx2: loads and verifies the config, then serves
/// ([`serve`]) until shutdown; `Ok` on a shutdown, a lost coordinator or a signal.
pub fn serve_local(a: &Assignment) -> Result<(), ServeError> {
    let loaded = load(a)?;
    let mut endpoint = WorkerEndpoint::open(a, &loaded)?;
    serve(&mut endpoint, &loaded, Some(a.worker))
}

/// Publishes into a run's service `name` (e.g. [`COORDINATOR_SERVICE`] or [`worker_service`])
/// as any process of the same user could: what the message-trust tests use to forge messages.
/// It only publishes (no subscriber), so it takes nothing away from the run's own receivers.
pub struct Injector {
    outbox: Outbox,
    _service: (PubSub, Event),
    _node: Node<ipc::Service>,
}

impl std::fmt::Debug for Injector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Injector")
            .field("service", &self.outbox.name)
            .finish_non_exhaustive()
    }
}

impl Injector {
    /// Opens service `name` of the run with this prefix and creates a publisher on it.
    pub fn open(prefix: &str, name: &str) -> Result<Self, FabricError> {
        let config = iceoryx_config(prefix)?;
        let node = make_node(&config, "ridega-injector")?;
        let service = open_pair(&node, name)?;
        let outbox = Outbox::new(&service.0, &service.1, name)?;
        Ok(Injector {
            outbox,
            _service: service,
            _node: node,
        })
    }

    /// Publishes `msg` and notifies the receiver.
    pub fn send(&self, msg: &IslandMsg) -> Result<(), FabricError> {
        self.outbox.send(msg)
    }
}

/// Workers on this host over iceoryx2 shared memory: slot `k` is the service `ridega/w{k}`.
#[derive(Debug)]
pub struct Iceoryx2Link(pub CoordinatorFabric);

impl Link for Iceoryx2Link {
    fn name(&self) -> &'static str {
        "iceoryx2"
    }

    fn send(&mut self, slot: usize, msg: &IslandMsg, _: Duration) -> Result<(), FabricError> {
        self.0.send(slot, msg)
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<Heard>, FabricError> {
        Ok(self
            .0
            .receive(timeout)?
            .map(|Received { msg, sender_pid }| Heard::Message {
                origin: Origin::Pid(sender_pid),
                msg: Box::new(msg),
            }))
    }

    fn cleanup_dead(&mut self) -> usize {
        self.0.cleanup_dead_nodes()
    }
}

/// Service name of worker `k`'s inbound channel.
pub fn worker_service(k: usize) -> String {
    format!("ridega/w{k}")
}

/// The run id in a file name made by [`run_prefix`] (`ridega_<16 hex>_...`), if it is one.
pub fn run_id_of(name: &str) -> Option<u64> {
    let rest = name.strip_prefix("ridega_")?;
    let (hex, tail) = (rest.get(..16)?, rest.get(16..)?);
    if !tail.starts_with('_') || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    u64::from_str_radix(hex, 16).ok()
}

/// iceoryx2's root folder (`/tmp/iceoryx2/` by default): service, node and event files.
pub(crate) fn iceoryx_root() -> PathBuf {
    let cfg = Config::default();
    PathBuf::from(String::from_utf8_lossy(cfg.global.root_path().as_bytes()).into_owned())
}

/// Whether a run's iceoryx2 nodes could belong to a live process: any node alive, or in a
/// state iceoryx2 cannot tell (inaccessible, undefined). Only all-dead (or no nodes) is dead.
pub(crate) fn nodes_maybe_alive(prefix: &str) -> bool {
    let Ok(cfg) = iceoryx_config(prefix) else {
        return true;
    };
    let mut alive = false;
    let listed = Node::<ipc::Service>::list(&cfg, |state| {
        if !matches!(state, NodeState::Dead(_)) {
            alive = true;
        }
        CallbackProgression::Continue
    });
    alive || listed.is_err()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;
    use crate::fabric::leftovers::{remove_shm_files, shm_files};
    use crate::fabric::wire::{kind, MAX_EPOCH_GENERATIONS, MAX_POPULATION, MAX_TEXT};
    use std::hash::{DefaultHasher, Hash, Hasher};

    const WAIT: Duration = Duration::from_secs(10);

    /// A prefix unique to the test and the process.
    fn prefix(test: &str) -> String {
        let mut h = DefaultHasher::new();
        test.hash(&mut h);
        std::process::id().hash(&mut h);
        std::time::SystemTime::now().hash(&mut h);
        run_prefix(h.finish())
    }

    #[test]
    fn run_ids_are_read_back_from_file_names_made_by_run_prefix() {
        for id in [0, 1, 0xdead_beef, u64::MAX] {
            let name = format!("{}node.global_mgmt", run_prefix(id));
            assert_eq!(run_id_of(&name), Some(id));
        }
        for name in [
            "ridega_",
            "ridega_xyz0000000000000_a",
            "ridega_00000000deadbeefX",
            "iox_x",
        ] {
            assert_eq!(run_id_of(name), None, "{name}");
        }
    }

    /// Removes the prefix's /dev/shm files when the test ends, also on panic.
    struct ShmGuard(String);
    impl Drop for ShmGuard {
        fn drop(&mut self) {
            remove_shm_files(&self.0);
        }
    }

    fn msg(kind: u32, worker: u32, island: u32, epoch: u32) -> IslandMsg {
        let mut m = IslandMsg::new(kind);
        m.worker = worker;
        m.island = island;
        m.epoch = epoch;
        m.members[0] = u64::from(epoch) * 7 + 1;
        m.members[MAX_POPULATION - 1] = u64::from(island);
        m
    }

    fn recv_c(c: &CoordinatorFabric) -> IslandMsg {
        let r = c.receive(WAIT).unwrap().expect("coordinator timed out");
        // every sender in these tests is a thread of this process
        assert_eq!(r.sender_pid, Some(std::process::id()));
        r.msg
    }

    fn recv_w(w: &WorkerFabric) -> IslandMsg {
        let r = w.receive(WAIT).unwrap().expect("worker timed out");
        assert_eq!(r.sender_pid, Some(std::process::id()));
        r.msg
    }

    #[test]
    fn fabric_round_trips_in_order() {
        let p = prefix("fabric_round_trips_in_order");
        let _g = ShmGuard(p.clone());
        let n = 100u32;
        {
            let c = CoordinatorFabric::create(&p, 1, 4).unwrap();
            assert!(!c.worker_connected(0));
            let pw = p.clone();
            let worker = std::thread::spawn(move || {
                let w = WorkerFabric::open(&pw, 0).unwrap();
                w.send(&msg(kind::HELLO, 0, 0, 0)).unwrap();
                for _ in 0..n {
                    let mut m = recv_w(&w);
                    assert_eq!(m.kind, kind::EPOCH_REQUEST);
                    m.kind = kind::EPOCH_RESULT;
                    m.members[1] = m.members[0] * 3;
                    w.send(&m).unwrap();
                }
                assert_eq!(recv_w(&w).kind, kind::SHUTDOWN);
            });
            let hello = recv_c(&c);
            assert_eq!(hello.kind, kind::HELLO);
            assert!(c.worker_connected(0));
            assert!(!c.worker_connected(1));
            assert!(!shm_files(&p).is_empty());
            let t0 = Instant::now();
            for e in 0..n {
                c.send(0, &msg(kind::EPOCH_REQUEST, 0, e % 4, e)).unwrap();
                let r = recv_c(&c);
                assert_eq!(r.kind, kind::EPOCH_RESULT);
                assert_eq!(r.epoch, e);
                assert_eq!(r.island, e % 4);
                assert_eq!(r.members[0], u64::from(e) * 7 + 1);
                assert_eq!(r.members[1], (u64::from(e) * 7 + 1) * 3);
            }
            let rtt = t0.elapsed() / n;
            eprintln!("fabric round trip (event-driven, two threads): {rtt:?}");
            c.send(0, &IslandMsg::new(kind::SHUTDOWN)).unwrap();
            worker.join().unwrap();
            // the worker is gone: sending to it is an error, not a silent drop
            assert!(c.send(0, &IslandMsg::new(kind::SHUTDOWN)).is_err());
            assert_eq!(c.cleanup_dead_nodes(), 0);
            eprintln!("shm files while open: {:?}", shm_files(&p));
        }
        eprintln!("shm files after drop: {:?}", shm_files(&p));
        remove_shm_files(&p);
        assert!(shm_files(&p).is_empty());
    }

    #[test]
    fn fabric_bursts_are_not_dropped() {
        let p = prefix("fabric_bursts_are_not_dropped");
        let _g = ShmGuard(p.clone());
        let islands = 16u32;
        let c = CoordinatorFabric::create(&p, 2, islands as usize).unwrap();
        let pw = p.clone();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
        let worker = std::thread::spawn(move || {
            let w = WorkerFabric::open(&pw, 1).unwrap();
            w.send(&msg(kind::HELLO, 1, 0, 0)).unwrap();
            ready_tx.send(()).unwrap();
            go_rx.recv_timeout(WAIT).unwrap();
            for e in 0..2 * islands {
                let m = recv_w(&w);
                assert_eq!(m.epoch, e);
            }
            for i in 0..islands {
                w.send(&msg(kind::EPOCH_RESULT, 1, i, 0)).unwrap();
            }
        });
        ready_rx.recv_timeout(WAIT).unwrap();
        // receiving the hello connects our subscriber to the worker's publisher, which is what
        // lets its later samples outlive the worker (see the module doc)
        assert_eq!(recv_c(&c).kind, kind::HELLO);
        for e in 0..2 * islands {
            c.send(1, &msg(kind::EPOCH_REQUEST, 1, e % islands, e))
                .unwrap();
        }
        go_tx.send(()).unwrap();
        // the worker's `islands` sends complete (and the worker is gone) before we read any
        worker.join().unwrap();
        for i in 0..islands {
            let m = recv_c(&c);
            assert_eq!((m.island, m.worker), (i, 1));
        }
        assert!(c.receive(Duration::from_millis(10)).unwrap().is_none());
    }

    #[test]
    fn fabric_receive_times_out() {
        let p = prefix("fabric_receive_times_out");
        let _g = ShmGuard(p.clone());
        let c = CoordinatorFabric::create(&p, 1, 1).unwrap();
        let timeout = Duration::from_millis(200);
        let t0 = Instant::now();
        assert!(c.receive(timeout).unwrap().is_none());
        assert!(t0.elapsed() >= timeout - Duration::from_millis(20));
        let w = WorkerFabric::open(&p, 0).unwrap();
        let t0 = Instant::now();
        assert!(w.receive(timeout).unwrap().is_none());
        assert!(t0.elapsed() >= timeout - Duration::from_millis(20));
        assert!(c.receive(Duration::ZERO).unwrap().is_none());
    }

    #[test]
    fn fabric_prefixes_isolate_runs() {
        let pa = prefix("fabric_prefixes_isolate_runs_a");
        let pb = prefix("fabric_prefixes_isolate_runs_b");
        assert_ne!(pa, pb);
        let _ga = ShmGuard(pa.clone());
        let _gb = ShmGuard(pb.clone());
        let ca = CoordinatorFabric::create(&pa, 1, 2).unwrap();
        let cb = CoordinatorFabric::create(&pb, 1, 2).unwrap();
        let wa = WorkerFabric::open(&pa, 0).unwrap();
        let wb = WorkerFabric::open(&pb, 0).unwrap();
        ca.send(0, &msg(kind::EPOCH_REQUEST, 0, 0, 1)).unwrap();
        wb.send(&msg(kind::EPOCH_RESULT, 0, 0, 2)).unwrap();
        assert_eq!(recv_w(&wa).epoch, 1);
        assert_eq!(recv_c(&cb).epoch, 2);
        let short = Duration::from_millis(50);
        assert!(wb.receive(short).unwrap().is_none());
        assert!(ca.receive(short).unwrap().is_none());
        assert!(wa.receive(short).unwrap().is_none());
        assert!(cb.receive(short).unwrap().is_none());
    }

    #[test]
    fn fabric_bytes_round_trip_exactly() {
        let p = prefix("fabric_bytes_round_trip_exactly");
        let _g = ShmGuard(p.clone());
        let c = CoordinatorFabric::create(&p, 1, 1).unwrap();
        let w = WorkerFabric::open(&p, 0).unwrap();
        let mut m = IslandMsg::new(kind::EPOCH_RESULT);
        m.run_id = 0xdead_beef_0bad_f00d; // not this run's id: still delivered
        m.config_hash = 0x0123_4567_89ab_cdef;
        m.worker = 7;
        m.island = 11;
        m.epoch = 13;
        m.generations = 17;
        m.population = MAX_POPULATION as u32;
        m.initial = 1;
        m.n_stats = MAX_EPOCH_GENERATIONS as u32;
        m.generation = 19;
        m.evaluations = 23;
        m.best_chromosome = 29;
        m.best_objective = -1.5e-300;
        m.rng_seed = std::array::from_fn(|i| i as u8 ^ 0xa5);
        m.rng_stream = 31;
        m.rng_word_pos = [37, u64::MAX];
        m.eval_nanos = 41;
        m.kernel_nanos = 47;
        m.batch = 43;
        m.members = std::array::from_fn(|i| (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        m.objectives = std::array::from_fn(|i| i as f64 * 0.25 - 100.0);
        for (i, s) in m.stats.iter_mut().enumerate() {
            let f = i as f64;
            s.generation = i as u64;
            s.evaluations = 2 * i as u64;
            s.best = f;
            s.mean = f + 0.5;
            s.worst = f + 1.0;
            s.std = f * 0.1;
            s.hamming_to_best = f * 0.01;
            s.best_so_far = !(i as u64);
            s.best_so_far_objective = -f;
        }
        m.set_text(&"x".repeat(MAX_TEXT + 10));
        w.send(&m).unwrap();
        let r = recv_c(&c);
        assert_eq!(r.run_id, m.run_id);
        assert_eq!(r.config_hash, m.config_hash);
        assert_eq!(
            (r.kind, r.worker, r.island, r.epoch, r.generations),
            (m.kind, m.worker, m.island, m.epoch, m.generations)
        );
        assert_eq!(
            (r.population, r.initial, r.n_stats, r.text_len, r.batch),
            (m.population, m.initial, m.n_stats, m.text_len, m.batch)
        );
        assert_eq!(
            (r.generation, r.evaluations, r.best_chromosome, r.rng_stream),
            (m.generation, m.evaluations, m.best_chromosome, m.rng_stream)
        );
        assert_eq!(r.best_objective.to_bits(), m.best_objective.to_bits());
        assert_eq!(r.rng_seed, m.rng_seed);
        assert_eq!(r.rng_word_pos, m.rng_word_pos);
        assert_eq!(r.eval_nanos, m.eval_nanos);
        assert_eq!(r.kernel_nanos, m.kernel_nanos);
        assert_eq!(r.members, m.members);
        let bits = |a: &[f64]| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&r.objectives), bits(&m.objectives));
        assert_eq!(r.stats, m.stats);
        assert_eq!(r.text, m.text);
        assert_eq!(r.text(), m.text());
    }
}

/// iceoryx2 shared memory: workers on this host, started by the pool.
#[derive(Debug, Clone, Copy)]
pub struct Iceoryx2;

impl crate::fabric::link::Transport for Iceoryx2 {
    fn name(&self) -> &'static str {
        "iceoryx2"
    }

    fn open(
        &self,
        run: &crate::fabric::link::Opening,
    ) -> Result<crate::fabric::link::Opened, FabricError> {
        let fabric = CoordinatorFabric::create(run.prefix, run.workers, run.islands)?;
        let args = [
            "--prefix".into(),
            run.prefix.into(),
            "--workers".into(),
            run.workers.to_string().into(),
            "--run-id".into(),
            format!("{:016x}", run.run_id).into(),
            "--config".into(),
            run.config.as_os_str().to_owned(),
            "--config-hash".into(),
            run.config_hash.into(),
        ];
        Ok(crate::fabric::link::Opened {
            link: Box::new(Iceoryx2Link(fabric)),
            spawn: crate::fabric::link::Spawn::Local,
            max_slots: run.workers,
            worker: crate::fabric::link::WorkerArgs {
                args: args.to_vec(),
                env: Vec::new(),
            },
        })
    }
}
