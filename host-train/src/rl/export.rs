//! Export of a trained actor to an `agent-core` weight blob.

use agent_core::blob::{encode_f32, F32_BLOB_MAX_LEN};
use agent_core::{
    ActorParamsF32, Header, ModelF32, Normaliser, Observation, Provenance, Quantisation,
};

use super::actor_params::ActorParams;
use super::model::ActorCritic;
use super::normalizer::{RunningNorm, NORM_CLIP, NORM_EPSILON};
use super::train_config::{EnvKind, TrainConfig};
use crate::agent_policy::{
    agreement, int8_blob, int8_from_f32_blob, quantize, record_observations,
};
use crate::error::{Error, Result};

/// FNV-1a 64 of `text` (the configuration hash stored in blobs).
pub fn config_hash(text: &str) -> u64 {
    text.bytes().fold(0xCBF2_9CE4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

/// The blob normaliser of `norm` (frozen running statistics).
pub fn normaliser(norm: &RunningNorm) -> Normaliser {
    let (mean, var) = norm.mean_var_f32();
    Normaliser {
        mean,
        var,
        eps: NORM_EPSILON as f32,
        clip: NORM_CLIP,
    }
}

/// Blob header for an actor trained with `norm`.
pub fn header(norm: &RunningNorm, quantisation: Quantisation, provenance: Provenance) -> Header {
    let mut h = Header::new(quantisation, provenance);
    h.normaliser = normaliser(norm);
    h
}

impl ActorParams {
    /// Borrowed view in `agent-core`'s parameter struct.
    pub fn as_agent(&self) -> ActorParamsF32<'_> {
        ActorParamsF32 {
            enc_w: &self.enc_w,
            enc_b: &self.enc_b,
            ln_gamma: &self.ln_gamma,
            ln_beta: &self.ln_beta,
            queries: &self.queries,
            wq: &self.wq,
            bq: &self.bq,
            wk: &self.wk,
            bk: &self.bk,
            wv: &self.wv,
            bv: &self.bv,
            wo: &self.wo,
            bo: &self.bo,
            w1: &self.w1,
            b1: &self.b1,
            w2: &self.w2,
            b2: &self.b2,
            w3: &self.w3,
            b3: &self.b3,
        }
    }
}

/// An f32 blob of `model`'s actor with `norm`'s statistics.
pub fn f32_blob(
    model: &ActorCritic,
    norm: &RunningNorm,
    provenance: Provenance,
) -> Result<Vec<u8>> {
    let params = ActorParams::from_model(model);
    let header = header(norm, Quantisation::F32, provenance);
    let mut out = vec![0u8; F32_BLOB_MAX_LEN];
    let n = encode_f32(&params.as_agent(), &header, &mut out)
        .map_err(|e| Error::Export(format!("encoding the f32 blob: {e}")))?;
    out.truncate(n);
    Ok(out)
}

/// `agent-core`'s f32 model of `model`'s actor (boxed: about 613 KiB).
pub fn model_f32(
    model: &ActorCritic,
    norm: &RunningNorm,
    provenance: Provenance,
) -> Result<Box<ModelF32>> {
    let params = ActorParams::from_model(model);
    let header = header(norm, Quantisation::F32, provenance);
    let mut m = Box::new(ModelF32::zeroed());
    m.set_params(&params.as_agent(), &header)
        .map_err(|e| Error::Export(format!("actor parameters: {e}")))?;
    Ok(m)
}

/// Export the actor of the checkpoint at `checkpoint` to `out` (f32, or
/// int8 when `int8`); returns a one-line description.
pub fn export_checkpoint(
    checkpoint: &std::path::Path,
    int8: bool,
    out: &std::path::Path,
) -> Result<String> {
    use super::checkpoint::Checkpoint;
    use super::weights;
    use burn::tensor::Device;

    let ckpt = Checkpoint::load(checkpoint)?;
    let state = &ckpt.state;
    let device = Device::flex();
    let fresh = ActorCritic::new(state.config.model, state.config.seed, &device);
    let model = weights::load(fresh, &state.params).map_err(|msg| Error::Checkpoint {
        path: checkpoint.to_path_buf(),
        msg,
    })?;
    let norm = if state.config.normalize_observations {
        state.norm.clone()
    } else {
        RunningNorm::default()
    };
    let provenance = Provenance {
        config_hash: config_hash(&ckpt.config_toml),
        training_steps: state.env_steps,
    };
    if int8 {
        let config = TrainConfig::parse(&ckpt.config_toml, checkpoint)?;
        let observations = calibration_observations(&config)?;
        let m = model_f32(&model, &norm, provenance)?;
        let q = quantize(&m, &observations)?;
        let agree = agreement(&m, &q, &observations);
        let blob = int8_blob(&q)?;
        super::checkpoint::write_atomic(out, &blob)?;
        return Ok(format!(
            "wrote {} ({} bytes, int8, iteration {}, {} env steps); calibrated on {} observations: {agree}",
            out.display(),
            blob.len(),
            state.iteration,
            state.env_steps,
            observations.len()
        ));
    }
    let blob = f32_blob(&model, &norm, provenance)?;
    super::checkpoint::write_atomic(out, &blob)?;
    Ok(format!(
        "wrote {} ({} bytes, f32, iteration {}, {} env steps)",
        out.display(),
        blob.len(),
        state.iteration,
        state.env_steps
    ))
}

/// int8 calibration observations of a VO training config: the agent
/// observation of every agent step of a heuristic VO run over each training
/// slice (`[vo] sequences` x `train_frames`, at the training resolution).
pub fn calibration_observations(config: &TrainConfig) -> Result<Vec<Observation>> {
    if config.run.env != EnvKind::Vo {
        return Err(Error::Export(format!(
            "int8 calibration records VO observations: the training config has env {:?}, not vo",
            config.run.env
        )));
    }
    let (train, _) = super::session::load_vo_pools(config)?;
    let mut observations = Vec::new();
    for frames in train.iter() {
        observations.extend(record_observations(frames, 0..frames.len(), true)?);
    }
    if observations.is_empty() {
        return Err(Error::Export(
            "int8 calibration: the VO produced no agent step on the training frames".into(),
        ));
    }
    Ok(observations)
}

/// Derive an int8 blob from the f32 blob at `blob`, calibrated on the
/// training frames of the VO training config at `config`; returns a
/// one-line description with the int8/f32 agreement.
pub fn export_int8_from_blob(
    blob: &std::path::Path,
    config: &std::path::Path,
    out: &std::path::Path,
) -> Result<String> {
    let bytes = std::fs::read(blob).map_err(|e| Error::io(blob, e))?;
    let (cfg, _) = TrainConfig::load(config)?;
    let observations = calibration_observations(&cfg)?;
    let (q, agree) = int8_from_f32_blob(&bytes, &blob.display().to_string(), &observations)?;
    super::checkpoint::write_atomic(out, &q)?;
    Ok(format!(
        "wrote {} ({} bytes, int8 from {}); calibrated on {} observations of {}: {agree}",
        out.display(),
        q.len(),
        blob.display(),
        observations.len(),
        config.display()
    ))
}
