//! An `agent-core` weight blob (f32 or int8, told apart by the header) as a
//! [`DecisionPolicy`] for the VO runner, and the int8 derivation of an f32
//! model: calibration observations recorded from VO runs steered by the f32
//! policy itself (the deployment distribution), fold, calibrate, quantise,
//! encode.
//!
//! The policy decides only on agent-valid steps
//! ([`FrameReport::is_agent_step`]); elsewhere it hands the frame to the VO
//! heuristic ([`Decisions::HEURISTIC`]), exactly like training and like the
//! firmware loop (`firmware_sim::firmware`), whose decisions it matches bit
//! for bit (same folded f32 / int8 forward, same argmax).

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use agent_core::blob::decode_f32;
use agent_core::int8::{encode_int8, INT8_BLOB_MAX_LEN};
use agent_core::{
    calibrate, quantize_int8, FoldedF32, ModelF32, ModelInt8, Observation, Policy, Quantisation,
    Scratch,
};
use firmware_sim::host::{load_model, BoxedModel};
use vo_core::report::FrameReport;
use vo_core::{Config, Decisions};

use crate::ablation::Ablation;
use crate::error::{Error, Result};
use crate::runner::{run_vo, BuiltinPolicy, DecisionPolicy, FrameSource};

/// A decoded agent blob deciding keyframe and grid cell per agent step.
/// Clones share the (read-only) network and get their own scratch memory
/// and counters, so one decoded blob serves parallel runs.
#[derive(Debug)]
pub struct AgentPolicy {
    model: Arc<BoxedModel>,
    scratch: Box<Scratch>,
    label: String,
    /// What the agent sees and decides (as it was trained).
    ablation: Ablation,
    /// Agent steps decided so far.
    pub steps: usize,
    /// Time spent in the network so far (ns).
    pub decide_ns: u64,
}

impl Clone for AgentPolicy {
    fn clone(&self) -> Self {
        Self {
            model: Arc::clone(&self.model),
            scratch: Box::new(Scratch::new()),
            label: self.label.clone(),
            ablation: self.ablation,
            steps: 0,
            decide_ns: 0,
        }
    }
}

/// Decode an f32 blob into a boxed model (`what` names the blob in errors).
pub fn decode_f32_model(bytes: &[u8], what: &str) -> Result<Box<ModelF32>> {
    let mut m = Box::new(ModelF32::zeroed());
    decode_f32(bytes, &mut m).map_err(|e| blob_error(what, e))?;
    Ok(m)
}

/// The folded f32 network of `model`.
pub fn fold(model: &ModelF32) -> Box<FoldedF32> {
    let mut f = Box::new(FoldedF32::zeroed());
    f.fold_from(model);
    f
}

fn blob_error(what: &str, e: agent_core::Error) -> Error {
    // names the blob file, not an export step (this is loading)
    Error::Blob {
        path: what.into(),
        source: e,
    }
}

impl AgentPolicy {
    /// Decode `bytes` (f32 or int8 blob, detected from the header).
    pub fn from_blob(bytes: &[u8], what: &str) -> Result<Self> {
        let model = load_model(bytes).map_err(|e| blob_error(what, e))?;
        let kind = model.kind();
        Ok(AgentPolicy {
            model: Arc::new(model),
            scratch: Box::new(Scratch::new()),
            label: format!("agent({what}, {kind})"),
            ablation: Ablation::FULL,
            steps: 0,
            decide_ns: 0,
        })
    }

    /// The same agent with `ablation` applied at every decision (an agent
    /// trained with `[vo.env.ablation]` is run with the same one).
    pub fn with_ablation(mut self, ablation: Ablation) -> Self {
        if !ablation.is_full() {
            self.label = format!("{} ablation {}", self.label, ablation.label());
        }
        self.ablation = ablation;
        self
    }

    /// "f32" or "int8".
    pub fn kind(&self) -> &'static str {
        self.model.kind()
    }

    /// Mean network time per decision (µs; 0 before the first).
    pub fn mean_decide_us(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.decide_ns as f64 / 1e3 / self.steps as f64
        }
    }

    /// Read and decode the blob at `path`.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_blob(&bytes, &path.display().to_string())
    }

    /// The network.
    pub fn model(&self) -> &BoxedModel {
        &self.model
    }

    /// Greedy decisions for `obs` (what [`DecisionPolicy::decide`] takes at
    /// an agent step; not counted in its statistics).
    pub fn decide_observation(&mut self, obs: &Observation) -> Decisions {
        self.model.decide(obs, &mut self.scratch)
    }

    /// Logits for `obs` (layout of `agent_core::forward_f32_logits`).
    pub fn logits(&mut self, obs: &Observation) -> [f32; agent_core::dims::N_LOGITS] {
        self.model.logits(obs, &mut self.scratch)
    }
}

impl DecisionPolicy for AgentPolicy {
    fn decide(&mut self, r: &FrameReport) -> Decisions {
        if !r.is_agent_step() {
            return Decisions::HEURISTIC;
        }
        self.steps += 1;
        let t0 = Instant::now();
        let obs = self.ablation.actor_observation(Observation::from_report(r));
        let d = self.decide_observation(&obs);
        let d = self.ablation.decisions(d);
        self.decide_ns += u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        d
    }
    fn name(&self) -> String {
        self.label.clone()
    }
}

/// The agent policy a `--policy` argument names: `None` for a built-in
/// policy name, the decoded blob for a path (anything containing a path
/// separator or a dot, or an existing file).
pub fn from_policy_arg(arg: &str) -> Result<Option<AgentPolicy>> {
    let path = Path::new(arg);
    if path.is_file() || arg.contains(['/', '\\', '.']) {
        AgentPolicy::load(path).map(Some)
    } else {
        Ok(None)
    }
}

/// A `--policy` choice: a built-in policy or an agent blob (cheap to clone
/// for parallel runs).
#[derive(Clone, Debug)]
pub enum PolicyChoice {
    /// A built-in policy.
    Builtin(BuiltinPolicy),
    /// A decoded agent blob.
    Agent(AgentPolicy),
}

impl DecisionPolicy for PolicyChoice {
    fn decide(&mut self, tracked: &FrameReport) -> Decisions {
        match self {
            PolicyChoice::Builtin(p) => p.decide(tracked),
            PolicyChoice::Agent(p) => p.decide(tracked),
        }
    }
    fn name(&self) -> String {
        match self {
            PolicyChoice::Builtin(p) => p.name(),
            PolicyChoice::Agent(p) => p.name(),
        }
    }
}

/// `choice` with the ablation named by `ablation` (`Ablation::parse`
/// names) applied when it is an agent blob; a built-in policy is
/// returned as it is (it has no network to ablate).
pub fn with_ablation(choice: PolicyChoice, ablation: Option<&str>) -> Result<PolicyChoice> {
    let Some(list) = ablation else {
        return Ok(choice);
    };
    let a = Ablation::parse_flag(list)?;
    Ok(match choice {
        PolicyChoice::Agent(p) => PolicyChoice::Agent(p.with_ablation(a)),
        builtin => builtin,
    })
}

/// Records the agent observation of every agent step while `inner`
/// decides (calibration data for int8).
struct Recorder<'p> {
    inner: &'p mut dyn DecisionPolicy,
    observations: Vec<Observation>,
}

impl DecisionPolicy for Recorder<'_> {
    fn decide(&mut self, tracked: &FrameReport) -> Decisions {
        if tracked.is_agent_step() {
            self.observations.push(Observation::from_report(tracked));
        }
        self.inner.decide(tracked)
    }
    fn name(&self) -> String {
        format!("{} (recording)", self.inner.name())
    }
}

/// The agent observations of a VO run (configuration `vo_config`,
/// ground-truth initialisation, as in training and `rlvo run`) over
/// `frames[range]` with `policy` deciding. Deterministic: the VO and the
/// policies are.
pub fn record_observations(
    frames: &dyn FrameSource,
    range: std::ops::Range<usize>,
    vo_config: Config,
    policy: &mut dyn DecisionPolicy,
    progress: bool,
) -> Result<Vec<Observation>> {
    let slice = SliceSource {
        inner: frames,
        range,
    };
    let mut rec = Recorder {
        inner: policy,
        observations: Vec::new(),
    };
    run_vo(&slice, vo_config, &mut rec, None, progress)?;
    Ok(rec.observations)
}

/// Frames `range` of another source.
struct SliceSource<'a> {
    inner: &'a dyn FrameSource,
    range: std::ops::Range<usize>,
}

impl FrameSource for SliceSource<'_> {
    fn camera(&self) -> vo_core::Camera {
        self.inner.camera()
    }
    fn len(&self) -> usize {
        self.range
            .end
            .min(self.inner.len())
            .saturating_sub(self.range.start)
    }
    fn frame(&self, i: usize) -> Result<(Vec<u8>, f64, Option<vo_core::Se3>)> {
        self.inner.frame(self.range.start + i)
    }
}

/// int8 model of `model` calibrated on `observations` (nearest rounding).
pub fn quantize(model: &ModelF32, observations: &[Observation]) -> Result<Box<ModelInt8>> {
    let folded = fold(model);
    let mut scratch = Box::new(Scratch::new());
    let cal = calibrate(&folded, observations, &mut scratch)
        .map_err(|e| Error::Export(format!("calibration: {e:?}")))?;
    let mut header = model.header;
    header.quantisation = Quantisation::Int8;
    let mut q = Box::new(ModelInt8::zeroed());
    quantize_int8(&folded, &header, &cal, None, &mut q)
        .map_err(|e| Error::Export(format!("quantisation: {e:?}")))?;
    Ok(q)
}

/// The encoded blob of `q`.
pub fn int8_blob(q: &ModelInt8) -> Result<Vec<u8>> {
    let mut out = vec![0u8; INT8_BLOB_MAX_LEN];
    let n = encode_int8(q, &mut out)
        .map_err(|e| Error::Export(format!("encoding the int8 blob: {e:?}")))?;
    out.truncate(n);
    Ok(out)
}

/// How well an int8 model follows its f32 original.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Agreement {
    /// Observations compared.
    pub count: usize,
    /// Observations where both pick the same (argmax) action.
    pub same: usize,
    /// Largest |logit difference|.
    pub max_err: f32,
    /// Mean |logit difference| (over all logits).
    pub mean_err: f32,
}

impl Agreement {
    /// Fraction of observations with the same action (1 when empty).
    pub fn rate(&self) -> f64 {
        if self.count == 0 {
            1.0
        } else {
            self.same as f64 / self.count as f64
        }
    }
}

impl std::fmt::Display for Agreement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "same action {}/{} ({:.2}%), logit error max {:.4} mean {:.5}",
            self.same,
            self.count,
            100.0 * self.rate(),
            self.max_err,
            self.mean_err
        )
    }
}

/// Compare `q` against the f32 `model` on `observations`.
pub fn agreement(model: &ModelF32, q: &ModelInt8, observations: &[Observation]) -> Agreement {
    let folded = fold(model);
    let mut scratch = Box::new(Scratch::new());
    let mut a = Agreement {
        count: observations.len(),
        ..Agreement::default()
    };
    let mut sum = 0.0f64;
    for obs in observations {
        let lf = folded.logits(obs, &mut scratch);
        let lq = q.logits(obs, &mut scratch);
        if agent_core::Action::argmax(&lf) == agent_core::Action::argmax(&lq) {
            a.same += 1;
        }
        for (x, y) in lf.iter().zip(&lq) {
            let d = (x - y).abs();
            a.max_err = a.max_err.max(d);
            sum += f64::from(d);
        }
    }
    let n = observations.len() * agent_core::dims::N_LOGITS;
    a.mean_err = if n == 0 { 0.0 } else { (sum / n as f64) as f32 };
    a
}

/// Derive an int8 blob from the f32 blob `f32_bytes`, calibrated on
/// `observations` (e.g. [`record_observations`] with the f32 blob's own
/// [`AgentPolicy`]); returns the blob and its agreement with the f32 model
/// on the same observations.
pub fn int8_from_f32_blob(
    f32_bytes: &[u8],
    what: &str,
    observations: &[Observation],
) -> Result<(Vec<u8>, Agreement)> {
    let m = decode_f32_model(f32_bytes, what)?;
    let q = quantize(&m, observations)?;
    let agree = agreement(&m, &q, observations);
    Ok((int8_blob(&q)?, agree))
}
