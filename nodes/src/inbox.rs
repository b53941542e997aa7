//! The controller's inputs between messages, as a pure state machine: the latest target broadcast,
//! the latest reading of each sonar, and the odometry waiting for them. An odometry message is ready
//! to answer when the target broadcast is at least as new as it (unless `wait_for_target` is off)
//! and, for a genome that reads sonars, every sonar reading carries its stamp (and, for a Jordan
//! genome, `needs_status`, the MAV's status too: its episode and step tell where the context units
//! start; for a signalling genome, `teammates` too: each teammate's signal of the step before, or
//! word that it did not fly then, [`crate::teammates`]). An odometry that is
//! not ready waits until `timeout` after its first arrival (a re-sent copy of the same step, or a
//! newer step arriving while it waits, keeps that deadline), then is answered with the latest of
//! everything, flagged stale.
//!
//! The odometry of a MAV that has ended (no forward speed: [`crate::convert::flying`]) is not
//! answered: the sim reads no command for it and publishes no sonar ranges for it, so a wait could
//! only time out.
//!
//! Two rules keep a controller useful when its peers fail:
//! - *A silent tracker*: once a step has timed out waiting for the target, later steps do not wait
//!   for it again; they are answered at once with the last fix (flagged stale) until the next
//!   broadcast arrives (any: a tracker catching up is waited for again). A static target is still
//!   hit at full speed.
//! - *A new run*: an odometry older than the newest one seen means the sim restarted (sim time
//!   jumped back, as ROS treats a `/clock` jump). Target and sonar readings stamped after it belong
//!   to the old run and are dropped, so the new run's first steps wait for their own.

use std::time::{Duration, Instant};

use mavteam_core::signal::Announcement;
use mavteam_core::sonar::SONAR_COUNT;
use mavteam_msgs::builtin_interfaces::Time;
use mavteam_msgs::geometry_msgs::PointStamped;
use mavteam_msgs::mav_team_msgs::{MavStatus, Signal};
use mavteam_msgs::nav_msgs::Odometry;
use mavteam_msgs::sensor_msgs::Range;

/// An odometry message with what the network needs to answer it.
#[derive(Debug, Clone, PartialEq)]
pub struct Ready {
    pub odom: Odometry,
    pub target: PointStamped,
    pub sonar: [f32; SONAR_COUNT],
    /// The MAV's status of the same step, when one has arrived (always, unless stale, with
    /// `needs_status`).
    pub status: Option<MavStatus>,
    /// Answered after the timeout with an older target or sonar reading (or none: +inf).
    pub stale: bool,
    /// What this step hears of its teammates (with `teammates`; missing signals are not heard).
    pub said: Vec<Announcement>,
}

/// What the inbox is waiting for, for log lines.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Missing {
    Target,
    Sonar(Vec<usize>),
    Status,
    /// The teammates whose signal of the step before is due.
    Signals(Vec<usize>),
}

/// Something the controller logs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// A step timed out waiting for the target: from now on the last fix is used without waiting.
    TrackerSilent,
    /// A fresh broadcast after a silence.
    TrackerBack,
    /// A new run of the sim (new settings, then a step not newer than the newest, `from`): the old
    /// run's target and sonar readings dropped.
    NewRun { from: Time, to: Time },
    /// An odometry older than the newest, with no `/sim/settings` since: not a new run (a forged or
    /// stray state); dropped.
    NotThisRun { stamp: Time, newest: Time },
}

#[derive(Debug, Default)]
pub struct Inbox {
    target: Option<PointStamped>,
    sonar: [Option<Range>; SONAR_COUNT],
    status: Option<MavStatus>,
    /// Wait for the MAV's status of each step too (a Jordan or signalling genome).
    pub needs_status: bool,
    /// Wait for the teammates' signals too (a signalling genome).
    pub teammates: Option<crate::teammates::Teammates>,
    waiting: Option<(Odometry, Instant)>,
    /// The tracker missed a step's deadline and has not caught up since.
    tracker_silent: bool,
    /// The newest odometry stamp seen (for noticing a restarted sim).
    newest_odom: Option<Time>,
    /// A `/sim/settings` sample of a writer not seen before came after the newest odometry. A sim
    /// publishes its settings before its first step, so only then is an older stamp a new run: a
    /// forged `/sim/team_state` stamped 0 must not make the controllers drop their run's inputs,
    /// even right after the sim re-sent its settings (it does at every episode start).
    run_evidence: bool,
    /// The writer of the last `/sim/settings` sample (its GID).
    settings_writer: Option<[u8; 16]>,
    events: Vec<Event>,
}

impl Inbox {
    /// The latest target broadcast, if any.
    pub fn target(&self) -> Option<&PointStamped> {
        self.target.as_ref()
    }

    /// When the waiting odometry times out.
    pub fn deadline(&self) -> Option<Instant> {
        self.waiting.as_ref().map(|(_, t)| *t)
    }

    /// Stamp of the odometry waiting for its inputs.
    pub fn waiting_stamp(&self) -> Option<Time> {
        self.waiting.as_ref().map(|(o, _)| o.header.stamp)
    }

    /// The events since the last call, oldest first.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// What an odometry with `stamp` still lacks.
    pub fn missing(&self, stamp: Time, wait_for_target: bool, needs_sonar: bool) -> Option<Missing> {
        let target_due = wait_for_target && !self.tracker_silent;
        if self.target.is_none() || target_due && self.target.as_ref().is_some_and(|t| t.header.stamp < stamp) {
            return Some(Missing::Target);
        }
        let late: Vec<usize> = (0..SONAR_COUNT).filter(|&k| self.sonar[k].as_ref().is_none_or(|r| r.header.stamp != stamp)).collect();
        if needs_sonar && !late.is_empty() {
            return Some(Missing::Sonar(late));
        }
        let status = self.status.as_ref().filter(|s| s.header.stamp == stamp);
        if self.needs_status && status.is_none() {
            return Some(Missing::Status);
        }
        if let (Some(t), Some(s)) = (&self.teammates, status) {
            let due = t.missing(s);
            if !due.is_empty() {
                return Some(Missing::Signals(due));
            }
        }
        None
    }

    fn ready(&self, odom: Odometry, stale: bool) -> Option<Ready> {
        let target = self.target.clone()?;
        let stale = stale || self.tracker_silent && target.header.stamp < odom.header.stamp;
        let sonar = std::array::from_fn(|k| self.sonar[k].as_ref().map_or(f32::INFINITY, |r| r.range));
        let status = self.status.clone().filter(|s| s.header.stamp == odom.header.stamp);
        let said = match (&self.teammates, &status) {
            (Some(t), Some(s)) => t.said(s),
            _ => Vec::new(),
        };
        Some(Ready { odom, target, sonar, status, stale, said })
    }

    /// A `/sim/settings` sample of `writer` (its GID) arrived; the controller compares the content
    /// itself. Only a writer not seen before (a sim started or restarted) is evidence of a new run.
    pub fn on_settings(&mut self, writer: [u8; 16]) {
        if self.settings_writer != Some(writer) {
            self.settings_writer = Some(writer);
            self.run_evidence = true;
        }
    }

    /// An odometry message arrived at `now`.
    pub fn on_odom(&mut self, odom: Odometry, now: Instant, timeout: Duration, wait_for_target: bool, needs_sonar: bool) -> Option<Ready> {
        if !crate::convert::flying(&odom) {
            return None;
        }
        let stamp = odom.header.stamp;
        match self.newest_odom {
            Some(newest) if stamp < newest && !self.run_evidence => {
                self.events.push(Event::NotThisRun { stamp, newest });
                return None;
            }
            // Not newer, after new settings: a new run, perhaps stamped as the last run's step was
            // (a sim restarted during step 0). What was stamped this step or later is the old run's;
            // the new run's come again with the sim's re-sends.
            Some(newest) if stamp <= newest && self.run_evidence => {
                self.events.push(Event::NewRun { from: newest, to: stamp });
                self.target = self.target.take().filter(|t| t.header.stamp < stamp);
                self.sonar.iter_mut().for_each(|r| *r = r.take().filter(|r| r.header.stamp < stamp));
                self.status = self.status.take().filter(|s| s.header.stamp < stamp);
                if let Some(t) = &mut self.teammates {
                    t.new_run(stamp);
                }
                self.waiting = None;
                self.tracker_silent = false;
                self.newest_odom = Some(stamp);
                self.run_evidence = false;
            }
            Some(newest) if stamp <= newest => {}
            _ => {
                self.newest_odom = Some(stamp);
                self.run_evidence = false;
            }
        }
        if self.missing(odom.header.stamp, wait_for_target, needs_sonar).is_none() {
            self.waiting = None;
            return self.ready(odom, false);
        }
        // The wait began with the first unanswered odometry: a re-sent copy, or a newer step that
        // came first (the sim gave up on this one sooner than we do), keeps its deadline.
        let deadline = match &self.waiting {
            Some((_, deadline)) => *deadline,
            None => now + timeout,
        };
        self.waiting = Some((odom, deadline));
        None
    }

    /// Re-check the waiting odometry after a target or sonar message.
    fn recheck(&mut self, wait_for_target: bool, needs_sonar: bool) -> Option<Ready> {
        let stamp = self.waiting.as_ref()?.0.header.stamp;
        if self.missing(stamp, wait_for_target, needs_sonar).is_some() {
            return None;
        }
        let (odom, _) = self.waiting.take()?;
        self.ready(odom, false)
    }

    /// A (finite) target broadcast arrived.
    pub fn on_target(&mut self, target: PointStamped, wait_for_target: bool, needs_sonar: bool) -> Option<Ready> {
        // Any broadcast, even a late one, means the tracker is there: wait for it again (a tracker
        // catching up after a pause must not leave us flying an old episode's fix).
        if self.tracker_silent {
            self.tracker_silent = false;
            self.events.push(Event::TrackerBack);
        }
        self.target = Some(target);
        self.recheck(wait_for_target, needs_sonar)
    }

    /// Sonar `k` (0..9) reported.
    pub fn on_sonar(&mut self, k: usize, range: Range, wait_for_target: bool, needs_sonar: bool) -> Option<Ready> {
        if k >= SONAR_COUNT {
            return None;
        }
        self.sonar[k] = Some(range);
        self.recheck(wait_for_target, needs_sonar)
    }

    /// The MAV's status arrived.
    pub fn on_status(&mut self, status: MavStatus, wait_for_target: bool, needs_sonar: bool) -> Option<Ready> {
        self.status = Some(status);
        self.recheck(wait_for_target, needs_sonar)
    }

    /// A teammate's signal arrived (checked: [`crate::convert::announcement_of`]).
    pub fn on_signal(&mut self, signal: &Signal, said: Announcement, wait_for_target: bool, needs_sonar: bool) -> Option<Ready> {
        self.teammates.as_mut()?.on_signal(signal, said);
        self.recheck(wait_for_target, needs_sonar)
    }

    /// A teammate's status arrived.
    pub fn on_teammate_status(&mut self, status: &MavStatus, wait_for_target: bool, needs_sonar: bool) -> Option<Ready> {
        self.teammates.as_mut()?.on_status(status);
        self.recheck(wait_for_target, needs_sonar)
    }

    /// The clock passed `now`: a timed-out odometry is answered with the latest inputs (none
    /// without any target broadcast yet: it is dropped).
    pub fn on_deadline(&mut self, now: Instant) -> Option<Ready> {
        match &self.waiting {
            Some((_, deadline)) if *deadline <= now => {
                let (odom, _) = self.waiting.take()?;
                let target_late = self.target.as_ref().is_some_and(|t| t.header.stamp < odom.header.stamp);
                if target_late && !self.tracker_silent {
                    self.tracker_silent = true;
                    self.events.push(Event::TrackerSilent);
                }
                self.ready(odom, true)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The GIDs of a sim's settings writer, and of the same sim restarted.
    const SIM: [u8; 16] = [1; 16];
    const RESTARTED: [u8; 16] = [2; 16];
    use mavteam_msgs::std_msgs::Header;

    fn t(sec: i32) -> Time {
        Time { sec, nanosec: 0 }
    }
    /// The odometry of a flying MAV at `sec`.
    fn odom(sec: i32) -> Odometry {
        let mut o = Odometry { header: Header { stamp: t(sec), frame_id: "map".into() }, ..Default::default() };
        o.twist.twist.linear.x = 150.0;
        o
    }
    fn target(sec: i32) -> PointStamped {
        PointStamped { header: Header { stamp: t(sec), frame_id: "map".into() }, ..Default::default() }
    }
    fn range(sec: i32, r: f32) -> Range {
        Range { header: Header { stamp: t(sec), frame_id: String::new() }, range: r, ..Default::default() }
    }
    const TIMEOUT: Duration = Duration::from_millis(500);

    /// An ended MAV's odometry (the sim's final state of an episode) is neither answered nor waited
    /// for, and leaves a flying step's wait as it was.
    #[test]
    fn an_ended_mav_is_not_answered() {
        let mut inbox = Inbox::default();
        let now = Instant::now();
        inbox.on_target(target(1), true, true);
        assert!(inbox.on_odom(odom(1), now, TIMEOUT, true, true).is_none(), "waits for its sonars");
        let mut ended = odom(2);
        ended.twist.twist.linear.x = 0.0;
        assert!(inbox.on_odom(ended.clone(), now, TIMEOUT, true, true).is_none());
        assert_eq!(inbox.waiting_stamp(), Some(t(1)), "the flying step still waits, with its deadline");
        inbox.on_deadline(now + TIMEOUT).expect("step 1 answered stale at its deadline");
        assert!(inbox.on_odom(ended, now, TIMEOUT, true, true).is_none());
        assert_eq!(inbox.deadline(), None, "nothing waits for an ended MAV");
        let mut plain = Inbox::default();
        plain.on_target(target(5), true, false);
        let mut ended = odom(5);
        ended.twist.twist.linear.x = 0.0;
        assert!(plain.on_odom(ended, now, TIMEOUT, true, false).is_none(), "not answered even with every input there");
        assert!(plain.on_odom(odom(5), now, TIMEOUT, true, false).is_some());
    }

    #[test]
    fn a_jordan_genome_waits_for_the_status_of_its_step() {
        let status = |sec: i32, step: u32| MavStatus { header: Header { stamp: t(sec), frame_id: "map".into() }, step, ..Default::default() };
        let mut inbox = Inbox { needs_status: true, ..Default::default() };
        let now = Instant::now();
        inbox.on_target(target(1), true, false);
        inbox.on_status(status(0, 0), true, false);
        assert!(inbox.on_odom(odom(1), now, TIMEOUT, true, false).is_none(), "the status of step 1 is missing");
        assert_eq!(inbox.missing(t(1), true, false), Some(Missing::Status));
        let r = inbox.on_status(status(1, 7), true, false).unwrap();
        assert_eq!(r.status.map(|s| s.step), Some(7));
        // Timed out without it: answered stale, with no status.
        inbox.on_target(target(2), true, false);
        assert!(inbox.on_odom(odom(2), now, TIMEOUT, true, false).is_none());
        let late = inbox.on_deadline(now + TIMEOUT).unwrap();
        assert!(late.stale && late.status.is_none());
    }

    #[test]
    fn answers_at_once_when_the_target_is_fresh() {
        let mut inbox = Inbox::default();
        let now = Instant::now();
        assert!(inbox.on_target(target(1), true, false).is_none());
        let r = inbox.on_odom(odom(1), now, TIMEOUT, true, false).unwrap();
        assert!(!r.stale && r.sonar == [f32::INFINITY; SONAR_COUNT]);
    }

    #[test]
    fn waits_for_a_late_target_then_answers() {
        let mut inbox = Inbox::default();
        let now = Instant::now();
        inbox.on_target(target(1), true, false);
        assert!(inbox.on_odom(odom(2), now, TIMEOUT, true, false).is_none());
        assert_eq!(inbox.deadline(), Some(now + TIMEOUT));
        let r = inbox.on_target(target(2), true, false).unwrap();
        assert_eq!((r.odom.header.stamp, r.target.header.stamp, r.stale), (t(2), t(2), false));
        assert!(inbox.deadline().is_none());
    }

    /// A silent tracker: re-sent odometry of the same step does not restart the wait, and the step
    /// is answered with the last fix, flagged stale.
    #[test]
    fn resent_odometry_keeps_the_deadline_and_the_last_fix_is_used() {
        let mut inbox = Inbox::default();
        let start = Instant::now();
        inbox.on_target(target(1), true, false);
        assert!(inbox.on_odom(odom(2), start, TIMEOUT, true, false).is_none());
        for k in 1..20 {
            let now = start + Duration::from_millis(50 * k);
            assert!(inbox.on_odom(odom(2), now, TIMEOUT, true, false).is_none());
            assert_eq!(inbox.deadline(), Some(start + TIMEOUT), "re-send {k}");
            if now >= start + TIMEOUT {
                let r = inbox.on_deadline(now).unwrap();
                assert!(r.stale && r.target.header.stamp == t(1));
                return;
            }
        }
        panic!("the deadline never passed");
    }

    /// After one timed-out step the tracker counts as silent: later steps are answered at once with
    /// the last fix, stale, until a broadcast as new as the odometry arrives.
    #[test]
    fn a_silent_tracker_costs_one_timeout_then_the_last_fix_is_flown() {
        let mut inbox = Inbox::default();
        let start = Instant::now();
        inbox.on_target(target(1), true, false);
        assert!(inbox.on_odom(odom(2), start, TIMEOUT, true, false).is_none());
        assert!(inbox.on_deadline(start + TIMEOUT).unwrap().stale);
        assert_eq!(inbox.take_events(), vec![Event::TrackerSilent]);
        let r = inbox.on_odom(odom(3), start + TIMEOUT, TIMEOUT, true, false).expect("no second wait");
        assert!(r.stale && r.target.header.stamp == t(1));
        assert!(inbox.take_events().is_empty(), "one log line per silence");
        // Any broadcast, even a late one (a tracker catching up), ends the silence: steps wait again.
        inbox.on_target(target(2), true, false);
        assert_eq!(inbox.take_events(), vec![Event::TrackerBack]);
        assert!(inbox.on_odom(odom(4), start + TIMEOUT, TIMEOUT, true, false).is_none(), "waits again");
        let r = inbox.on_target(target(4), true, false).unwrap();
        assert!(!r.stale && r.odom.header.stamp == t(4));
    }

    /// A restarted sim: its odometry is older than the last run's; that run's target is dropped, and
    /// the new run's first step waits for its own broadcast.
    #[test]
    fn sim_time_going_back_drops_the_old_runs_inputs() {
        let mut inbox = Inbox::default();
        let now = Instant::now();
        inbox.on_target(target(50), true, true);
        for k in 0..SONAR_COUNT {
            inbox.on_sonar(k, range(50, 3.0), true, true);
        }
        assert!(inbox.on_odom(odom(50), now, TIMEOUT, true, true).is_some());
        inbox.on_settings(SIM);
        assert!(inbox.on_odom(odom(0), now, TIMEOUT, true, true).is_none(), "the old run's target must not answer step 0");
        assert_eq!(inbox.take_events(), vec![Event::NewRun { from: t(50), to: t(0) }]);
        assert!(inbox.target().is_none());
        assert!(inbox.on_target(target(0), true, true).is_none(), "still waits for step 0's sonars");
        assert_eq!(inbox.missing(t(0), true, true), Some(Missing::Sonar((0..SONAR_COUNT).collect())));
    }

    /// An older stamp with no `/sim/settings` of a new writer before it (a forged
    /// `/sim/team_state` stamped 0) is not a new run: dropped, the run's inputs kept; nor is it
    /// right after the sim re-sent its settings (it does at every episode start: found in CI, a
    /// forged state then restarted the controllers' run). A new writer's settings (a restarted
    /// sim) make the next one a new run.
    #[test]
    fn an_older_stamp_without_new_settings_is_not_a_new_run() {
        let mut inbox = Inbox::default();
        let now = Instant::now();
        inbox.on_settings(SIM);
        inbox.on_target(target(50), true, false);
        assert!(inbox.on_odom(odom(50), now, TIMEOUT, true, false).is_some());
        for resent in [false, true] {
            if resent {
                inbox.on_settings(SIM);
            }
            assert!(inbox.on_odom(odom(0), now, TIMEOUT, true, false).is_none(), "resent settings: {resent}");
            assert_eq!(inbox.take_events(), vec![Event::NotThisRun { stamp: t(0), newest: t(50) }]);
            assert!(inbox.target().is_some(), "the run's fix is kept");
            assert!(inbox.on_odom(odom(50), now, TIMEOUT, true, false).is_some(), "and still answers its step");
        }
        inbox.on_settings(RESTARTED);
        inbox.on_odom(odom(0), now, TIMEOUT, true, false);
        assert_eq!(inbox.take_events(), vec![Event::NewRun { from: t(50), to: t(0) }]);
    }

    /// A sim restarted during step 0 stamps its step 0 as the last run's: after its settings, that
    /// run's fix of step 0 must not answer the new step 0.
    #[test]
    fn a_new_run_stamped_as_the_last_runs_step_drops_that_runs_fix() {
        let mut inbox = Inbox::default();
        let now = Instant::now();
        inbox.on_settings(SIM);
        inbox.on_target(target(0), true, false);
        assert!(inbox.on_odom(odom(0), now, TIMEOUT, true, false).is_some());
        assert!(inbox.on_odom(odom(0), now, TIMEOUT, true, false).is_some(), "a re-sent step is answered again");
        inbox.on_settings(RESTARTED);
        assert!(inbox.on_odom(odom(0), now, TIMEOUT, true, false).is_none(), "the new run's step 0 waits for its own fix");
        assert_eq!(inbox.take_events(), vec![Event::NewRun { from: t(0), to: t(0) }]);
        assert!(inbox.on_target(target(0), true, false).is_some());
    }

    /// A sim whose lockstep timeout is shorter than ours moves on to the next step while we wait:
    /// the newer odometry replaces the old one but not the deadline, so the wait still ends.
    #[test]
    fn newer_steps_while_waiting_keep_the_deadline() {
        let mut inbox = Inbox::default();
        let start = Instant::now();
        inbox.on_target(target(1), true, false);
        assert!(inbox.on_odom(odom(2), start, TIMEOUT, true, false).is_none());
        assert!(inbox.on_odom(odom(3), start + Duration::from_millis(300), TIMEOUT, true, false).is_none());
        assert_eq!(inbox.deadline(), Some(start + TIMEOUT));
        let r = inbox.on_deadline(start + TIMEOUT).unwrap();
        assert!(r.stale && r.odom.header.stamp == t(3), "the newest step is answered");
    }

    #[test]
    fn without_wait_for_target_the_latest_is_used() {
        let mut inbox = Inbox::default();
        inbox.on_target(target(1), false, false);
        assert!(inbox.on_odom(odom(5), Instant::now(), TIMEOUT, false, false).is_some());
    }

    #[test]
    fn a_sonar_genome_waits_for_all_nine_ranges_of_the_step() {
        let mut inbox = Inbox::default();
        let now = Instant::now();
        inbox.on_target(target(3), true, true);
        for k in 0..8 {
            assert!(inbox.on_sonar(k, range(3, k as f32), true, true).is_none());
        }
        assert!(inbox.on_odom(odom(3), now, TIMEOUT, true, true).is_none());
        assert_eq!(inbox.missing(t(3), true, true), Some(Missing::Sonar(vec![8])));
        assert!(inbox.on_sonar(8, range(2, 1.0), true, true).is_none(), "an older reading does not count");
        let r = inbox.on_sonar(8, range(3, 8.0), true, true).unwrap();
        assert_eq!(r.sonar, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        assert!(inbox.on_sonar(9, range(3, 1.0), true, true).is_none(), "no sonar 9");
    }

    #[test]
    fn no_target_ever_means_no_answer() {
        let mut inbox = Inbox::default();
        let now = Instant::now();
        assert!(inbox.on_odom(odom(1), now, TIMEOUT, true, false).is_none());
        assert!(inbox.on_deadline(now + TIMEOUT).is_none());
    }
}
