//! Shared harness of the DDS integration tests: real node processes (killed on drop), a test-side
//! DDS peer built on the same ros2-client layer, and deadlines with messages on every wait.
//!
//! Every participant is loopback-only (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`) and the suite must
//! run inside the private network namespace that `scripts/test.sh` creates; each test has its own
//! ROS domain id.
#![allow(dead_code)]

pub mod rtps;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mavteam_core::{GenomeFile, Provenance, GENE_COUNT};
use mavteam_msgs::RosMessage;
use mavteam_nodes::ros::{qos_state, NodeSpec, ParamClient, ParamValue, Qos, RosNode, Writer};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// Refuse to run DDS tests where multicast could leave the machine.
pub fn assert_private_network() {
    // /proc/self/net/dev lists the interfaces of this process's network namespace.
    let dev = std::fs::read_to_string("/proc/self/net/dev").unwrap_or_default();
    let ifaces: Vec<String> = dev.lines().skip(2).filter_map(|l| l.split(':').next()).map(|n| n.trim().to_string()).collect();
    assert!(
        ifaces.iter().all(|i| i == "lo"),
        "DDS tests must run in a loopback-only network namespace (scripts/test.sh makes one); interfaces here: {ifaces:?}"
    );
}

pub fn bin(name: &str) -> PathBuf {
    let p = match name {
        "mav_sim" => env!("CARGO_BIN_EXE_mav_sim"),
        "target_tracker" => env!("CARGO_BIN_EXE_target_tracker"),
        "mav_controller" => env!("CARGO_BIN_EXE_mav_controller"),
        "mavteam" => env!("CARGO_BIN_EXE_mavteam"),
        "controller_container" => env!("CARGO_BIN_EXE_controller_container"),
        "mav_recorder" => env!("CARGO_BIN_EXE_mav_recorder"),
        "mav_bridge" => env!("CARGO_BIN_EXE_mav_bridge"),
        other => panic!("unknown binary {other}"),
    };
    PathBuf::from(p)
}

pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("mavteam-dds-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }

    pub fn genome(&self, name: &str, genes: &[(usize, f64)]) -> PathBuf {
        let mut g = [0.0; GENE_COUNT];
        for &(i, v) in genes {
            g[i] = v;
        }
        let p = self.0.join(name);
        GenomeFile::new(g, Provenance { tool: "test".into(), ..Default::default() }).save(&p).unwrap();
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The processes of one test, killed (SIGTERM, then SIGKILL) on drop; their output goes to log files
/// that a failing test prints.
pub struct Procs {
    pub domain: u16,
    pub children: Vec<(String, Child)>,
    logs: PathBuf,
    /// An address-space limit (bytes, `ulimit -v`) for the processes started from now on: a test that
    /// provokes huge allocations makes a runaway abort its own process, not wake the OOM killer.
    pub address_space_limit: Option<u64>,
    _share: Share,
}

/// The machine as a test holds it: shared, or alone.
#[allow(dead_code)]
enum Share {
    Shared(std::sync::RwLockReadGuard<'static, ()>),
    Alone(std::sync::RwLockWriteGuard<'static, ()>),
}

/// Tests share the machine; a heavy one (a 64-MAV swarm) takes it [`alone`], so that its minutes of
/// two busy cores do not stretch the others' deadlines, nor theirs its own.
static MACHINE: std::sync::RwLock<()> = std::sync::RwLock::new(());

/// A share of the machine, held by every test's processes (a panicking test leaves it usable).
pub fn share() -> std::sync::RwLockReadGuard<'static, ()> {
    MACHINE.read().unwrap_or_else(|e| e.into_inner())
}

/// The whole machine: waits until no other test runs processes, and keeps them out until dropped.
pub fn alone() -> std::sync::RwLockWriteGuard<'static, ()> {
    MACHINE.write().unwrap_or_else(|e| e.into_inner())
}

pub fn command(program: &Path, domain: u16) -> Command {
    let mut cmd = Command::new(program);
    cmd.current_dir(repo()).env("ROS_DOMAIN_ID", domain.to_string()).env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST").stdin(Stdio::null());
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    cmd
}

/// `ulimit -v BYTES` for the process `cmd` starts.
pub fn limit_address_space(cmd: &mut Command, bytes: u64) {
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(move || {
            let limit = libc::rlimit { rlim_cur: bytes, rlim_max: bytes };
            if libc::setrlimit(libc::RLIMIT_AS, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// The peak resident set of process `pid` so far (bytes, `VmHWM` in /proc): a transient allocation
/// counts too.
pub fn peak_rss_bytes(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status.lines().find_map(|l| l.strip_prefix("VmHWM:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok()).map_or(0, |kb| kb * 1024)
}

impl Procs {
    pub fn new(domain: u16) -> Self {
        Self::holding(domain, Share::Shared(share()))
    }

    /// As [`Procs::new`], for processes that take the machine [`alone`].
    pub fn alone(domain: u16) -> Self {
        Self::holding(domain, Share::Alone(alone()))
    }

    fn holding(domain: u16, share: Share) -> Self {
        assert_private_network();
        let logs = std::env::temp_dir().join(format!("mavteam-dds-logs-{domain}-{}", std::process::id()));
        std::fs::create_dir_all(&logs).unwrap();
        Procs { domain, children: Vec::new(), logs, address_space_limit: None, _share: share }
    }

    /// Start `bin` with `--ros-args ARGS`; stdout and stderr to `<tag>.log`.
    pub fn start(&mut self, tag: &str, binary: &str, ros_args: &[&str]) -> u32 {
        let mut cmd = command(&bin(binary), self.domain);
        if let Some(bytes) = self.address_space_limit {
            limit_address_space(&mut cmd, bytes);
        }
        self.spawn_logged(tag, cmd, ros_args)
    }

    /// Whether process `tag` still runs or has ended with exit code 0 (not aborted, not killed).
    pub fn running_or_done(&mut self, tag: &str) -> bool {
        let (_, child) = self.children.iter_mut().find(|(t, _)| t == tag).unwrap_or_else(|| panic!("no process {tag}"));
        match child.try_wait() {
            Ok(None) => true,
            Ok(Some(status)) => status.success(),
            Err(_) => false,
        }
    }

    /// Spawn `cmd --ros-args ARGS` as process `tag`, stdout and stderr to `<tag>.log`.
    pub fn spawn_logged(&mut self, tag: &str, mut cmd: Command, ros_args: &[&str]) -> u32 {
        let log = File::create(self.logs.join(format!("{tag}.log"))).unwrap();
        cmd.arg("--ros-args").args(ros_args).stdout(log.try_clone().unwrap()).stderr(log);
        let child = cmd.spawn().unwrap_or_else(|e| panic!("starting {tag} ({cmd:?}): {e}"));
        let pid = child.id();
        self.children.push((tag.to_string(), child));
        pid
    }

    /// The usual team: sim, tracker, one controller per MAV (all flying `genome`).
    pub fn team(&mut self, team_size: usize, genome: &Path, sim_args: &[&str]) {
        self.team_in(None, team_size, genome, sim_args);
    }

    /// [`Procs::team`] with a settings file for the sim and every controller.
    pub fn team_in(&mut self, settings: Option<&Path>, team_size: usize, genome: &Path, sim_args: &[&str]) {
        let team = format!("team_size:={team_size}");
        let settings = format!("settings_file:={}", settings.map(|p| p.display().to_string()).unwrap_or_default());
        let mut args = vec!["-p", team.as_str(), "-p", settings.as_str()];
        args.extend_from_slice(sim_args);
        self.start("mav_sim", "mav_sim", &args);
        self.start("target_tracker", "target_tracker", &[]);
        for i in 0..team_size {
            let ns = format!("__ns:=/mav_{i}");
            let g = format!("genome_file:={}", genome.display());
            self.start(&format!("mav_{i}"), "mav_controller", &["-r", &ns, "-p", &g, "-p", &settings]);
        }
    }

    /// The pid of process `tag`.
    pub fn pid(&self, tag: &str) -> u32 {
        self.children.iter().find(|(t, _)| t == tag).unwrap_or_else(|| panic!("no process {tag}")).1.id()
    }

    /// Everything process `tag` has written so far.
    pub fn log(&self, tag: &str) -> String {
        std::fs::read_to_string(self.logs.join(format!("{tag}.log"))).unwrap_or_default()
    }

    pub fn kill(&mut self, tag: &str) {
        let (_, child) = self.children.iter_mut().find(|(t, _)| t == tag).unwrap_or_else(|| panic!("no process {tag}"));
        let _ = child.kill();
        let _ = child.wait();
    }

    /// The last lines of every process's log, with its exit status, or (when it still runs and gdb
    /// is installed) its threads' stacks: a node that hangs or dies silently says where.
    pub fn logs(&mut self) -> String {
        let mut out = String::new();
        for (tag, child) in &mut self.children {
            let text = std::fs::read_to_string(self.logs.join(format!("{tag}.log"))).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(15).collect();
            let state = match child.try_wait() {
                Ok(Some(status)) => format!("exited: {status}"),
                Ok(None) => "running".to_string(),
                Err(e) => format!("unknown: {e}"),
            };
            out.push_str(&format!("--- {tag} ({state}; last lines)\n{}\n", tail.into_iter().rev().collect::<Vec<_>>().join("\n")));
            if state == "running" && text.trim().is_empty() {
                out.push_str(&stacks(child.id()));
            }
        }
        out
    }
}

/// The stacks of every thread of process `pid` (gdb in batch mode), or why not.
fn stacks(pid: u32) -> String {
    let out = Command::new("gdb").args(["-p", &pid.to_string(), "-batch", "-nx", "-ex", "thread apply all bt 40"]).stdin(Stdio::null()).output();
    match out {
        Ok(o) => {
            let text = String::from_utf8_lossy(&o.stdout);
            let frames: Vec<&str> = text.lines().filter(|l| l.starts_with('#') || l.starts_with("Thread")).collect();
            format!("    stacks of the silent process {pid}:\n{}\n", frames.join("\n"))
        }
        Err(e) => format!("    (no stacks of process {pid}: gdb: {e})\n"),
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        if std::thread::panicking() {
            // Before the processes are stopped: a hung one can still be looked at.
            eprintln!("{}", self.logs());
        }
        for (_, c) in &mut self.children {
            unsafe {
                libc::kill(c.id() as i32, libc::SIGTERM);
            }
        }
        let deadline = Instant::now() + Duration::from_secs(3);
        for (_, c) in &mut self.children {
            while Instant::now() < deadline && matches!(c.try_wait(), Ok(None)) {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = std::fs::remove_dir_all(&self.logs);
    }
}

/// A DDS participant on the test's side, over the same layer as the nodes (their ROS adapter).
pub struct Peer {
    pub node: RosNode,
    executor: Arc<smol::Executor<'static>>,
    param_clients: std::collections::HashMap<String, ParamClient>,
}

/// Messages of one subscription.
pub struct Inbox<M> {
    rx: smol::channel::Receiver<M>,
    topic: String,
}

impl<M> Inbox<M> {
    /// The next message, or panic naming the topic and what was awaited.
    pub fn next(&self, within: Duration, what: &str) -> M {
        self.try_next(within).unwrap_or_else(|| panic!("no message on {} within {within:?}: expected {what}", self.topic))
    }

    pub fn try_next(&self, within: Duration) -> Option<M> {
        smol::block_on(async {
            futures::select! {
                m = futures::FutureExt::fuse(self.rx.recv()) => m.ok(),
                _ = futures::FutureExt::fuse(smol::Timer::after(within)) => None,
            }
        })
    }

    /// The first message satisfying `pred` before `within` has passed.
    pub fn until(&self, within: Duration, what: &str, mut pred: impl FnMut(&M) -> bool) -> M {
        let deadline = Instant::now() + within;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.try_next(left) {
                Some(m) if pred(&m) => return m,
                Some(_) => {}
                None => panic!("no message on {} within {within:?} satisfying: {what}", self.topic),
            }
        }
    }
}

impl Peer {
    pub fn new(domain: u16) -> Self {
        assert_private_network();
        let spec = NodeSpec { name: "test_peer", namespace: "/", parameters: vec![] };
        let mut node = RosNode::with_args(spec, vec!["test".into()], domain, true, None, None).expect("test peer node");
        let executor = Arc::new(smol::Executor::new());
        let ex = executor.clone();
        std::thread::spawn(move || smol::block_on(ex.run(futures::future::pending::<()>())));
        node.spawn_background(&executor).unwrap();
        Peer { node, executor, param_clients: Default::default() }
    }

    pub fn subscribe<M: RosMessage>(&mut self, topic: &str) -> Inbox<M> {
        self.subscribe_qos(topic, qos_state())
    }

    pub fn subscribe_qos<M: RosMessage>(&mut self, topic: &str, qos: Qos) -> Inbox<M> {
        let sub = self.node.subscribe::<M>(topic, qos).unwrap();
        let (tx, rx) = smol::channel::unbounded();
        let name = topic.to_string();
        mavteam_nodes::ros::spawn_forward(
            &self.executor,
            sub,
            move |msg| tx.try_send(msg).is_ok(),
            move |e| eprintln!("test peer: {name}: undecodable message: {e}"),
        );
        Inbox { rx, topic: topic.to_string() }
    }

    pub fn publisher<M: RosMessage>(&mut self, topic: &str) -> Writer<M> {
        self.node.publisher::<M>(topic, qos_state()).unwrap()
    }

    /// `ros2 param set NODE NAME VALUE`: (successful, reason). One client per node, kept; the wait
    /// for the service is bounded (10 s); a request whose answer does not come within 5 s is sent again (a fresh client's response reader may not
    /// be matched by the server yet, and DDS drops the answer), up to 20 s in all.
    pub fn set_parameter(&mut self, node: &str, name: &str, value: ParamValue) -> (bool, String) {
        if !self.param_clients.contains_key(node) {
            let client = self.node.parameter_client(node).unwrap();
            self.param_clients.insert(node.to_string(), client);
        }
        let client = &self.param_clients[node];
        let deadline = Instant::now() + Duration::from_secs(20);
        smol::block_on(async {
            client.wait_for_service(&self.node, Duration::from_secs(10)).await;
            while Instant::now() < deadline {
                if let Some(answer) = client.set(name, &value, Duration::from_secs(5)).await.expect("sending set_parameters") {
                    return answer;
                }
            }
            panic!("{node}/set_parameters did not answer within 20 s (4 requests)")
        })
    }
}

/// Two network namespaces ("hosts"), each with loopback and one TAP interface, joined by a relay of
/// ours in this process that copies Ethernet frames between the two TAPs with seeded loss and
/// delay (this kernel has no `netem`). Nothing else is attached to the TAPs, so no packet can leave
/// the machine. Processes are started in a host with [`Procs::start_in`].
pub struct TwoHosts {
    /// Holder processes whose network namespaces are the hosts.
    holders: Vec<Child>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    relay: Vec<std::thread::JoinHandle<()>>,
    /// Frames copied and dropped, both directions.
    pub counts: Arc<std::sync::Mutex<(u64, u64)>>,
}

/// Open a TAP device named `name` in the network namespace of `pid` (from a thread that joins it).
fn open_tap(pid: u32, name: &str) -> File {
    let (pid, name) = (pid, name.to_string());
    std::thread::spawn(move || unsafe {
        let ns = File::open(format!("/proc/{pid}/ns/net")).unwrap();
        assert_eq!(libc::setns(std::os::fd::AsRawFd::as_raw_fd(&ns), libc::CLONE_NEWNET), 0, "setns: {}", std::io::Error::last_os_error());
        let tun = std::fs::OpenOptions::new().read(true).write(true).open("/dev/net/tun").expect("/dev/net/tun");
        #[repr(C)]
        struct IfReq {
            name: [u8; 16],
            flags: libc::c_short,
            _pad: [u8; 22],
        }
        let mut req = IfReq { name: [0; 16], flags: (libc::IFF_TAP | libc::IFF_NO_PI) as libc::c_short, _pad: [0; 22] };
        req.name[..name.len()].copy_from_slice(name.as_bytes());
        const TUNSETIFF: libc::c_ulong = 0x4004_54ca;
        assert_eq!(libc::ioctl(std::os::fd::AsRawFd::as_raw_fd(&tun), TUNSETIFF, &mut req), 0, "TUNSETIFF: {}", std::io::Error::last_os_error());
        tun
    })
    .join()
    .unwrap()
}

fn in_ns(pid: u32, script: &str) {
    let status = Command::new("nsenter").args(["-t", &pid.to_string(), "-n", "sh", "-ec", script]).status().expect("nsenter");
    assert!(status.success(), "in namespace of {pid}: {script}");
}

impl TwoHosts {
    /// Hosts 10.88.0.1 and 10.88.0.2 on one link; each frame is dropped with `loss` and delivered
    /// `delay` after it was sent, in order (seeded: the same frames drop in every run of a sequence).
    pub fn new(loss: f64, delay: Duration, seed: u64) -> Self {
        assert_private_network();
        let mut holders = Vec::new();
        for _ in 0..2 {
            let mut cmd = Command::new("unshare");
            cmd.args(["--net", "sleep", "3600"]).stdin(Stdio::null());
            unsafe {
                use std::os::unix::process::CommandExt;
                cmd.pre_exec(|| {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                    Ok(())
                });
            }
            holders.push(cmd.spawn().expect("unshare --net"));
        }
        // unshare has entered its namespace once its ns link differs from ours.
        let ours = std::fs::read_link("/proc/self/ns/net").unwrap();
        for h in &holders {
            let deadline = Instant::now() + Duration::from_secs(5);
            while std::fs::read_link(format!("/proc/{}/ns/net", h.id())).map(|l| l == ours).unwrap_or(true) {
                assert!(Instant::now() < deadline, "the host namespace did not appear");
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        let taps: Vec<File> = holders.iter().map(|h| open_tap(h.id(), "mtap0")).collect();
        for (k, h) in holders.iter().enumerate() {
            in_ns(
                h.id(),
                &format!(
                    "ip link set lo up; ip link set lo multicast on; ip addr add 10.88.0.{}/24 dev mtap0; ip link set mtap0 multicast on; ip link set mtap0 up; ip route add 224.0.0.0/4 dev mtap0",
                    k + 1
                ),
            );
        }
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let counts = Arc::new(std::sync::Mutex::new((0, 0)));
        let mut relay = Vec::new();
        for (dir, (from, to)) in [(0u64, (0, 1)), (1, (1, 0))] {
            let reader = taps[from].try_clone().unwrap();
            let writer = taps[to].try_clone().unwrap();
            let (stop, counts) = (stop.clone(), counts.clone());
            relay.push(std::thread::spawn(move || relay_frames(reader, writer, loss, delay, seed.wrapping_add(dir), stop, counts)));
        }
        TwoHosts { holders, stop, relay, counts }
    }

    /// The pid whose network namespace is host `k` (0 or 1).
    pub fn host(&self, k: usize) -> u32 {
        self.holders[k].id()
    }
}

/// Copy frames from `reader` to `writer`: each dropped with probability `loss`, the rest written
/// `delay` after they were read, in order.
fn relay_frames(
    reader: File,
    writer: File,
    loss: f64,
    delay: Duration,
    seed: u64,
    stop: Arc<std::sync::atomic::AtomicBool>,
    counts: Arc<std::sync::Mutex<(u64, u64)>>,
) {
    use rand::{Rng, SeedableRng};
    use std::io::{Read, Write};
    let (tx, rx) = std::sync::mpsc::channel::<(Instant, Vec<u8>)>();
    let writer_stop = stop.clone();
    let delivery = std::thread::spawn(move || {
        let mut writer = writer;
        while let Ok((due, frame)) = rx.recv() {
            if writer_stop.load(std::sync::atomic::Ordering::Relaxed) {
                return;
            }
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
            let _ = writer.write_all(&frame);
        }
    });
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut reader = reader;
    let fd = std::os::fd::AsRawFd::as_raw_fd(&reader);
    let mut buf = vec![0u8; 65536];
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        // Wait at most 100 ms so that the thread notices `stop`.
        let mut poll = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
        if unsafe { libc::poll(&mut poll, 1, 100) } <= 0 {
            continue;
        }
        let Ok(n) = reader.read(&mut buf) else { break };
        let dropped = rng.random::<f64>() < loss;
        if let Ok(mut c) = counts.lock() {
            if dropped {
                c.1 += 1;
            } else {
                c.0 += 1;
            }
        }
        if !dropped && tx.send((Instant::now() + delay, buf[..n].to_vec())).is_err() {
            break;
        }
    }
    drop(tx);
    let _ = delivery.join();
}

impl Drop for TwoHosts {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for h in &mut self.holders {
            let _ = h.kill();
            let _ = h.wait();
        }
        for r in self.relay.drain(..) {
            let _ = r.join();
        }
    }
}

impl Procs {
    /// [`Procs::start`] inside the network namespace of `host` (a [`TwoHosts::host`]), discovering
    /// over its link (not loopback only).
    pub fn start_in(&mut self, host: u32, tag: &str, binary: &str, ros_args: &[&str]) -> u32 {
        let mut cmd = command(Path::new("nsenter"), self.domain);
        cmd.env("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET").args(["-t", &host.to_string(), "-n", "--"]).arg(bin(binary));
        self.spawn_logged(tag, cmd, ros_args)
    }
}
