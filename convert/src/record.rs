//! Recordings as rosbag2 writes them to MCAP: profile `ros2`, one `ros2msg` schema per type (its
//! `.msg` text with its dependencies, [`mavteam_msgs::definitions`]), one channel per topic with
//! encoding `cdr` and `offered_qos_profiles` in its metadata, payloads as on the wire (CDR with the
//! 4-byte encapsulation header), log time = sim time. Chunks are uncompressed (no C library) and
//! end at every [`Recording::flush`], so a file cut short by a kill is readable up to its last one.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use mavteam_msgs::definitions::ros2msg_schema;

use crate::topics::{Message, TopicInfo};

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {source}")]
    Create { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Schema(#[from] mavteam_msgs::definitions::UnknownType),
    #[error("writing the recording: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("the settings as JSON: {0}")]
    Settings(#[from] serde_json::Error),
    #[error("the recording's writer thread {0}")]
    Writer(&'static str),
    #[error("encoding a message as CDR: {0}")]
    Encode(#[from] cdr_encoding::Error),
    #[error("channel {0} is not in this recording")]
    NoChannel(u16),
}

/// An MCAP file being written.
pub struct Recording<W: Write + Seek> {
    writer: mcap::Writer<W>,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
    /// Messages written so far.
    pub messages: u64,
}

impl Recording<BufWriter<File>> {
    /// A new recording at `path` (an existing file is replaced).
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create { path: path.to_owned(), source })?;
        Recording::new(BufWriter::new(file))
    }
}

impl<W: Write + Seek> Recording<W> {
    pub fn new(out: W) -> Result<Self, RecordError> {
        let options = mcap::WriteOptions::new().profile("ros2").library(concat!("mavteam ", env!("CARGO_PKG_VERSION"))).compression(None).chunk_size(None);
        Ok(Recording { writer: options.create(out)?, schemas: HashMap::new(), channels: HashMap::new(), sequence: HashMap::new(), messages: 0 })
    }

    /// The channel of `topic`, added (with its type's schema) the first time it is asked for.
    pub fn channel(&mut self, topic: &TopicInfo) -> Result<u16, RecordError> {
        if let Some(id) = self.channels.get(&topic.name) {
            return Ok(*id);
        }
        let schema = match self.schemas.get(&topic.ros_type) {
            Some(id) => *id,
            None => {
                let text = ros2msg_schema(&topic.ros_type)?;
                let id = self.writer.add_schema(&topic.ros_type, "ros2msg", text.as_bytes())?;
                self.schemas.insert(topic.ros_type.clone(), id);
                id
            }
        };
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), topic.qos.offered_qos_profiles())]);
        let id = self.writer.add_channel(schema, &topic.name, "cdr", &metadata)?;
        self.channels.insert(topic.name.clone(), id);
        Ok(id)
    }

    /// One payload (CDR with its encapsulation header) on `channel` at `log_time_ns`.
    pub fn write(&mut self, channel: u16, log_time_ns: u64, payload: &[u8]) -> Result<(), RecordError> {
        let sequence = self.sequence.entry(channel).or_insert(0);
        *sequence += 1;
        let header = mcap::records::MessageHeader { channel_id: channel, sequence: *sequence, log_time: log_time_ns, publish_time: log_time_ns };
        self.writer.write_to_known_channel(&header, payload).map_err(|e| match e {
            mcap::McapError::UnknownChannel(..) => RecordError::NoChannel(channel),
            e => RecordError::Mcap(e),
        })?;
        self.messages += 1;
        Ok(())
    }

    /// A message of the run on its topic at `log_time_ns`.
    pub fn put(&mut self, message: &Message, log_time_ns: u64) -> Result<(), RecordError> {
        let channel = self.channel(&message.topic())?;
        self.write(channel, log_time_ns, &message.cdr()?)
    }

    /// Ends the current chunk and hands it to the file: what a kill leaves readable.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        Ok(self.writer.flush()?)
    }

    /// Writes the summary (indexes, statistics) and footer.
    pub fn finish(mut self) -> Result<W, RecordError> {
        self.writer.finish()?;
        Ok(self.writer.into_inner())
    }
}
