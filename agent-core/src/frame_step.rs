//! One frame through the VO with the agent steering: track the frame, let
//! the policy decide at an agent step, finish the frame.
//!
//! The host runner (`host_train::runner::run_vo`), the RL environment
//! (`host_train::rl::env::vo_env::VoEnv`) and the firmware loop
//! (`firmware_sim::firmware::Firmware`) drive the VO through [`FrameStep`],
//! so they agree on when the policy is asked (only while
//! [`Vo::awaiting_decision`]: the VO tracks now and tracked at the previous
//! frame), on what it sees (the tracked frame's report, before any keyframe
//! insertion) and on how the frame's time splits between the VO and the
//! policy. The runner runs both halves in one call
//! ([`FrameStep::step`]); the RL environment returns the observation to
//! its trainer between them ([`FrameStep::track`], then
//! [`FrameStep::finish`] with the trainer's action), and so does the
//! firmware loop, which also times the forward pass alone
//! ([`FrameStep::ticks`]).

use vo_core::report::FrameReport;
use vo_core::{Decisions, Error, ImageView, Se3, Vo};

/// A monotonic tick counter (host: nanoseconds; Cortex-M: SysTick cycles).
pub trait Clock {
    /// The current tick count.
    fn ticks(&mut self) -> u64;
}

/// A clock that always reads 0 (for runs where time does not matter).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn ticks(&mut self) -> u64 {
        0
    }
}

impl<C: Clock + ?Sized> Clock for &mut C {
    fn ticks(&mut self) -> u64 {
        (**self).ticks()
    }
}

/// Where one frame's time went.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameTicks {
    /// Ticks in the VO (tracking and finishing the frame).
    pub vo: u64,
    /// Ticks between tracking and finishing: the policy's decision (0 when
    /// the heuristic decided).
    pub policy: u64,
    /// Ticks in [`Vo::track`] alone (part of `vo`).
    pub track: u64,
    /// Ticks in [`Vo::decide`] alone, with any keyframe insertion (part of
    /// `vo`).
    pub finish: u64,
}

/// The frame-step driver: a clock and the timing of the frame in progress.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameStep<C> {
    clock: C,
    tracked_at: u64,
    track_ticks: u64,
}

impl<C: Clock> FrameStep<C> {
    /// A driver timing with `clock`.
    pub fn new(clock: C) -> Self {
        Self {
            clock,
            tracked_at: 0,
            track_ticks: 0,
        }
    }

    /// The clock's reading now (to time a part of the policy's decision
    /// between [`FrameStep::track`] and [`FrameStep::finish`]).
    pub fn ticks(&mut self) -> u64 {
        self.clock.ticks()
    }

    /// First half: track `image` (with the ground truth when the VO's
    /// initialisation uses it). Returns the tracked frame's report when
    /// this is an agent step (the frame awaits the policy's decisions),
    /// `None` when the frame is already complete (initialising,
    /// relocalising, lost).
    pub fn track<'v, S: AsRef<[u8]> + AsMut<[u8]>, const K: usize>(
        &mut self,
        vo: &'v mut Vo<S, K>,
        image: ImageView,
        timestamp: f64,
        ground_truth: Option<&Se3>,
    ) -> Result<Option<&'v FrameReport<K>>, Error> {
        let t0 = self.clock.ticks();
        vo.track(image, timestamp, ground_truth)?;
        self.tracked(vo, t0)
    }

    /// [`FrameStep::track`] of the frame a camera driver wrote into the VO
    /// itself ([`Vo::next_frame_mut`], tracked by [`Vo::track_in_place`]):
    /// no separate frame buffer.
    pub fn track_in_place<'v, S: AsRef<[u8]> + AsMut<[u8]>, const K: usize>(
        &mut self,
        vo: &'v mut Vo<S, K>,
        timestamp: f64,
        ground_truth: Option<&Se3>,
    ) -> Result<Option<&'v FrameReport<K>>, Error> {
        let t0 = self.clock.ticks();
        vo.track_in_place(timestamp, ground_truth)?;
        self.tracked(vo, t0)
    }

    /// After tracking (started at `t0`): the timing, and the report when
    /// the frame awaits the policy.
    fn tracked<'v, S: AsRef<[u8]> + AsMut<[u8]>, const K: usize>(
        &mut self,
        vo: &'v Vo<S, K>,
        t0: u64,
    ) -> Result<Option<&'v FrameReport<K>>, Error> {
        self.tracked_at = self.clock.ticks();
        self.track_ticks = self.tracked_at.saturating_sub(t0);
        Ok(if vo.awaiting_decision() {
            Some(vo.report())
        } else {
            None
        })
    }

    /// Second half: finish the tracked frame with `decisions` (the
    /// policy's at an agent step; without an open decision nothing
    /// changes), and return its final report and where its time went.
    pub fn finish<'v, S: AsRef<[u8]> + AsMut<[u8]>, const K: usize>(
        &mut self,
        vo: &'v mut Vo<S, K>,
        decisions: Decisions,
    ) -> Result<(&'v FrameReport<K>, FrameTicks), Error> {
        let t2 = self.clock.ticks();
        let policy = t2.saturating_sub(self.tracked_at);
        let report = vo.decide(decisions)?;
        let t3 = self.clock.ticks();
        let finish = t3.saturating_sub(t2);
        let ticks = FrameTicks {
            vo: self.track_ticks.saturating_add(finish),
            policy,
            track: self.track_ticks,
            finish,
        };
        Ok((report, ticks))
    }

    /// Both halves: track `image`, let `policy` decide on the tracked
    /// frame's report at an agent step (the VO's heuristic decides
    /// otherwise), finish the frame.
    pub fn step<'v, S: AsRef<[u8]> + AsMut<[u8]>, const K: usize, P>(
        &mut self,
        vo: &'v mut Vo<S, K>,
        image: ImageView,
        timestamp: f64,
        ground_truth: Option<&Se3>,
        policy: P,
    ) -> Result<(&'v FrameReport<K>, FrameTicks), Error>
    where
        P: FnOnce(&FrameReport<K>) -> Decisions,
    {
        let decisions = match self.track(vo, image, timestamp, ground_truth)? {
            Some(report) => policy(report),
            None => Decisions::HEURISTIC,
        };
        self.finish(vo, decisions)
    }
}
