//! The flight-controller main loop, `no_std` and allocation-free.
//!
//! Per frame: the VO tracks the frame ([`Vo::track`]); if that is an agent
//! step (tracking now and at the previous frame) the policy turns the
//! tracked frame's report into the decisions for this very frame (keyframe
//! yes/no, grid cell size), otherwise the VO's heuristics decide; the VO
//! finishes the frame ([`Vo::decide`]) and a [`Telemetry`] record goes out.
//! The agent sees the frame it decides on, after tracking and before any
//! keyframe insertion, as the heuristics do.
//!
//! All memory is borrowed from the caller and sized at compile time: the
//! VO and its pyramid storage ([`STORAGE_BYTES`]), the model. There is no
//! frame buffer: each frame's pixels are read straight into the VO's next
//! pyramid ([`Vo::next_frame_mut`], as a camera's DMA would write them), the
//! rest of the record through a few bytes of stack. The host puts the
//! memory on the heap once at start-up, the Cortex-M7 image in `static`s.
//!
//! The policy is any [`agent_core::Policy`]: the folded f32 network
//! ([`FoldedF32`], from an f32 blob), the int8 one ([`ModelInt8`], from an
//! int8 blob) or an [`agent_core::LoadedModel`] of either: the same forward
//! passes, argmax and `Action::decisions` as
//! `host_train::agent_policy::AgentPolicy`, so the loop and `rlvo run
//! --policy BLOB` decide bit for bit alike.

use core::mem::MaybeUninit;

use agent_core::{
    Action, FoldedF32, FrameStep, ModelF32, ModelInt8, Observation, Policy, Quantisation, Scratch,
};
use vo_core::report::FrameReport;
use vo_core::{Camera, Config, Decisions, Stage, Vo};

use crate::error::Error;
use crate::replay::{ByteSource, FrameHead, ReplayReader, FRAME_PAYLOAD_OVERHEAD, RECORD_OVERHEAD};
use crate::telemetry::{Telemetry, TelemetrySink, TELEMETRY_MAX};

/// Widest frame the firmware is built for.
pub const MAX_WIDTH: usize = 320;
/// Tallest frame the firmware is built for.
pub const MAX_HEIGHT: usize = 240;
/// Largest frame in pixels.
pub const MAX_FRAME_PIXELS: usize = MAX_WIDTH * MAX_HEIGHT;
/// Bytes of the VO's image storage (two pyramids of the largest frame).
pub const STORAGE_BYTES: usize = vo_core::storage_bytes(MAX_WIDTH, MAX_HEIGHT);
/// Largest replay record the loop accepts: one frame of the largest size
/// (a reader with a frame buffer would need this many bytes; the loop reads
/// the pixels into the VO's pyramid storage instead).
pub const FRAME_RECORD_MAX: usize = MAX_FRAME_PIXELS + FRAME_PAYLOAD_OVERHEAD + RECORD_OVERHEAD;

/// The weight storage of a blob, from its header.
pub fn blob_quantisation(blob: &[u8]) -> Result<Quantisation, Error> {
    agent_core::blob::read_header(blob)
        .map(|h| h.quantisation)
        .map_err(Error::Blob)
}

/// The weight storage a blob's header claims, read from the first bytes
/// alone without checking the CRC (which needs the whole blob): only to
/// name the cause when a blob does not fit a buffer; `None` when the
/// prefix does not start with a readable header.
pub fn peek_quantisation(prefix: &[u8]) -> Option<Quantisation> {
    use agent_core::blob::{MAGIC, PREAMBLE_LEN};
    if prefix.get(..MAGIC.len())? != MAGIC {
        return None;
    }
    let header = prefix.get(PREAMBLE_LEN..)?;
    postcard::take_from_bytes::<agent_core::Header>(header)
        .ok()
        .map(|(h, _)| h.quantisation)
}

/// Load an f32 blob from a byte slice (as if from flash) into `model`.
pub fn load_blob_f32(blob: &[u8], model: &mut ModelF32) -> Result<(), Error> {
    agent_core::decode_f32(blob, model).map_err(Error::Blob)
}

/// Load an f32 blob into `model` and fold it into `folded` (the network
/// the loop runs); `model` is only working memory afterwards.
pub fn load_blob_folded(
    blob: &[u8],
    model: &mut ModelF32,
    folded: &mut FoldedF32,
) -> Result<(), Error> {
    load_blob_f32(blob, model)?;
    folded.fold_from(model);
    Ok(())
}

/// Load an int8 blob from a byte slice (as if from flash) into `model`.
pub fn load_blob_int8(blob: &[u8], model: &mut ModelInt8) -> Result<(), Error> {
    agent_core::int8::decode_int8(blob, model).map_err(Error::Blob)
}

/// The loop's tick counter (host: nanoseconds; Cortex-M: SysTick cycles)
/// and the clock that always reads 0: the frame-step driver's.
pub use agent_core::frame_step::{Clock, NoClock};

/// What one frame produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameResult {
    /// The telemetry record sent for the frame.
    pub telemetry: Telemetry,
    /// Ticks spent in the VO (`track_ticks + finish_ticks`).
    pub vo_ticks: u64,
    /// Ticks spent deciding by the policy: observation, forward pass,
    /// argmax (0 when the heuristic decided).
    pub agent_ticks: u64,
    /// Ticks in [`Vo::track`] (pyramid, KLT, pose, seeds).
    pub track_ticks: u64,
    /// Ticks in the policy's forward pass alone (part of `agent_ticks`).
    pub forward_ticks: u64,
    /// Ticks in [`Vo::decide`]: finishing the frame, with the keyframe
    /// insertion (structure refinement, new features) when one is inserted.
    pub finish_ticks: u64,
}

impl FrameResult {
    /// Ticks of the VO and the agent together (the per-frame cost).
    pub fn frame_ticks(&self) -> u64 {
        self.vo_ticks.saturating_add(self.agent_ticks)
    }
}

/// Totals over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Totals {
    /// Frames processed.
    pub frames: u32,
    /// Frames after which the VO was tracking.
    pub tracking: u32,
    /// Frames the agent decided.
    pub agent_steps: u32,
    /// Keyframes inserted.
    pub keyframes: u32,
    /// Times the VO was lost (and reset).
    pub lost: u32,
    /// Ticks in the VO, all frames.
    pub vo_ticks: u64,
    /// Ticks in the policy, all frames.
    pub agent_ticks: u64,
    /// Most ticks of one frame in the VO.
    pub vo_ticks_max: u64,
    /// Most ticks of one policy step.
    pub agent_ticks_max: u64,
    /// Ticks in [`Vo::track`], all frames.
    pub track_ticks: u64,
    /// Ticks in the policy's forward passes, all frames.
    pub forward_ticks: u64,
    /// Most ticks of one forward pass.
    pub forward_ticks_max: u64,
    /// Ticks in [`Vo::decide`], all frames.
    pub finish_ticks: u64,
    /// Most ticks of one frame, VO and agent together.
    pub frame_ticks_max: u64,
}

impl Totals {
    fn add(&mut self, r: &FrameResult) {
        self.frames += 1;
        let t = &r.telemetry;
        self.tracking += u32::from(t.stage == Stage::Tracking);
        self.agent_steps += u32::from(t.action.is_some());
        self.keyframes += u32::from(t.keyframe);
        self.lost += u32::from(t.stage == Stage::Lost);
        self.vo_ticks += r.vo_ticks;
        self.agent_ticks += r.agent_ticks;
        self.vo_ticks_max = self.vo_ticks_max.max(r.vo_ticks);
        self.agent_ticks_max = self.agent_ticks_max.max(r.agent_ticks);
        self.track_ticks += r.track_ticks;
        self.forward_ticks += r.forward_ticks;
        self.forward_ticks_max = self.forward_ticks_max.max(r.forward_ticks);
        self.finish_ticks += r.finish_ticks;
        self.frame_ticks_max = self.frame_ticks_max.max(r.frame_ticks());
    }
}

/// Bytes of the VO's state without its pyramid storage (the `Vo` the loop
/// drives; a `static` on the firmware).
pub const VO_STATE_BYTES: usize = core::mem::size_of::<Vo<&'static mut [u8]>>();

/// Bytes of the policy's working memory (observation and forward-pass
/// scratch): on the stack during a decision only, never while the VO
/// tracks, so it adds nothing to the loop's peak stack as long as the
/// forward pass is not the deepest part of the frame.
pub const POLICY_STACK_BYTES: usize =
    core::mem::size_of::<Observation>() + core::mem::size_of::<Scratch>();

/// Check `camera` against the frame size the firmware is built for (at
/// most [`MAX_WIDTH`] x [`MAX_HEIGHT`]).
pub fn check_camera(camera: &Camera) -> Result<(), Error> {
    let pixels = camera.width.saturating_mul(camera.height);
    if camera.width as usize > MAX_WIDTH
        || camera.height as usize > MAX_HEIGHT
        || pixels as usize > MAX_FRAME_PIXELS
    {
        return Err(Error::FrameSize {
            frame: 0,
            expected: MAX_FRAME_PIXELS as u32,
            found: pixels,
        });
    }
    Ok(())
}

/// The loop's VO for `camera` with the VO `config`, built in `slot` (a
/// `static` on the firmware, so the state never sits in a stack frame);
/// `storage` needs `vo_core::storage_bytes` of the camera.
pub fn init_vo<'v, 's>(
    slot: &'v mut MaybeUninit<Vo<&'s mut [u8]>>,
    camera: Camera,
    config: Config,
    storage: &'s mut [u8],
) -> Result<&'v mut Vo<&'s mut [u8]>, Error> {
    check_camera(&camera)?;
    Ok(Vo::init_in(slot, camera, config, storage)?)
}

/// The onboard loop: the VO (with borrowed pyramid storage) and the policy,
/// driven frame by frame through [`FrameStep`].
pub struct Firmware<'a, 's, P: Policy> {
    vo: &'a mut Vo<&'s mut [u8]>,
    policy: &'a P,
}

impl<'a, 's, P: Policy> Firmware<'a, 's, P> {
    /// The loop over `vo` (from [`init_vo`], or any VO of a camera that
    /// passes [`check_camera`]) steered by `policy`.
    pub fn new(vo: &'a mut Vo<&'s mut [u8]>, policy: &'a P) -> Self {
        Self { vo, policy }
    }

    /// The VO.
    pub fn vo(&self) -> &Vo<&'s mut [u8]> {
        self.vo
    }

    /// Process the frame whose pixels are already in the VO
    /// ([`Vo::next_frame_mut`]; the rest of its record is `head`).
    pub fn step_in_place<C: Clock>(
        &mut self,
        head: &FrameHead,
        clock: &mut C,
    ) -> Result<FrameResult, Error> {
        // Track the frame, let the agent decide on it (an agent step: the
        // VO tracks now and did at the previous frame), finish the frame.
        let gt = head.gt_se3();
        let mut steps = FrameStep::new(clock);
        let (decisions, action, forward_ticks) =
            match steps.track_in_place(self.vo, head.timestamp, gt.as_ref())? {
                Some(report) => decide_by_policy(self.policy, report, &mut steps),
                None => (Decisions::HEURISTIC, None, 0),
            };
        let (report, ticks) = steps.finish(self.vo, decisions)?;
        Ok(FrameResult {
            telemetry: Telemetry {
                frame: head.index,
                timestamp: head.timestamp,
                stage: report.stage,
                pose: report.pose.to_array7(),
                keyframe: report.keyframe_inserted,
                grid_cell_px: report.grid_cell_px,
                action,
                tracked: report.tracked,
            },
            vo_ticks: ticks.vo,
            agent_ticks: ticks.policy,
            track_ticks: ticks.track,
            forward_ticks,
            finish_ticks: ticks.finish,
        })
    }

    /// Run the rest of `reader` through the loop: each frame's pixels read
    /// straight into the VO's pyramid storage (no frame buffer: on the part
    /// the camera's DMA would write there), telemetry to `sink`, `on_frame`
    /// after each frame (the per-frame report). Stops at the first error.
    pub fn run<S: ByteSource, C: Clock, T: TelemetrySink>(
        &mut self,
        reader: &mut ReplayReader<S>,
        clock: &mut C,
        sink: &mut T,
        mut on_frame: impl FnMut(&FrameResult),
    ) -> Result<Totals, Error> {
        let mut totals = Totals::default();
        let mut out = [0u8; TELEMETRY_MAX];
        loop {
            let pixels = self.vo.next_frame_mut()?;
            let Some(head) = reader.next_frame_in_place(pixels, FRAME_RECORD_MAX)? else {
                break;
            };
            let r = self.step_in_place(&head, clock)?;
            sink.send(r.telemetry.encode(&mut out)?)?;
            totals.add(&r);
            on_frame(&r);
        }
        Ok(totals)
    }
}

/// The policy's decisions on a tracked frame's report, the action taken
/// (head indices) and the ticks of the forward pass alone. Not inlined: the
/// observation and the scratch live in this frame only, so they are off
/// the stack while the VO tracks (the deepest part of a frame).
#[inline(never)]
fn decide_by_policy<P: Policy, C: Clock>(
    policy: &P,
    report: &FrameReport,
    steps: &mut FrameStep<C>,
) -> (Decisions, Option<(u8, u8)>, u64) {
    let mut obs: Observation = Observation {
        stats: report.map_stats,
        ..Observation::default()
    };
    // same capacity on both sides; a larger report would be cut
    for kp in report.keypoints.iter() {
        if obs.keypoints.push(*kp).is_err() {
            break;
        }
    }
    // a constant: zeroed in place (`Scratch::new()` as a call builds its
    // arrays in temporaries first, 14 KB more stack)
    let mut scratch: Scratch = const { Scratch::new() };
    let f0 = steps.ticks();
    let (a, decisions) = act(policy, &obs, &mut scratch);
    let forward = steps.ticks().saturating_sub(f0);
    (decisions, Some((a.keyframe as u8, a.grid as u8)), forward)
}

/// The forward pass and argmax, in a frame of its own (its locals are not
/// added to the caller's, which holds the observation and the scratch).
#[inline(never)]
fn act<P: Policy>(policy: &P, obs: &Observation, scratch: &mut Scratch) -> (Action, Decisions) {
    policy.act(obs, scratch)
}

/// The start of both per-frame report lines: what the frame gave (frame,
/// time, stage, keyframe, grid, tracked count, who decided).
fn write_frame_fields<W: core::fmt::Write>(w: &mut W, t: &Telemetry) -> core::fmt::Result {
    write!(
        w,
        "frame {:4} t={:.3} stage={:?} kf={} grid={} tracked={} ",
        t.frame, t.timestamp, t.stage, t.keyframe as u8, t.grid_cell_px, t.tracked
    )?;
    match t.action {
        Some((k, g)) => write!(w, "decision=agent({k},{g})"),
        None => write!(w, "decision=heuristic"),
    }
}

/// Write the per-frame report line (host and firmware print the same).
pub fn write_frame_line<W: core::fmt::Write>(
    w: &mut W,
    r: &FrameResult,
    ticks_per_us: u64,
) -> core::fmt::Result {
    let us = |ticks: u64| ticks / ticks_per_us.max(1);
    write_frame_fields(w, &r.telemetry)?;
    write!(
        w,
        " vo_us={} agent_us={}",
        us(r.vo_ticks),
        us(r.agent_ticks)
    )
}

/// The start of both totals lines: the frame counts.
fn write_totals_counts<W: core::fmt::Write>(w: &mut W, t: &Totals) -> core::fmt::Result {
    write!(
        w,
        "totals: frames={} tracking={} agent_steps={} keyframes={} lost={}",
        t.frames, t.tracking, t.agent_steps, t.keyframes, t.lost
    )
}

/// Write the end-of-run totals line.
pub fn write_totals_line<W: core::fmt::Write>(
    w: &mut W,
    t: &Totals,
    ticks_per_us: u64,
) -> core::fmt::Result {
    let us = |ticks: u64| ticks / ticks_per_us.max(1);
    let n = u64::from(t.frames.max(1));
    let agent_n = u64::from(t.agent_steps.max(1));
    write_totals_counts(w, t)?;
    write!(
        w,
        " vo_us_mean={} vo_us_max={} agent_us_mean={} agent_us_max={}",
        us(t.vo_ticks) / n,
        us(t.vo_ticks_max),
        us(t.agent_ticks) / agent_n,
        us(t.agent_ticks_max)
    )
}

/// Write the per-frame report line with the cost counted in instructions
/// (the Cortex-M7 image under QEMU `-icount`, where the clock advances a
/// fixed number of instructions per tick): the same fields as
/// [`write_frame_line`], then `insn=` (VO + agent) and its parts per stage.
pub fn write_frame_line_insn<W: core::fmt::Write>(
    w: &mut W,
    r: &FrameResult,
    insn_per_tick: u64,
) -> core::fmt::Result {
    let n = |ticks: u64| ticks.saturating_mul(insn_per_tick);
    write_frame_fields(w, &r.telemetry)?;
    write!(
        w,
        " insn={} track_insn={} decide_insn={} forward_insn={} finish_insn={}",
        n(r.frame_ticks()),
        n(r.track_ticks),
        n(r.agent_ticks),
        n(r.forward_ticks),
        n(r.finish_ticks)
    )
}

/// Write the end-of-run totals line in instructions (see
/// [`write_frame_line_insn`]): means per frame, and per agent decision.
pub fn write_totals_line_insn<W: core::fmt::Write>(
    w: &mut W,
    t: &Totals,
    insn_per_tick: u64,
) -> core::fmt::Result {
    let n = |ticks: u64| ticks.saturating_mul(insn_per_tick);
    let frames = u64::from(t.frames.max(1));
    let decisions = u64::from(t.agent_steps.max(1));
    write_totals_counts(w, t)?;
    write!(
        w,
        " insn_mean={} insn_max={} track_insn_mean={} finish_insn_mean={} \
         decide_insn_mean={} decide_insn_max={} forward_insn_mean={} forward_insn_max={}",
        n(t.vo_ticks.saturating_add(t.agent_ticks)) / frames,
        n(t.frame_ticks_max),
        n(t.track_ticks) / frames,
        n(t.finish_ticks) / frames,
        n(t.agent_ticks) / decisions,
        n(t.agent_ticks_max),
        n(t.forward_ticks) / decisions,
        n(t.forward_ticks_max)
    )
}
