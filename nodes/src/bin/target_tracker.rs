//! `target_tracker`: the satellite-like broadcast. See mavteam_nodes::tracker.
use std::sync::{Arc, Mutex};

use mavteam_nodes::ros::{node_main, ParamCallback, RosNode};
use mavteam_nodes::tracker;

fn main() {
    let changed = Arc::new(Mutex::new(false));
    let flag = changed.clone();
    let on_set: ParamCallback = Box::new(move |_, _| {
        *flag.lock().map_err(|_| "internal lock poisoned".to_string())? = true;
        Ok(())
    });
    node_main("target_tracker", tracker::ABOUT, tracker::spec(), |spec| RosNode::new(spec, None, Some(on_set)), |node, ex| tracker::run(node, ex, changed));
}
