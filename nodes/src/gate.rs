//! The sim's lockstep gate as a pure state machine: for each step, which MAVs the sim waits for,
//! when it re-sends their state, when it gives up, and which commands the step then uses. The sim
//! node only moves messages and the clock in and out (docs/topics.md, "Robustness", states these
//! rules; each has a unit test below).
//!
//! - A flying MAV is waited for until its command for the current step arrives, `timeout` after the
//!   step was published. Until then its state is re-sent every `resend`, and once a step has waited
//!   [`SETTINGS_RESEND`], the sim's settings every [`SETTINGS_RESEND`] too: a tracker that missed
//!   them broadcasts no target, and its team cannot answer (seen in CI: a late-matched
//!   transient-local reader that never got the start-up sample). The first step a MAV is
//!   waited for at all (since the sim started) waits up to `first_timeout` instead, if longer: its
//!   controller may still be matching its inputs (a container of 64 starts in seconds).
//! - A MAV without a command at the deadline flies the default command (straight, no detonation)
//!   for that step: a *substituted* command, counted per episode (an episode with any is not the
//!   model's, and says so).
//! - After `dropout_steps` such steps in a row, or at once when the writer DDS had seen on its
//!   command topic is gone, the gate stops waiting for the MAV (*dropped*). This is remembered across episodes, so
//!   a dead controller costs its timeouts once, not in every episode.
//! - A dropped MAV is waited for again after any sign of life: a command of any stamp, or a writer
//!   on its command topic appearing again. While every flying MAV is dropped, each step still
//!   listens for `resend` (and re-sends the settings as a waiting step does): a team that was
//!   stopped all at once then finds the sim pacing, not racing, and its first answer brings it back.
//! - Commands: only the current step's stamp counts (older ones answer re-sends; newer ones are
//!   from another run and are noted); non-finite values and values outside [-1, 1] are refused
//!   (the MAV is still waited for, and flies the default command if nothing valid comes), each with
//!   a note for the log. A command computed on stale inputs (`inputs_stale`) is flown and counted
//!   ([`Gate::stale`]): like a substituted one, it makes the episode not the model's.

use std::time::{Duration, Instant};

use mavteam_core::Command;
use mavteam_msgs::builtin_interfaces::Time;
use mavteam_msgs::mav_team_msgs::MavCommand;

/// How long a step waits before the sim's settings are re-sent with its state, and how often again.
/// Long beside a step's usual wait, so that a run whose commands come in time sends no more of them.
pub const SETTINGS_RESEND: Duration = Duration::from_secs(1);

/// The gate's timing (the sim's parameters of the same names).
#[derive(Debug, Clone, Copy)]
pub struct GateSettings {
    /// `lockstep_timeout_ms`.
    pub timeout: Duration,
    /// `resend_ms`.
    pub resend: Duration,
    /// `dropout_steps` (at least 1).
    pub dropout_steps: u32,
    /// `startup_wait_s`: how long a MAV's very first step waits for it (at least `timeout`).
    pub first_timeout: Duration,
}

/// Something the sim logs.
#[derive(Debug, Clone, PartialEq)]
pub enum Note {
    /// The command was refused.
    Refused { mav: usize, why: String },
    /// A stamp later than the current step: another run's (a restarted sim) or a broken clock.
    Ahead { mav: usize, stamp: Time, step: Time },
    /// No command within the timeout: the MAV flew the default command for `step`.
    Missed { mav: usize, step: u32 },
    /// The gate stopped waiting for the MAV after `missed` steps without a command.
    Dropped { mav: usize, missed: u32 },
    /// No writer on the MAV's command topic: not waited for.
    Gone { mav: usize },
    /// A dropped MAV showed life; it is waited for again.
    Back { mav: usize },
}

/// The command a message asks for, or why it is refused: a network's outputs are in [-1, 1], so
/// a value outside (or not finite) is no controller's answer (a fault or a forgery). Clamping it,
/// as this once did, flew a command no genome gave and passed the episode as the model's.
pub fn sanitise(c: &MavCommand) -> Result<Command, String> {
    let values = [("yaw", c.yaw), ("pitch", c.pitch), ("roll", c.roll)];
    if let Some((name, v)) = values.iter().find(|(_, v)| !v.is_finite()) {
        return Err(format!("{name} = {v} is not finite"));
    }
    let outside: Vec<&str> = values.iter().filter(|(_, v)| v.abs() > 1.0).map(|(n, _)| *n).collect();
    if !outside.is_empty() {
        return Err(format!("{} outside [-1, 1]", outside.join(", ")));
    }
    Ok(Command { yaw: c.yaw, pitch: c.pitch, roll: c.roll, detonate: c.detonate, signal: 0.0 })
}

/// The lockstep gate of a team of `n` MAVs.
#[derive(Debug)]
pub struct Gate {
    settings: GateSettings,
    /// Steps in a row without a command, per MAV (reset by a command).
    missed: Vec<u32>,
    /// Not waited for (see the module doc); kept across episodes.
    dropped: Vec<bool>,
    /// A writer on the MAV's command topic, as DDS last reported it (`None`: never seen one, which
    /// may be discovery still under way, not a controller gone).
    present: Vec<Option<bool>>,
    /// The current step.
    stamp: Time,
    flying: Vec<bool>,
    got: Vec<Option<Command>>,
    /// Whether the command in `got` was computed on stale inputs.
    got_stale: Vec<bool>,
    /// When the current step was published (its deadlines count from it).
    started: Instant,
    /// Not yet waited for in any step since the sim started.
    first: Vec<bool>,
    next_resend: Instant,
    /// When the sim's settings are to be re-sent, if the step still waits.
    next_settings: Instant,
    substituted: u32,
    stale: u32,
    notes: Vec<Note>,
}

impl Gate {
    pub fn new(n: usize, settings: GateSettings, now: Instant) -> Self {
        let settings = GateSettings { dropout_steps: settings.dropout_steps.max(1), ..settings };
        Gate {
            settings,
            missed: vec![0; n],
            dropped: vec![false; n],
            present: vec![None; n],
            stamp: Time::default(),
            flying: vec![false; n],
            got: vec![None; n],
            got_stale: vec![false; n],
            started: now,
            first: vec![true; n],
            next_resend: now,
            next_settings: now + SETTINGS_RESEND,
            substituted: 0,
            stale: 0,
            notes: Vec::new(),
        }
    }

    /// A new episode: its substituted-command count starts at 0 (who is dropped is remembered).
    pub fn begin_episode(&mut self) {
        self.substituted = 0;
        self.stale = 0;
        self.missed.iter_mut().for_each(|m| *m = 0);
    }

    /// Step `stamp` was published at `now`; `flying[i]`: MAV i needs a command.
    pub fn begin_step(&mut self, stamp: Time, flying: &[bool], now: Instant) {
        self.stamp = stamp;
        self.flying.clear();
        self.flying.extend_from_slice(flying);
        self.got.iter_mut().for_each(|g| *g = None);
        self.started = now;
        self.next_resend = now + self.settings.resend;
        if !self.listening() {
            self.next_settings = now + SETTINGS_RESEND;
        }
    }

    /// A command from MAV `i` arrived (any stamp).
    pub fn on_command(&mut self, i: usize, msg: &MavCommand) {
        if i >= self.got.len() {
            return;
        }
        if self.dropped[i] {
            // Any answer, even to an old step, shows the controller is there again.
            self.dropped[i] = false;
            self.notes.push(Note::Back { mav: i });
        }
        if msg.header.stamp != self.stamp {
            if msg.header.stamp > self.stamp {
                self.notes.push(Note::Ahead { mav: i, stamp: msg.header.stamp, step: self.stamp });
            }
            return;
        }
        match sanitise(msg) {
            Ok(cmd) => {
                self.got[i] = Some(cmd);
                self.got_stale[i] = msg.inputs_stale;
            }
            Err(why) => self.notes.push(Note::Refused { mav: i, why }),
        }
    }

    /// What DDS knows: `present[i]` is true when MAV i's command topic has a writer.
    pub fn on_presence(&mut self, present: &[bool]) {
        for (i, &p) in present.iter().enumerate().take(self.present.len()) {
            let was = self.present[i];
            if was == Some(p) || was.is_none() && !p {
                continue;
            }
            self.present[i] = Some(p);
            if !p && !self.dropped[i] {
                self.dropped[i] = true;
                self.notes.push(Note::Gone { mav: i });
            } else if p && self.dropped[i] {
                self.dropped[i] = false;
                self.notes.push(Note::Back { mav: i });
            }
        }
    }

    /// The MAVs the current step still waits for.
    pub fn waiting(&self) -> Vec<usize> {
        (0..self.got.len()).filter(|&i| self.is_waiting(i)).collect()
    }

    fn is_waiting(&self, i: usize) -> bool {
        self.flying[i] && self.got[i].is_none() && !self.dropped[i]
    }

    /// Every flying MAV is dropped (none waited for): the step listens `resend` for a sign of life.
    /// Racing through steps instead flooded the controllers, so that a team stopped all at once
    /// never caught up, and the sim's loop never yielded (deaf to its commands and to SIGTERM).
    fn listening(&self) -> bool {
        let flying = || (0..self.got.len()).filter(|&i| self.flying[i]);
        flying().next().is_some() && flying().all(|i| self.dropped[i] && self.got[i].is_none())
    }

    /// True when the step can go: every awaited command is in, or the deadline has passed.
    pub fn ready(&self, now: Instant) -> bool {
        now >= self.current_deadline() || !self.listening() && !(0..self.got.len()).any(|i| self.is_waiting(i))
    }

    /// The step's deadline: the longer one while it waits for a MAV's very first command; `resend`
    /// while it only listens.
    fn current_deadline(&self) -> Instant {
        let timeout = self.settings.timeout;
        if self.listening() {
            self.started + self.settings.resend
        } else if (0..self.got.len()).any(|i| self.first[i] && self.is_waiting(i)) {
            self.started + timeout.max(self.settings.first_timeout)
        } else {
            self.started + timeout
        }
    }

    /// When the node should look again (the next re-send or the deadline).
    pub fn wake_at(&self) -> Instant {
        self.current_deadline().min(self.next_resend)
    }

    /// The MAVs whose state is to be re-sent at `now` (empty before the re-send time).
    pub fn due_resends(&mut self, now: Instant) -> Vec<usize> {
        if now < self.next_resend {
            return Vec::new();
        }
        self.next_resend = now + self.settings.resend;
        self.waiting()
    }

    /// True when the sim's settings are to be re-sent at `now`: some MAV is still waited for (or every
    /// one is dropped) and the step has waited [`SETTINGS_RESEND`] since it began or since the last
    /// re-send of them (across steps, while every MAV is dropped: `next_settings` is kept then).
    pub fn due_settings(&mut self, now: Instant) -> bool {
        if now < self.next_settings || self.waiting().is_empty() && !self.listening() {
            return false;
        }
        self.next_settings = now + SETTINGS_RESEND;
        true
    }

    /// The commands the step uses: each flying MAV's own, or the default one (substituted, noted).
    pub fn finish(&mut self, step: u32) -> Vec<Command> {
        let mut commands = vec![Command::default(); self.got.len()];
        for i in (0..self.got.len()).filter(|&i| self.flying[i]) {
            self.first[i] = false;
            match self.got[i] {
                Some(c) => {
                    commands[i] = c;
                    self.missed[i] = 0;
                    self.stale += self.got_stale[i] as u32;
                }
                None => {
                    self.substituted += 1;
                    self.missed[i] += 1;
                    if !self.dropped[i] {
                        self.notes.push(Note::Missed { mav: i, step });
                        if self.missed[i] >= self.settings.dropout_steps {
                            self.dropped[i] = true;
                            self.notes.push(Note::Dropped { mav: i, missed: self.missed[i] });
                        }
                    }
                }
            }
        }
        commands
    }

    /// Commands of this episode's steps that were not the controllers' (lockstep: 0 = the model's).
    pub fn substituted(&self) -> u32 {
        self.substituted
    }

    /// Commands of this episode's steps that their controllers computed on stale inputs.
    pub fn stale(&self) -> u32 {
        self.stale
    }

    /// The notes since the last call, oldest first.
    pub fn take_notes(&mut self) -> Vec<Note> {
        std::mem::take(&mut self.notes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavteam_msgs::std_msgs::Header;

    const SETTINGS: GateSettings =
        GateSettings { timeout: Duration::from_millis(1000), resend: Duration::from_millis(50), dropout_steps: 3, first_timeout: Duration::ZERO };

    /// A MAV's very first step waits `first_timeout` for it (a controller still starting), once;
    /// after that the usual timeout holds, also in later episodes.
    #[test]
    fn a_mavs_first_step_waits_the_start_up_time_once() {
        let now = Instant::now();
        let settings = GateSettings { first_timeout: Duration::from_secs(10), ..SETTINGS };
        let mut g = Gate::new(2, settings, now);
        g.begin_step(t(1), &[true, true], now);
        g.on_command(0, &cmd(1, 0.0));
        assert!(!g.ready(now + Duration::from_secs(5)), "mav_1 has not answered yet: its first step waits longer");
        assert_eq!(g.wake_at(), now + Duration::from_millis(50), "re-sends go on meanwhile");
        assert!(g.ready(now + Duration::from_secs(10)));
        g.finish(0);
        assert_eq!(g.substituted(), 1);
        g.begin_step(t(2), &[true, true], now);
        assert!(g.ready(now + Duration::from_secs(1)), "its second step waits the usual timeout");
        g.finish(1);
        g.begin_episode();
        g.begin_step(t(3), &[true, true], now);
        assert!(g.ready(now + Duration::from_secs(1)), "and so does a later episode's first step");
    }

    fn t(sec: i32) -> Time {
        Time { sec, nanosec: 0 }
    }
    fn cmd(sec: i32, yaw: f64) -> MavCommand {
        MavCommand { header: Header { stamp: t(sec), frame_id: String::new() }, yaw, pitch: 0.5, roll: -0.25, detonate: false, inputs_stale: false }
    }

    #[test]
    fn the_step_goes_when_every_flying_mav_has_answered() {
        let now = Instant::now();
        let mut g = Gate::new(3, SETTINGS, now);
        g.begin_step(t(1), &[true, true, false], now);
        assert_eq!(g.waiting(), vec![0, 1], "a MAV that is not flying is not waited for");
        g.on_command(1, &cmd(1, 0.25));
        assert!(!g.ready(now));
        g.on_command(0, &cmd(1, -0.5));
        assert!(g.ready(now));
        let c = g.finish(0);
        assert_eq!((c[0].yaw, c[1].yaw, c[1].pitch, c[1].roll), (-0.5, 0.25, 0.5, -0.25));
        assert_eq!(c[2], Command::default());
        assert_eq!(g.substituted(), 0);
        assert!(g.take_notes().is_empty());
    }

    #[test]
    fn old_stamps_are_ignored_and_newer_ones_noted() {
        let now = Instant::now();
        let mut g = Gate::new(1, SETTINGS, now);
        g.begin_step(t(5), &[true], now);
        g.on_command(0, &cmd(4, 0.1));
        assert_eq!(g.waiting(), vec![0], "a re-send's answer to step 4 does not answer step 5");
        g.on_command(0, &cmd(9, 0.1));
        assert_eq!(g.take_notes(), vec![Note::Ahead { mav: 0, stamp: t(9), step: t(5) }]);
        assert_eq!(g.waiting(), vec![0]);
        g.on_command(7, &cmd(5, 0.1));
        assert!(g.take_notes().is_empty(), "no MAV 7: ignored");
    }

    /// Non-finite and out-of-range commands are refused, not clamped: the MAV is still waited for,
    /// and without a valid answer its step is substituted (counted).
    #[test]
    fn non_finite_and_out_of_range_commands_are_refused() {
        let now = Instant::now();
        let mut g = Gate::new(2, SETTINGS, now);
        g.begin_step(t(1), &[true, true], now);
        g.on_command(0, &cmd(1, f64::NAN));
        g.on_command(1, &MavCommand { roll: -3.0, ..cmd(1, 1e308) });
        let notes = g.take_notes();
        assert!(matches!(&notes[0], Note::Refused { mav: 0, why } if why.contains("yaw = NaN")), "{notes:?}");
        assert!(matches!(&notes[1], Note::Refused { mav: 1, why } if why == "yaw, roll outside [-1, 1]"), "{notes:?}");
        assert_eq!(g.waiting(), vec![0, 1]);
        g.on_command(1, &cmd(1, 1.0));
        assert_eq!(g.waiting(), vec![0], "a valid answer after a refused one is taken");
        let c = g.finish(0);
        assert_eq!((c[0], c[1].yaw), (Command::default(), 1.0));
        assert_eq!(g.substituted(), 1);
    }

    /// A command computed on stale inputs is flown and counted; the count is per episode.
    #[test]
    fn stale_answers_are_flown_and_counted() {
        let now = Instant::now();
        let mut g = Gate::new(2, SETTINGS, now);
        g.begin_episode();
        g.begin_step(t(1), &[true, true], now);
        g.on_command(0, &MavCommand { inputs_stale: true, ..cmd(1, 0.5) });
        g.on_command(1, &cmd(1, 0.25));
        let c = g.finish(0);
        assert_eq!((c[0].yaw, g.stale(), g.substituted()), (0.5, 1, 0));
        g.begin_step(t(2), &[true, true], now);
        g.on_command(0, &cmd(2, 0.5));
        g.on_command(1, &cmd(2, 0.5));
        g.finish(1);
        assert_eq!(g.stale(), 1, "a fresh answer is not stale");
        g.begin_episode();
        assert_eq!(g.stale(), 0);
    }

    #[test]
    fn state_is_resent_every_resend_period_to_the_silent_only() {
        let now = Instant::now();
        let mut g = Gate::new(2, SETTINGS, now);
        g.begin_step(t(1), &[true, true], now);
        g.on_command(0, &cmd(1, 0.0));
        assert!(g.due_resends(now + Duration::from_millis(49)).is_empty());
        assert_eq!(g.wake_at(), now + Duration::from_millis(50));
        assert_eq!(g.due_resends(now + Duration::from_millis(50)), vec![1]);
        assert_eq!(g.wake_at(), now + Duration::from_millis(100));
        assert!(g.due_resends(now + Duration::from_millis(60)).is_empty());
    }

    #[test]
    fn the_settings_are_resent_only_while_a_step_waits_long() {
        let now = Instant::now();
        let mut g = Gate::new(2, GateSettings { first_timeout: Duration::from_secs(10), ..SETTINGS }, now);
        g.begin_step(t(1), &[true, true], now);
        let at = |ms: u64| now + Duration::from_millis(ms);
        assert!(!g.due_settings(at(999)), "not before a second of waiting");
        assert!(g.due_settings(at(1000)));
        assert!(!g.due_settings(at(1500)), "then once a second");
        assert!(g.due_settings(at(2100)));
        // A new step starts the count again; a step whose commands are all in sends none.
        g.begin_step(t(2), &[true, true], at(2200));
        assert!(!g.due_settings(at(3100)));
        g.on_command(0, &cmd(2, 0.0));
        g.on_command(1, &cmd(2, 0.0));
        assert!(!g.due_settings(at(3300)), "nobody waits");
    }

    #[test]
    fn after_the_timeout_the_default_command_is_flown_and_counted() {
        let now = Instant::now();
        let mut g = Gate::new(2, SETTINGS, now);
        g.begin_episode();
        g.begin_step(t(1), &[true, true], now);
        g.on_command(0, &cmd(1, 0.3));
        assert!(!g.ready(now + Duration::from_millis(999)));
        assert!(g.ready(now + SETTINGS.timeout));
        let c = g.finish(7);
        assert_eq!(c[1], Command::default());
        assert_eq!(g.substituted(), 1);
        assert_eq!(g.take_notes(), vec![Note::Missed { mav: 1, step: 7 }]);
        g.begin_episode();
        assert_eq!(g.substituted(), 0, "counted per episode");
    }

    /// Dropped after `dropout_steps` misses in a row; the drop outlives the episode (a dead
    /// controller costs its timeouts once); any command brings the MAV back.
    #[test]
    fn a_silent_mav_is_dropped_across_episodes_until_it_answers() {
        let now = Instant::now();
        let mut g = Gate::new(2, SETTINGS, now);
        g.begin_episode();
        for step in 0..3 {
            g.begin_step(t(step), &[true, true], now);
            g.on_command(0, &cmd(step, 0.0));
            g.finish(step as u32);
        }
        let notes = g.take_notes();
        assert_eq!(notes.last(), Some(&Note::Dropped { mav: 1, missed: 3 }), "{notes:?}");
        g.begin_episode();
        g.begin_step(t(10), &[true, true], now);
        assert_eq!(g.waiting(), vec![0], "still dropped in the next episode");
        g.on_command(0, &cmd(10, 0.0));
        assert!(g.ready(now), "the step does not wait for the dropped MAV");
        g.finish(0);
        assert_eq!(g.substituted(), 1, "its default command is still counted");
        assert!(g.take_notes().is_empty(), "no log line per step for a dropped MAV");
        // The controller answers an old step: it is back, and waited for from now on.
        g.on_command(1, &cmd(10, 0.0));
        assert_eq!(g.take_notes(), vec![Note::Back { mav: 1 }]);
        g.begin_step(t(11), &[true, true], now);
        assert_eq!(g.waiting(), vec![0, 1]);
    }

    /// A whole team dropped (all stopped at once): each step listens `resend` instead of going at
    /// once, re-sends the settings every second across steps, and a command of any stamp brings its
    /// MAV back; one answering the current step is flown.
    #[test]
    fn a_team_dropped_whole_is_listened_for_each_step() {
        let now = Instant::now();
        let at = |ms: u64| now + Duration::from_millis(ms);
        let mut g = Gate::new(2, SETTINGS, now);
        g.begin_episode();
        for step in 0..3 {
            g.begin_step(t(step), &[true, true], at(0));
            g.finish(step as u32);
        }
        assert!(g.take_notes().iter().filter(|n| matches!(n, Note::Dropped { .. })).count() == 2);
        g.begin_step(t(3), &[true, true], at(0));
        assert!(g.waiting().is_empty());
        assert!(!g.ready(at(49)), "listens for the resend period");
        assert_eq!(g.wake_at(), at(50));
        assert!(g.ready(at(50)));
        g.finish(3);
        let mut settings = 0;
        for (k, step) in (4..44).enumerate() {
            g.begin_step(t(step), &[true, true], at(50 * (k as u64 + 1)));
            settings += g.due_settings(at(50 * (k as u64 + 1) + 10)) as u32;
            g.finish(step as u32);
        }
        assert_eq!(settings, 2, "the settings go out once a second while the team is gone (2 s of steps)");
        g.begin_step(t(44), &[true, true], at(3000));
        g.on_command(1, &cmd(44, 0.75));
        assert_eq!(g.take_notes(), vec![Note::Back { mav: 1 }]);
        assert!(g.ready(at(3000)), "mav_1's command answers the step; mav_0 is still dropped");
        let c = g.finish(44);
        assert_eq!(c[1].yaw, 0.75, "the answer of a MAV coming back is flown");
        g.begin_step(t(45), &[true, true], at(3001));
        assert_eq!(g.waiting(), vec![1]);
        assert!(!g.ready(at(3001) + SETTINGS.timeout - Duration::from_millis(1)), "the back MAV is waited for again");
    }

    #[test]
    fn a_mav_whose_writer_is_gone_is_not_waited_for_until_one_appears() {
        let now = Instant::now();
        let mut g = Gate::new(3, SETTINGS, now);
        g.on_presence(&[true, false, true]);
        assert!(g.take_notes().is_empty(), "never seen a writer: discovery may be under way");
        g.on_presence(&[true, true, true]);
        assert!(g.take_notes().is_empty());
        g.on_presence(&[true, false, true]);
        assert_eq!(g.take_notes(), vec![Note::Gone { mav: 1 }]);
        g.begin_step(t(1), &[true, true, true], now);
        assert_eq!(g.waiting(), vec![0, 2]);
        g.on_presence(&[true, false, true]);
        assert!(g.take_notes().is_empty(), "only changes are news");
        g.on_presence(&[true, true, true]);
        assert_eq!(g.take_notes(), vec![Note::Back { mav: 1 }]);
        assert_eq!(g.waiting(), vec![0, 1, 2]);
    }

    #[test]
    fn a_mav_that_lands_is_no_longer_waited_for() {
        let now = Instant::now();
        let mut g = Gate::new(2, SETTINGS, now);
        g.begin_step(t(1), &[true, false], now);
        g.on_command(0, &cmd(1, 0.0));
        assert!(g.ready(now));
        assert_eq!(g.finish(0)[1], Command::default());
        assert_eq!(g.substituted(), 0, "a MAV that is not flying needs no command");
    }
}
