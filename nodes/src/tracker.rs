//! `target_tracker`: the paper's satellite-like tracking system. Reads the sim's truth on
//! `/sim/target_state` and broadcasts `/target/position` to every MAV, once per state, stamped with
//! the state's step: the position is the satellite fix of core's [`Fix`], with the sim's `fix`
//! settings (from `/sim/settings`), the same function the offline path flies, so that a lockstep
//! team equals offline with any fix. Parameters can override each fix setting (then offline runs of
//! the sim's settings fly another fix, which the start-up line says).

use std::sync::Arc;

use anyhow::Result;
use futures::StreamExt;
use glam::DVec3;
use mavteam_core::target::{Fix, FixSettings};
use mavteam_msgs::geometry_msgs::{Point, PointStamped};
use mavteam_msgs::mav_team_msgs::TargetState;
use mavteam_msgs::std_msgs::String as RosString;

use crate::ros::{qos_latched, qos_state, NodeSpec, Range, RosNode};

pub const ABOUT: &str = "target_tracker: the satellite-like tracker. Broadcasts /target/position from the sim's /sim/target_state with the satellite fix of the sim's settings (period, latency, noise, dropout; parameters may override them).";

crate::parameters! {
    /// target_tracker's parameters (docs/parameters.md): each overrides one field of the sim's fix;
    /// at its default (0 or -1) it follows the sim. All settable: the fix restarts with them.
    pub struct TrackerParameters {
        /// A fix every this many steps; 0 = the sim's fix.period_steps.
        period_steps: u32 = 0, "steps", Range::Between(0.0, mavteam_core::target::MAX_LATENCY_STEPS as f64), Settable;
        /// A fix reaches the MAVs this many steps after it was taken; -1 = the sim's.
        latency_steps: i64 = -1, "steps", Range::OrBetween(-1.0, 0.0, mavteam_core::target::MAX_LATENCY_STEPS as f64), Settable;
        /// Gaussian noise of x and y, standard deviation; -1 = the sim's.
        noise_std_gu: f64 = -1.0, "GU", Range::OrBetween(-1.0, 0.0, 1e9), Settable;
        /// Probability that a fix is lost (the last one is kept); -1 = the sim's.
        dropout_probability: f64 = -1.0, "", Range::OrBetween(-1.0, 0.0, 1.0), Settable;
    }
}

pub fn spec() -> NodeSpec {
    NodeSpec::of::<TrackerParameters>("target_tracker", "/")
}

/// The parameters' overrides of the sim's fix settings (None: the sim's).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub period_steps: Option<u32>,
    pub latency_steps: Option<u32>,
    pub noise_std_gu: Option<f64>,
    pub dropout_probability: Option<f64>,
}

impl Overrides {
    /// The declared values: 0 and -1 follow the sim.
    pub fn of(p: &TrackerParameters) -> Self {
        Overrides {
            period_steps: Some(p.period_steps).filter(|v| *v != 0),
            latency_steps: u32::try_from(p.latency_steps).ok(),
            noise_std_gu: Some(p.noise_std_gu).filter(|v| *v != -1.0),
            dropout_probability: Some(p.dropout_probability).filter(|v| *v != -1.0),
        }
    }

    pub fn apply(&self, sim: &FixSettings) -> FixSettings {
        FixSettings {
            period_steps: self.period_steps.unwrap_or(sim.period_steps),
            latency_steps: self.latency_steps.unwrap_or(sim.latency_steps),
            noise_std_gu: self.noise_std_gu.unwrap_or(sim.noise_std_gu),
            dropout_probability: self.dropout_probability.unwrap_or(sim.dropout_probability),
        }
    }

    pub fn any(&self) -> bool {
        *self != Overrides::default()
    }
}

/// The `fix` section of the sim's settings JSON (absent: the exact fix).
pub fn fix_of_settings(json: &str) -> Result<FixSettings, String> {
    let value: serde_json::Value = serde_json::from_str(json).map_err(|e| format!("/sim/settings: not JSON: {e}"))?;
    match value.get("fix") {
        None => Ok(FixSettings::default()),
        Some(f) => {
            let fix: FixSettings = serde_json::from_value(f.clone()).map_err(|e| format!("/sim/settings: fix: {e}"))?;
            fix.validate().map_err(|e| format!("/sim/settings: {e}"))?;
            Ok(fix)
        }
    }
}

/// The broadcast model, pure: give it the sim's fix settings, then each target state; it answers
/// with what goes out (nothing until the sim's settings are known).
pub struct Tracker {
    pub overrides: Overrides,
    sim: Option<FixSettings>,
    /// The fix of the current episode: (episode, seed) and its state.
    fix: Option<((u32, u64), Fix)>,
    /// Set when a fix other than the exact one started after its episode's step 0 (a tracker
    /// started or restarted mid-episode): (episode, step). Its broadcasts are then not offline's.
    pub joined_late: Option<(u32, u32)>,
}

impl Tracker {
    pub fn new(overrides: Overrides) -> Self {
        Tracker { overrides, sim: None, fix: None, joined_late: None }
    }

    /// The sim's settings arrived (or changed): later states use them.
    /// The sim's fix settings: new ones restart the fix and give the fix now flown; the same again
    /// (the sim re-publishes its settings at every episode start) change nothing (`None`).
    pub fn on_settings(&mut self, sim: FixSettings) -> Option<FixSettings> {
        if self.sim.as_ref() == Some(&sim) {
            return None;
        }
        self.sim = Some(sim);
        self.fix = None;
        self.effective()
    }

    /// New overrides (a parameter set): the fix restarts with them, once the sim's settings are
    /// known (the fix then flown).
    pub fn on_overrides(&mut self, overrides: Overrides) -> Option<FixSettings> {
        self.overrides = overrides;
        self.fix = None;
        self.effective()
    }

    /// The fix flown: the sim's settings with the overrides.
    pub fn effective(&self) -> Option<FixSettings> {
        self.sim.as_ref().map(|s| self.overrides.apply(s))
    }

    pub fn on_state(&mut self, state: &TargetState) -> Option<PointStamped> {
        let settings = self.effective()?;
        let id = (state.episode, state.seed);
        if self.fix.as_ref().is_none_or(|(current, _)| *current != id) {
            if state.step > 0 && !settings.is_exact() {
                self.joined_late = Some((state.episode, state.step));
            }
            self.fix = Some((id, Fix::new(&settings, state.seed)));
        }
        let Some((_, fix)) = &mut self.fix else { return None };
        let p = state.position;
        let b = fix.observe(state.step, DVec3::new(p.x, p.y, p.z));
        Some(PointStamped { header: state.header.clone(), point: Point { x: b.x, y: b.y, z: b.z } })
    }
}

fn describe(f: &FixSettings) -> String {
    format!("period {} steps, latency {} steps, noise {} GU, dropout {}", f.period_steps, f.latency_steps, f.noise_std_gu, f.dropout_probability)
}

pub async fn run(mut node: RosNode, executor: Arc<smol::Executor<'static>>) -> Result<()> {
    node.spawn_background(&executor)?;
    let publisher = node.publisher::<PointStamped>("/target/position", qos_state())?;
    let states = node.subscribe::<TargetState>("/sim/target_state", qos_state())?;
    let settings = node.subscribe::<RosString>("/sim/settings", qos_latched(1))?;
    let mut tracker = Tracker::new(Overrides::of(&node.parameters()?));
    let o = &tracker.overrides;
    let show = |v: Option<String>| v.unwrap_or_else(|| "the sim's".into());
    node.logger.info(&format!(
        "broadcasting /target/position with the sim's fix; overrides: period {} steps, latency {} steps, noise {} GU, dropout {}",
        show(o.period_steps.map(|v| v.to_string())),
        show(o.latency_steps.map(|v| v.to_string())),
        show(o.noise_std_gu.map(|v| v.to_string())),
        show(o.dropout_probability.map(|v| v.to_string())),
    ));
    let mut states = Box::pin(states.stream()).fuse();
    let mut settings = Box::pin(settings.stream()).fuse();
    let mut warned_waiting = false;
    loop {
        if node.take_parameter_change() {
            if let Some(f) = tracker.on_overrides(Overrides::of(&node.parameters()?)) {
                node.logger.info(&format!("parameters changed; the fix restarts with {}", describe(&f)));
            }
        }
        futures::select! {
            m = settings.next() => match m {
                Some(Ok(json)) => match fix_of_settings(&json.data) {
                    Ok(sim) => {
                        if let Some(f) = tracker.on_settings(sim) {
                            let note = if tracker.overrides.any() { " (parameters override the sim's: offline runs of its settings fly another fix)" } else { "" };
                            node.logger.info(&format!("the sim's settings: fix {}{note}", describe(&f)));
                        }
                    }
                    Err(e) => node.logger.warn(&format!("{e}; kept the previous fix")),
                },
                Some(Err(e)) => node.logger.malformed("/sim/settings", e),
                None => break,
            },
            m = states.next() => match m {
                Some(Ok(state)) => {
                    let p = state.position;
                    if ![p.x, p.y, p.z].iter().all(|v| v.is_finite()) {
                        node.logger.warn("/sim/target_state: non-finite position dropped");
                        continue;
                    }
                    let out = tracker.on_state(&state);
                    if let Some((episode, step)) = tracker.joined_late.take() {
                        node.logger.warn(&format!(
                            "joined episode {episode} at step {step} with a late, noisy or lossy fix: its fix starts here, so this episode's broadcasts are not the offline ones"
                        ));
                    }
                    match out {
                        Some(out) => {
                            if let Err(e) = publisher.publish(out) {
                                node.logger.warn(&format!("publishing /target/position failed: {e}"));
                            }
                        }
                        None if !warned_waiting => {
                            node.logger.warn("a target state before the sim's /sim/settings: not broadcasting until they arrive");
                            warned_waiting = true;
                        }
                        None => {}
                    }
                }
                Some(Err(e)) => node.logger.malformed("/sim/target_state", e),
                None => break,
            },
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavteam_msgs::builtin_interfaces::Time;
    use mavteam_msgs::std_msgs::Header;

    fn state(episode: u32, step: u32, x: f64) -> TargetState {
        TargetState {
            header: Header { stamp: Time::from_nanos(step as i64 * 20_000_000), frame_id: "map".into() },
            episode,
            seed: 7 + episode as u64,
            step,
            position: Point { x, y: 1.0, z: 15.0 },
            ..Default::default()
        }
    }

    #[test]
    fn nothing_goes_out_before_the_sims_settings_then_the_exact_fix_relays_the_truth() {
        let mut t = Tracker::new(Overrides::default());
        assert_eq!(t.on_state(&state(0, 0, 1.0)), None);
        t.on_settings(fix_of_settings("{\"team_size\": 4}").unwrap());
        for k in 0..10 {
            let out = t.on_state(&state(0, k, k as f64 * 1.5)).unwrap();
            assert_eq!((out.point.x, out.header.stamp), (k as f64 * 1.5, state(0, k, 0.0).header.stamp));
        }
    }

    #[test]
    fn the_broadcast_is_cores_fix_of_the_episode() {
        let sim = fix_of_settings(r#"{"fix": {"period_steps": 2, "latency_steps": 3, "noise_std_gu": 4.0, "dropout_probability": 0.25}}"#).unwrap();
        let mut t = Tracker::new(Overrides::default());
        t.on_settings(sim.clone());
        for episode in 0..2 {
            assert_eq!(t.joined_late, None);
            let mut offline = Fix::new(&sim, 7 + episode as u64);
            for k in 0..50 {
                if k == 20 {
                    // The sim's settings again (it re-publishes them): the fix goes on.
                    assert_eq!(t.on_settings(sim.clone()), None);
                }
                let want = offline.observe(k, DVec3::new(k as f64, 1.0, 15.0));
                let got = t.on_state(&state(episode, k, k as f64)).unwrap().point;
                assert_eq!((got.x, got.y, got.z), (want.x, want.y, want.z), "episode {episode} step {k}");
            }
        }
        // New overrides mid-episode restart the fix with them (the sim's settings again did not).
        let noisy = Overrides { noise_std_gu: Some(9.0), ..Default::default() };
        assert_eq!(t.on_overrides(noisy.clone()), Some(noisy.apply(&sim)));
        let mut restarted = Fix::new(&noisy.apply(&sim), 8);
        let want = restarted.observe(30, DVec3::new(30.0, 1.0, 15.0));
        let got = t.on_state(&state(1, 30, 30.0)).unwrap().point;
        assert_eq!((got.x, got.y, got.z), (want.x, want.y, want.z));
        assert_eq!(t.joined_late, Some((1, 30)));
        // A tracker (re)started mid-episode says that its fix is not offline's.
        let mut late = Tracker::new(Overrides::default());
        late.on_settings(sim);
        late.on_state(&state(5, 17, 1.0)).unwrap();
        assert_eq!(late.joined_late, Some((5, 17)));
    }

    #[test]
    fn overrides_replace_single_fields_and_bad_settings_are_refused() {
        let o = Overrides { noise_std_gu: Some(9.0), ..Default::default() };
        let f = o.apply(&FixSettings { latency_steps: 5, ..Default::default() });
        assert_eq!((f.noise_std_gu, f.latency_steps, f.period_steps), (9.0, 5, 1));
        assert!(fix_of_settings(r#"{"fix": {"period_steps": 0}}"#).unwrap_err().contains("fix.period_steps"));
        assert!(fix_of_settings(r#"{"fix": {"loud": 1}}"#).unwrap_err().contains("loud"));
        assert!(fix_of_settings("[").unwrap_err().contains("not JSON"));
    }

    #[test]
    fn out_of_range_values_are_refused_and_the_defaults_follow_the_sim() {
        use crate::ros::{ParamValue, Parameters};
        let d = TrackerParameters::declarations();
        let p = |name: &str| d.iter().find(|p| p.name == name).unwrap();
        assert!(p("dropout_probability").accept(ParamValue::Double(1.5), false).unwrap_err().to_string().contains("dropout_probability"));
        assert!(p("noise_std_gu").accept(ParamValue::Double(-2.0), false).is_err());
        assert!(p("noise_std_gu").accept(ParamValue::Double(-1.0), false).is_ok());
        assert!(p("latency_steps").accept(ParamValue::Integer(-2), false).is_err());
        assert!(p("period_steps").accept(ParamValue::Integer(5), false).is_ok());
        assert!(p("period_steps").accept(ParamValue::Integer(-1), false).is_err());
        let defaults = TrackerParameters { period_steps: 0, latency_steps: -1, noise_std_gu: -1.0, dropout_probability: -1.0 };
        assert_eq!(Overrides::of(&defaults), Overrides::default());
        let set = TrackerParameters { period_steps: 4, latency_steps: 0, noise_std_gu: 2.0, dropout_probability: 0.0 };
        assert_eq!(Overrides::of(&set), Overrides { period_steps: Some(4), latency_steps: Some(0), noise_std_gu: Some(2.0), dropout_probability: Some(0.0) });
    }
}
