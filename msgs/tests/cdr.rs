//! Byte-level CDR (little endian, XCDR1 as ROS 2 uses it) of every message type, against bytes
//! written out field by field in `.msg` order, and the `.msg` files against the Rust structs.

use byteorder::LittleEndian;
use mavteam_msgs::builtin_interfaces::{Duration, Time};
use mavteam_msgs::geometry_msgs::*;
use mavteam_msgs::mav_team_msgs::*;
use mavteam_msgs::nav_msgs::Odometry;
use mavteam_msgs::rosgraph_msgs::Clock;
use mavteam_msgs::sensor_msgs::{BatteryState, Range};
use mavteam_msgs::std_msgs::{ColorRGBA, Header};
use mavteam_msgs::tf2_msgs::TFMessage;
use mavteam_msgs::visualization_msgs::{Marker, MarkerArray};
use mavteam_msgs::RosMessage;

/// Hand-rolled CDR writer for the expected bytes: primitives aligned to their size from the start.
#[derive(Default)]
struct Cdr(Vec<u8>);

impl Cdr {
    fn align(mut self, n: usize) -> Self {
        while !self.0.len().is_multiple_of(n) {
            self.0.push(0);
        }
        self
    }
    fn u8(mut self, v: u8) -> Self {
        self.0.push(v);
        self
    }
    fn u32(self, v: u32) -> Self {
        let mut s = self.align(4);
        s.0.extend(v.to_le_bytes());
        s
    }
    fn i32(self, v: i32) -> Self {
        let mut s = self.align(4);
        s.0.extend(v.to_le_bytes());
        s
    }
    fn u64(self, v: u64) -> Self {
        let mut s = self.align(8);
        s.0.extend(v.to_le_bytes());
        s
    }
    fn f32(self, v: f32) -> Self {
        let mut s = self.align(4);
        s.0.extend(v.to_le_bytes());
        s
    }
    fn f64(self, v: f64) -> Self {
        let mut s = self.align(8);
        s.0.extend(v.to_le_bytes());
        s
    }
    /// ROS string: u32 length including the NUL, bytes, NUL.
    fn string(self, s: &str) -> Self {
        let mut c = self.u32(s.len() as u32 + 1);
        c.0.extend(s.as_bytes());
        c.0.push(0);
        c
    }
    fn time(self, sec: i32, nanosec: u32) -> Self {
        self.i32(sec).u32(nanosec)
    }
    fn header(self, sec: i32, nanosec: u32, frame: &str) -> Self {
        self.time(sec, nanosec).string(frame)
    }
}

fn encode<T: serde::Serialize>(v: &T) -> Vec<u8> {
    cdr_encoding::to_vec::<T, LittleEndian>(v).unwrap()
}

fn round_trip<T: serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug>(v: &T) {
    let bytes = encode(v);
    let (back, used) = cdr_encoding::from_bytes::<T, LittleEndian>(&bytes).unwrap();
    assert_eq!(&back, v);
    assert_eq!(used, bytes.len());
}

fn header(sec: i32, frame: &str) -> Header {
    Header { stamp: Time { sec, nanosec: 500 }, frame_id: frame.into() }
}

#[test]
fn time_and_clock() {
    let t = Time { sec: -2, nanosec: 7 };
    assert_eq!(encode(&t), Cdr::default().time(-2, 7).0);
    assert_eq!(encode(&Clock { clock: t }), Cdr::default().time(-2, 7).0);
    assert_eq!(Time::from_nanos(1_500_000_000), Time { sec: 1, nanosec: 500_000_000 });
    assert_eq!(Time::from_nanos(-1), Time { sec: -1, nanosec: 999_999_999 });
    assert_eq!(Time::from_nanos(123_456_789_012).to_nanos(), 123_456_789_012);
    assert_eq!(encode(&Duration { sec: 3, nanosec: 4 }), Cdr::default().u32(3).u32(4).0);
}

#[test]
fn point_stamped_aligns_the_point_after_the_string() {
    let m = PointStamped { header: header(1, "map"), point: Point { x: 1.5, y: -2.0, z: 15.0 } };
    // "map" + NUL ends at byte 16: the f64s start at 16 with no padding; "mapx" would need 4 bytes.
    let expected = Cdr::default().header(1, 500, "map").f64(1.5).f64(-2.0).f64(15.0).0;
    assert_eq!(encode(&m), expected);
    let m2 = PointStamped { header: header(1, "mapx"), point: Point { x: 1.5, y: -2.0, z: 15.0 } };
    let bytes = encode(&m2);
    assert_eq!(bytes.len(), 8 + 4 + 5 + 7 + 24);
    assert_eq!(bytes, Cdr::default().header(1, 500, "mapx").f64(1.5).f64(-2.0).f64(15.0).0);
}

#[test]
fn odometry_layout() {
    let mut m = Odometry { header: header(3, "map"), child_frame_id: "mav_0/base_link".into(), ..Default::default() };
    m.pose.pose.position = Point { x: 1.0, y: 2.0, z: 3.0 };
    m.pose.pose.orientation = Quaternion { x: 0.1, y: 0.2, z: 0.3, w: 0.9 };
    m.pose.covariance[0] = 0.5;
    m.twist.twist.linear.x = 150.0;
    m.twist.twist.angular.z = -0.25;
    m.twist.covariance[35] = 9.0;
    let mut e = Cdr::default();
    e = e.header(3, 500, "map").string("mav_0/base_link");
    for v in [1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0.9] {
        e = e.f64(v);
    }
    for i in 0..36 {
        e = e.f64(if i == 0 { 0.5 } else { 0.0 });
    }
    for v in [150.0, 0.0, 0.0, 0.0, 0.0, -0.25] {
        e = e.f64(v);
    }
    for i in 0..36 {
        e = e.f64(if i == 35 { 9.0 } else { 0.0 });
    }
    assert_eq!(encode(&m), e.0);
    round_trip(&m);
}

#[test]
fn battery_state_layout() {
    let m = BatteryState {
        header: header(1, "mav_2/base_link"),
        voltage: f32::NAN,
        charge: 812.0,
        capacity: 1000.0,
        design_capacity: 1000.0,
        percentage: 0.812,
        power_supply_status: 2,
        power_supply_health: 1,
        present: true,
        cell_voltage: vec![1.0],
        location: "mav_2".into(),
        ..Default::default()
    };
    let mut e = Cdr::default();
    e = e.header(1, 500, "mav_2/base_link").f32(f32::NAN).f32(0.0).f32(0.0).f32(812.0).f32(1000.0).f32(1000.0).f32(0.812);
    e = e.u8(2).u8(1).u8(0).u8(1).u32(1).f32(1.0).u32(0).string("mav_2").string("");
    assert_eq!(encode(&m), e.0);
}

#[test]
fn range_layout_is_kilteds_with_variance() {
    let m = Range {
        header: header(3, "mav_0/sonar_4"),
        radiation_type: Range::ULTRASOUND,
        field_of_view: 0.26,
        min_range: 0.0,
        max_range: 150.0,
        range: f32::INFINITY,
        variance: 0.0,
    };
    let mut e = Cdr::default();
    e = e.header(3, 500, "mav_0/sonar_4").u8(0).f32(0.26).f32(0.0).f32(150.0).f32(f32::INFINITY).f32(0.0);
    assert_eq!(encode(&m), e.0);
    round_trip(&m);
}

#[test]
fn tf_message_layout() {
    let t = TransformStamped {
        header: header(2, "map"),
        child_frame_id: "mav_1/base_link".into(),
        transform: Transform { translation: Vector3 { x: 4.0, y: 5.0, z: 6.0 }, rotation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 } },
    };
    let m = TFMessage { transforms: vec![t.clone(), t] };
    let mut e = Cdr::default();
    e = e.u32(2);
    for _ in 0..2 {
        e = e.header(2, 500, "map").string("mav_1/base_link");
        for v in [4.0, 5.0, 6.0, 0.0, 0.0, 0.0, 1.0] {
            e = e.f64(v);
        }
    }
    assert_eq!(encode(&m), e.0);
    round_trip(&m);
}

#[test]
fn marker_layout() {
    let m = Marker {
        header: header(1, "map"),
        ns: "mavs".into(),
        id: 7,
        r#type: Marker::SPHERE,
        action: Marker::ADD,
        pose: Pose { position: Point { x: 1.0, y: 2.0, z: 3.0 }, orientation: Quaternion::default() },
        scale: Vector3 { x: 30.0, y: 30.0, z: 30.0 },
        color: ColorRGBA { r: 1.0, g: 0.0, b: 0.0, a: 0.5 },
        lifetime: Duration { sec: 0, nanosec: 0 },
        frame_locked: false,
        points: vec![Point { x: 9.0, y: 8.0, z: 7.0 }],
        text: "T".into(),
        ..Default::default()
    };
    let mut e = Cdr::default();
    e = e.header(1, 500, "map").string("mavs").i32(7).i32(2).i32(0);
    for v in [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0, 30.0, 30.0, 30.0] {
        e = e.f64(v);
    }
    e = e.f32(1.0).f32(0.0).f32(0.0).f32(0.5).i32(0).u32(0).u8(0);
    e = e.u32(1).f64(9.0).f64(8.0).f64(7.0);
    e = e.u32(0); // colors
    e = e.string(""); // texture_resource
    e = e.header(0, 0, "").string("").u32(0); // texture: CompressedImage
    e = e.u32(0); // uv_coordinates
    e = e.string("T").string(""); // text, mesh_resource
    e = e.string("").u32(0); // mesh_file
    e = e.u8(0); // mesh_use_embedded_materials
    assert_eq!(encode(&m), e.0);
    round_trip(&MarkerArray { markers: vec![m.clone(), m] });
}

#[test]
fn mav_command_layout() {
    let m = MavCommand { header: header(4, "mav_3/base_link"), yaw: 0.25, pitch: -1.0, roll: 0.125, detonate: true, inputs_stale: true };
    let e = Cdr::default().header(4, 500, "mav_3/base_link").f64(0.25).f64(-1.0).f64(0.125).u8(1).u8(1).0;
    assert_eq!(encode(&m), e);
    round_trip(&m);
}

#[test]
fn mav_status_layout() {
    let m = MavStatus { header: header(4, "map"), mav_id: 3, episode: 1, seed: 1 << 40, step: 9, state: MavStatus::STATE_EXITED, energy_fu: 991 };
    let e = Cdr::default().header(4, 500, "map").u32(3).u32(1).u64(1 << 40).u32(9).u8(2).u32(991).0;
    assert_eq!(encode(&m), e);
}

#[test]
fn signal_layout() {
    let m = Signal {
        header: header(4, "map"),
        mav_id: 2,
        episode: 1,
        seed: 1 << 40,
        step: 9,
        position: Point { x: 1.0, y: -2.0, z: 3.5 },
        attacking: true,
        values: vec![-0.5],
    };
    let e = Cdr::default().header(4, 500, "map").u32(2).u32(1).u64(1 << 40).u32(9).f64(1.0).f64(-2.0).f64(3.5).u8(1).u32(1).f64(-0.5).0;
    assert_eq!(encode(&m), e);
    round_trip(&m);
}

#[test]
fn team_state_layout() {
    let pose = Pose { position: Point { x: 1.0, y: 2.0, z: 3.0 }, orientation: Quaternion { x: 0.0, y: 0.5, z: -0.5, w: 0.75 } };
    let mav = |mav_id, ranges: Vec<f32>| MavState { mav_id, pose, forward_speed: 250.0, state: MavStatus::STATE_FLYING, energy_fu: 77, ranges };
    let m = TeamState { header: header(4, "map"), episode: 1, seed: 1 << 40, step: 9, mavs: vec![mav(0, vec![f32::INFINITY, 2.5]), mav(5, vec![])] };
    let entry = |c: Cdr, id: u32| c.u32(id).f64(1.0).f64(2.0).f64(3.0).f64(0.0).f64(0.5).f64(-0.5).f64(0.75).f64(250.0).u8(0).u32(77);
    let e = Cdr::default().header(4, 500, "map").u32(1).u64(1 << 40).u32(9).u32(2);
    let e = entry(e, 0).u32(2).f32(f32::INFINITY).f32(2.5);
    let e = entry(e, 5).u32(0).0;
    assert_eq!(encode(&m), e);
    round_trip(&m);
}

#[test]
fn team_command_layout() {
    let cmd = MavCommand { header: header(4, "mav_3/base_link"), yaw: 0.25, pitch: -1.0, roll: 0.125, detonate: true, inputs_stale: false };
    let m = TeamCommand { mav_ids: vec![3], commands: vec![cmd] };
    let e = Cdr::default().u32(1).u32(3).u32(1).header(4, 500, "mav_3/base_link").f64(0.25).f64(-1.0).f64(0.125).u8(1).u8(0).0;
    assert_eq!(encode(&m), e);
    round_trip(&m);
}

#[test]
fn episode_result_layout() {
    let m = EpisodeResult {
        header: header(9, "map"),
        episode: 1,
        seed: 5,
        success: true,
        steps: 145,
        has_detonation: true,
        closest_detonation_gu: 14.25,
        energy_retained_fu: 856,
        mavs: vec![MavResult { id: 0, cause: "detonated".into(), steps: 145, energy_fu: 856, position: Point { x: 1.0, y: 2.0, z: 3.0 } }],
        substituted_commands: 7,
        stale_commands: 4,
        hits: 2,
        target: Point { x: 500.5, y: 300.0, z: 15.0 },
    };
    let mut e = Cdr::default();
    e = e.header(9, 500, "map").u32(1).u64(5).u8(1).u32(145).u8(1).f64(14.25).u32(856);
    e = e.u32(1).u32(0).string("detonated").u32(145).u32(856).f64(1.0).f64(2.0).f64(3.0).u32(7);
    e = e.u32(4).u32(2).f64(500.5).f64(300.0).f64(15.0);
    assert_eq!(encode(&m), e.0);
    round_trip(&m);
}

#[test]
fn target_state_layout() {
    let m = TargetState {
        header: header(3, "map"),
        episode: 2,
        seed: 1 << 33,
        step: 40,
        behaviour: "cooperative".into(),
        position: Point { x: 1.5, y: 2.0, z: 15.0 },
        hits: 1,
        hits_required: 2,
        neutralised: false,
    };
    let mut e = Cdr::default().header(3, 500, "map").u32(2).u64(1 << 33).u32(40).string("cooperative");
    e = e.f64(1.5).f64(2.0).f64(15.0).u32(1).u32(2).u8(0);
    assert_eq!(encode(&m), e.0);
    round_trip(&m);
}

#[test]
fn genome_info_layout() {
    let m = GenomeInfo {
        header: header(0, ""),
        genome_file: "g.json".into(),
        architecture: "paper3d-8in-4out".into(),
        genes: vec![1.0, -2.0],
        sha256: "ab".into(),
        provenance_json: "{}".into(),
    };
    let e = Cdr::default().header(0, 500, "").string("g.json").string("paper3d-8in-4out").u32(2).f64(1.0).f64(-2.0).string("ab").string("{}").0;
    assert_eq!(encode(&m), e);
}

/// The `.msg` files declare exactly the fields the Rust structs have, in the same order.
#[test]
fn msg_files_match_the_structs() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("mav_team_msgs/msg");
    let fields = |name: &str| -> Vec<String> {
        std::fs::read_to_string(dir.join(format!("{name}.msg")))
            .unwrap()
            .lines()
            .map(|l| l.split('#').next().unwrap().trim().to_string())
            .filter(|l| !l.is_empty() && !l.contains('='))
            .map(|l| l.split_whitespace().nth(1).unwrap().to_string())
            .collect()
    };
    // Order against the list the byte-layout tests above encode; names against serde's view of the struct.
    fn serde_names<T: serde::Serialize + Default>() -> Vec<String> {
        let mut keys: Vec<String> = serde_json::to_value(T::default()).unwrap().as_object().unwrap().keys().cloned().collect();
        keys.sort();
        keys
    }
    let check = |name: &str, rust: &[&str], mut serde: Vec<String>| {
        assert_eq!(fields(name), rust, "{name}.msg field order");
        let mut sorted: Vec<String> = rust.iter().map(|s| s.to_string()).collect();
        sorted.sort();
        serde.sort();
        assert_eq!(sorted, serde, "{name}: Rust struct fields");
    };
    let expect = |name: &str, rust: &[&str]| {
        let serde = match name {
            "MavCommand" => serde_names::<MavCommand>(),
            "MavStatus" => serde_names::<MavStatus>(),
            "MavResult" => serde_names::<MavResult>(),
            "EpisodeResult" => serde_names::<EpisodeResult>(),
            "TargetState" => serde_names::<TargetState>(),
            "Signal" => serde_names::<Signal>(),
            "MavState" => serde_names::<MavState>(),
            "TeamState" => serde_names::<TeamState>(),
            "TeamCommand" => serde_names::<TeamCommand>(),
            _ => serde_names::<GenomeInfo>(),
        };
        check(name, rust, serde)
    };
    expect("MavCommand", &["header", "yaw", "pitch", "roll", "detonate", "inputs_stale"]);
    expect("MavStatus", &["header", "mav_id", "episode", "seed", "step", "state", "energy_fu"]);
    expect("MavResult", &["id", "cause", "steps", "energy_fu", "position"]);
    expect(
        "EpisodeResult",
        &[
            "header",
            "episode",
            "seed",
            "success",
            "steps",
            "has_detonation",
            "closest_detonation_gu",
            "energy_retained_fu",
            "mavs",
            "substituted_commands",
            "stale_commands",
            "hits",
            "target",
        ],
    );
    expect("TargetState", &["header", "episode", "seed", "step", "behaviour", "position", "hits", "hits_required", "neutralised"]);
    expect("GenomeInfo", &["header", "genome_file", "architecture", "genes", "sha256", "provenance_json"]);
    expect("Signal", &["header", "mav_id", "episode", "seed", "step", "position", "attacking", "values"]);
    expect("MavState", &["mav_id", "pose", "forward_speed", "state", "energy_fu", "ranges"]);
    expect("TeamState", &["header", "episode", "seed", "step", "mavs"]);
    expect("TeamCommand", &["mav_ids", "commands"]);
    assert_eq!(MavCommand::ros_type(), "mav_team_msgs/msg/MavCommand");
    assert_eq!(Odometry::ros_type(), "nav_msgs/msg/Odometry");
    assert_eq!(Clock::ros_type(), "rosgraph_msgs/msg/Clock");
}
