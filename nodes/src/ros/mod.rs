//! The thin layer over ros2-client every node uses: context from the ROS environment, node names and
//! remaps from the ROS command line, declared parameters with their overrides, QoS profiles, full-name
//! rosout logging and `/clock` (rosgraph_msgs/msg/Clock) for `use_sim_time`.

use std::collections::BTreeMap;
use std::net::{IpAddr, Ipv4Addr};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context as _, Result};
use futures::StreamExt;
use mavteam_msgs::builtin_interfaces::Time;
use mavteam_msgs::rosgraph_msgs::Clock;
use mavteam_msgs::RosMessage;
use ros2_client::log::LogLevel;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
use ros2_client::rosout::RosoutRaw;
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeLoggingHandle, NodeName, NodeOptions, Parameter, ParameterValue, Publisher, QosProfile, ServiceMapping,
    ServiceTypeName, Subscription,
};
use rustdds::DomainParticipantBuilder;

use args::{domain_id_from_env, localhost_only_from_env, resolve_name, split_args, RosArgs};

pub mod args;
pub mod params;

pub use mavteam_convert::wire::Qos;
pub use params::{Access, Param, ParamValue, Parameters, Range};

/// Reliable, volatile, keep last 100: state and command topics. A reliable writer also serves
/// rclpy's default (reliable) and sensor-data (best-effort) subscriptions.
pub fn qos_state() -> Qos {
    Qos::state()
}

/// Reliable, transient local, keep last `depth`: latched topics (genome info, episode results).
pub fn qos_latched(depth: u32) -> Qos {
    Qos::latched(depth)
}

/// ros2-client's profile of one of ours.
fn profile(qos: Qos) -> QosProfile {
    let profile = QosProfile::publisher_default()
        .reliability(Reliability::Reliable { when_full: WhenFull::Wait(std::time::Duration::from_millis(100)) })
        .history(History::KeepLast { depth: qos.depth as usize });
    let profile = if qos.transient_local { profile.durability(Durability::TransientLocal) } else { profile };
    if qos.reliable {
        profile
    } else {
        profile.reliability(Reliability::BestEffort)
    }
}

/// A failure of the middleware, as the nodes see it: the ROS adapter's own error type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct RosError(pub String);

impl RosError {
    fn of(e: impl std::fmt::Debug) -> Self {
        RosError(format!("{e:?}"))
    }
}

/// A topic writer.
pub struct Writer<M: RosMessage> {
    inner: Publisher<M>,
}

impl<M: RosMessage> Writer<M> {
    pub fn publish(&self, message: M) -> std::result::Result<(), RosError> {
        self.inner.publish(message).map_err(|e| RosError(e.to_string()))
    }

    /// Readers DDS has matched with this writer.
    pub fn readers(&self, node: &RosNode) -> usize {
        self.inner.get_subscription_count(&node.node)
    }
}

/// A topic reader: [`Reader::stream`] or [`spawn_forward`] takes its messages.
pub struct Reader<M: RosMessage> {
    inner: Subscription<M>,
}

impl<M: RosMessage> Reader<M> {
    /// Every message as it arrives; one that does not decode is an `Err` with what was wrong.
    pub fn stream(&self) -> impl futures::Stream<Item = std::result::Result<M, RosError>> + '_ {
        self.inner.async_stream().map(|m| m.map(|(msg, _)| msg).map_err(RosError::of))
    }

    /// Each sample with its writer's GID: which publisher (participant and writer) sent it.
    pub fn stream_with_writer(&self) -> impl futures::Stream<Item = std::result::Result<(M, [u8; 16]), RosError>> + '_ {
        self.inner.async_stream().map(|m| m.map(|(msg, info)| (msg, info.publisher_gid().to_bytes16())).map_err(RosError::of))
    }
}

/// Longest refusal reason a parameter service replies with, bytes.
pub const MAX_REASON_BYTES: usize = 1000;
/// Longest log line, bytes (a message quoting a huge input is cut).
pub const MAX_LOG_BYTES: usize = 4000;

/// Log levels in rosout's numbering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    Debug = 10,
    Info = 20,
    Warn = 30,
    Error = 40,
}

impl Level {
    fn parse(s: &str) -> Result<Self> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "debug" => Level::Debug,
            "info" => Level::Info,
            "warn" | "warning" => Level::Warn,
            "error" | "fatal" => Level::Error,
            other => bail!("--log-level: expected debug, info, warn or error, got {other:?}"),
        })
    }
}

/// What a node declares: its default name and namespace and its parameters ([`Parameters`]).
pub struct NodeSpec {
    pub name: &'static str,
    pub namespace: &'static str,
    pub parameters: Vec<Param>,
}

impl NodeSpec {
    pub fn of<P: Parameters>(name: &'static str, namespace: &'static str) -> Self {
        NodeSpec { name, namespace, parameters: P::declarations() }
    }
}

fn to_ros_value(v: &ParamValue) -> ParameterValue {
    match v.clone() {
        ParamValue::Bool(b) => ParameterValue::Boolean(b),
        ParamValue::Integer(i) => ParameterValue::Integer(i),
        ParamValue::Double(d) => ParameterValue::Double(d),
        ParamValue::String(s) => ParameterValue::String(s),
        ParamValue::BoolArray(a) => ParameterValue::BooleanArray(a),
        ParamValue::IntegerArray(a) => ParameterValue::IntegerArray(a),
        ParamValue::DoubleArray(a) => ParameterValue::DoubleArray(a),
        ParamValue::StringArray(a) => ParameterValue::StringArray(a),
    }
}

/// Ours of ros2-client's value; `Err` names what has no counterpart (not set, a byte array).
fn from_ros_value(v: &ParameterValue) -> std::result::Result<ParamValue, String> {
    Ok(match v.clone() {
        ParameterValue::Boolean(b) => ParamValue::Bool(b),
        ParameterValue::Integer(i) => ParamValue::Integer(i),
        ParameterValue::Double(d) => ParamValue::Double(d),
        ParameterValue::String(s) => ParamValue::String(s),
        ParameterValue::BooleanArray(a) => ParamValue::BoolArray(a),
        ParameterValue::IntegerArray(a) => ParamValue::IntegerArray(a),
        ParameterValue::DoubleArray(a) => ParamValue::DoubleArray(a),
        ParameterValue::StringArray(a) => ParamValue::StringArray(a),
        ParameterValue::NotSet => return Err("no value".into()),
        ParameterValue::ByteArray(_) => return Err("a byte array".into()),
    })
}

/// A validator or set-action callback: `Err` is the refusal reason rclpy sees.
pub type ParamCallback = Box<dyn Fn(&str, &ParamValue) -> Result<(), String> + Send + Sync>;

/// Shared logger with the node's full name (`mav_0.mav_controller`, as rclcpp names it).
#[derive(Clone)]
pub struct Logger {
    handle: Arc<NodeLoggingHandle>,
    pub name: String,
    min_level: Level,
    clock: SimClock,
    /// Per topic, the rate limit of "malformed message dropped" lines.
    malformed: Arc<std::sync::Mutex<Repeats<String>>>,
}

impl Logger {
    pub fn log(&self, level: Level, msg: &str) {
        if level < self.min_level {
            return;
        }
        let stamp = self.clock.now();
        let msg = mavteam_core::clip(msg, MAX_LOG_BYTES);
        let msg = msg.as_ref();
        let label = match level {
            Level::Debug => "DEBUG",
            Level::Info => "INFO",
            Level::Warn => "WARN",
            Level::Error => "ERROR",
        };
        eprintln!("[{label}] [{}.{:09}] [{}]: {msg}", stamp.sec, stamp.nanosec, self.name);
        let ros_level = match level {
            Level::Debug => LogLevel::Debug,
            Level::Info => LogLevel::Info,
            Level::Warn => LogLevel::Warn,
            Level::Error => LogLevel::Error,
        };
        self.handle.rosout_raw(ros2_client::builtin_interfaces::Time::from_nanos(stamp.to_nanos()), ros_level, &self.name, msg, file!(), "", line!());
    }

    pub fn info(&self, msg: &str) {
        self.log(Level::Info, msg)
    }
    pub fn warn(&self, msg: &str) {
        self.log(Level::Warn, msg)
    }

    /// A sample on `topic` that did not decode (`error`, as [`Reader::stream`] gives it). Said at
    /// most every [`REPEATS_PERIOD`] per topic with how many were held back, since a faulty or
    /// hostile peer sends them by the thousand, and with the error's kind only: its text quotes
    /// the peer's bytes.
    pub fn malformed(&self, topic: &str, error: impl std::fmt::Display) {
        let held = self.malformed.lock().unwrap_or_else(|e| e.into_inner()).admit(topic.to_owned(), std::time::Instant::now());
        if let Some(held) = held {
            self.warn(&malformed_line(topic, &error.to_string(), held));
        }
    }
}

/// How long a node waits before it repeats a warning of the same kind (with the count it held back).
pub const REPEATS_PERIOD: Duration = Duration::from_secs(5);

/// The line [`Logger::malformed`] says.
fn malformed_line(topic: &str, error: &str, held: u64) -> String {
    let kind: String = error.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').take(40).collect();
    let kind = if kind.is_empty() { "undecodable" } else { &kind };
    let more = if held > 0 { format!(" ({held} more since the last such line)") } else { String::new() };
    format!("{topic}: malformed message dropped: {kind}{more}")
}

/// The node's notion of now: wall time, or the latest `/clock` when `use_sim_time` is true.
#[derive(Clone, Default)]
pub struct SimClock {
    sim: Arc<Mutex<Option<Time>>>,
    use_sim_time: Arc<std::sync::atomic::AtomicBool>,
}

impl SimClock {
    pub fn now(&self) -> Time {
        if self.use_sim_time.load(std::sync::atomic::Ordering::Relaxed) {
            self.sim.lock().map(|t| t.unwrap_or_default()).unwrap_or_default()
        } else {
            let d = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
            Time { sec: d.as_secs() as i32, nanosec: d.subsec_nanos() }
        }
    }
}

/// One DDS participant and its ROS context, shared by every node of a process (one node per
/// process, or many in a container, as rclcpp composes nodes).
#[derive(Clone)]
pub struct Dds {
    participant: rustdds::DomainParticipant,
    context: Context,
    /// The latest `/clock` of the process, read by one subscription (the first node's) for every
    /// node on this participant: a container of 64 controllers then takes each tick once, not 64
    /// times (the swarm issue), and every node's sim time is the same.
    sim_time: Arc<Mutex<Option<Time>>>,
    clock_subscribed: Arc<std::sync::atomic::AtomicBool>,
}

impl Dds {
    /// The participant of `ROS_DOMAIN_ID` and `ROS_AUTOMATIC_DISCOVERY_RANGE`/`ROS_LOCALHOST_ONLY`.
    pub fn from_env() -> Result<Self> {
        Self::new(domain_id_from_env()?, localhost_only_from_env())
    }

    pub fn new(domain: u16, localhost_only: bool) -> Result<Self> {
        rustdds::fragment_limits::set_max_process_bytes(MAX_REASSEMBLY_BYTES);
        let mut builder = DomainParticipantBuilder::new(domain);
        if localhost_only {
            builder = builder.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        let participant = builder.build().with_context(|| format!("creating the DDS participant on domain {domain}"))?;
        let context = Context::from_domain_participant(participant.clone()).context("creating the ROS context")?;
        Ok(Dds { participant, context, sim_time: Arc::default(), clock_subscribed: Arc::default() })
    }
}

/// A running node: the ros2-client node plus what ros2-client does not do for us.
pub struct RosNode {
    node: Node,
    participant: rustdds::DomainParticipant,
    pub namespace: String,
    pub name: String,
    pub args: RosArgs,
    pub logger: Logger,
    pub clock: SimClock,
    clock_sub: Option<Reader<Clock>>,
    /// Set by every parameter change after start-up; [`RosNode::take_parameter_change`] clears it.
    changed: Arc<std::sync::atomic::AtomicBool>,
}

impl RosNode {
    /// Parse the command line and environment, create the context and the node with its parameters.
    /// `validator` sees every parameter change before it is made; `on_set` after.
    pub fn new(spec: NodeSpec, validator: Option<ParamCallback>, on_set: Option<ParamCallback>) -> Result<Self> {
        let argv: Vec<String> = std::env::args().collect();
        // Bad ROS arguments are an error before the environment is read or a socket opened.
        check_ros_args(&argv)?;
        Self::with_args(spec, argv, domain_id_from_env()?, localhost_only_from_env(), validator, on_set)
    }

    /// As [`RosNode::new`] with explicit arguments and DDS settings (for tests and embedding).
    pub fn with_args(
        spec: NodeSpec,
        argv: Vec<String>,
        domain: u16,
        localhost_only: bool,
        validator: Option<ParamCallback>,
        on_set: Option<ParamCallback>,
    ) -> Result<Self> {
        Self::on(&Dds::new(domain, localhost_only)?, spec, argv, validator, on_set)
    }

    /// A node on an existing participant (a container's): its own name, namespace, parameters and
    /// services from `argv`'s ROS arguments, as a node of its own process would have.
    pub fn on(dds: &Dds, spec: NodeSpec, argv: Vec<String>, validator: Option<ParamCallback>, on_set: Option<ParamCallback>) -> Result<Self> {
        // Non-ROS arguments are ignored, as rclcpp leaves them to the application; ours take none.
        let (_own_args, args) = split_args(argv)?;
        let namespace = args.namespace.clone().unwrap_or_else(|| spec.namespace.to_string());
        let name = args.node_name.clone().unwrap_or_else(|| spec.name.to_string());
        let min_level = args.log_level.as_deref().map(Level::parse).transpose()?.unwrap_or(Level::Info);

        let mut overrides: BTreeMap<String, ParamValue> = args.parameter_overrides(&namespace, &name)?;
        let use_sim_time = match overrides.remove("use_sim_time") {
            None => false,
            Some(ParamValue::Bool(b)) => b,
            Some(other) => bail!("parameter use_sim_time: expected a bool, got {other:?}"),
        };
        // No node of ours reads the ROS graph (DDS endpoint counts are what the sim asks): without
        // its ros_discovery_info reader a container of 64 nodes no longer decodes every node
        // list 64 times over while a swarm starts (docs/performance.md, "256 MAVs: the first
        // episode").
        let mut options = NodeOptions::new().enable_rosout(true).start_parameter_services(true).track_ros_graph(false);
        for param in &spec.parameters {
            let value = match overrides.remove(param.name) {
                Some(v) => param.accept(v, true)?,
                None => param.default.clone(),
            };
            options = options.declare_parameter(param.name, to_ros_value(&value));
        }
        if let Some(unknown) = overrides.keys().next() {
            let known: Vec<&str> = spec.parameters.iter().map(|p| p.name).collect();
            bail!("parameter {unknown}: node {name} has no such parameter (it has: use_sim_time, {})", known.join(", "));
        }
        let declared = spec.parameters.clone();
        let started = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let started_check = started.clone();
        let node_label = name.clone();
        options = options.parameter_validator(Box::new(move |n, v| {
            let check = || {
                if n == "use_sim_time" {
                    return match v {
                        ParameterValue::Boolean(_) => Ok(()),
                        other => Err(format!("parameter use_sim_time: expected a bool, got {other:?}")),
                    };
                }
                let param = declared.iter().find(|p| p.name == n).ok_or_else(|| format!("parameter {n}: node {node_label} has no such parameter"))?;
                let value = from_ros_value(v).map_err(|got| format!("parameter {n}: expected {}, got {got}", params::type_label(&param.default)))?;
                let value = param.accept(value, false).map_err(|e| e.to_string())?;
                if started_check.load(std::sync::atomic::Ordering::SeqCst) && param.access == Access::Startup {
                    return Err(format!("{n} is read at start-up only; restart {node_label} to change it"));
                }
                match &validator {
                    Some(f) => f(n, &value),
                    None => Ok(()),
                }
            };
            // The reason goes back in the service reply: a long one (it may quote the input) must not
            // make the reply too large to deliver.
            check().map_err(|reason| mavteam_core::clip(&reason, MAX_REASON_BYTES).into_owned())
        }));
        let clock = SimClock { sim: dds.sim_time.clone(), use_sim_time: Arc::new(use_sim_time.into()) };
        let clock_for_set = clock.clone();
        let set_logger: Arc<Mutex<Option<Logger>>> = Arc::new(Mutex::new(None));
        let logger_slot = set_logger.clone();
        let changed = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let changed_by_set = changed.clone();
        options = options.parameter_set_action(Box::new(move |n, v| {
            if n == "use_sim_time" {
                if let ParameterValue::Boolean(b) = v {
                    clock_for_set.use_sim_time.store(*b, std::sync::atomic::Ordering::Relaxed);
                }
            }
            let result = match (&on_set, from_ros_value(v)) {
                (Some(f), Ok(value)) => f(n, &value),
                _ => Ok(()),
            };
            // Only changes after start-up are news (the slot is empty while declaring).
            if let (Ok(()), Ok(Some(logger))) = (&result, logger_slot.lock().as_deref()) {
                logger.info(&format!("parameter {n} set to {v:?}"));
                changed_by_set.store(true, std::sync::atomic::Ordering::SeqCst);
            }
            result
        }));

        let (participant, context) = (dds.participant.clone(), &dds.context);
        let node_name = NodeName::new(&namespace, &name).map_err(|e| anyhow::anyhow!("node name {namespace}/{name}: {e:?}"))?;
        let full_name = if namespace == "/" { format!("/{name}") } else { format!("{namespace}/{name}") };
        let node = context.new_node(node_name, options).with_context(|| format!("creating node {full_name}"))?;
        started.store(true, std::sync::atomic::Ordering::SeqCst);
        if use_sim_time {
            node.set_parameter("use_sim_time", ParameterValue::Boolean(true)).map_err(|e| anyhow::anyhow!("use_sim_time: {e}"))?;
        }
        let log_name = format!("{}{}", namespace.trim_start_matches('/').replace('/', "."), if namespace == "/" { name.clone() } else { format!(".{name}") });
        let logger = Logger {
            handle: Arc::new(node.logging_handle()),
            name: log_name,
            min_level,
            clock: clock.clone(),
            malformed: Arc::new(std::sync::Mutex::new(Repeats::new(REPEATS_PERIOD))),
        };
        if let Ok(mut slot) = set_logger.lock() {
            *slot = Some(logger.clone());
        }
        let mut me = RosNode { node, participant, namespace, name, args, logger, clock, clock_sub: None, changed };
        if !dds.clock_subscribed.swap(true, std::sync::atomic::Ordering::SeqCst) {
            me.clock_sub = Some(me.subscribe::<Clock>("/clock", qos_state())?);
        }
        Ok(me)
    }

    /// The fully resolved, remapped name of a topic.
    pub fn topic_name(&self, name: &str) -> String {
        self.args.remap(&resolve_name(name, &self.namespace), &self.namespace)
    }

    fn topic<M: RosMessage>(&mut self, name: &str, qos: &QosProfile) -> Result<rustdds::Topic> {
        let full = self.topic_name(name);
        let parsed = Name::parse(&full).map_err(|e| anyhow::anyhow!("topic {full}: {e:?}"))?;
        self.node.create_topic(&parsed, MessageTypeName::new(M::PACKAGE, M::NAME), qos).with_context(|| format!("creating topic {full} ({})", M::ros_type()))
    }

    pub fn publisher<M: RosMessage>(&mut self, name: &str, qos: Qos) -> Result<Writer<M>> {
        let qos = profile(qos);
        let topic = self.topic::<M>(name, &qos)?;
        let inner = self.node.create_publisher(&topic, Some(qos)).with_context(|| format!("publisher on {}", self.topic_name(name)))?;
        Ok(Writer { inner })
    }

    pub fn subscribe<M: RosMessage>(&mut self, name: &str, qos: Qos) -> Result<Reader<M>> {
        let qos = profile(qos);
        let topic = self.topic::<M>(name, &qos)?;
        let inner = self.node.create_subscription(&topic, Some(qos)).with_context(|| format!("subscription to {}", self.topic_name(name)))?;
        Ok(Reader { inner })
    }

    /// Start the background work on `executor`: ros2-client's spinner (parameter services, graph) and
    /// our `/clock` listener (if this node holds its process's, see [`Dds`]).
    pub fn spawn_background(&mut self, executor: &smol::Executor<'static>) -> Result<()> {
        let spinner = self.node.spinner().context("starting the node spinner")?;
        executor
            .spawn(async move {
                if let Err(e) = spinner.spin().await {
                    eprintln!("spinner stopped: {e:?}");
                }
            })
            .detach();
        if let Some(sub) = self.clock_sub.take() {
            let sim = self.clock.sim.clone();
            let logger = self.logger.clone();
            spawn_forward(
                executor,
                sub,
                move |c: Clock| {
                    if let Ok(mut t) = sim.lock() {
                        *t = Some(c.clock);
                    }
                    true
                },
                move |e| logger.malformed("/clock", e),
            );
        }
        Ok(())
    }

    /// For each of `topics` (resolved names), whether DDS knows a writer on it (one look at the
    /// discovered writers for all of them).
    pub fn publishers_present(&self, topics: &[String]) -> Vec<bool> {
        let writers: std::collections::HashSet<String> =
            self.participant.discovered_writers().into_iter().map(|w| w.publication_topic_data.topic_name).collect();
        topics.iter().map(|t| writers.contains(&format!("rt{t}"))).collect()
    }

    /// The GUIDs (16 bytes: prefix, entity id) of the remote writers DDS has discovered on
    /// `topic` (a resolved ROS name), or on every ROS topic with `None`; for the tests that act as
    /// a hostile peer, which forges datagrams in those writers' names.
    pub fn discovered_writer_guids(&self, topic: Option<&str>) -> Vec<[u8; 16]> {
        let dds_name = topic.map(|t| format!("rt{t}"));
        self.participant
            .discovered_writers()
            .into_iter()
            .filter(|w| {
                let name = &w.publication_topic_data.topic_name;
                dds_name.as_ref().map_or(name.starts_with("rt/"), |n| n == name)
            })
            .map(|w| w.writer_proxy.remote_writer_guid.to_bytes())
            .collect()
    }

    /// The GUIDs of the remote readers DDS has discovered on ROS topics, as
    /// [`RosNode::discovered_writer_guids`] gives the writers'.
    pub fn discovered_reader_guids(&self) -> Vec<[u8; 16]> {
        self.participant
            .discovered_readers()
            .into_iter()
            .filter(|r| r.subscription_topic_data.topic_name().starts_with("rt/"))
            .map(|r| r.reader_proxy.remote_reader_guid.to_bytes())
            .collect()
    }

    /// How many remote readers and writers DDS has discovered (all topics): while it still grows,
    /// discovery is under way.
    pub fn discovered_endpoints(&self) -> usize {
        self.participant.discovered_readers().len() + self.participant.discovered_writers().len()
    }

    /// The current value of a declared parameter.
    pub fn param(&self, name: &str) -> std::result::Result<ParamValue, params::ParamError> {
        let v = self.node.get_parameter(name).ok_or_else(|| params::ParamError::Undeclared { name: name.into() })?;
        from_ros_value(&v).map_err(|got| params::ParamError::Type { name: name.into(), expected: "a declared value", got })
    }

    /// Whether a parameter was set (`ros2 param set`) since the last call: a node that acts on
    /// settable parameters re-reads [`RosNode::parameters`] when this says so.
    pub fn take_parameter_change(&self) -> bool {
        self.changed.swap(false, std::sync::atomic::Ordering::SeqCst)
    }

    /// The node's parameters as their struct, with their current values.
    pub fn parameters<P: Parameters>(&self) -> std::result::Result<P, params::ParamError> {
        P::read(&|name| self.param(name).ok())
    }

    /// How many writers DDS knows on `topic` (a resolved name).
    pub fn publisher_count(&self, topic: &str) -> usize {
        self.node.publisher_count(topic)
    }
}

/// A client of another node's `set_parameters` service: what `ros2 param set` does.
pub struct ParamClient {
    inner: ros2_client::service::Client<SetParametersRequest, SetParametersResponse>,
}

impl RosNode {
    /// A client of the parameters of `node` (its full name, `/mav_0/mav_controller`).
    pub fn parameter_client(&mut self, node: &str) -> Result<ParamClient> {
        let qos = QosProfile::publisher_default().history(History::KeepLast { depth: 1 });
        let name = Name::new(node, "set_parameters").map_err(|e| anyhow::anyhow!("node {node}: {e:?}"))?;
        let inner = self
            .node
            .create_client::<SetParametersRequest, SetParametersResponse>(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("rcl_interfaces", "SetParameters"),
                qos.clone(),
                qos,
            )
            .with_context(|| format!("a client of {node}/set_parameters"))?;
        Ok(ParamClient { inner })
    }
}

impl ParamClient {
    /// Waits until the service is discovered, at most `within`; whether it was. ros2-client's wait
    /// resolves on graph events and can miss one that came before it was called: a caller sends its
    /// requests anyway.
    pub async fn wait_for_service(&self, node: &RosNode, within: Duration) -> bool {
        futures::select! {
            _ = FutureExt::fuse(self.inner.wait_for_service(&node.node)) => true,
            _ = FutureExt::fuse(smol::Timer::after(within)) => false,
        }
    }

    /// One request to set `name` to `value`: the answer (successful, reason), or `None` if none came
    /// within `within` (a fresh client's reader may not be matched yet, and DDS drops the answer).
    pub async fn set(&self, name: &str, value: &ParamValue, within: Duration) -> std::result::Result<Option<(bool, String)>, RosError> {
        let request = SetParametersRequest { parameter: vec![Parameter { name: name.into(), value: to_ros_value(value) }.into()] };
        let id = self.inner.async_send_request(request).await.map_err(RosError::of)?;
        futures::select! {
            r = FutureExt::fuse(self.inner.async_receive_response(id)) => {
                let r: SetParametersResponse = r.map_err(RosError::of)?;
                let first = r.results.first().ok_or_else(|| RosError("set_parameters answered with no result".into()))?;
                Ok(Some((first.successful, first.reason.clone())))
            }
            _ = FutureExt::fuse(smol::Timer::after(within)) => Ok(None),
        }
    }
}

/// Decode a sample's serialized payload (the 4-byte encapsulation header, then the data) as a
/// subscription of ours does: the header's representation must be one the CDR adapter supports,
/// then the adapter decodes. Exposed for the fuzz tests, which feed it arbitrary bytes.
pub fn decode_sample<M: RosMessage>(payload: &[u8]) -> std::result::Result<M, String> {
    use rustdds::no_key::DeserializerAdapter;
    use rustdds::CDRDeserializerAdapter;
    let sample = rustdds::SerializedPayload::from_bytes(&rustdds::bytes::Bytes::copy_from_slice(payload)).map_err(|e| e.to_string())?;
    let encoding = <CDRDeserializerAdapter<M> as DeserializerAdapter<M>>::supported_encodings()
        .iter()
        .find(|r| **r == sample.representation_identifier)
        .ok_or_else(|| format!("unsupported representation {:?}", sample.representation_identifier))?;
    CDRDeserializerAdapter::<M>::from_bytes(&sample.value, *encoding).map_err(|e| e.to_string())
}

/// A sample as it came off the wire: its CDR payload with the 4-byte encapsulation header (the
/// representation the writer used, options zero), never decoded: what a recorder stores.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawSample(pub Vec<u8>);

/// RustDDS adapter that keeps a sample's bytes instead of deserializing them.
pub struct RawAdapter;

#[derive(Clone)]
pub struct RawDecoder;

impl rustdds::no_key::DeserializerAdapter<RawSample> for RawAdapter {
    type Error = std::io::Error;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [rustdds::RepresentationIdentifier] {
        use rustdds::RepresentationIdentifier as R;
        &[R::CDR_LE, R::CDR_BE, R::CDR2_LE, R::CDR2_BE, R::D_CDR2_LE, R::D_CDR2_BE]
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl rustdds::no_key::DefaultDecoder<RawSample> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> rustdds::no_key::Decode<'de, RawSample> for RawDecoder {
    type Error = std::io::Error;

    fn decode_bytes(self, input: &'de [u8], encoding: rustdds::RepresentationIdentifier) -> std::io::Result<RawSample> {
        let mut bytes = Vec::with_capacity(input.len() + 4);
        bytes.extend_from_slice(&encoding.to_bytes());
        bytes.extend_from_slice(&[0, 0]);
        bytes.extend_from_slice(input);
        Ok(RawSample(bytes))
    }
}

impl RosNode {
    /// A reader of `name` (type `pkg/msg/Name`) that hands over raw samples ([`RawSample`]) to
    /// `on_sample` from a task on `executor`. Its reader is a plain DDS reader on the node's
    /// participant: ros2-client lists only readers of typed subscriptions in the ROS graph.
    pub fn forward_raw(
        &mut self,
        executor: &smol::Executor<'static>,
        name: &str,
        ros_type: &str,
        qos: Qos,
        mut on_sample: impl FnMut(RawSample) + Send + 'static,
        on_error: impl Fn(String) + Send + 'static,
    ) -> Result<()> {
        let full = self.topic_name(name);
        let (package, type_name) = match ros_type.split('/').collect::<Vec<_>>()[..] {
            [package, "msg", type_name] | [package, type_name] => (package.to_string(), type_name.to_string()),
            _ => bail!("topic {full}: type {ros_type}: expected package/msg/Name"),
        };
        let parsed = Name::parse(&full).map_err(|e| anyhow::anyhow!("topic {full}: {e:?}"))?;
        let qos = profile(qos);
        let topic =
            self.node.create_topic(&parsed, MessageTypeName::new(&package, &type_name), &qos).with_context(|| format!("creating topic {full} ({ros_type})"))?;
        let dds_qos = rustdds::QosPolicies::from(&qos);
        let reader = self
            .participant
            .create_subscriber(&dds_qos)
            .and_then(|s| s.create_simple_datareader_no_key::<RawSample, RawAdapter>(&topic, Some(dds_qos)))
            .with_context(|| format!("reader of {full}"))?;
        executor
            .spawn(async move {
                let mut stream = Box::pin(reader.as_async_stream());
                while let Some(m) = stream.next().await {
                    match m {
                        Ok(change) => on_sample(change.into_value()),
                        Err(e) => on_error(format!("{e:?}")),
                    }
                }
            })
            .detach();
        Ok(())
    }

    /// The topics DDS has discovered so far, as (ROS name, `pkg/msg/Name`, offered transient local),
    /// ROS topics only (`rt/` in DDS).
    pub fn discovered_topics(&self) -> Vec<(String, String, bool)> {
        self.participant
            .discovered_topics()
            .into_iter()
            .filter_map(|t| {
                let d = &t.topic_data;
                let name = d.name.strip_prefix("rt")?.to_string();
                let ros_type = dds_type_to_ros(&d.type_name)?;
                let latched = matches!(d.durability, Some(rustdds::policy::Durability::TransientLocal));
                Some((name, ros_type, latched))
            })
            .collect()
    }
}

/// `nav_msgs::msg::dds_::Odometry_` -> `nav_msgs/msg/Odometry`.
pub fn dds_type_to_ros(dds: &str) -> Option<String> {
    let parts: Vec<&str> = dds.split("::").collect();
    match parts[..] {
        [package, kind, "dds_", name] => Some(format!("{package}/{kind}/{}", name.strip_suffix('_')?)),
        _ => None,
    }
}

/// Hand every message of `sub` to `on_message` from a task on `executor`, until it returns false;
/// messages that do not decode go to `on_error` (with what was wrong) and are dropped.
pub fn spawn_forward<M: RosMessage>(
    executor: &smol::Executor<'static>,
    sub: Reader<M>,
    mut on_message: impl FnMut(M) -> bool + Send + 'static,
    on_error: impl Fn(String) + Send + 'static,
) {
    executor
        .spawn(async move {
            let mut stream = Box::pin(sub.stream());
            while let Some(m) = stream.next().await {
                match m {
                    Ok(msg) => {
                        if !on_message(msg) {
                            break;
                        }
                    }
                    Err(e) => on_error(e.0),
                }
            }
        })
        .detach();
}

/// `BINARY --help`: what the node is, its parameters with defaults, the ROS arguments it reads.
pub fn help_text(binary: &str, about: &str, spec: &NodeSpec) -> String {
    let mut t = format!("{about}\n\nUsage: {binary} [--help] [--ros-args [-r FROM:=TO] [-p NAME:=VALUE] [--params-file FILE] [--log-level LEVEL]]\n\n");
    t += &format!(
        "Node {}{}{} ({}), parameters (docs/parameters.md):\n",
        spec.namespace,
        if spec.namespace == "/" { "" } else { "/" },
        spec.name,
        "rename with -r __node:=NAME, -r __ns:=/NS"
    );
    for p in &spec.parameters {
        let unit = if p.unit.is_empty() { String::new() } else { format!(", {}", p.unit) };
        let range = if p.range == Range::Any { String::new() } else { format!(", {}", p.range.describe()) };
        let fixed = if p.access == Access::Startup { ", start-up only" } else { ", settable" };
        t += &format!("  {:<22} {}{unit} (default {}{range}{fixed}): {}\n", p.name, p.type_name(), p.default_text(), p.doc);
    }
    t += "  use_sim_time           bool (default false, settable): follow /clock\n\nEnvironment: ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST), ROS_LOCALHOST_ONLY.\n";
    t
}

/// `-h` or `--help` among the arguments before `--ros-args`.
fn wants_help(argv: &[String]) -> bool {
    argv.iter().skip(1).take_while(|a| *a != "--ros-args").any(|a| a == "-h" || a == "--help")
}

/// The whole `main()` of a node binary: with `--help`, print [`help_text`] and exit 0 before reading
/// the environment or opening DDS; else build the node from `spec`, run `body` with it on an
/// executor until the body ends, SIGINT/SIGTERM arrives or a DDS thread dies; any error goes to
/// stderr as `BINARY: error: ...`, exit 1.
pub fn node_main<Fut>(
    binary: &str,
    about: &str,
    spec: NodeSpec,
    build: impl FnOnce(NodeSpec) -> Result<RosNode>,
    body: impl FnOnce(RosNode, Arc<smol::Executor<'static>>) -> Fut,
) where
    Fut: std::future::Future<Output = Result<()>> + Send + 'static,
{
    let help = help_text(binary, about, &spec);
    process_main(binary, &help, move |executor| Ok(body(build(spec)?, executor)));
}

/// [`node_main`] for a process that builds its own nodes (a container): `start` gets the executor
/// and returns the process's main future.
pub fn process_main<Fut>(binary: &str, help: &str, start: impl FnOnce(Arc<smol::Executor<'static>>) -> Result<Fut>)
where
    Fut: std::future::Future<Output = Result<()>> + Send + 'static,
{
    if wants_help(&std::env::args().collect::<Vec<_>>()) {
        print!("{help}");
        return;
    }
    raise_open_file_limit();
    let executor = Arc::new(smol::Executor::new());
    let result = start(executor.clone()).and_then(|main| {
        let dds_threads = thread_names("self", DDS_THREAD_PREFIX);
        let reporter = report_refused_fragments(binary.to_string());
        run_node(executor, async move {
            futures::select! {
                r = Box::pin(main).fuse() => r,
                _ = Box::pin(reporter).fuse() => Ok(()),
                e = Box::pin(watch_threads(dds_threads, DDS_THREAD_PREFIX, Duration::from_millis(500))).fuse() => Err(e),
            }
        })
    });
    if let Err(e) = result {
        eprintln!("{binary}: error: {}", mavteam_core::clip(&format!("{e:#}"), MAX_LOG_BYTES));
        std::process::exit(1);
    }
}

/// Raise the soft limit of open files to the hard one (as Go's runtime does for every program):
/// RustDDS holds several descriptors per endpoint, ~200 per node, so a container of 64 controllers
/// needs ~13 000, far above the usual soft limit of 1024. Left as it is if that fails.
fn raise_open_file_limit() {
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit/setrlimit only read and write the struct passed.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) == 0 && limit.rlim_cur < limit.rlim_max {
            limit.rlim_cur = limit.rlim_max;
            libc::setrlimit(libc::RLIMIT_NOFILE, &limit);
        }
    }
}

/// The ROS arguments of `argv` parse (`--ros-args ...`); else the error naming the bad one. A
/// process checks them before it reads the environment or opens DDS.
pub fn check_ros_args(argv: &[String]) -> Result<()> {
    split_args(argv.to_vec())?;
    Ok(())
}

/// At most one of a repeated log line per `period` (a flood of bad samples must not flood the
/// log); the line itself carries the count so far.
#[derive(Debug)]
pub struct RateLimit {
    period: Duration,
    next: Option<std::time::Instant>,
}

impl RateLimit {
    pub fn new(period: Duration) -> Self {
        RateLimit { period, next: None }
    }

    /// Whether a line is due at `now` (the first always is); if so, the next is `period` later.
    pub fn due(&mut self, now: std::time::Instant) -> bool {
        if self.next.is_some_and(|n| now < n) {
            return false;
        }
        self.next = Some(now + self.period);
        true
    }
}

/// [`RateLimit`] per kind of line: `admit` says whether a line of `key` is due, and how many
/// of its kind were held back since the last one.
#[derive(Debug)]
pub struct Repeats<K: Ord> {
    period: Duration,
    kinds: BTreeMap<K, (RateLimit, u64)>,
}

impl<K: Ord> Repeats<K> {
    pub fn new(period: Duration) -> Self {
        Repeats { period, kinds: BTreeMap::new() }
    }

    /// `Some(held back)` when a line of `key` is due at `now`, else `None` (it is counted).
    pub fn admit(&mut self, key: K, now: std::time::Instant) -> Option<u64> {
        let period = self.period;
        let (limit, held) = self.kinds.entry(key).or_insert_with(|| (RateLimit::new(period), 0));
        if limit.due(now) {
            Some(std::mem::take(held))
        } else {
            *held += 1;
            None
        }
    }
}

/// The bytes a node process's incomplete fragmented samples may hold in all (RustDDS's
/// `fragment_limits`; each sample at most its reader's bound, 1 MiB unless a topic says less):
/// forged DATA_FRAGs grow a node by at most this much (docs/reliability.md, "A hostile network").
pub const MAX_REASSEMBLY_BYTES: usize = 16 << 20;

/// Resolves never; says on stderr, at most every [`REPEATS_PERIOD`], how many fragmented
/// samples RustDDS dropped over its bounds (forged or faulty DATA_FRAGs), so that a node under
/// such a flood says so once, not once per datagram.
async fn report_refused_fragments(binary: String) {
    let (mut reported, mut limit) = (0, RateLimit::new(REPEATS_PERIOD));
    loop {
        smol::Timer::after(Duration::from_millis(250)).await;
        let n = rustdds::fragment_limits::refused_count();
        if n > reported && limit.due(std::time::Instant::now()) {
            eprintln!("[WARN] [{binary}]: dropped {} fragmented DDS samples larger than their bounds ({n} since start)", n - reported);
            reported = n;
        }
    }
}

/// What RustDDS names its threads (the participant's event loop and discovery).
pub const DDS_THREAD_PREFIX: &str = "RustDDS";

/// The names of the threads of process `pid` (`"self"`: this one) that start with `prefix` (Linux
/// truncates them to 15 bytes), sorted.
pub fn thread_names(pid: &str, prefix: &str) -> Vec<String> {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return Vec::new() };
    let mut names: Vec<String> = tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("comm")).ok())
        .map(|n| n.trim_end().to_string())
        .filter(|n| n.starts_with(prefix))
        .collect();
    names.sort();
    names
}

/// Resolves (with the error to end the node with) once a thread of `expected` has ended: a node
/// whose DDS threads are gone is deaf and mute, and must not stay up looking healthy.
pub async fn watch_threads(expected: Vec<String>, prefix: &str, period: Duration) -> anyhow::Error {
    loop {
        smol::Timer::after(period).await;
        let mut now = thread_names("self", prefix);
        let gone: Vec<&String> = expected
            .iter()
            .filter(|name| match now.iter().position(|n| n == *name) {
                Some(k) => {
                    now.swap_remove(k);
                    false
                }
                None => true,
            })
            .collect();
        if !gone.is_empty() {
            return anyhow::anyhow!("DDS thread(s) {gone:?} ended: this node can no longer communicate; exiting");
        }
    }
}

/// Run a node's main future with its background tasks on one executor until the future ends, or
/// until SIGINT/SIGTERM (then `Ok`).
pub fn run_node<F>(executor: Arc<smol::Executor<'static>>, main: F) -> Result<()>
where
    F: std::future::Future<Output = Result<()>> + Send + 'static,
{
    let (stop_tx, stop_rx) = smol::channel::bounded::<()>(1);
    ctrlc::set_handler(move || {
        let _ = stop_tx.try_send(());
    })
    .context("installing the SIGINT/SIGTERM handler")?;
    let ex = executor.clone();
    std::thread::spawn(move || smol::block_on(ex.run(futures::future::pending::<()>())));
    smol::block_on(executor.run(async move {
        futures::select! {
            r = Box::pin(main).fuse() => r,
            _ = stop_rx.recv().fuse() => Ok(()),
        }
    }))
}

use futures::FutureExt;

#[cfg(test)]
mod tests {
    use super::args::params_from_file;
    use super::*;

    fn specs() -> Vec<(&'static str, NodeSpec, &'static str)> {
        vec![
            ("mav_sim.yaml", crate::sim::spec(), "/"),
            ("target_tracker.yaml", crate::tracker::spec(), "/"),
            ("mav_controller.yaml", crate::controller::spec(), "/mav_3"),
            ("mav_recorder.yaml", crate::recorder::spec(), "/"),
            ("mav_bridge.yaml", crate::bridge::spec(), "/"),
        ]
    }

    #[test]
    fn a_rate_limit_lets_one_line_through_per_period() {
        let t0 = std::time::Instant::now();
        let mut r = RateLimit::new(Duration::from_secs(5));
        let due: Vec<bool> = [0, 1, 4999, 5000, 5001, 12000].iter().map(|&ms| r.due(t0 + Duration::from_millis(ms))).collect();
        assert_eq!(due, [true, false, false, true, false, true]);
    }

    #[test]
    fn repeats_are_limited_per_kind_and_counted() {
        let t0 = std::time::Instant::now();
        let mut r = Repeats::new(Duration::from_secs(5));
        assert_eq!(r.admit("ahead", t0), Some(0));
        assert_eq!(r.admit("ahead", t0), None);
        assert_eq!(r.admit("refused", t0), Some(0), "another kind has its own limit");
        assert_eq!(r.admit("ahead", t0 + Duration::from_millis(10)), None);
        assert_eq!(r.admit("ahead", t0 + Duration::from_secs(5)), Some(2), "two held back");
    }

    /// A malformed sample is said by kind, never by what the peer sent.
    #[test]
    fn malformed_lines_name_the_topic_and_kind_only() {
        let error = r#"Deserialization { reason: "Unknown representation id RepresentationIdentifier { bytes: [63, 76] } , Topic = rt/mav_0/odom" }"#;
        assert_eq!(malformed_line("/mav_0/odom", error, 0), "/mav_0/odom: malformed message dropped: Deserialization");
        assert_eq!(malformed_line("/clock", "", 12), "/clock: malformed message dropped: undecodable (12 more since the last such line)");
    }

    /// Every shipped node parameter file names only declared parameters, with their types and the
    /// defaults the code declares (so the files document the code).
    #[test]
    fn shipped_parameter_files_match_the_node_specs() {
        let params = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params");
        for (file, spec, ns) in specs() {
            let path = params.join(file);
            let values = params_from_file(&path, ns, spec.name).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(values.len(), spec.parameters.len(), "{file} lists every parameter of {}", spec.name);
            for (name, value) in values {
                let declared = spec.parameters.iter().find(|p| p.name == name).unwrap_or_else(|| panic!("{file}: {name} is not a parameter of {}", spec.name));
                assert_eq!(value, declared.default, "{file}: {name} is the declared default");
            }
        }
    }

    /// Every declared default is a value its own range admits.
    #[test]
    fn every_default_is_in_its_range() {
        for (_, spec, _) in specs() {
            for p in &spec.parameters {
                assert_eq!(p.accept(p.default.clone(), false).as_ref(), Ok(&p.default), "{}: {}", spec.name, p.name);
            }
        }
    }

    /// docs/parameters.md has one table per node whose rows are the node's declarations: name,
    /// type and unit, default, range, and "(start-up)" exactly for the start-up-only ones.
    #[test]
    fn parameters_md_matches_the_declarations() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/parameters.md");
        let doc = std::fs::read_to_string(&path).unwrap();
        for (_, spec, _) in specs() {
            let heading = format!("## {} (", spec.name);
            let section = doc.split("\n## ").find(|s| format!("## {s}").starts_with(&heading)).unwrap_or_else(|| panic!("parameters.md: no section {heading}"));
            let rows: Vec<Vec<&str>> = section
                .lines()
                .filter(|l| l.starts_with("| ") && !l.starts_with("| parameter"))
                .map(|l| l.trim_matches('|').splitn(5, '|').map(str::trim).collect())
                .collect();
            let expected: Vec<String> = spec
                .parameters
                .iter()
                .map(|p| {
                    let kind = if p.unit.is_empty() { p.type_name().to_string() } else { format!("{}, {}", p.type_name(), p.unit) };
                    let range = if p.range == Range::Any { "any".to_string() } else { p.range.describe() };
                    format!("| {} | {kind} | {} | {range} |", p.name, p.default_text())
                })
                .collect();
            let found: Vec<String> = rows.iter().map(|r| format!("| {} |", r[..4.min(r.len())].join(" | "))).collect();
            assert_eq!(found, expected, "parameters.md, section {}: the first four columns", spec.name);
            for (p, row) in spec.parameters.iter().zip(&rows) {
                let says_startup = row.get(4).is_some_and(|m| m.contains("(start-up)"));
                assert_eq!(
                    says_startup,
                    p.access == Access::Startup,
                    "parameters.md, {}: {} says (start-up) iff it is read at start-up only",
                    spec.name,
                    p.name
                );
            }
        }
    }

    /// Only this module names ros2-client or RustDDS: the nodes, binaries and tests see our types.
    #[test]
    fn only_the_adapter_names_the_middleware() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut offenders = Vec::new();
        let mut dirs = vec![root.join("nodes/src"), root.join("tests")];
        while let Some(dir) = dirs.pop() {
            for entry in std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()) {
                if entry.is_dir() {
                    if entry != root.join("nodes/src/ros") {
                        dirs.push(entry);
                    }
                } else if entry.extension().is_some_and(|e| e == "rs") {
                    let text = std::fs::read_to_string(&entry).unwrap();
                    if text.contains(concat!("ros2", "_client")) || text.contains(concat!("rust", "dds::")) {
                        offenders.push(entry.display().to_string());
                    }
                }
            }
        }
        assert!(offenders.is_empty(), "name ros2-client or RustDDS outside nodes/src/ros: {offenders:?}");
    }

    /// A watched thread that ends is reported by name; live ones are not.
    #[test]
    fn the_watchdog_reports_an_ended_thread() {
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let spawn = |name: &str, stop: Arc<std::sync::atomic::AtomicBool>, life: Duration| {
            std::thread::Builder::new().name(name.into()).spawn(move || {
                let end = std::time::Instant::now() + life;
                while std::time::Instant::now() < end && !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(5));
                }
            })
        };
        let keeps = spawn("wdtest keeps", stop.clone(), Duration::from_secs(30)).unwrap();
        let ends = spawn("wdtest ends", stop.clone(), Duration::from_millis(300)).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        let expected = thread_names("self", "wdtest");
        assert_eq!(expected, vec!["wdtest ends".to_string(), "wdtest keeps".to_string()]);
        let e = smol::block_on(watch_threads(expected, "wdtest", Duration::from_millis(20))).to_string();
        assert!(e.contains("wdtest ends") && !e.contains("keeps"), "{e}");
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        ends.join().unwrap();
        keeps.join().unwrap();
    }
}
