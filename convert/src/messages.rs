//! Core model <-> ROS messages, one function per message. Positions are GU published as metres
//! (1 GU = 1 m) in the `map` frame (REP 103 ENU = arena axes); attitudes are the model's own body
//! (FLU) -> world quaternion, copied bit for bit, so a controller reading odometry derives exactly
//! the inputs the offline runner derives.

use glam::{DQuat, DVec3};
use mavteam_core::episode::{EpisodeOutcome, MavOutcome, World};
use mavteam_core::sonar::{SONAR_COUNT, SONAR_DIRECTIONS_DEG};
use mavteam_core::worldmap::WorldMap;
use mavteam_core::{Cause, Command};
use mavteam_msgs::builtin_interfaces::{Duration, Time};
use mavteam_msgs::geometry_msgs::{Point, PointStamped, Pose, Quaternion, Transform, TransformStamped, Vector3};
use mavteam_msgs::mav_team_msgs::{EpisodeResult, MavCommand, MavResult, MavState, MavStatus, Signal, TargetState, TeamCommand, TeamState};
use mavteam_msgs::nav_msgs::Odometry;
use mavteam_msgs::sensor_msgs::{BatteryState, Range};
use mavteam_msgs::std_msgs::{ColorRGBA, Header};
use mavteam_msgs::tf2_msgs::TFMessage;
use mavteam_msgs::visualization_msgs::{Marker, MarkerArray};

pub const MAP_FRAME: &str = "map";

pub fn body_frame(mav: usize) -> String {
    format!("mav_{mav}/base_link")
}

/// Frame of sonar `k` of MAV `mav` (its x axis along the ray, REP 117).
pub fn sonar_frame(mav: usize, k: usize) -> String {
    format!("mav_{mav}/sonar_{k}")
}

/// Topic of sonar `k` of MAV `mav`.
pub fn sonar_topic(mav: usize, k: usize) -> String {
    crate::wire::TopicName::Sonar { mav, k }.to_string()
}

/// The nine Range messages of MAV `i` at the current state ([`World::sonar_readings`], exact f32).
pub fn ranges(world: &World, i: usize, stamp: Time) -> [Range; SONAR_COUNT] {
    let s = &world.settings.sonar;
    let readings = world.sonar_readings(i);
    std::array::from_fn(|k| Range {
        header: header(stamp, &sonar_frame(i, k)),
        radiation_type: Range::ULTRASOUND,
        field_of_view: s.field_of_view_deg.to_radians() as f32,
        min_range: s.min_range_gu as f32,
        max_range: s.range_gu as f32,
        range: readings[k],
        variance: 0.0,
    })
}

/// `mav_N/base_link -> mav_N/sonar_k` for every MAV and sensor: no offset, rotated so that x points
/// along the ray (yaw by the azimuth, then pitch up by the elevation). Published once on /tf_static.
pub fn sonar_transforms(team_size: usize, stamp: Time) -> TFMessage {
    let mut transforms = Vec::with_capacity(team_size * SONAR_COUNT);
    for i in 0..team_size {
        for (k, (az, el)) in SONAR_DIRECTIONS_DEG.iter().enumerate() {
            // FLU: positive elevation (up) is a negative rotation about y.
            let q = DQuat::from_rotation_z(az.to_radians()) * DQuat::from_rotation_y(-el.to_radians());
            transforms.push(TransformStamped {
                header: header(stamp, &body_frame(i)),
                child_frame_id: sonar_frame(i, k),
                transform: Transform { translation: Vector3::default(), rotation: quaternion(q) },
            });
        }
    }
    TFMessage { transforms }
}

/// The buildings as grey boxes in `map` (namespace `buildings`, id = index in the world file).
pub fn obstacles(map: &WorldMap, stamp: Time) -> MarkerArray {
    let grey = ColorRGBA { r: 0.55, g: 0.57, b: 0.6, a: 0.9 };
    let boxes = map.buildings().iter().enumerate().map(|(i, b)| {
        let pose = Pose { position: Point { x: b.centre[0], y: b.centre[1], z: b.size[2] / 2.0 }, orientation: Quaternion::default() };
        marker(stamp, "buildings", i as i32, Marker::CUBE, pose, Vector3 { x: b.size[0], y: b.size[1], z: b.size[2] }, grey)
    });
    let clear = Marker { action: Marker::DELETEALL, header: header(stamp, MAP_FRAME), ns: "buildings".into(), ..Default::default() };
    MarkerArray { markers: std::iter::once(clear).chain(boxes).collect() }
}

pub fn header(stamp: Time, frame: &str) -> Header {
    Header { stamp, frame_id: frame.to_string() }
}

pub fn point(v: DVec3) -> Point {
    Point { x: v.x, y: v.y, z: v.z }
}

pub fn quaternion(q: DQuat) -> Quaternion {
    Quaternion { x: q.x, y: q.y, z: q.z, w: q.w }
}

/// The pose an odometry message carries, as the model's types (exact).
pub fn pose_of(odom: &Odometry) -> (DVec3, DQuat) {
    let p = odom.pose.pose.position;
    let q = odom.pose.pose.orientation;
    (DVec3::new(p.x, p.y, p.z), DQuat::from_xyzw(q.x, q.y, q.z, q.w))
}

pub fn cause_state(cause: Option<Cause>) -> u8 {
    match cause {
        None => MavStatus::STATE_FLYING,
        Some(Cause::Detonated) => MavStatus::STATE_DETONATED,
        Some(Cause::Exited) => MavStatus::STATE_EXITED,
        Some(Cause::OutOfEnergy) => MavStatus::STATE_OUT_OF_ENERGY,
        Some(Cause::Collided) => MavStatus::STATE_COLLIDED,
        Some(Cause::Crashed) => MavStatus::STATE_CRASHED,
        Some(Cause::Survived) => MavStatus::STATE_SURVIVED,
    }
}

/// Odometry of MAV `i`: pose in `map`; twist in the body frame (FLU): forward speed in GU/s and the
/// body rates of the last command in rad/s (FLU signs), given `step_period_s` of sim time per step.
pub fn odometry(world: &World, i: usize, stamp: Time, step_period_s: f64, last: Option<&Command>) -> Odometry {
    let m = &world.mavs[i];
    let mut o = Odometry { header: header(stamp, MAP_FRAME), child_frame_id: body_frame(i), ..Default::default() };
    o.pose.pose = Pose { position: point(m.position), orientation: quaternion(m.attitude) };
    if m.flying() {
        o.twist.twist.linear.x = world.settings.speed_gu_per_step / step_period_s;
    }
    if let Some(c) = last {
        let r = mavteam_core::flight::paper_to_flu(c.rotation(world.settings.max_turn_deg));
        o.twist.twist.angular = Vector3 { x: r.about_x_rad / step_period_s, y: r.about_y_rad / step_period_s, z: r.about_z_rad / step_period_s };
    }
    o
}

/// A controller's answer for the step stamped `stamp` (frame `mav_N/base_link`).
pub fn command(c: &Command, stamp: Time, frame: &str, inputs_stale: bool) -> MavCommand {
    MavCommand { header: header(stamp, frame), yaw: c.yaw, pitch: c.pitch, roll: c.roll, detonate: c.detonate, inputs_stale }
}

/// `/mav_N/signal` of an announcement ([`mavteam_core::signal`]) sent at the step of `status` (the
/// sender's MavStatus of that step), stamped with the step's stamp.
pub fn signal(a: &mavteam_core::signal::Announcement, status: &MavStatus, stamp: Time) -> Signal {
    Signal {
        header: header(stamp, "map"),
        mav_id: a.mav as u32,
        episode: status.episode,
        seed: status.seed,
        step: status.step,
        position: point(a.position),
        attacking: a.attacking,
        values: a.values.to_vec(),
    }
}

/// The announcement a `/mav_N/signal` message carries; refused (with why) when it is not one a
/// teammate of a team of `team_size` could send.
pub fn announcement_of(s: &Signal, team_size: usize) -> Result<mavteam_core::signal::Announcement, String> {
    use mavteam_core::signal::SELF_ORGANISED_OUTPUTS;
    if s.mav_id as usize >= team_size {
        return Err(format!("mav_id {} is not in a team of {team_size}", s.mav_id));
    }
    let p = s.position;
    if ![p.x, p.y, p.z].iter().all(|v| v.is_finite()) {
        return Err("non-finite position".into());
    }
    let values: [f64; SELF_ORGANISED_OUTPUTS] =
        s.values.as_slice().try_into().map_err(|_| format!("expected {SELF_ORGANISED_OUTPUTS} values, found {}", s.values.len()))?;
    if !values.iter().all(|v| (-1.0..=1.0).contains(v)) {
        return Err(format!("values {values:?}: expected each in [-1, 1]"));
    }
    Ok(mavteam_core::signal::Announcement { mav: s.mav_id as usize, position: DVec3::new(p.x, p.y, p.z), attacking: s.attacking, values })
}

/// Whether an odometry message is of a MAV still flying: every flying MAV moves forward at the
/// model's constant speed, an ended one not at all ([`odometry`]'s twist).
pub fn flying(odom: &Odometry) -> bool {
    odom.twist.twist.linear.x > 0.0
}

/// MAV `i`'s entry of `/sim/team_state`: the fields of its odometry, status and sonar ranges
/// (`ranges` when the sim publishes them and it flies) that a controller reads, copied bit for bit.
pub fn mav_state(odom: &Odometry, status: &MavStatus, ranges: Option<&[Range]>) -> MavState {
    MavState {
        mav_id: status.mav_id,
        pose: odom.pose.pose,
        forward_speed: odom.twist.twist.linear.x,
        state: status.state,
        energy_fu: status.energy_fu,
        ranges: ranges.map(|r| r.iter().map(|r| r.range).collect()).unwrap_or_default(),
    }
}

/// What one entry of a `/sim/team_state` message stands for: MAV `mav_id`'s odometry, status and
/// sonar ranges as a controller reads them (pose, forward speed, stamp; the status; each range).
/// Fields a controller does not read are left at their defaults (the twist's rates, covariances,
/// a range's field of view and limits). An entry that no controller could fly is refused with
/// what is wrong: a non-finite pose, or a number of ranges other than 0 or nine.
pub fn per_mav_of(team: &TeamState, entry: &MavState) -> Result<(Odometry, MavStatus, Vec<Range>), String> {
    let id = entry.mav_id as usize;
    let (p, q) = (entry.pose.position, entry.pose.orientation);
    if ![p.x, p.y, p.z, q.x, q.y, q.z, q.w, entry.forward_speed].iter().all(|v| v.is_finite()) {
        return Err(format!("mav_id {id}: non-finite pose or forward_speed"));
    }
    if !(entry.ranges.is_empty() || entry.ranges.len() == SONAR_COUNT) {
        return Err(format!("mav_id {id}: {} sonar ranges, expected 0 or {SONAR_COUNT}", entry.ranges.len()));
    }
    let stamp = team.header.stamp;
    let mut odom = Odometry { header: header(stamp, MAP_FRAME), child_frame_id: body_frame(id), ..Default::default() };
    odom.pose.pose = entry.pose;
    odom.twist.twist.linear.x = entry.forward_speed;
    let status = MavStatus {
        header: header(stamp, MAP_FRAME),
        mav_id: entry.mav_id,
        episode: team.episode,
        seed: team.seed,
        step: team.step,
        state: entry.state,
        energy_fu: entry.energy_fu,
    };
    let ranges = entry
        .ranges
        .iter()
        .enumerate()
        .map(|(k, &range)| Range { header: header(stamp, &sonar_frame(id, k)), radiation_type: Range::ULTRASOUND, range, ..Default::default() })
        .collect();
    Ok((odom, status, ranges))
}

/// The (MAV index, command) pairs of a `/sim/team_cmd` message, each as if it had come on that
/// MAV's `/mav_N/cmd`; refused when its two lists differ in length or an index is not below
/// `team_size`.
pub fn commands_of(team: TeamCommand, team_size: usize) -> Result<Vec<(usize, MavCommand)>, String> {
    if team.mav_ids.len() != team.commands.len() {
        return Err(format!("{} mav_ids but {} commands", team.mav_ids.len(), team.commands.len()));
    }
    if let Some(id) = team.mav_ids.iter().find(|&&id| id as usize >= team_size) {
        return Err(format!("mav_id {id} is not one of the team's {team_size} MAVs"));
    }
    Ok(team.mav_ids.into_iter().map(|id| id as usize).zip(team.commands).collect())
}

/// Battery of MAV `i`: energy as charge (FU in place of Ah) and percentage (0..1).
pub fn battery(world: &World, i: usize, stamp: Time) -> BatteryState {
    let m = &world.mavs[i];
    let capacity = world.settings.energy_fu as f32;
    BatteryState {
        header: header(stamp, &body_frame(i)),
        voltage: f32::NAN,
        temperature: f32::NAN,
        current: f32::NAN,
        charge: m.energy as f32,
        capacity,
        design_capacity: capacity,
        percentage: m.energy as f32 / capacity,
        power_supply_status: BatteryState::POWER_SUPPLY_STATUS_DISCHARGING,
        power_supply_health: BatteryState::POWER_SUPPLY_HEALTH_GOOD,
        power_supply_technology: BatteryState::POWER_SUPPLY_TECHNOLOGY_UNKNOWN,
        present: m.flying(),
        cell_voltage: Vec::new(),
        cell_temperature: Vec::new(),
        location: format!("mav_{i}"),
        serial_number: String::new(),
    }
}

pub fn status(world: &World, i: usize, episode: u32, stamp: Time) -> MavStatus {
    let m = &world.mavs[i];
    MavStatus {
        header: header(stamp, MAP_FRAME),
        mav_id: i as u32,
        episode,
        seed: world.seed,
        step: world.steps(),
        state: cause_state(m.cause),
        energy_fu: m.energy,
    }
}

pub fn target(world: &World, stamp: Time) -> PointStamped {
    PointStamped { header: header(stamp, MAP_FRAME), point: point(world.target()) }
}

/// The target's truth and hits (`/sim/target_state`), what the tracker derives its fix from.
pub fn target_state(world: &World, episode: u32, stamp: Time) -> TargetState {
    let t = &world.progress.target;
    let s = &world.settings.target;
    TargetState {
        header: header(stamp, MAP_FRAME),
        episode,
        seed: world.seed,
        step: world.steps(),
        behaviour: s.behaviour.as_str().into(),
        position: point(world.target()),
        hits: t.hits,
        hits_required: s.hits_required(),
        neutralised: t.neutralised,
    }
}

/// `map -> mav_N/base_link` for every MAV still flying.
pub fn transforms(world: &World, stamp: Time) -> TFMessage {
    TFMessage {
        transforms: world
            .mavs
            .iter()
            .enumerate()
            .filter(|(_, m)| m.flying())
            .map(|(i, m)| TransformStamped {
                header: header(stamp, MAP_FRAME),
                child_frame_id: body_frame(i),
                transform: Transform { translation: Vector3 { x: m.position.x, y: m.position.y, z: m.position.z }, rotation: quaternion(m.attitude) },
            })
            .collect(),
    }
}

/// The target sphere's colour: orange standing, yellow hit but standing, grey neutralised.
fn target_color(world: &World) -> ColorRGBA {
    let t = &world.progress.target;
    match (t.neutralised, t.hits) {
        (true, _) => ColorRGBA { r: 0.5, g: 0.5, b: 0.5, a: 0.8 },
        (false, 0) => ColorRGBA { r: 1.0, g: 0.6, b: 0.0, a: 0.8 },
        (false, _) => ColorRGBA { r: 1.0, g: 1.0, b: 0.0, a: 0.8 },
    }
}

fn marker(stamp: Time, ns: &str, id: i32, kind: i32, pose: Pose, scale: Vector3, color: ColorRGBA) -> Marker {
    Marker {
        header: header(stamp, MAP_FRAME),
        ns: ns.into(),
        id,
        r#type: kind,
        action: Marker::ADD,
        pose,
        scale,
        color,
        lifetime: Duration::default(),
        ..Default::default()
    }
}

/// RViz markers: the arena's edges, the target sphere (orange; yellow once hit but standing, grey
/// when neutralised), the satellite fix the MAVs fly (a small magenta sphere, when the fix is not
/// the truth), one arrow per flying MAV (5 GU long, 3.5 GU wide) and a sphere per detonation (red:
/// miss, green: hit).
pub fn markers(world: &World, stamp: Time) -> MarkerArray {
    let s = &world.settings;
    let (x, y, z) = (s.arena_x_gu, s.arena_y_gu, s.arena_z_gu);
    let corners = [[0.0, 0.0], [x, 0.0], [x, y], [0.0, y]];
    let mut edges = Vec::new();
    for i in 0..4 {
        let (a, b) = (corners[i], corners[(i + 1) % 4]);
        for h in [0.0, z] {
            edges.push(Point { x: a[0], y: a[1], z: h });
            edges.push(Point { x: b[0], y: b[1], z: h });
        }
        edges.push(Point { x: a[0], y: a[1], z: 0.0 });
        edges.push(Point { x: a[0], y: a[1], z });
    }
    let white = ColorRGBA { r: 1.0, g: 1.0, b: 1.0, a: 1.0 };
    let mut arena = marker(stamp, "arena", 0, Marker::LINE_LIST, Pose::default(), Vector3 { x: 2.0, y: 0.0, z: 0.0 }, white);
    arena.points = edges;
    let d = 2.0 * s.target_radius_gu;
    let mut out = vec![
        Marker { action: Marker::DELETEALL, header: header(stamp, MAP_FRAME), ..Default::default() },
        arena,
        marker(
            stamp,
            "target",
            0,
            Marker::SPHERE,
            Pose { position: point(world.target()), orientation: Quaternion::default() },
            Vector3 { x: d, y: d, z: d },
            target_color(world),
        ),
    ];
    if !s.fix.is_exact() {
        out.push(marker(
            stamp,
            "fix",
            0,
            Marker::SPHERE,
            Pose { position: point(world.broadcast()), orientation: Quaternion::default() },
            Vector3 { x: 6.0, y: 6.0, z: 6.0 },
            ColorRGBA { r: 1.0, g: 0.0, b: 1.0, a: 0.9 },
        ));
    }
    for (i, m) in world.mavs.iter().enumerate().filter(|(_, m)| m.flying()) {
        out.push(marker(
            stamp,
            "mavs",
            i as i32,
            Marker::ARROW,
            Pose { position: point(m.position), orientation: quaternion(m.attitude) },
            Vector3 { x: 5.0, y: 3.5, z: 1.0 },
            ColorRGBA { r: 0.2, g: 0.6, b: 1.0, a: 1.0 },
        ));
    }
    for (k, det) in world.detonations.iter().enumerate() {
        let hit = det.distance_gu <= s.success_radius_gu;
        let color = if hit { ColorRGBA { r: 0.0, g: 1.0, b: 0.0, a: 0.7 } } else { ColorRGBA { r: 1.0, g: 0.0, b: 0.0, a: 0.5 } };
        out.push(marker(
            stamp,
            "detonations",
            k as i32,
            Marker::SPHERE,
            Pose { position: point(det.position), orientation: Quaternion::default() },
            Vector3 { x: 10.0, y: 10.0, z: 10.0 },
            color,
        ));
    }
    MarkerArray { markers: out }
}

pub fn episode_result(world: &World, episode: u32, stamp: Time) -> EpisodeResult {
    let o = world.outcome();
    EpisodeResult {
        header: header(stamp, MAP_FRAME),
        episode,
        seed: o.seed,
        success: o.success,
        steps: o.steps,
        has_detonation: o.closest_detonation_gu.is_some(),
        closest_detonation_gu: o.closest_detonation_gu.unwrap_or(0.0),
        energy_retained_fu: o.energy_retained.unwrap_or(0),
        mavs: o
            .mavs
            .iter()
            .map(|m| MavResult {
                id: m.id as u32,
                cause: m.cause.map(|c| c.as_str().to_string()).unwrap_or_default(),
                steps: m.steps,
                energy_fu: m.energy,
                position: Point { x: m.position[0], y: m.position[1], z: m.position[2] },
            })
            .collect(),
        // The sim fills it in: the world does not know who commanded it.
        substituted_commands: 0,
        stale_commands: 0,
        hits: o.hits,
        target: Point { x: o.target[0], y: o.target[1], z: o.target[2] },
    }
}

fn parse_cause(s: &str) -> Option<Cause> {
    Cause::ALL.into_iter().find(|c| c.as_str() == s)
}

/// An EpisodeResult as the `mav-evolve episode` outcome (same JSON schema, same floats).
pub fn outcome_of(r: &EpisodeResult) -> EpisodeOutcome {
    EpisodeOutcome {
        seed: r.seed,
        success: r.success,
        steps: r.steps,
        closest_detonation_gu: r.has_detonation.then_some(r.closest_detonation_gu),
        energy_retained: r.has_detonation.then_some(r.energy_retained_fu),
        hits: r.hits,
        target: [r.target.x, r.target.y, r.target.z],
        mavs: r
            .mavs
            .iter()
            .map(|m| MavOutcome {
                id: m.id as usize,
                cause: parse_cause(&m.cause),
                steps: m.steps,
                energy: m.energy_fu,
                position: [m.position.x, m.position.y, m.position.z],
            })
            .collect(),
    }
}

/// Sim time of a global step count: `steps * period`.
pub fn sim_time(global_step: u64, step_period_ns: u64) -> Time {
    Time::from_nanos((global_step * step_period_ns) as i64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavteam_core::{run_episode, Network, ScenarioSettings, GENE_COUNT};

    /// A robust target hit once turns yellow, neutralised grey; a noisy fix shows as its own marker.
    #[test]
    fn markers_show_the_target_state_and_the_fix() {
        use mavteam_core::target::{Behaviour, FixSettings, TargetSettings};
        let genome = mavteam_core::GenomeFile::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/genomes/default.genome.json")).unwrap();
        let s = ScenarioSettings {
            target: TargetSettings { behaviour: Behaviour::Robust, ..Default::default() },
            fix: FixSettings { noise_std_gu: 5.0, ..Default::default() },
            ..Default::default()
        };
        let network = genome.network();
        let mut colours = Vec::new();
        let observe = &mut |w: &World, _: Option<&[mavteam_core::Command]>| {
            let m = markers(w, Time::default());
            let target = m.markers.iter().find(|k| k.ns == "target").unwrap();
            colours.push((target.color.r, target.color.g, target.color.b));
            let fix = m.markers.iter().find(|k| k.ns == "fix").expect("a fix marker with a noisy fix");
            assert_eq!((fix.pose.position.x, fix.pose.position.y), (w.broadcast().x, w.broadcast().y));
        };
        let end = (0..20).map(|seed| run_episode(&s, &network, seed, Some(observe))).find(|w| w.progress.success).expect("a neutralised target");
        assert!(end.progress.target.hits >= 2);
        assert!(colours.contains(&(1.0, 0.6, 0.0)) && colours.contains(&(1.0, 1.0, 0.0)) && colours.contains(&(0.5, 0.5, 0.5)), "{colours:?}");
        let exact = markers(&World::from_seed(&ScenarioSettings::default(), 1), Time::default());
        assert!(exact.markers.iter().all(|k| k.ns != "fix"), "no fix marker when the fix is the truth");
    }

    #[test]
    fn episode_result_round_trips_to_the_offline_json() {
        let mut genes = [0.0; GENE_COUNT];
        genes[26] = 0.3;
        genes[28] = -0.5;
        genes[24] = 0.6;
        for seed in 0..5 {
            let world = run_episode(&ScenarioSettings::default(), &Network::new(genes), seed, None);
            let json = serde_json::to_string(&world.outcome()).unwrap();
            let back = serde_json::to_string(&outcome_of(&episode_result(&world, 3, Time::default()))).unwrap();
            assert_eq!(json, back);
        }
    }

    #[test]
    fn odometry_pose_is_exact() {
        let world = World::from_seed(&ScenarioSettings::default(), 9);
        let o = odometry(&world, 2, Time::default(), 0.02, None);
        let (p, q) = pose_of(&o);
        assert_eq!(p, world.mavs[2].position);
        assert_eq!(q, world.mavs[2].attitude);
        assert_eq!(o.child_frame_id, "mav_2/base_link");
        assert_eq!(o.twist.twist.linear.x, 150.0);
    }

    #[test]
    fn odometry_says_whether_its_mav_flies() {
        let mut world = World::from_seed(&ScenarioSettings::default(), 9);
        assert!(flying(&odometry(&world, 1, Time::default(), 0.02, None)));
        world.mavs[1].cause = Some(Cause::Crashed);
        assert!(!flying(&odometry(&world, 1, Time::default(), 0.02, None)));
    }

    #[test]
    fn command_rates_are_flu() {
        let world = World::from_seed(&ScenarioSettings::default(), 9);
        let c = Command { yaw: 1.0, pitch: 1.0, roll: 1.0, detonate: false, signal: 0.0 };
        let w = odometry(&world, 0, Time::default(), 1.0, Some(&c)).twist.twist.angular;
        // + paper yaw (nose right) = negative rotation about FLU z; + pitch (nose up) = negative about y.
        assert!(w.z < 0.0 && w.y < 0.0 && w.x > 0.0);
    }
}
