//! What a signalling controller knows of its teammates, as a pure state machine: their recent
//! signals (`/mav_j/signal`) and which of them flew at each recent step (`/mav_j/status`). A step `s`
//! of ours (our MavStatus) can be answered once, for every teammate, its signal of step `s - 1` has
//! arrived or its status says it was not flying then (it sent none): then [`Teammates::said`] is
//! exactly what the offline world heard at that step ([`mavteam_core::episode::World::said`]).

use std::collections::VecDeque;

use mavteam_core::signal::Announcement;
use mavteam_msgs::builtin_interfaces::Time;
use mavteam_msgs::mav_team_msgs::{MavStatus, Signal};

/// Steps of signals and statuses kept per teammate: a teammate may run a few steps ahead of us only
/// in real time (in lockstep it cannot pass a step we have not answered).
pub const KEPT_STEPS: usize = crate::convert::topics::SIGNAL_DEPTH as usize;

/// (seed, episode, step): a step of one run's episode.
pub type StepKey = (u64, u32, u32);

#[derive(Debug, Default, Clone)]
struct Mate {
    /// Recent signals, oldest first, with their stamps.
    signals: VecDeque<(StepKey, Time, Announcement)>,
    /// Recent statuses: step and whether it was flying then, oldest first, with their stamps.
    flying: VecDeque<(StepKey, Time, bool)>,
}

#[derive(Debug, Clone)]
pub struct Teammates {
    me: usize,
    mates: Vec<Mate>,
}

impl Teammates {
    /// MAV `me` of a team of `team_size`.
    pub fn new(me: usize, team_size: usize) -> Self {
        Teammates { me, mates: vec![Mate::default(); team_size] }
    }

    pub fn team_size(&self) -> usize {
        self.mates.len()
    }

    /// A teammate's signal, already checked ([`crate::convert::announcement_of`]).
    pub fn on_signal(&mut self, s: &Signal, a: Announcement) {
        let Some(mate) = self.mates.get_mut(a.mav).filter(|_| a.mav != self.me) else { return };
        let key = (s.seed, s.episode, s.step);
        mate.signals.retain(|(k, _, _)| *k != key);
        mate.signals.push_back((key, s.header.stamp, a));
        if mate.signals.len() > KEPT_STEPS {
            mate.signals.pop_front();
        }
    }

    /// A teammate's status.
    pub fn on_status(&mut self, s: &MavStatus) {
        let Some(mate) = self.mates.get_mut(s.mav_id as usize).filter(|_| s.mav_id as usize != self.me) else { return };
        let key = (s.seed, s.episode, s.step);
        mate.flying.retain(|(k, _, _)| *k != key);
        mate.flying.push_back((key, s.header.stamp, s.state == MavStatus::STATE_FLYING));
        if mate.flying.len() > KEPT_STEPS {
            mate.flying.pop_front();
        }
    }

    /// The step whose signals a step of ours (its status) hears: the one before it, if any.
    fn heard_step(mine: &MavStatus) -> Option<StepKey> {
        mine.step.checked_sub(1).map(|s| (mine.seed, mine.episode, s))
    }

    /// The teammates whose signal for our step (`mine`) is still unknown: not arrived, and not known
    /// to have flown no step then.
    pub fn missing(&self, mine: &MavStatus) -> Vec<usize> {
        let Some(key) = Self::heard_step(mine) else { return Vec::new() };
        let known = |m: &Mate| m.signals.iter().any(|(k, _, _)| *k == key) || m.flying.iter().any(|(k, _, flying)| *k == key && !flying);
        (0..self.mates.len()).filter(|&j| j != self.me && !known(&self.mates[j])).collect()
    }

    /// What our step (`mine`) hears: the teammates' signals of the step before, in MAV order.
    pub fn said(&self, mine: &MavStatus) -> Vec<Announcement> {
        let Some(key) = Self::heard_step(mine) else { return Vec::new() };
        self.mates.iter().filter_map(|m| m.signals.iter().find(|(k, _, _)| *k == key).map(|(_, _, a)| *a)).collect()
    }

    /// A new run began at `stamp` (sim time went back): what was stamped after it is the old run's.
    pub fn new_run(&mut self, stamp: Time) {
        for m in &mut self.mates {
            m.signals.retain(|(_, t, _)| *t <= stamp);
            m.flying.retain(|(_, t, _)| *t <= stamp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn status(mav: u32, step: u32, state: u8) -> MavStatus {
        MavStatus { mav_id: mav, seed: 5, episode: 1, step, state, header: stamped(step), ..Default::default() }
    }
    fn stamped(step: u32) -> mavteam_msgs::std_msgs::Header {
        mavteam_msgs::std_msgs::Header { stamp: Time { sec: step as i32, nanosec: 0 }, frame_id: "map".into() }
    }
    fn signal(mav: u32, step: u32, v: f64) -> (Signal, Announcement) {
        let s = Signal { header: stamped(step), mav_id: mav, seed: 5, episode: 1, step, values: vec![v], ..Default::default() };
        (s, Announcement { mav: mav as usize, position: DVec3::ZERO, attacking: false, values: [v] })
    }

    #[test]
    fn a_step_waits_for_every_teammate_that_flew_the_step_before() {
        let mut t = Teammates::new(1, 4);
        let mine = status(1, 3, MavStatus::STATE_FLYING);
        assert!(t.missing(&status(1, 0, 0)).is_empty(), "step 0 hears nothing");
        assert_eq!(t.missing(&mine), vec![0, 2, 3]);
        let (s, a) = signal(2, 2, 0.5);
        t.on_signal(&s, a);
        t.on_status(&status(0, 2, MavStatus::STATE_DETONATED));
        assert_eq!(t.missing(&mine), vec![3], "2 sent; 0 ended before step 2 and sends nothing");
        t.on_status(&status(3, 2, MavStatus::STATE_FLYING));
        assert_eq!(t.missing(&mine), vec![3], "3 flew step 2: its signal is due");
        let (s, a) = signal(3, 2, -1.0);
        t.on_signal(&s, a);
        let (old, old_a) = signal(0, 1, 0.25);
        t.on_signal(&old, old_a);
        assert!(t.missing(&mine).is_empty());
        assert_eq!(t.said(&mine).iter().map(|a| (a.mav, a.values[0])).collect::<Vec<_>>(), [(2, 0.5), (3, -1.0)], "step 2's only, in MAV order");
        // Our own echo and strangers are ignored.
        let (own, own_a) = signal(1, 2, 1.0);
        t.on_signal(&own, own_a);
        assert_eq!(t.said(&mine).len(), 2);
    }

    #[test]
    fn a_new_run_forgets_what_came_after_it_and_old_steps_are_dropped() {
        let mut t = Teammates::new(0, 2);
        for step in 0..20 {
            let (s, a) = signal(1, step, 0.0);
            t.on_signal(&s, a);
        }
        assert!(t.missing(&status(0, 19, 0)).is_empty());
        assert_eq!(t.missing(&status(0, 5, 0)), vec![1], "only the last {KEPT_STEPS} steps are kept");
        t.new_run(Time { sec: 15, nanosec: 0 });
        assert_eq!(t.missing(&status(0, 19, 0)), vec![1]);
        assert!(t.missing(&status(0, 16, 0)).is_empty());
    }
}
