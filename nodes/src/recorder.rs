//! `mav_recorder`: records topics to an MCAP file that rosbag2 and its readers open, as `ros2 bag
//! record` does (`mavteam_convert::record` has the layout). Samples are stored as they came off the
//! wire, never decoded. Log time is the node's now: sim time with `use_sim_time`, else wall time.
//!
//! The rules are pure ([`crate::topic_plan::Plan`]: which topics to read when; [`Spool`]: a
//! bounded queue to a writer thread that drops and counts rather than waits, so a slow disk never
//! slows a run); [`run`] only moves samples.

use std::collections::HashMap;
use std::io::{Seek, Write};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use mavteam_convert::record::{RecordError, Recording};
use mavteam_convert::topics::TopicInfo;

use crate::ros::{NodeSpec, Range, RosNode};
use crate::topic_plan::{Plan, Selection};

pub const ABOUT: &str = "mav_recorder: records topics (all, or a list) to an MCAP file in rosbag2's layout (profile ros2, ros2msg schemas, CDR payloads, offered QoS), as `ros2 bag record` does; with use_sim_time the log time is sim time.";

/// What the recorder's start-up log line says once its first readers exist (the launcher waits
/// for it before starting the sim).
pub const READY: &str = "recording to ";

crate::parameters! {
    /// mav_recorder's parameters as declared (docs/parameters.md); [`RecorderParams`] is what it
    /// records with.
    pub struct RecorderParameters {
        /// The MCAP file to write; required (an existing file is replaced).
        output: String = String::new(), "path", Range::Any, Startup;
        /// all, or topic names separated by commas.
        topics: String = "all".into(), "", Range::Any, Startup;
        /// Samples waiting for the disk; a full queue drops new samples and counts them.
        queue: usize = 10_000, "samples", Range::Between(1.0, 10_000_000.0), Startup;
        /// End a chunk this often (wall clock): a killed recorder's file reads up to its last chunk.
        flush_every_s: f64 = 1.0, "s", Range::Between(0.01, 3600.0), Startup;
    }
}

pub fn spec() -> NodeSpec {
    NodeSpec::of::<RecorderParameters>("mav_recorder", "/")
}

/// One sample for the writer, or the end of the recording.
enum Item {
    Sample {
        topic: Arc<TopicInfo>,
        log_time_ns: u64,
        payload: Vec<u8>,
    },
    /// Reader tasks may outlive the spool (they hold senders): the writer stops on this, not on the
    /// last sender's drop.
    End,
}

/// A bounded queue to the thread that writes the recording. `push` never blocks: when the queue
/// is full the sample is dropped and counted. The thread ends a chunk every `flush_every`, so a
/// killed recorder leaves a file readable up to then; dropping the spool finishes the file.
pub struct Spool {
    tx: Option<SyncSender<Item>>,
    dropped: Arc<AtomicU64>,
    thread: Option<JoinHandle<Result<u64, RecordError>>>,
}

impl Spool {
    pub fn new<W: Write + Seek + Send + 'static>(recording: Recording<W>, capacity: usize, flush_every: Duration) -> Self {
        let (tx, rx) = std::sync::mpsc::sync_channel(capacity.max(1));
        let thread = std::thread::Builder::new().name("mcap-writer".into()).spawn(move || write_all(recording, rx, flush_every)).ok();
        Spool { tx: Some(tx), dropped: Arc::new(AtomicU64::new(0)), thread }
    }

    /// A handle for reader tasks.
    pub fn sender(&self) -> SpoolSender {
        SpoolSender { tx: self.tx.clone(), dropped: self.dropped.clone() }
    }

    /// Samples dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Whether the writer thread has ended (only after an error, while the spool is open).
    pub fn writer_ended(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Closes the queue, waits for the writer to write what is queued and finish the file; the
    /// number of messages written.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        self.close()
    }

    fn close(&mut self) -> Result<u64, RecordError> {
        if let Some(tx) = self.tx.take() {
            // Blocks only while the writer drains the queue ahead of it (or not at all if it ended).
            let _ = tx.send(Item::End);
        }
        match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|_| Err(RecordError::Writer("panicked"))),
            None => Err(RecordError::Writer("did not start")),
        }
    }
}

impl Drop for Spool {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.close();
        }
    }
}

/// What reader tasks push samples through.
#[derive(Clone)]
pub struct SpoolSender {
    tx: Option<SyncSender<Item>>,
    dropped: Arc<AtomicU64>,
}

impl SpoolSender {
    /// Queues a sample; false if it was dropped (queue full or writer gone).
    pub fn push(&self, topic: &Arc<TopicInfo>, log_time_ns: u64, payload: Vec<u8>) -> bool {
        let item = Item::Sample { topic: topic.clone(), log_time_ns, payload };
        match self.tx.as_ref().map(|tx| tx.try_send(item)) {
            Some(Ok(())) => true,
            Some(Err(TrySendError::Full(_))) | Some(Err(TrySendError::Disconnected(_))) | None => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }
}

fn write_all<W: Write + Seek>(mut recording: Recording<W>, rx: Receiver<Item>, flush_every: Duration) -> Result<u64, RecordError> {
    let mut channels: HashMap<String, u16> = HashMap::new();
    let mut last_flush = Instant::now();
    loop {
        match rx.recv_timeout(flush_every.saturating_sub(last_flush.elapsed())) {
            Ok(Item::Sample { topic, log_time_ns, payload }) => {
                let channel = match channels.get(&topic.name) {
                    Some(c) => *c,
                    None => {
                        let c = recording.channel(&topic)?;
                        channels.insert(topic.name.clone(), c);
                        c
                    }
                };
                recording.write(channel, log_time_ns, &payload)?;
            }
            Err(RecvTimeoutError::Timeout) => {}
            Ok(Item::End) | Err(RecvTimeoutError::Disconnected) => break,
        }
        if last_flush.elapsed() >= flush_every {
            recording.flush()?;
            last_flush = Instant::now();
        }
    }
    let written = recording.messages;
    let mut out = recording.finish()?;
    out.flush().map_err(|e| RecordError::Mcap(e.into()))?;
    Ok(written)
}

/// The recorder's parameters (docs/parameters.md).
#[derive(Debug, Clone)]
pub struct RecorderParams {
    pub output: std::path::PathBuf,
    pub selection: Selection,
    pub queue: usize,
    pub flush_every: Duration,
}

impl RecorderParams {
    pub fn from_node(node: &RosNode) -> Result<Self> {
        let p: RecorderParameters = node.parameters()?;
        if p.output.is_empty() {
            bail!("parameter output: expected the path of the MCAP file to write (-p output:=run.mcap)");
        }
        let selection = Selection::parse(&p.topics).map_err(anyhow::Error::msg)?;
        Ok(RecorderParams { output: p.output.into(), selection, queue: p.queue, flush_every: Duration::from_secs_f64(p.flush_every_s) })
    }
}

/// Record until stopped (SIGINT/SIGTERM: the file is finished) or until writing fails.
pub async fn run(mut node: RosNode, executor: Arc<smol::Executor<'static>>) -> Result<()> {
    let params = RecorderParams::from_node(&node)?;
    node.spawn_background(&executor)?;
    let recording = Recording::create(&params.output).with_context(|| "parameter output".to_string())?;
    let spool = Spool::new(recording, params.queue, params.flush_every);
    let mut plan = Plan::new(params.selection.clone());
    let open = |node: &mut RosNode, topic| read_into(node, &executor, &spool, topic);
    let reading = plan.open_new(&mut node, true, open)?;
    node.logger.info(&format!("{READY}{} ({} topics so far)", params.output.display(), reading));
    let mut reported_drops = 0;
    let mut last_report = Instant::now();
    let mut warned_missing = false;
    let started = Instant::now();
    loop {
        smol::Timer::after(Duration::from_millis(100)).await;
        plan.open_new(&mut node, false, open)?;
        if !warned_missing && started.elapsed() > Duration::from_secs(10) {
            let missing = plan.missing();
            if !missing.is_empty() {
                node.logger.warn(&format!("listed topics not seen after 10 s (not recorded until they appear): {}", missing.join(", ")));
            }
            warned_missing = true;
        }
        let dropped = spool.dropped();
        if dropped > reported_drops && last_report.elapsed() >= Duration::from_secs(1) {
            node.logger.warn(&format!("{dropped} samples dropped so far: the disk is slower than the run (queue {} samples)", params.queue));
            reported_drops = dropped;
            last_report = Instant::now();
        }
        if spool.writer_ended() {
            return match spool.finish() {
                Ok(_) => Ok(()),
                Err(e) => Err(anyhow::anyhow!("{}: {e}", params.output.display())),
            };
        }
    }
}

/// A raw reader of `topic` whose samples go to `spool`, stamped with the node's now.
fn read_into(node: &mut RosNode, executor: &smol::Executor<'static>, spool: &Spool, topic: TopicInfo) -> Result<()> {
    let topic = Arc::new(topic);
    let (tx, clock, logger) = (spool.sender(), node.clock.clone(), node.logger.clone());
    let (t, name) = (topic.clone(), topic.name.clone());
    node.forward_raw(
        executor,
        &topic.name,
        &topic.ros_type,
        topic.qos,
        move |sample| {
            tx.push(&t, clock.now().to_nanos().max(0) as u64, sample.0);
        },
        move |e| logger.warn(&format!("{name}: sample dropped: {e}")),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A writer that blocks until released: a disk that cannot keep up.
    #[derive(Clone)]
    struct SlowDisk {
        gate: Arc<(std::sync::Mutex<bool>, std::sync::Condvar)>,
        bytes: Arc<std::sync::Mutex<std::io::Cursor<Vec<u8>>>>,
    }

    impl Write for SlowDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let (open, cv) = &*self.gate;
            let mut g = open.lock().unwrap();
            while !*g {
                g = cv.wait(g).unwrap();
            }
            self.bytes.lock().unwrap().write(buf)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Seek for SlowDisk {
        fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
            self.bytes.lock().unwrap().seek(pos)
        }
    }

    /// With the disk stuck, pushes never wait: what does not fit is dropped and counted; once the
    /// disk is back, everything queued is written and the file reads back complete.
    #[test]
    fn a_slow_disk_drops_and_counts_and_never_blocks() {
        let disk = SlowDisk { gate: Arc::new((std::sync::Mutex::new(true), std::sync::Condvar::new())), bytes: Default::default() };
        // A small BufWriter so that the writer thread reaches the stuck disk at the first message;
        // the file's header goes out before the disk sticks.
        let recording = Recording::new(std::io::BufWriter::with_capacity(16, disk.clone())).unwrap();
        *disk.gate.0.lock().unwrap() = false;
        let spool = Spool::new(recording, 8, Duration::from_secs(3600));
        let topic = Arc::new(mavteam_convert::topics::run_topic("/clock").unwrap());
        let tx = spool.sender();
        let t0 = Instant::now();
        let pushed: Vec<bool> =
            (0..100u64).map(|i| tx.push(&topic, i, mavteam_convert::wire::cdr(&mavteam_msgs::rosgraph_msgs::Clock::default()).unwrap())).collect();
        assert!(t0.elapsed() < Duration::from_secs(5), "pushing waited for the disk");
        let kept = pushed.iter().filter(|k| **k).count() as u64;
        assert_eq!(spool.dropped(), 100 - kept);
        assert!((8..=10).contains(&kept), "a queue of 8 (+1 being written) keeps {kept}");
        {
            let (open, cv) = &*disk.gate;
            *open.lock().unwrap() = true;
            cv.notify_all();
        }
        assert_eq!(spool.finish().unwrap(), kept, "finished while a sender is still alive, as reader tasks are");
        assert!(!tx.push(&topic, 0, Vec::new()), "nothing is taken after the end");
        let bytes = disk.bytes.lock().unwrap().get_ref().clone();
        let read: Vec<_> = mcap::MessageStream::new(&bytes).unwrap().collect::<Result<_, _>>().unwrap();
        assert_eq!(read.len() as u64, kept);
        assert!(read.iter().all(|m| m.channel.topic == "/clock"));
    }
}
