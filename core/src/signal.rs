//! Signals between teammates (beyond the paper: section VI.C, "from explicit, pre-defined
//! communication protocols, to self-organizing signaling systems"). One rule for every path: the
//! scalar step, the batched path and the DDS controller call [`heard`].
//!
//! Every MAV flying at the start of step `s` sends an [`Announcement`] of that step: where it is, whether it is
//! attacking (within `attack_radius_gu` of the fix it flies at), and its self-organised signal
//! outputs (an architecture with no such output sends 0). Teammates hear it at step `s + 1`, when
//! they compute their inputs: only the ones within `range_gu` of where it was sent from, and each
//! link (sender, receiver, step) is lost with `loss_probability`, drawn from the episode seed, so
//! offline and DDS lose the same ones. A MAV that ended in step `s` was still heard then (its message
//! was on its way). What the network reads of what it heard:
//!
//! - explicit ([`EXPLICIT_SIGNAL_INPUTS`]): of the nearest heard teammate (the lower index on ties), the
//!   bearing from the receiver's nose (psi of Table II, signed: + to the left, in tenths of 180
//!   degrees, toward 0), its distance level (Table I's levels), and 1 if it was attacking; all 0 when
//!   nobody was heard;
//! - self-organised ([`SELF_ORGANISED_SIGNAL_INPUTS`] per output): the mean of the heard teammates' values,
//!   0 when nobody was heard.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::flight::{body_axes, horizontal_angle_deg};
use crate::rng::{derive_seed, ModelRng};
use crate::sensors::discretise_distance;
use crate::ModelError;

/// Inputs the explicit protocol gives: bearing, distance level, attacking.
pub const EXPLICIT_SIGNAL_INPUTS: usize = 3;
/// Self-organised signal outputs of a signalling architecture (and the inputs hearing them).
pub const SELF_ORGANISED_OUTPUTS: usize = 1;
pub const SELF_ORGANISED_SIGNAL_INPUTS: usize = SELF_ORGANISED_OUTPUTS;

/// Signal settings (part of the scenario settings, `signals`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SignalSettings {
    /// Farthest distance between a sender (where it sent from) and a receiver (where it hears), GU.
    /// Default 400 (a little under a third of the arena's diagonal).
    pub range_gu: f64,
    /// Chance that one teammate does not hear one message, 0..=1. Default 0.
    pub loss_probability: f64,
    /// A MAV announces "attacking" when it is within this distance of the fix it flies at, GU.
    /// Default 100.
    pub attack_radius_gu: f64,
}

impl Default for SignalSettings {
    fn default() -> Self {
        SignalSettings { range_gu: 400.0, loss_probability: 0.0, attack_radius_gu: 100.0 }
    }
}

impl SignalSettings {
    pub fn is_default(&self) -> bool {
        *self == SignalSettings::default()
    }

    pub fn validate(&self) -> Result<(), ModelError> {
        for (field, v) in [("signals.range_gu", self.range_gu), ("signals.attack_radius_gu", self.attack_radius_gu)] {
            if !(v.is_finite() && (0.0..=crate::scenario::MAX_LENGTH_GU).contains(&v)) {
                return Err(ModelError::setting(field, format!("expected 0..=1e9 GU, got {v}")));
            }
        }
        if !(0.0..=1.0).contains(&self.loss_probability) {
            return Err(ModelError::setting("signals.loss_probability", format!("expected 0..=1, got {}", self.loss_probability)));
        }
        Ok(())
    }

    /// Is a MAV `distance_gu` from its fix attacking?
    pub fn attacking(&self, distance_gu: f64) -> bool {
        distance_gu <= self.attack_radius_gu
    }

    /// Is the message MAV `from` sent at step `sent_step` of the episode `seed` lost for `to`?
    pub fn lost(&self, seed: u64, sent_step: u32, from: usize, to: usize) -> bool {
        self.loss_probability > 0.0
            && ModelRng::from_seed(derive_seed(seed, "signal", &[sent_step as u64, from as u64, to as u64])).chance(self.loss_probability)
    }
}

/// What a MAV sends at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Announcement {
    pub mav: usize,
    /// Where it was at the start of the step, world ENU, GU.
    pub position: DVec3,
    pub attacking: bool,
    /// Its self-organised signal outputs, in [-1, 1].
    pub values: [f64; SELF_ORGANISED_OUTPUTS],
}

/// What one MAV heard at a step: the inputs of either kind of signal.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Heard {
    pub explicit: [f64; EXPLICIT_SIGNAL_INPUTS],
    pub mean: [f64; SELF_ORGANISED_SIGNAL_INPUTS],
    /// Teammates heard.
    pub count: usize,
}

/// What MAV `me` at `position`/`attitude` hears at step `step` of the episode `seed` of `said`, its
/// teammates' announcements of the step before (in any order; its own, if there, is skipped).
/// Nothing at step 0: nobody has spoken yet.
pub fn heard(me: usize, position: DVec3, attitude: DQuat, said: &[Announcement], seed: u64, step: u32, s: &SignalSettings) -> Heard {
    let Some(sent_step) = step.checked_sub(1) else { return Heard::default() };
    let mut order: Vec<&Announcement> = said.iter().filter(|a| a.mav != me).collect();
    order.sort_by_key(|a| a.mav);
    let mut out = Heard::default();
    let mut sum = [0.0; SELF_ORGANISED_SIGNAL_INPUTS];
    let mut nearest: Option<(f64, &Announcement)> = None;
    for a in order {
        let d = position.distance(a.position);
        if d > s.range_gu || s.lost(seed, sent_step, a.mav, me) {
            continue;
        }
        out.count += 1;
        for (total, v) in sum.iter_mut().zip(a.values) {
            *total += v;
        }
        if nearest.is_none_or(|(best, _)| d < best) {
            nearest = Some((d, a));
        }
    }
    if let Some((d, a)) = nearest {
        let (forward, _, _) = body_axes(attitude);
        let psi = horizontal_angle_deg(forward, position, a.position);
        // Signed: + counter-clockwise (to the left), - to the right, in (-180, 180].
        let signed = if psi > 180.0 { psi - 360.0 } else { psi };
        out.explicit = [(signed / 18.0).trunc() / 10.0, discretise_distance(d), if a.attacking { 1.0 } else { 0.0 }];
        out.mean = sum.map(|total| total / out.count as f64);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::level_attitude;

    fn said(mav: usize, x: f64, y: f64, attacking: bool, v: f64) -> Announcement {
        Announcement { mav, position: DVec3::new(x, y, 100.0), attacking, values: [v] }
    }

    #[test]
    fn nearest_teammate_within_range_and_the_mean_of_all_heard() {
        // Heading +X (east) at the origin, 100 GU up.
        let (p, q) = (DVec3::new(0.0, 0.0, 100.0), level_attitude(0.0));
        let s = SignalSettings { range_gu: 300.0, ..Default::default() };
        let all = [said(2, 0.0, 100.0, true, 0.5), said(0, 0.0, 0.0, false, 1.0), said(3, 1000.0, 0.0, false, -1.0), said(1, 200.0, 0.0, false, -0.25)];
        // Me (0) skipped, 3 out of range: heard 1 and 2, mean 0.125; nearest is 2 (100 GU to the left).
        let h = heard(0, p, q, &all, 7, 4, &s);
        assert_eq!(heard(0, p, q, &all, 7, 0, &s), Heard::default(), "step 0 hears nothing");
        assert_eq!(h.count, 2);
        assert_eq!(h.mean, [0.125]);
        assert_eq!(h.explicit, [0.5, discretise_distance(100.0), 1.0]);
        // To the right and behind: bearing -135 degrees is -0.7 (toward 0).
        let h = heard(0, p, q, &[said(4, -100.0, -100.0, false, 0.0)], 7, 4, &s);
        assert_eq!(h.explicit[0], -0.7);
        assert_eq!(heard(0, p, q, &[], 7, 4, &s), Heard::default(), "nobody heard: all 0");
        // Ties go to the lower index, whatever the order.
        let tie = [said(5, 0.0, -50.0, false, 0.0), said(4, 0.0, 50.0, true, 0.0)];
        assert_eq!(heard(0, p, q, &tie, 7, 4, &s).explicit[2], 1.0);
    }

    #[test]
    fn losses_are_seeded_per_link_and_step_at_the_set_rate() {
        let s = SignalSettings { loss_probability: 0.3, ..Default::default() };
        let lost = (0..20_000u32).filter(|&k| s.lost(11, k, 1, 2)).count();
        assert!((5400..6600).contains(&lost), "{lost} of 20000 lost at 0.3");
        assert_eq!(s.lost(11, 5, 1, 2), s.lost(11, 5, 1, 2));
        let differs = |f: &dyn Fn(u64) -> bool| (0..64).any(|k| f(k) != s.lost(11, k as u32, 1, 2));
        assert!(differs(&|k| s.lost(12, k as u32, 1, 2)), "another seed");
        assert!(differs(&|k| s.lost(11, k as u32, 2, 1)), "the other direction");
        assert!(!SignalSettings::default().lost(11, 5, 1, 2));
        assert!(SignalSettings { loss_probability: 1.0, ..s }.lost(11, 5, 1, 2));
    }

    #[test]
    fn settings_out_of_range_are_named() {
        let e = SignalSettings { loss_probability: 1.5, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("signals.loss_probability"), "{e}");
        let e = SignalSettings { range_gu: f64::NAN, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("signals.range_gu"), "{e}");
    }
}
