//! The ROS 2 command line and environment, which ros2-client does not read: `--ros-args` with
//! `-r __ns:=`, `-r __node:=`, `-r from:=to` remaps, `-p name:=value`, `--params-file FILE`,
//! `--log-level LEVEL`, ended by `--` or the end of the arguments; and `ROS_DOMAIN_ID`,
//! `ROS_AUTOMATIC_DISCOVERY_RANGE` / `ROS_LOCALHOST_ONLY`.
//!
//! Parameter files are ROS YAML: top-level keys are node names (`/**`, `/**/name`, `/*/name`,
//! `/ns/name`, or `name` for `/name`), each holding `ros__parameters:`. Files apply in command-line
//! order, matching sections in file order; `-p` beats every file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A parameter value as written on the command line or in a parameter file.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl ParamValue {
    /// ROS's reading of a YAML scalar or sequence.
    fn from_yaml(v: &serde_yaml::Value) -> Result<Self, String> {
        use serde_yaml::Value as Y;
        Ok(match v {
            Y::Bool(b) => ParamValue::Bool(*b),
            Y::Number(n) if n.is_i64() => ParamValue::Integer(n.as_i64().unwrap_or_default()),
            Y::Number(n) => ParamValue::Double(n.as_f64().unwrap_or(f64::NAN)),
            Y::String(s) => ParamValue::String(s.clone()),
            Y::Sequence(items) => {
                let values = items.iter().map(ParamValue::from_yaml).collect::<Result<Vec<_>, _>>()?;
                if values.iter().all(|v| matches!(v, ParamValue::Bool(_))) && !values.is_empty() {
                    ParamValue::BoolArray(values.into_iter().map(|v| matches!(v, ParamValue::Bool(true))).collect())
                } else if values.iter().all(|v| matches!(v, ParamValue::Integer(_))) && !values.is_empty() {
                    ParamValue::IntegerArray(values.into_iter().map(|v| if let ParamValue::Integer(i) = v { i } else { 0 }).collect())
                } else if values.iter().all(|v| matches!(v, ParamValue::Integer(_) | ParamValue::Double(_))) && !values.is_empty() {
                    ParamValue::DoubleArray(
                        values
                            .into_iter()
                            .map(|v| match v {
                                ParamValue::Integer(i) => i as f64,
                                ParamValue::Double(d) => d,
                                _ => 0.0,
                            })
                            .collect(),
                    )
                } else if values.iter().all(|v| matches!(v, ParamValue::String(_))) {
                    ParamValue::StringArray(values.into_iter().map(|v| if let ParamValue::String(s) = v { s } else { String::new() }).collect())
                } else {
                    return Err("arrays must hold values of one type".into());
                }
            }
            Y::Null => return Err("null is not a parameter value".into()),
            _ => return Err("expected a scalar or a sequence".into()),
        })
    }

    /// `-p name:=value`: the value is read as YAML, as ROS does (`1` int, `1.0` double, `true`).
    pub fn parse_cli(text: &str) -> Result<Self, String> {
        mavteam_core::check_yaml_depth(text)?;
        let yaml: serde_yaml::Value = serde_yaml::from_str(text).unwrap_or_else(|_| serde_yaml::Value::String(text.to_string()));
        match yaml {
            serde_yaml::Value::Null => Ok(ParamValue::String(text.to_string())),
            other => ParamValue::from_yaml(&other),
        }
    }
}

/// Errors of the ROS command line, naming the argument or file.
#[derive(Debug, thiserror::Error)]
pub enum RosArgsError {
    #[error("--ros-args: {0}")]
    Arg(String),
    #[error("{path}: {message}")]
    ParamsFile { path: PathBuf, message: String },
    #[error("ROS_DOMAIN_ID: expected an integer 0..=232, got {0:?}")]
    DomainId(String),
}

/// What the ROS part of a command line says.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __ns:=/x`.
    pub namespace: Option<String>,
    /// `-r __node:=x`.
    pub node_name: Option<String>,
    /// `-r from:=to`, in order.
    pub remaps: Vec<(String, String)>,
    /// `-p name:=value`, in order.
    pub params: Vec<(String, ParamValue)>,
    /// `--params-file FILE`, in order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level LEVEL`.
    pub log_level: Option<String>,
}

/// Split a process's arguments into (its own arguments, the ROS arguments). `--ros-args` starts a ROS
/// section, `--` ends it; several sections are allowed.
pub fn split_args(args: impl IntoIterator<Item = String>) -> Result<(Vec<String>, RosArgs), RosArgsError> {
    let mut own = Vec::new();
    let mut ros = RosArgs::default();
    let mut it = args.into_iter();
    let mut in_ros = false;
    while let Some(a) = it.next() {
        if !in_ros {
            if a == "--ros-args" {
                in_ros = true;
            } else {
                own.push(a);
            }
            continue;
        }
        let mut value = |flag: &str| it.next().ok_or_else(|| RosArgsError::Arg(format!("{flag} needs a value")));
        match a.as_str() {
            "--" => in_ros = false,
            "--ros-args" => {}
            "-r" | "--remap" => {
                let rule = value(&a)?;
                let (from, to) = rule.split_once(":=").ok_or_else(|| RosArgsError::Arg(format!("-r {rule:?}: expected from:=to")))?;
                match from {
                    "__ns" => ros.namespace = Some(normalise_namespace(to)?),
                    "__node" | "__name" => ros.node_name = Some(to.to_string()),
                    _ => ros.remaps.push((from.to_string(), to.to_string())),
                }
            }
            "-p" | "--param" => {
                let rule = value(&a)?;
                let (name, text) = rule.split_once(":=").ok_or_else(|| RosArgsError::Arg(format!("-p {rule:?}: expected name:=value")))?;
                let v = ParamValue::parse_cli(text).map_err(|e| RosArgsError::Arg(format!("-p {name}: {e}")))?;
                ros.params.push((name.to_string(), v));
            }
            "--params-file" => ros.params_files.push(PathBuf::from(value(&a)?)),
            "--log-level" => ros.log_level = Some(value(&a)?),
            "-e" | "--enclave" => {
                value(&a)?;
            }
            other => return Err(RosArgsError::Arg(format!("unknown argument {other:?}"))),
        }
    }
    Ok((own, ros))
}

fn normalise_namespace(ns: &str) -> Result<String, RosArgsError> {
    let ns = if ns.starts_with('/') { ns.to_string() } else { format!("/{ns}") };
    let ns = if ns.len() > 1 { ns.trim_end_matches('/').to_string() } else { ns };
    if ns.contains("//") || ns.chars().any(|c| !(c.is_ascii_alphanumeric() || c == '_' || c == '/')) {
        return Err(RosArgsError::Arg(format!("-r __ns:={ns}: not a valid namespace")));
    }
    Ok(ns)
}

/// Does the parameter-file key `key` apply to the node `/namespace/name`?
fn key_matches(key: &str, namespace: &str, name: &str) -> bool {
    let full = if namespace == "/" { format!("/{name}") } else { format!("{namespace}/{name}") };
    let key = if key.starts_with('/') { key.to_string() } else { format!("/{key}") };
    if key == "/**" || key == full {
        return true;
    }
    if let Some(rest) = key.strip_prefix("/**/") {
        return rest == name;
    }
    if let Some(rest) = key.strip_prefix("/*/") {
        return rest == name && namespace.matches('/').count() == 1 && namespace != "/";
    }
    false
}

/// Parameters from one ROS YAML parameter file for the node `/namespace/name`.
pub fn params_from_file(path: &Path, namespace: &str, name: &str) -> Result<Vec<(String, ParamValue)>, RosArgsError> {
    let err = |message: String| RosArgsError::ParamsFile { path: path.to_owned(), message };
    let text = mavteam_core::read_input(path)
        .map_err(|e| err(format!("cannot read: {e}")))
        .and_then(|b| String::from_utf8(b).map_err(|_| err("not UTF-8 text".into())))?;
    mavteam_core::check_yaml_depth(&text).map_err(err)?;
    let doc: serde_yaml::Value = serde_yaml::from_str(&text).map_err(|e| err(format!("not YAML: {e}")))?;
    let sections = doc.as_mapping().ok_or_else(|| err("expected a mapping of node names to `ros__parameters:`".into()))?;
    let mut out = Vec::new();
    for (key, section) in sections {
        let key = key.as_str().ok_or_else(|| err("node names must be strings".into()))?;
        let params =
            section.get("ros__parameters").and_then(|p| p.as_mapping()).ok_or_else(|| err(format!("{key}: expected `ros__parameters:` holding a mapping")))?;
        if section.as_mapping().map(|m| m.len()) != Some(1) {
            return Err(err(format!("{key}: only `ros__parameters:` is allowed under a node name")));
        }
        if !key_matches(key, namespace, name) {
            continue;
        }
        flatten(params, "", &mut out).map_err(|m| err(format!("{key}: {m}")))?;
    }
    Ok(out)
}

/// Nested mappings become dotted names, as in ROS.
fn flatten(map: &serde_yaml::Mapping, prefix: &str, out: &mut Vec<(String, ParamValue)>) -> Result<(), String> {
    for (k, v) in map {
        let k = k.as_str().ok_or("parameter names must be strings")?;
        let name = if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
        match v {
            serde_yaml::Value::Mapping(inner) => flatten(inner, &name, out)?,
            other => out.push((name.clone(), ParamValue::from_yaml(other).map_err(|e| format!("{name}: {e}"))?)),
        }
    }
    Ok(())
}

impl RosArgs {
    /// All parameter overrides for the node `/namespace/name`, lowest precedence first.
    pub fn parameter_overrides(&self, namespace: &str, name: &str) -> Result<BTreeMap<String, ParamValue>, RosArgsError> {
        let mut out = BTreeMap::new();
        for f in &self.params_files {
            out.extend(params_from_file(f, namespace, name)?);
        }
        out.extend(self.params.iter().cloned());
        Ok(out)
    }

    /// Apply the remap rules to a fully resolved topic name (`from` may be given relative to the node's
    /// namespace, as in ROS).
    pub fn remap(&self, resolved: &str, namespace: &str) -> String {
        for (from, to) in &self.remaps {
            if resolve_name(from, namespace) == resolved {
                return resolve_name(to, namespace);
            }
        }
        resolved.to_string()
    }
}

/// Resolve a topic name against a namespace: absolute names stay, relative ones go under it.
pub fn resolve_name(name: &str, namespace: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else if namespace == "/" {
        format!("/{name}")
    } else {
        format!("{namespace}/{name}")
    }
}

/// `ROS_DOMAIN_ID` (default 0).
pub fn domain_id_from_env() -> Result<u16, RosArgsError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(RosArgsError::DomainId(s)),
        },
    }
}

/// Whether discovery must stay on this host: `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (Iron and
/// later) or `ROS_LOCALHOST_ONLY=1` (older).
pub fn localhost_only_from_env() -> bool {
    std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").map(|v| v.eq_ignore_ascii_case("LOCALHOST")).unwrap_or(false)
        || std::env::var("ROS_LOCALHOST_ONLY").map(|v| v.trim() == "1").unwrap_or(false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn splits_own_and_ros_arguments() {
        let (own, ros) = split_args(args("--foo 1 --ros-args -r __ns:=/mav_2 -r __node:=ctl -r odom:=/other -p a:=1 -p b:=2.5 -p c:=true -p d:=hello -p e:=[1,2] --params-file x.yaml -- --bar")).unwrap();
        assert_eq!(own, args("--foo 1 --bar"));
        assert_eq!(ros.namespace.as_deref(), Some("/mav_2"));
        assert_eq!(ros.node_name.as_deref(), Some("ctl"));
        assert_eq!(ros.remaps, vec![("odom".to_string(), "/other".to_string())]);
        assert_eq!(
            ros.params,
            vec![
                ("a".into(), ParamValue::Integer(1)),
                ("b".into(), ParamValue::Double(2.5)),
                ("c".into(), ParamValue::Bool(true)),
                ("d".into(), ParamValue::String("hello".into())),
                ("e".into(), ParamValue::IntegerArray(vec![1, 2])),
            ]
        );
        assert_eq!(ros.params_files, vec![PathBuf::from("x.yaml")]);
        assert_eq!(ros.remap("/mav_2/odom", "/mav_2"), "/other");
        assert_eq!(ros.remap("/mav_2/cmd", "/mav_2"), "/mav_2/cmd");
    }

    #[test]
    fn bad_arguments_are_named() {
        assert!(split_args(args("--ros-args -p novalue")).unwrap_err().to_string().contains("novalue"));
        assert!(split_args(args("--ros-args --frobnicate")).unwrap_err().to_string().contains("--frobnicate"));
        assert!(split_args(args("--ros-args -r")).unwrap_err().to_string().contains("-r needs a value"));
        assert_eq!(split_args(args("--ros-args -r __ns:=mav_1")).unwrap().1.namespace.as_deref(), Some("/mav_1"));
    }

    #[test]
    fn params_files_match_node_names() {
        let dir = std::env::temp_dir().join(format!("mavteam-rosargs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("p.yaml");
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    a: 1\n    nested:\n      b: x\n/mav_1/mav_controller:\n  ros__parameters:\n    a: 2\n/**/mav_sim:\n  ros__parameters:\n    a: 3\nmav_controller:\n  ros__parameters:\n    a: 4\n",
        )
        .unwrap();
        let get = |ns: &str, name: &str| params_from_file(&f, ns, name).unwrap();
        assert_eq!(
            get("/mav_1", "mav_controller"),
            vec![("a".into(), ParamValue::Integer(1)), ("nested.b".into(), ParamValue::String("x".into())), ("a".into(), ParamValue::Integer(2))]
        );
        assert_eq!(get("/", "mav_sim").last().unwrap(), &("a".to_string(), ParamValue::Integer(3)));
        assert_eq!(get("/", "mav_controller").last().unwrap(), &("a".to_string(), ParamValue::Integer(4)));
        assert_eq!(get("/mav_0", "mav_controller").len(), 2);
        let ros = RosArgs { params_files: vec![f.clone()], params: vec![("a".into(), ParamValue::Integer(9))], ..Default::default() };
        assert_eq!(ros.parameter_overrides("/mav_1", "mav_controller").unwrap()["a"], ParamValue::Integer(9));
        std::fs::write(&f, "/**:\n  parameters:\n    a: 1\n").unwrap();
        let e = params_from_file(&f, "/", "x").unwrap_err().to_string();
        assert!(e.contains("p.yaml") && e.contains("ros__parameters"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn names_resolve() {
        assert_eq!(resolve_name("odom", "/mav_0"), "/mav_0/odom");
        assert_eq!(resolve_name("/clock", "/mav_0"), "/clock");
        assert_eq!(resolve_name("odom", "/"), "/odom");
    }
}
