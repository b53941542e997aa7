//! An offline run written as a recording: what the sim, the tracker and the controllers would
//! have published over DDS, with the sim's stamps (`mav-evolve episode --mcap`).

use mavteam_core::episode::World;
use mavteam_core::{Command, ScenarioSettings};
use mavteam_msgs::builtin_interfaces::Time;
use mavteam_msgs::geometry_msgs::PointStamped;

use crate::record::{RecordError, Recording};
use crate::topics::{markers_due, settings_message, start_messages, Message, RunShape, StateOf};

/// An offline run as a lockstep run over DDS publishes it: a [`StepObserver`] that writes the sim's
/// messages, the tracker's fix and the controllers' commands, step by step, with the sim's stamps
/// (one step of sim time between episodes, as the sim counts), into a recording. Log time = stamp.
pub struct Export<W: std::io::Write + std::io::Seek> {
    recording: Recording<W>,
    shape: RunShape,
    global_step: u64,
    episode: u32,
    last_commands: Vec<Option<Command>>,
    /// The first write that failed (an observer cannot return it).
    error: Option<RecordError>,
}

impl<W: std::io::Write + std::io::Seek> Export<W> {
    /// A run of `settings` into `recording`, starting with its latched messages.
    pub fn new(mut recording: Recording<W>, settings: &ScenarioSettings, shape: RunShape) -> Result<Self, RecordError> {
        let start = start_messages(settings, shape.sonar)?;
        for m in &start {
            recording.put(m, 0)?;
        }
        Ok(Export { recording, shape, global_step: 0, episode: 0, last_commands: Vec::new(), error: None })
    }

    /// Episode `episode` of the run starts: the sim re-publishes its settings.
    pub fn begin_episode(&mut self, episode: u32, settings: &ScenarioSettings) -> Result<(), RecordError> {
        self.episode = episode;
        self.last_commands = vec![None; settings.team_size];
        let m = Message::Settings(settings_message(settings)?);
        self.recording.put(&m, self.stamp_ns())
    }

    fn stamp(&self) -> Time {
        crate::messages::sim_time(self.global_step, self.shape.step_period_ns)
    }

    fn stamp_ns(&self) -> u64 {
        self.global_step * self.shape.step_period_ns
    }

    fn messages(&mut self, world: &World, commands: Option<&[Command]>) -> Vec<Message> {
        let mut out = Vec::new();
        let state = StateOf {
            world,
            episode: self.episode,
            stamp: self.stamp(),
            step_period_s: self.shape.step_period_ns as f64 * 1e-9,
            last_commands: &self.last_commands,
            sonar: self.shape.sonar,
        };
        state.all(markers_due(world, self.shape.markers_every, false), &mut |m| out.push(m));
        // The tracker answers every target state, the last one too.
        let fix = crate::messages::target_state(world, self.episode, state.stamp).header;
        out.push(Message::Fix(PointStamped { header: fix, point: crate::messages::point(world.broadcast()) }));
        match commands {
            Some(commands) => {
                for (i, c) in commands.iter().enumerate().filter(|(i, _)| world.mavs[*i].flying()) {
                    if self.shape.signals {
                        // What its controller says with the command, as over DDS.
                        let said = mavteam_core::episode::announcement(i, world.mavs[i].position, world.broadcast(), c.signal, &world.settings.signals);
                        out.push(Message::Signal {
                            mav: i,
                            msg: crate::messages::signal(&said, &crate::messages::status(world, i, self.episode, state.stamp), state.stamp),
                        });
                    }
                    out.push(Message::Command { mav: i, msg: crate::messages::command(c, state.stamp, &crate::messages::body_frame(i), false) });
                }
                for (last, c) in self.last_commands.iter_mut().zip(commands) {
                    *last = Some(*c);
                }
                self.global_step += 1;
            }
            None => {
                out.push(Message::Episode(crate::messages::episode_result(world, self.episode, state.stamp)));
                self.global_step += 1;
            }
        }
        out
    }

    /// Ends the recording; the first error of any step, if one failed.
    pub fn finish(self) -> Result<W, RecordError> {
        match self.error {
            Some(e) => Err(e),
            None => self.recording.finish(),
        }
    }
}

impl<W: std::io::Write + std::io::Seek> mavteam_core::episode::StepObserver for Export<W> {
    fn observe(&mut self, world: &World, commands: Option<&[Command]>) {
        let stamp = self.stamp_ns();
        for m in self.messages(world, commands) {
            if self.error.is_none() {
                if let Err(e) = self.recording.put(&m, stamp) {
                    self.error = Some(e);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavteam_core::{run_episode, GenomeFile};

    /// An exported episode reads back as rosbag2 writes MCAP: profile ros2, ros2msg schemas, cdr
    /// channels with their offered QoS, one odometry per state (the end state too), the latched
    /// topics first, the episode result last.
    #[test]
    fn an_exported_episode_reads_back_in_rosbag2_layout() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let genome = GenomeFile::load(&root.join("params/genomes/default.genome.json")).unwrap();
        let settings = ScenarioSettings::default();
        let mut export = Export::new(Recording::new(std::io::Cursor::new(Vec::new())).unwrap(), &settings, RunShape::of(&genome, &settings)).unwrap();
        export.begin_episode(0, &settings).unwrap();
        let world = run_episode(&settings, &genome.network(), 3, Some(&mut export));
        let bytes = export.finish().unwrap().into_inner();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.schemas.values().all(|s| s.encoding == "ros2msg"));
        assert!(summary.channels.values().all(|c| c.message_encoding == "cdr" && c.metadata["offered_qos_profiles"].contains("reliability: reliable")));
        assert!(!summary.channels.values().any(|c| c.topic.contains("sonar")), "no sonar ranges for a paper genome in the empty arena");
        let messages: Vec<_> = mcap::MessageStream::new(&bytes).unwrap().map(|m| m.unwrap()).collect();
        let topics: Vec<&str> = messages.iter().map(|m| m.channel.topic.as_str()).collect();
        assert_eq!(&topics[..3], ["/sim/settings", "/sim/obstacles", "/sim/settings"]);
        assert_eq!(topics.last(), Some(&"/sim/episode"));
        assert_eq!(topics.iter().filter(|t| **t == "/mav_0/odom").count() as u32, world.steps() + 1);
        let last_odom = messages.iter().rfind(|m| m.channel.topic == "/mav_2/odom").unwrap();
        assert_eq!(last_odom.log_time, world.steps() as u64 * RunShape::default().step_period_ns, "log time = sim time");
    }
}
