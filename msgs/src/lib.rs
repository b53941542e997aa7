//! ROS 2 message types as serde structs whose fields are in `.msg` order, so that a CDR serializer
//! (ros2-client / RustDDS) produces the bytes rclpy and rclcpp expect. Standard types are written here
//! (the `ros2-interfaces-*` crates do not build against ros2-client 0.12); our own interfaces are the
//! ROS package in `msgs/mav_team_msgs/` and mirrored in [`mav_team_msgs`].
//!
//! Every type implements [`RosMessage`], naming its ROS package and type, e.g.
//! `nav_msgs/msg/Odometry`. Byte-level CDR tests: `msgs/tests/cdr.rs`.

use serde::{Deserialize, Serialize};

pub mod definitions;

/// A ROS 2 message type: `PACKAGE/msg/NAME`.
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> + Clone + Send + Sync + 'static {
    const PACKAGE: &'static str;
    const NAME: &'static str;

    /// `package/msg/Name`, as `ros2 topic list -t` prints it.
    fn ros_type() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }
}

macro_rules! ros_message {
    ($package:literal, $($t:ident),+ $(,)?) => {
        $(impl $crate::RosMessage for $t {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = stringify!($t);
        })+
    };
}

pub mod builtin_interfaces {
    use super::*;

    /// builtin_interfaces/msg/Time.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
    pub struct Time {
        pub sec: i32,
        pub nanosec: u32,
    }

    /// builtin_interfaces/msg/Duration.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct Duration {
        pub sec: i32,
        pub nanosec: u32,
    }

    impl Time {
        /// From integer nanoseconds since the epoch (0 for simulated time's start).
        pub fn from_nanos(nanos: i64) -> Self {
            Time { sec: nanos.div_euclid(1_000_000_000) as i32, nanosec: nanos.rem_euclid(1_000_000_000) as u32 }
        }

        pub fn to_nanos(self) -> i64 {
            self.sec as i64 * 1_000_000_000 + self.nanosec as i64
        }
    }

    ros_message!("builtin_interfaces", Time, Duration);
}

pub mod std_msgs {
    use super::builtin_interfaces::Time;
    use super::*;

    /// std_msgs/msg/Header.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct Header {
        pub stamp: Time,
        pub frame_id: std::string::String,
    }

    /// std_msgs/msg/ColorRGBA.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct ColorRGBA {
        pub r: f32,
        pub g: f32,
        pub b: f32,
        pub a: f32,
    }

    /// std_msgs/msg/String.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct String {
        pub data: std::string::String,
    }

    ros_message!("std_msgs", Header, ColorRGBA, String);
}

pub mod geometry_msgs {
    use super::std_msgs::Header;
    use super::*;
    use serde_big_array::BigArray;

    /// geometry_msgs/msg/Point.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Point {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }

    /// geometry_msgs/msg/Vector3.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Vector3 {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }

    /// geometry_msgs/msg/Quaternion (x, y, z, w order, as in the .msg).
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct Quaternion {
        pub x: f64,
        pub y: f64,
        pub z: f64,
        pub w: f64,
    }

    impl Default for Quaternion {
        fn default() -> Self {
            Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
        }
    }

    /// geometry_msgs/msg/Pose.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Pose {
        pub position: Point,
        pub orientation: Quaternion,
    }

    /// geometry_msgs/msg/PoseWithCovariance.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct PoseWithCovariance {
        pub pose: Pose,
        #[serde(with = "BigArray")]
        pub covariance: [f64; 36],
    }

    /// geometry_msgs/msg/Twist.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Twist {
        pub linear: Vector3,
        pub angular: Vector3,
    }

    /// geometry_msgs/msg/TwistWithCovariance.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct TwistWithCovariance {
        pub twist: Twist,
        #[serde(with = "BigArray")]
        pub covariance: [f64; 36],
    }

    impl Default for PoseWithCovariance {
        fn default() -> Self {
            PoseWithCovariance { pose: Pose::default(), covariance: [0.0; 36] }
        }
    }

    impl Default for TwistWithCovariance {
        fn default() -> Self {
            TwistWithCovariance { twist: Twist::default(), covariance: [0.0; 36] }
        }
    }

    /// geometry_msgs/msg/PointStamped.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PointStamped {
        pub header: Header,
        pub point: Point,
    }

    /// geometry_msgs/msg/Transform.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Transform {
        pub translation: Vector3,
        pub rotation: Quaternion,
    }

    /// geometry_msgs/msg/TransformStamped.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TransformStamped {
        pub header: Header,
        pub child_frame_id: String,
        pub transform: Transform,
    }

    ros_message!("geometry_msgs", Point, Vector3, Quaternion, Pose, PoseWithCovariance, Twist, TwistWithCovariance, PointStamped, Transform, TransformStamped);
}

pub mod nav_msgs {
    use super::geometry_msgs::{PoseWithCovariance, TwistWithCovariance};
    use super::std_msgs::Header;
    use super::*;

    /// nav_msgs/msg/Odometry.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Odometry {
        pub header: Header,
        pub child_frame_id: String,
        pub pose: PoseWithCovariance,
        pub twist: TwistWithCovariance,
    }

    ros_message!("nav_msgs", Odometry);
}

pub mod sensor_msgs {
    use super::std_msgs::Header;
    use super::*;

    /// sensor_msgs/msg/BatteryState.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct BatteryState {
        pub header: Header,
        pub voltage: f32,
        pub temperature: f32,
        pub current: f32,
        pub charge: f32,
        pub capacity: f32,
        pub design_capacity: f32,
        pub percentage: f32,
        pub power_supply_status: u8,
        pub power_supply_health: u8,
        pub power_supply_technology: u8,
        pub present: bool,
        pub cell_voltage: Vec<f32>,
        pub cell_temperature: Vec<f32>,
        pub location: String,
        pub serial_number: String,
    }

    impl BatteryState {
        pub const POWER_SUPPLY_STATUS_DISCHARGING: u8 = 2;
        pub const POWER_SUPPLY_HEALTH_GOOD: u8 = 1;
        pub const POWER_SUPPLY_TECHNOLOGY_UNKNOWN: u8 = 0;
    }

    /// sensor_msgs/msg/CompressedImage.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct CompressedImage {
        pub header: Header,
        pub format: String,
        pub data: Vec<u8>,
    }

    /// sensor_msgs/msg/Range, Kilted's layout (`variance` since Jazzy; REP 117: +inf when nothing is
    /// within range, -inf when something is nearer than min_range).
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Range {
        pub header: Header,
        pub radiation_type: u8,
        /// Full cone angle, rad.
        pub field_of_view: f32,
        pub min_range: f32,
        pub max_range: f32,
        pub range: f32,
        /// Variance of the range, m^2 (0: unknown).
        pub variance: f32,
    }

    impl Range {
        pub const ULTRASOUND: u8 = 0;
        pub const INFRARED: u8 = 1;
    }

    ros_message!("sensor_msgs", BatteryState, CompressedImage, Range);
}

pub mod rosgraph_msgs {
    use super::builtin_interfaces::Time;
    use super::*;

    /// rosgraph_msgs/msg/Clock: what ROS tools publish and read on /clock.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct Clock {
        pub clock: Time,
    }

    ros_message!("rosgraph_msgs", Clock);
}

pub mod rcl_interfaces {
    use super::builtin_interfaces::Time;
    use super::*;

    /// rcl_interfaces/msg/Log: what /rosout carries.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct Log {
        pub stamp: Time,
        pub level: u8,
        pub name: String,
        pub msg: String,
        pub file: String,
        pub function: String,
        pub line: u32,
    }

    ros_message!("rcl_interfaces", Log);
}

pub mod tf2_msgs {
    use super::geometry_msgs::TransformStamped;
    use super::*;

    /// tf2_msgs/msg/TFMessage.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TFMessage {
        pub transforms: Vec<TransformStamped>,
    }

    ros_message!("tf2_msgs", TFMessage);
}

pub mod visualization_msgs {
    use super::builtin_interfaces::Duration;
    use super::geometry_msgs::{Point, Pose, Vector3};
    use super::sensor_msgs::CompressedImage;
    use super::std_msgs::{ColorRGBA, Header};
    use super::*;

    /// visualization_msgs/msg/UVCoordinate.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct UVCoordinate {
        pub u: f32,
        pub v: f32,
    }

    /// visualization_msgs/msg/MeshFile.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MeshFile {
        pub filename: String,
        pub data: Vec<u8>,
    }

    /// visualization_msgs/msg/Marker (Humble and later layout).
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Marker {
        pub header: Header,
        pub ns: String,
        pub id: i32,
        pub r#type: i32,
        pub action: i32,
        pub pose: Pose,
        pub scale: Vector3,
        pub color: ColorRGBA,
        pub lifetime: Duration,
        pub frame_locked: bool,
        pub points: Vec<Point>,
        pub colors: Vec<ColorRGBA>,
        pub texture_resource: String,
        pub texture: CompressedImage,
        pub uv_coordinates: Vec<UVCoordinate>,
        pub text: String,
        pub mesh_resource: String,
        pub mesh_file: MeshFile,
        pub mesh_use_embedded_materials: bool,
    }

    impl Marker {
        pub const ARROW: i32 = 0;
        pub const CUBE: i32 = 1;
        pub const SPHERE: i32 = 2;
        pub const LINE_LIST: i32 = 5;
        pub const ADD: i32 = 0;
        pub const DELETE: i32 = 2;
        pub const DELETEALL: i32 = 3;
    }

    /// visualization_msgs/msg/MarkerArray.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MarkerArray {
        pub markers: Vec<Marker>,
    }

    ros_message!("visualization_msgs", UVCoordinate, MeshFile, Marker, MarkerArray);
}

/// Our own interfaces: the ROS package `mav_team_msgs` (msgs/mav_team_msgs/msg/*.msg), field for field.
pub mod mav_team_msgs {
    use super::geometry_msgs::{Point, Pose};
    use super::std_msgs::Header;
    use super::*;

    /// mav_team_msgs/msg/MavCommand: one controller's answer to one step.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MavCommand {
        /// stamp = stamp of the odometry this command answers; frame_id = `mav_N/base_link`.
        pub header: Header,
        /// [-1, 1], paper sign: + nose right.
        pub yaw: f64,
        /// [-1, 1], + nose up.
        pub pitch: f64,
        /// [-1, 1], + right wing down.
        pub roll: f64,
        pub detonate: bool,
        /// Answered with inputs older than the step (a late or silent tracker or sonar).
        pub inputs_stale: bool,
    }

    /// mav_team_msgs/msg/MavStatus: a MAV's state after each step.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MavStatus {
        pub header: Header,
        pub mav_id: u32,
        pub episode: u32,
        pub seed: u64,
        pub step: u32,
        /// One of the STATE_* constants.
        pub state: u8,
        pub energy_fu: u32,
    }

    impl MavStatus {
        pub const STATE_FLYING: u8 = 0;
        pub const STATE_DETONATED: u8 = 1;
        pub const STATE_EXITED: u8 = 2;
        pub const STATE_OUT_OF_ENERGY: u8 = 3;
        pub const STATE_COLLIDED: u8 = 4;
        pub const STATE_SURVIVED: u8 = 5;
        pub const STATE_CRASHED: u8 = 6;
    }

    /// mav_team_msgs/msg/MavResult: one MAV's line of an episode result.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MavResult {
        pub id: u32,
        /// detonated | exited | out_of_energy | collided | crashed | survived
        pub cause: String,
        pub steps: u32,
        pub energy_fu: u32,
        /// Final centre, map frame, GU.
        pub position: Point,
    }

    /// mav_team_msgs/msg/EpisodeResult: published by the sim at each episode end.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct EpisodeResult {
        pub header: Header,
        pub episode: u32,
        pub seed: u64,
        pub success: bool,
        pub steps: u32,
        /// False when nothing detonated; then the two fields below are 0 and mean nothing.
        pub has_detonation: bool,
        pub closest_detonation_gu: f64,
        pub energy_retained_fu: u32,
        pub mavs: Vec<MavResult>,
        /// Lockstep: default commands flown for controllers that did not answer (0: the model's).
        pub substituted_commands: u32,
        /// Lockstep: commands that the controllers computed on stale inputs (`inputs_stale`; 0: the model's).
        pub stale_commands: u32,
        /// Detonations within the success radius.
        pub hits: u32,
        /// The target's true centre at the end, map frame, GU.
        pub target: Point,
    }

    /// mav_team_msgs/msg/TargetState: the target's truth and hits, with every state.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TargetState {
        pub header: Header,
        pub episode: u32,
        /// The episode's seed (the satellite fix derives its draws from it).
        pub seed: u64,
        /// Steps completed in the episode.
        pub step: u32,
        /// static | robust | escaping | cooperative
        pub behaviour: String,
        /// True centre, map frame, GU.
        pub position: Point,
        pub hits: u32,
        pub hits_required: u32,
        pub neutralised: bool,
    }

    /// mav_team_msgs/msg/GenomeInfo: which genome a controller flies (latched).
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct GenomeInfo {
        pub header: Header,
        pub genome_file: String,
        pub architecture: String,
        pub genes: Vec<f64>,
        /// sha256 of the file's bytes, hex.
        pub sha256: String,
        /// The file's provenance object, as JSON.
        pub provenance_json: String,
    }

    /// mav_team_msgs/msg/Signal: what a MAV says to its teammates at one step (section VI.C).
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Signal {
        /// stamp = stamp of the odometry the step's command answers; frame_id = `map`.
        pub header: Header,
        pub mav_id: u32,
        pub episode: u32,
        pub seed: u64,
        /// Steps completed when it was sent (its MavStatus of that step).
        pub step: u32,
        /// Where it was at the start of the step, map frame, GU.
        pub position: Point,
        /// Within `signals.attack_radius_gu` of the fix it flew at.
        pub attacking: bool,
        /// Self-organised signal outputs, [-1, 1].
        pub values: Vec<f64>,
    }

    /// mav_team_msgs/msg/MavState: one MAV's state at one step, compact (an element of TeamState).
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MavState {
        pub mav_id: u32,
        /// /mav_N/odom's pose.pose, map frame, GU.
        pub pose: Pose,
        /// /mav_N/odom's twist.twist.linear.x, GU/s.
        pub forward_speed: f64,
        /// MavStatus::STATE_*.
        pub state: u8,
        pub energy_fu: u32,
        /// The nine sonar ranges, GU, or none.
        pub ranges: Vec<f32>,
    }

    /// mav_team_msgs/msg/TeamState: many MAVs' state at one step (/sim/team_state).
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TeamState {
        /// stamp = the step's; frame_id = `map`.
        pub header: Header,
        pub episode: u32,
        pub seed: u64,
        pub step: u32,
        pub mavs: Vec<MavState>,
    }

    /// mav_team_msgs/msg/TeamCommand: many MAVs' commands (/sim/team_cmd); `commands[i]` is `mav_ids[i]`'s.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TeamCommand {
        pub mav_ids: Vec<u32>,
        pub commands: Vec<MavCommand>,
    }

    ros_message!("mav_team_msgs", MavCommand, MavStatus, MavResult, EpisodeResult, GenomeInfo, TargetState, Signal, MavState, TeamState, TeamCommand);
}
