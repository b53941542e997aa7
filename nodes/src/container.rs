//! `controller_container`: the controllers of many MAVs in one process and one DDS participant,
//! each the node `/mav_N/mav_controller` flying exactly as a `mav_controller` process would
//! ([`crate::controller`]), and the team topics they may share (docs/topics.md, "Team topics").

use std::sync::Arc;

use anyhow::{bail, Context as _, Result};
use mavteam_msgs::mav_team_msgs::{MavCommand, TeamCommand, TeamState};

use crate::controller::{self, Own};
use crate::convert;
use crate::ros::{self, RosNode};

pub const ABOUT: &str = "controller_container: the controllers of many MAVs in one process, one DDS participant. Each is the node /mav_N/mav_controller with its own parameters and services, flying exactly as a mav_controller process would. They read the sim's /sim/team_state and answer on /sim/team_cmd, a few messages per step for all of them (docs/topics.md, \"Team topics\"); with --per-mav-topics each reads its own odom, status and sonar_k and publishes its cmd instead.\n\nUsage: controller_container --mavs LIST [--per-mav-topics] [--ros-args ...]   LIST: 0-63, 0,2,5 or a mix; the ROS arguments go to every controller (a --params-file may address one as /mav_N/mav_controller)";

/// A container's own arguments (those before `--ros-args`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ContainerArgs {
    /// The MAVs it flies (`--mavs LIST`).
    pub mavs: Vec<usize>,
    /// Whether its members share the team topics (the default) rather than each reading and
    /// publishing its own per-MAV topics (`--per-mav-topics`).
    pub team_topics: bool,
}

impl ContainerArgs {
    /// Parses `argv` (the program name first): `--mavs LIST` once and `--per-mav-topics` at most
    /// once, in any order, before `--ros-args`. An error names the flag, never echoes an argument
    /// it does not know.
    pub fn parse(argv: &[String]) -> Result<Self> {
        let mut own = argv.iter().skip(1).take_while(|a| *a != "--ros-args");
        let (mut mavs, mut team_topics) = (None, true);
        while let Some(arg) = own.next() {
            match arg.as_str() {
                "--mavs" if mavs.is_none() => {
                    let list = own.next().context("--mavs: expected a LIST of MAVs after it (see --help)")?;
                    mavs = Some(parse_mavs(list)?);
                }
                "--per-mav-topics" if team_topics => team_topics = false,
                "--mavs" | "--per-mav-topics" => bail!("{arg} given twice (see --help)"),
                _ => bail!("an argument that is not --mavs LIST or --per-mav-topics before --ros-args (see --help)"),
            }
        }
        Ok(ContainerArgs { mavs: mavs.context("expected --mavs LIST (see --help)")?, team_topics })
    }
}

/// The MAVs of `--mavs LIST`: indices and inclusive ranges, comma-separated, each once.
pub fn parse_mavs(list: &str) -> Result<Vec<usize>> {
    let mut ids = Vec::new();
    for part in list.split(',').map(str::trim) {
        let number = |s: &str| s.trim().parse::<usize>().with_context(|| format!("--mavs {list:?}: {part:?} is not a MAV index or a range a-b"));
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (number(a)?, number(b)?);
                if b < a || b - a >= mavteam_core::scenario::MAX_TEAM_SIZE {
                    bail!("--mavs {list:?}: range {part:?} must go up, with at most {} MAVs", mavteam_core::scenario::MAX_TEAM_SIZE);
                }
                ids.extend(a..=b);
            }
            None => ids.push(number(part)?),
        }
    }
    let mut sorted = ids.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != ids.len() || ids.is_empty() || ids.len() > mavteam_core::scenario::MAX_TEAM_SIZE {
        bail!("--mavs {list:?}: expected 1 to {} distinct MAV indices", mavteam_core::scenario::MAX_TEAM_SIZE);
    }
    Ok(ids)
}

/// One controller of a container: the node `/mav_{id}/mav_controller` on `dds`, with `argv`'s ROS
/// arguments (the container's) and its own genome slots, ready for [`run`].
pub fn member(dds: &crate::ros::Dds, argv: &[String], id: usize) -> Result<Member> {
    let (validate, set, slots) = controller::genome_callbacks();
    let mut args = argv.to_vec();
    args.extend(["--ros-args".to_string(), "-r".to_string(), format!("__ns:=/mav_{id}")]);
    let node = RosNode::on(dds, controller::spec(), args, validate, set).with_context(|| format!("mav_{id}"))?;
    Ok(Member { id, node, slots })
}

/// A container's controller node, its MAV and its genome slots.
pub struct Member {
    pub id: usize,
    pub node: RosNode,
    pub slots: controller::GenomeSlots,
}

/// Run every member as its own task on the one executor, until one ends: an error names its MAV.
/// With `team_topics`, the members read their inputs from the container's one `/sim/team_state`
/// subscription and answer together on `/sim/team_cmd` ([`team_hub`]) instead of on their per-MAV
/// topics: the same inputs and the same answers, in a few DDS messages per step instead of several
/// per MAV.
pub async fn run_container(mut members: Vec<Member>, executor: Arc<smol::Executor<'static>>, team_topics: bool) -> Result<()> {
    let mut ports: Vec<Option<controller::TeamPort>> = members.iter().map(|_| None).collect();
    if team_topics && !members.is_empty() {
        let (commands, answers) = smol::channel::unbounded();
        let mut routes = std::collections::HashMap::new();
        for (slot, m) in ports.iter_mut().zip(&members) {
            let (tx, rx) = smol::channel::unbounded();
            routes.insert(m.id as u32, tx);
            *slot = Some(controller::TeamPort { inputs: rx, commands: commands.clone() });
        }
        team_hub(&mut members[0].node, &executor, routes, answers)?;
    }
    let tasks: Vec<_> = members
        .into_iter()
        .zip(ports)
        .map(|(m, port)| {
            let name = format!("{}/{}", m.node.namespace, m.node.name);
            let ex = executor.clone();
            executor.spawn(async move { controller::run(m.node, ex, m.slots, port).await.with_context(|| name) })
        })
        .collect();
    futures::future::select_all(tasks).await.0
}

/// The container's end of its team topics, on `node` (the first member's: `ros2 node info` shows
/// the two topics there). Each entry of `/sim/team_state` for one of `routes`' MAVs goes to that
/// member as its sonar ranges, status and odometry; an entry no controller could fly is dropped
/// and logged. The members' commands go out on `/sim/team_cmd`, as many in one message as have
/// come while the others were still working: how they are packed changes no result, as the sim
/// takes each as if it had come on its `/mav_N/cmd`.
fn team_hub(
    node: &mut RosNode,
    executor: &smol::Executor<'static>,
    routes: std::collections::HashMap<u32, smol::channel::Sender<Own>>,
    answers: smol::channel::Receiver<(usize, MavCommand)>,
) -> Result<()> {
    use crate::convert::topics::{TEAM_COMMAND_TOPIC, TEAM_STATE_TOPIC};
    let sub = node.subscribe::<TeamState>(TEAM_STATE_TOPIC, crate::convert::wire::Qos::team())?;
    let publisher = node.publisher::<TeamCommand>(TEAM_COMMAND_TOPIC, crate::convert::wire::Qos::team())?;
    let (logger, bad) = (node.logger.clone(), node.logger.clone());
    ros::spawn_forward(
        executor,
        sub,
        move |team| {
            for entry in &team.mavs {
                let Some(tx) = routes.get(&entry.mav_id) else { continue };
                match convert::per_mav_of(&team, entry) {
                    Ok((odom, status, ranges)) => {
                        for (k, r) in ranges.into_iter().enumerate() {
                            let _ = tx.try_send(Own::Sonar(k, Ok(r)));
                        }
                        let _ = tx.try_send(Own::Status(Ok(status)));
                        let _ = tx.try_send(Own::Odom(Ok(Box::new(odom))));
                    }
                    Err(e) => logger.warn(&format!("{TEAM_STATE_TOPIC}: {e}; entry dropped")),
                }
            }
            true
        },
        move |e| bad.malformed(TEAM_STATE_TOPIC, e),
    );
    let logger = node.logger.clone();
    executor
        .spawn(async move {
            while let Ok(first) = answers.recv().await {
                let mut batch = vec![first];
                // Let the members still working on this step finish first.
                loop {
                    smol::future::yield_now().await;
                    let before = batch.len();
                    batch.extend(std::iter::from_fn(|| answers.try_recv().ok()));
                    if batch.len() == before {
                        break;
                    }
                }
                let (mav_ids, commands) = batch.into_iter().map(|(id, c)| (id as u32, c)).unzip();
                if let Err(e) = publisher.publish(TeamCommand { mav_ids, commands }) {
                    logger.warn(&format!("publishing {TEAM_COMMAND_TOPIC} failed: {e}"));
                }
            }
        })
        .detach();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn container_lists_of_mavs() {
        assert_eq!(parse_mavs("0-3").unwrap(), vec![0, 1, 2, 3]);
        assert_eq!(parse_mavs("5, 0-1,9").unwrap(), vec![5, 0, 1, 9]);
        for bad in ["", "3-1", "1,1", "0-2,2", "x", "0-99999999", "-1"] {
            assert!(parse_mavs(bad).unwrap_err().to_string().contains("--mavs"), "{bad:?}");
        }
    }

    fn args(line: &str) -> Vec<String> {
        std::iter::once("controller_container").chain(line.split_whitespace()).map(String::from).collect()
    }

    #[test]
    fn container_arguments_parse_in_any_order_before_the_ros_arguments() {
        let team = ContainerArgs { mavs: vec![0, 1, 2], team_topics: true };
        assert_eq!(ContainerArgs::parse(&args("--mavs 0-2")).unwrap(), team);
        assert_eq!(ContainerArgs::parse(&args("--mavs 0-2 --ros-args -p seed:=3 --per-mav-topics")).unwrap(), team);
        let own = ContainerArgs { team_topics: false, ..team };
        assert_eq!(ContainerArgs::parse(&args("--mavs 0-2 --per-mav-topics")).unwrap(), own);
        assert_eq!(ContainerArgs::parse(&args("--per-mav-topics --mavs 0-2 --ros-args -r __ns:=/x")).unwrap(), own);
    }

    #[test]
    fn bad_container_arguments_name_the_flag_and_echo_nothing() {
        for (line, said) in [
            ("", "expected --mavs"),
            ("--per-mav-topics", "expected --mavs"),
            ("--mavs", "--mavs: expected a LIST"),
            ("--mavs 0-2 --mavs 3", "--mavs given twice"),
            ("--mavs 0-2 --per-mav-topics --per-mav-topics", "--per-mav-topics given twice"),
            ("--mavs 0-2 --s3cr3t", "not --mavs LIST or --per-mav-topics"),
            ("--ros-args --mavs 0-2", "expected --mavs"),
        ] {
            let e = ContainerArgs::parse(&args(line)).unwrap_err().to_string();
            assert!(e.contains(said) && !e.contains("s3cr3t"), "{line:?}: {e}");
        }
    }
}
