//! `target_tracker`: the satellite-like broadcast. See mavteam_nodes::tracker.
use std::sync::{Arc, Mutex};

fn main() {
    let result = (|| {
        let changed = Arc::new(Mutex::new(false));
        let flag = changed.clone();
        let on_set: mavteam_nodes::ros::ParamCallback = Box::new(move |_, _| {
            *flag.lock().map_err(|_| "internal lock poisoned".to_string())? = true;
            Ok(())
        });
        let node = mavteam_nodes::ros::RosNode::new(mavteam_nodes::tracker::spec(), Some(mavteam_nodes::tracker::validator()), Some(on_set))?;
        let executor = Arc::new(smol::Executor::new());
        mavteam_nodes::ros::run_node(executor.clone(), mavteam_nodes::tracker::run(node, executor, changed))
    })();
    if let Err(e) = result {
        eprintln!("target_tracker: error: {e:#}");
        std::process::exit(1);
    }
}
