//! The burn actor and `agent-core`'s f32 reference forward compute the same
//! logits: 1000 random observations with 0..=180 keypoints, random weights
//! (every tensor, biases and LayerNorm included) and a non-trivial
//! normaliser, through an actual encoded + decoded blob.
#![cfg(feature = "train")]

use agent_core::blob::decode_f32;
use agent_core::{forward_f32_logits, ModelF32, Provenance};
use burn::tensor::Device;
use host_train::rl::env::Observation;
use host_train::rl::learn::actor_params::f32_blob;
use host_train::rl::learn::model::{ActorCritic, Batch, ModelConfig, N_LOGITS};
use host_train::rl::learn::normalizer::RunningNorm;
use host_train::rl::learn::weights;
use host_train::rl::rng::Rng;
use vo_core::report::MAP_STATS;

fn random_model(seed: u64, device: &Device) -> ActorCritic {
    let model = ActorCritic::new(ModelConfig::default(), seed, device);
    let mut rng = Rng::new(seed);
    let mut params = weights::collect(&model);
    for p in &mut params {
        let fan_in = p.shape.first().copied().unwrap_or(1).max(1) as f64;
        let scale = if p.shape.len() == 2 {
            1.5 / fan_in.sqrt()
        } else {
            0.5
        };
        for v in &mut p.data {
            *v = rng.range(-scale, scale) as f32;
        }
    }
    weights::load(model, &params).unwrap()
}

fn random_observation(rng: &mut Rng) -> Observation {
    let mut o = Observation::default();
    for (i, s) in o.stats.iter_mut().enumerate() {
        *s = (rng.normal() * (1.0 + i as f64) + i as f64) as f32;
    }
    let n = match rng.below(10) {
        0 => 0,
        1 => 180,
        _ => rng.below(181),
    };
    for _ in 0..n {
        let inv_depth = if rng.below(5) == 0 {
            0.0
        } else {
            rng.range(0.05, 20.0) as f32
        };
        o.keypoints
            .push([inv_depth, rng.uniform() as f32, rng.uniform() as f32]);
    }
    o.valid = true;
    o
}

#[test]
fn burn_actor_matches_agent_core_f32_reference() {
    let device = Device::flex();
    let model = random_model(11, &device);
    let mut rng = Rng::new(5);
    let mut norm = RunningNorm::default();
    let fit: Vec<[f32; MAP_STATS]> = (0..64)
        .map(|_| random_observation(&mut rng).stats)
        .collect();
    norm.update(&fit);

    let blob = f32_blob(&model, &norm, Provenance::default()).unwrap();
    let mut device_model = Box::new(ModelF32::zeroed());
    decode_f32(&blob, &mut device_model).unwrap();

    let observations: Vec<Observation> = (0..1000).map(|_| random_observation(&mut rng)).collect();
    let mut max_diff = 0.0f32;
    let mut max_logit = 0.0f32;
    for chunk in observations.chunks(50) {
        let normed: Vec<Observation> = chunk
            .iter()
            .map(|o| Observation {
                stats: norm.normalize(&o.stats),
                ..o.clone()
            })
            .collect();
        let refs: Vec<&Observation> = normed.iter().collect();
        let logits = model
            .logits(&Batch::new(&refs, &device))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for (o, row) in chunk.iter().zip(logits.chunks(N_LOGITS)) {
            let mut a = agent_core::Observation::<180>::new(o.stats);
            for k in &o.keypoints {
                assert!(a.push(k[0], k[1], k[2]));
            }
            let reference = forward_f32_logits(&device_model, &a);
            for (x, y) in row.iter().zip(reference.iter()) {
                max_diff = max_diff.max((x - y).abs());
                max_logit = max_logit.max(y.abs());
            }
        }
    }
    eprintln!("max |logit| {max_logit:.3}, max abs difference {max_diff:.2e}");
    assert!(max_logit > 0.1, "degenerate test: logits too small");
    assert!(max_diff <= 1e-5, "burn vs agent-core: {max_diff}");
}
