//! The `.msg` definition of every type in this crate, as ROS 2 Kilted ships it (standard packages,
//! copied verbatim into `msgs/definitions/`) or as `msgs/mav_team_msgs` defines it, and the `ros2msg`
//! schema a rosbag2 recording stores for a type: its own text, then each type it depends on, once,
//! after a line of 80 `=` and `MSG: pkg/Type` (what rosbag2's MCAP storage writes).

/// `(package/msg/Name, definition)` for every type of this crate.
pub const DEFINITIONS: &[(&str, &str)] = &[
    ("builtin_interfaces/msg/Duration", include_str!("../definitions/builtin_interfaces/msg/Duration.msg")),
    ("builtin_interfaces/msg/Time", include_str!("../definitions/builtin_interfaces/msg/Time.msg")),
    ("geometry_msgs/msg/Point", include_str!("../definitions/geometry_msgs/msg/Point.msg")),
    ("geometry_msgs/msg/PointStamped", include_str!("../definitions/geometry_msgs/msg/PointStamped.msg")),
    ("geometry_msgs/msg/Pose", include_str!("../definitions/geometry_msgs/msg/Pose.msg")),
    ("geometry_msgs/msg/PoseWithCovariance", include_str!("../definitions/geometry_msgs/msg/PoseWithCovariance.msg")),
    ("geometry_msgs/msg/Quaternion", include_str!("../definitions/geometry_msgs/msg/Quaternion.msg")),
    ("geometry_msgs/msg/Transform", include_str!("../definitions/geometry_msgs/msg/Transform.msg")),
    ("geometry_msgs/msg/TransformStamped", include_str!("../definitions/geometry_msgs/msg/TransformStamped.msg")),
    ("geometry_msgs/msg/Twist", include_str!("../definitions/geometry_msgs/msg/Twist.msg")),
    ("geometry_msgs/msg/TwistWithCovariance", include_str!("../definitions/geometry_msgs/msg/TwistWithCovariance.msg")),
    ("geometry_msgs/msg/Vector3", include_str!("../definitions/geometry_msgs/msg/Vector3.msg")),
    ("nav_msgs/msg/Odometry", include_str!("../definitions/nav_msgs/msg/Odometry.msg")),
    ("rcl_interfaces/msg/Log", include_str!("../definitions/rcl_interfaces/msg/Log.msg")),
    ("rosgraph_msgs/msg/Clock", include_str!("../definitions/rosgraph_msgs/msg/Clock.msg")),
    ("sensor_msgs/msg/BatteryState", include_str!("../definitions/sensor_msgs/msg/BatteryState.msg")),
    ("sensor_msgs/msg/CompressedImage", include_str!("../definitions/sensor_msgs/msg/CompressedImage.msg")),
    ("sensor_msgs/msg/Range", include_str!("../definitions/sensor_msgs/msg/Range.msg")),
    ("std_msgs/msg/ColorRGBA", include_str!("../definitions/std_msgs/msg/ColorRGBA.msg")),
    ("std_msgs/msg/Header", include_str!("../definitions/std_msgs/msg/Header.msg")),
    ("std_msgs/msg/String", include_str!("../definitions/std_msgs/msg/String.msg")),
    ("tf2_msgs/msg/TFMessage", include_str!("../definitions/tf2_msgs/msg/TFMessage.msg")),
    ("visualization_msgs/msg/Marker", include_str!("../definitions/visualization_msgs/msg/Marker.msg")),
    ("visualization_msgs/msg/MarkerArray", include_str!("../definitions/visualization_msgs/msg/MarkerArray.msg")),
    ("visualization_msgs/msg/MeshFile", include_str!("../definitions/visualization_msgs/msg/MeshFile.msg")),
    ("visualization_msgs/msg/UVCoordinate", include_str!("../definitions/visualization_msgs/msg/UVCoordinate.msg")),
    ("mav_team_msgs/msg/EpisodeResult", include_str!("../mav_team_msgs/msg/EpisodeResult.msg")),
    ("mav_team_msgs/msg/GenomeInfo", include_str!("../mav_team_msgs/msg/GenomeInfo.msg")),
    ("mav_team_msgs/msg/MavCommand", include_str!("../mav_team_msgs/msg/MavCommand.msg")),
    ("mav_team_msgs/msg/MavResult", include_str!("../mav_team_msgs/msg/MavResult.msg")),
    ("mav_team_msgs/msg/MavState", include_str!("../mav_team_msgs/msg/MavState.msg")),
    ("mav_team_msgs/msg/MavStatus", include_str!("../mav_team_msgs/msg/MavStatus.msg")),
    ("mav_team_msgs/msg/Signal", include_str!("../mav_team_msgs/msg/Signal.msg")),
    ("mav_team_msgs/msg/TargetState", include_str!("../mav_team_msgs/msg/TargetState.msg")),
    ("mav_team_msgs/msg/TeamCommand", include_str!("../mav_team_msgs/msg/TeamCommand.msg")),
    ("mav_team_msgs/msg/TeamState", include_str!("../mav_team_msgs/msg/TeamState.msg")),
];

/// The definition of `ros_type` (`pkg/msg/Name`; `pkg/Name` is accepted too).
pub fn definition(ros_type: &str) -> Option<&'static str> {
    let full = full_name(ros_type);
    DEFINITIONS.iter().find(|(name, _)| *name == full).map(|(_, text)| *text)
}

fn full_name(ros_type: &str) -> String {
    match ros_type.split('/').collect::<Vec<_>>()[..] {
        [pkg, name] => format!("{pkg}/msg/{name}"),
        _ => ros_type.to_string(),
    }
}

const PRIMITIVES: &[&str] =
    &["bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"];

/// The message types a definition's fields name (`pkg/msg/Name`), in field order; constants and
/// primitives name none. `package` resolves a bare name (`Point` in geometry_msgs).
pub fn field_types(package: &str, text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        // Constants are of primitive types, so they name no dependency either.
        let (Some(ty), Some(_field)) = (words.next(), words.next()) else { continue };
        let base = ty.split(['[', '<']).next().unwrap_or(ty);
        if PRIMITIVES.contains(&base) {
            continue;
        }
        let dep = match base.split('/').collect::<Vec<_>>()[..] {
            ["Header"] => "std_msgs/msg/Header".to_string(),
            [name] => format!("{package}/msg/{name}"),
            [pkg, name] => format!("{pkg}/msg/{name}"),
            _ => continue,
        };
        out.push(dep);
    }
    out
}

/// Why a schema cannot be built.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownType(pub String);

impl std::fmt::Display for UnknownType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "no message definition for {}", self.0)
    }
}

impl std::error::Error for UnknownType {}

/// The `ros2msg` schema of `ros_type`: its definition, then every type it depends on (depth first,
/// each once) as `====...` (80), `MSG: pkg/Name`, definition.
pub fn ros2msg_schema(ros_type: &str) -> Result<String, UnknownType> {
    let top = full_name(ros_type);
    let text = definition(&top).ok_or_else(|| UnknownType(top.clone()))?;
    let mut out = text.trim_end().to_string();
    out.push('\n');
    let mut seen = vec![top.clone()];
    let mut stack: Vec<String> = field_types(package_of(&top), text).into_iter().rev().collect();
    while let Some(dep) = stack.pop() {
        if seen.contains(&dep) {
            continue;
        }
        let text = definition(&dep).ok_or_else(|| UnknownType(format!("{dep} (a field type of {top})")))?;
        out.push_str(&"=".repeat(80));
        out.push('\n');
        out.push_str(&format!("MSG: {}\n", dep.replace("/msg/", "/")));
        out.push_str(text.trim_end());
        out.push('\n');
        stack.extend(field_types(package_of(&dep), text).into_iter().rev());
        seen.push(dep);
    }
    Ok(out)
}

fn package_of(full: &str) -> &str {
    full.split('/').next().unwrap_or("")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every type of the crate has a definition, and so does every type its definition names.
    #[test]
    fn every_type_has_a_definition_and_a_schema() {
        for (name, _) in DEFINITIONS {
            let schema = ros2msg_schema(name).unwrap_or_else(|e| panic!("{e}"));
            assert!(!schema.contains("MSG: ") || schema.contains(&"=".repeat(80)));
        }
    }

    #[test]
    fn odometry_schema_lists_each_dependency_once() {
        let s = ros2msg_schema("nav_msgs/msg/Odometry").unwrap();
        let deps: Vec<&str> = s.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
        assert_eq!(
            deps,
            [
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
                "geometry_msgs/TwistWithCovariance",
                "geometry_msgs/Twist",
                "geometry_msgs/Vector3"
            ]
        );
        assert!(s.starts_with(definition("nav_msgs/Odometry").unwrap().trim_end()));
        assert_eq!(ros2msg_schema("nav_msgs/msg/Nope"), Err(UnknownType("nav_msgs/msg/Nope".into())));
    }

    #[test]
    fn field_types_skip_constants_primitives_and_bounds() {
        let text = "uint8 A=1\nstring<=8 s\nint32[3] v\nHeader header\nPoint[] points # comment\nfoo_msgs/Bar[<=4] bars\n";
        assert_eq!(field_types("geometry_msgs", text), ["std_msgs/msg/Header", "geometry_msgs/msg/Point", "foo_msgs/msg/Bar"]);
    }
}
