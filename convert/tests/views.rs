//! The shipped Foxglove layout and RViz config name only topics a run has, with the QoS the run's
//! writers offer (a transient-local display of a volatile topic would show nothing).

use std::path::PathBuf;

use mavteam_convert::topics::run_topic;

fn params() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../params")
}

#[test]
fn the_foxglove_layout_names_run_topics() {
    let text = std::fs::read_to_string(params().join("foxglove/mavteam.layout.json")).unwrap();
    let layout: serde_json::Value = serde_json::from_str(&text).unwrap();
    let panels = layout["configById"].as_object().unwrap();
    assert!(panels.contains_key("3D!team") && panels.contains_key("Plot!energy") && panels.contains_key("Plot!distance"));
    for topic in panels["3D!team"]["topics"].as_object().unwrap().keys() {
        assert!(run_topic(topic).is_some(), "3D panel: {topic} is not a run topic");
    }
    let script = &layout["userNodes"]["distance"];
    let output = "/studio_script/distance";
    assert!(script["sourceCode"].as_str().unwrap().contains(output));
    for plot in ["Plot!energy", "Plot!distance"] {
        for path in panels[plot]["paths"].as_array().unwrap() {
            let value = path["value"].as_str().unwrap();
            let topic = value.split('.').next().unwrap();
            assert!(topic == output || run_topic(topic).is_some(), "{plot}: {value}");
        }
    }
    for input in ["/sim/target", "/mav_3/odom"] {
        assert!(script["sourceCode"].as_str().unwrap().contains(input) && run_topic(input).is_some());
    }
}

#[test]
fn the_rviz_config_names_run_topics_with_their_durability() {
    let text = std::fs::read_to_string(params().join("rviz/mavteam.rviz")).unwrap();
    let config: serde_yaml::Value = serde_yaml::from_str(&text).unwrap();
    let displays = config["Visualization Manager"]["Displays"].as_sequence().unwrap();
    let mut seen = 0;
    for d in displays {
        let Some(topic) = d.get("Topic") else { continue };
        let name = topic["Value"].as_str().unwrap();
        let info = run_topic(name).unwrap_or_else(|| panic!("{name} is not a run topic"));
        let durability = if info.qos.transient_local { "Transient Local" } else { "Volatile" };
        assert_eq!(topic["Durability Policy"].as_str(), Some(durability), "{name}");
        seen += 1;
    }
    assert_eq!(seen, 2);
    assert_eq!(config["Visualization Manager"]["Global Options"]["Fixed Frame"].as_str(), Some(mavteam_convert::MAP_FRAME));
}
