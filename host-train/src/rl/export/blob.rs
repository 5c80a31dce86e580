//! Export of a trained actor to an `agent-core` weight blob: f32 straight
//! from the checkpoint; int8 from that f32 blob (or a shipped one),
//! calibrated on rollouts recorded with the f32 policy steering the VO over
//! the training frames of the run's config. Every step is deterministic (VO,
//! policy, calibration, encoding), so re-exporting gives identical bytes.

use std::path::Path;

use agent_core::int8::decode_int8;
use agent_core::{ModelInt8, Observation, Provenance};

use crate::agent_policy::{
    agreement, decode_f32_model, int8_from_f32_blob, record_observations, AgentPolicy,
};
use crate::atomic_file::write_atomic;
use crate::error::{Error, Result};
use crate::rl::env::synth_source::SynthEpisodes;
use crate::rl::learn::actor_params::f32_blob;
use crate::rl::learn::model::ActorCritic;
use crate::rl::learn::normalizer::RunningNorm;
use crate::rl::learn::train_config::{load_vo_pools, EnvKind, TrainConfig};
use crate::runner::FrameSource;

/// FNV-1a 64 of `text` (the configuration hash stored in blobs).
pub fn config_hash(text: &str) -> u64 {
    text.bytes().fold(0xCBF2_9CE4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

/// Export the actor of the checkpoint at `checkpoint` to `out` (f32, or
/// int8 when `int8`); returns a one-line description.
pub fn export_checkpoint(
    checkpoint: &std::path::Path,
    int8: bool,
    out: &std::path::Path,
) -> Result<String> {
    use super::checkpoint::Checkpoint;
    use crate::rl::learn::weights;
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
    let blob = f32_blob(&model, &norm, provenance)?;
    let what = format!(
        "iteration {}, {} env steps",
        state.iteration, state.env_steps
    );
    if int8 {
        // through the f32 blob, so checkpoint -> int8 and checkpoint -> f32
        // -> `--blob` -> int8 give the same bytes
        let config = TrainConfig::parse(&ckpt.config_toml, checkpoint)?;
        return int8_export(&blob, &config, out, &what);
    }
    write_atomic(out, &blob)?;
    Ok(format!(
        "wrote {} ({} bytes, f32, {what})",
        out.display(),
        blob.len()
    ))
}

/// Recorded rollouts of a VO training config steered by `policy` (with the
/// config's `[vo.config]` VO settings): the agent observation of every agent
/// step of a VO run over each training slice (`[vo] sequences` x
/// `train_frames`, at the training resolution) or, for a `[vo.synth]`
/// config, over [`CALIBRATION_SEQUENCES`] fixed training-range synthetic
/// sequences; and the same over the validation slices / held-out sequences
/// (kept out of the calibration).
pub fn calibration_observations(
    config: &TrainConfig,
    policy: &mut AgentPolicy,
) -> Result<(Vec<Observation>, Vec<Observation>)> {
    if config.run.env != EnvKind::Vo {
        return Err(Error::Export(format!(
            "int8 calibration records VO observations: the training config has env {:?}, not vo",
            config.run.env
        )));
    }
    let vo = config.vo.vo_config().map_err(Error::Export)?;
    let (calibration, held_out) = if let Some(synth) = &config.vo.synth {
        let episodes = SynthEpisodes::new(synth)?;
        let train = episodes.calibration(CALIBRATION_SEQUENCES)?;
        let validation = episodes.validation()?;
        (
            record_all(train.iter().map(|s| &**s), vo, policy)?,
            record_all(validation.iter().map(|s| &**s), vo, policy)?,
        )
    } else {
        let (train, validation) = load_vo_pools(config)?;
        (
            record_all(train.iter(), vo, policy)?,
            record_all(validation.iter(), vo, policy)?,
        )
    };
    if calibration.is_empty() {
        return Err(Error::Export(
            "int8 calibration: the VO produced no agent step on the training frames".into(),
        ));
    }
    Ok((calibration, held_out))
}

/// The agent observations of whole VO runs over each of `sources`.
fn record_all<'a, S: FrameSource + 'a>(
    sources: impl Iterator<Item = &'a S>,
    vo: vo_core::Config,
    policy: &mut AgentPolicy,
) -> Result<Vec<Observation>> {
    let mut obs = Vec::new();
    for frames in sources {
        obs.extend(record_observations(
            frames,
            0..frames.len(),
            vo,
            policy,
            true,
        )?);
    }
    Ok(obs)
}

/// Synthetic training-range sequences an int8 export of a `[vo.synth]`
/// config calibrates on.
pub const CALIBRATION_SEQUENCES: usize = 8;

/// int8 from the f32 blob `f32_bytes` (named `what`), calibrated on the
/// rollouts of `config` steered by the f32 policy, written to `out`.
fn int8_export(f32_bytes: &[u8], config: &TrainConfig, out: &Path, what: &str) -> Result<String> {
    let mut policy = AgentPolicy::from_blob(f32_bytes, what)?;
    let (calibration, held_out) = calibration_observations(config, &mut policy)?;
    let (q, agree) = int8_from_f32_blob(f32_bytes, what, &calibration)?;
    let f32_model = decode_f32_model(f32_bytes, what)?;
    let mut q_model = Box::new(ModelInt8::zeroed());
    decode_int8(&q, &mut q_model).map_err(|e| Error::Export(format!("re-reading int8: {e:?}")))?;
    let held = agreement(&f32_model, &q_model, &held_out);
    write_atomic(out, &q)?;
    Ok(format!(
        "wrote {} ({} bytes, int8 from {what}); calibrated on {} observations of the training \
         frames: {agree}; held-out validation frames: {held}",
        out.display(),
        q.len(),
        calibration.len(),
    ))
}

/// Derive an int8 blob from the f32 blob at `blob`, calibrated on the
/// training frames of the VO training config at `config`; returns a
/// one-line description with the int8/f32 agreement.
pub fn export_int8_from_blob(blob: &Path, config: &Path, out: &Path) -> Result<String> {
    let bytes = std::fs::read(blob).map_err(|e| Error::io(blob, e))?;
    let (cfg, _) = TrainConfig::load(config)?;
    int8_export(&bytes, &cfg, out, &blob.display().to_string())
}
