//! Which topics a node that reads any of them (the recorder, the Foxglove bridge) reads, when: a
//! pure plan over the topic selection and what DDS discovery has seen.

use std::collections::BTreeSet;

use anyhow::Result;
use mavteam_convert::topics::{run_topic, TopicInfo};
use mavteam_convert::wire::Qos;
use mavteam_msgs::definitions::definition;

use crate::ros::RosNode;

/// Which topics to record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Selection {
    /// Every ROS topic discovered, as it appears.
    All,
    /// These names only (absolute).
    Listed(BTreeSet<String>),
}

impl Selection {
    /// `all`, or topic names separated by commas (`/mav_0/odom,/clock`).
    pub fn parse(s: &str) -> Result<Self, String> {
        if s.trim() == "all" {
            return Ok(Selection::All);
        }
        let names: BTreeSet<String> = s.split(',').map(|n| n.trim().to_string()).filter(|n| !n.is_empty()).collect();
        if names.is_empty() {
            return Err("parameter topics: expected \"all\" or a comma-separated list of topic names, got nothing".into());
        }
        if let Some(bad) = names.iter().find(|n| !n.starts_with('/')) {
            return Err(format!("parameter topics: {bad:?} is not an absolute topic name (expected /name)"));
        }
        Ok(Selection::Listed(names))
    }

    fn wants(&self, name: &str) -> bool {
        match self {
            Selection::All => true,
            Selection::Listed(names) => names.contains(name),
        }
    }
}

/// Which topics to read, when: the listed topics of our runs at once (readers exist before anyone
/// publishes), every other wanted topic once DDS has discovered it with a type we have the
/// definition of (a recording without the definition would be undecodable).
#[derive(Debug)]
pub struct Plan {
    selection: Selection,
    subscribed: BTreeSet<String>,
    noted: BTreeSet<String>,
}

impl Plan {
    pub fn new(selection: Selection) -> Self {
        Plan { selection, subscribed: BTreeSet::new(), noted: BTreeSet::new() }
    }

    /// The listed topics that are run topics of ours, with their types and QoS.
    pub fn initial(&mut self) -> Vec<TopicInfo> {
        let Selection::Listed(names) = &self.selection else { return Vec::new() };
        let topics: Vec<TopicInfo> = names.iter().filter_map(|n| run_topic(n)).collect();
        self.subscribed.extend(topics.iter().map(|t| t.name.clone()));
        topics
    }

    /// Newly discovered topics (name, `pkg/msg/Name`, offered transient local) to read now, and one
    /// note per topic skipped for want of its definition.
    pub fn on_discovered(&mut self, discovered: &[(String, String, bool)]) -> (Vec<TopicInfo>, Vec<String>) {
        let (mut read, mut notes) = (Vec::new(), Vec::new());
        for (name, ros_type, latched) in discovered {
            if self.subscribed.contains(name) || !self.selection.wants(name) {
                continue;
            }
            if definition(ros_type).is_none() {
                if self.noted.insert(name.clone()) {
                    notes.push(format!("{name}: no definition of {ros_type} here; not recorded"));
                }
                continue;
            }
            self.subscribed.insert(name.clone());
            let qos = if *latched { Qos::latched(100) } else { Qos::state() };
            read.push(TopicInfo { name: name.clone(), ros_type: ros_type.clone(), qos });
        }
        (read, notes)
    }

    /// One look at DDS discovery: opens (with `open`) every topic to read from now on, logs the
    /// notes, and says how many it opened. With `first`, the listed run topics too.
    pub fn open_new(&mut self, node: &mut RosNode, first: bool, mut open: impl FnMut(&mut RosNode, TopicInfo) -> Result<()>) -> Result<usize> {
        // The listed run topics first: discovery then skips them.
        let mut new = if first { self.initial() } else { Vec::new() };
        let (discovered, notes) = self.on_discovered(&node.discovered_topics());
        new.extend(discovered);
        for note in notes {
            node.logger.warn(&note);
        }
        let n = new.len();
        for topic in new {
            open(node, topic)?;
        }
        Ok(n)
    }

    /// Listed topics not read yet (not discovered, or without a definition).
    pub fn missing(&self) -> Vec<String> {
        match &self.selection {
            Selection::All => Vec::new(),
            Selection::Listed(names) => names.iter().filter(|n| !self.subscribed.contains(*n)).cloned().collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selections_parse_or_say_what_was_expected() {
        assert_eq!(Selection::parse("all"), Ok(Selection::All));
        assert_eq!(Selection::parse(" /clock, /mav_0/odom ,"), Ok(Selection::Listed(["/clock".to_string(), "/mav_0/odom".to_string()].into())));
        assert!(Selection::parse("clock").unwrap_err().contains("\"clock\""));
        assert!(Selection::parse(" , ").unwrap_err().contains("got nothing"));
    }

    #[test]
    fn listed_run_topics_are_read_at_once_and_others_once_discovered() {
        let mut plan = Plan::new(Selection::parse("/mav_3/odom,/sim/episode,/chatter,/mystery").unwrap());
        let first: Vec<(String, String)> = plan.initial().into_iter().map(|t| (t.name, t.ros_type)).collect();
        assert_eq!(
            first,
            [("/mav_3/odom".to_string(), "nav_msgs/msg/Odometry".to_string()), ("/sim/episode".into(), "mav_team_msgs/msg/EpisodeResult".into())]
        );
        assert_eq!(plan.missing(), ["/chatter", "/mystery"]);
        let discovered = [
            ("/chatter".to_string(), "std_msgs/msg/String".to_string(), false),
            ("/mystery".into(), "foo_msgs/msg/Bar".into(), false),
            ("/mav_3/odom".into(), "nav_msgs/msg/Odometry".into(), false),
            ("/unlisted".into(), "std_msgs/msg/String".into(), false),
        ];
        let (read, notes) = plan.on_discovered(&discovered);
        assert_eq!(read.iter().map(|t| t.name.as_str()).collect::<Vec<_>>(), ["/chatter"]);
        assert_eq!(notes, ["/mystery: no definition of foo_msgs/msg/Bar here; not recorded"]);
        let (read, notes) = plan.on_discovered(&discovered);
        assert!(read.is_empty() && notes.is_empty(), "each topic once, each note once");
        assert_eq!(plan.missing(), ["/mystery"]);
    }

    #[test]
    fn all_reads_every_discovered_topic_latched_ones_transient_local() {
        let mut plan = Plan::new(Selection::All);
        assert!(plan.initial().is_empty());
        let (read, _) =
            plan.on_discovered(&[("/sim/settings".into(), "std_msgs/msg/String".into(), true), ("/clock".into(), "rosgraph_msgs/msg/Clock".into(), false)]);
        assert_eq!(read[0].qos, Qos::latched(100));
        assert_eq!(read[1].qos, Qos::state());
    }
}
