//! Observations recorded from `vo_core::Vo` runs on rendered frames: the
//! int8 path against f32 on them, and their shape.

mod common;

use agent_core::observation::Observation;
use agent_core::*;
use common::*;

fn normaliser_of(obs: &[Observation]) -> Normaliser {
    let mut n = Normaliser::IDENTITY;
    for i in 0..24 {
        let xs: Vec<f64> = obs.iter().map(|o| f64::from(o.stats[i])).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        n.mean[i] = mean as f32;
        n.var[i] = var as f32;
    }
    n
}

/// Observations of the runs with seeds `first..`, `frames` frames each,
/// until at least `min_obs` are recorded or `max_runs` runs are done. Runs
/// are recorded `threads` at a time and appended in seed order, so the
/// result does not depend on `threads`.
fn record_runs(
    first: u64,
    max_runs: u64,
    min_obs: usize,
    frames: usize,
    threads: u64,
) -> (Vec<Observation>, u64) {
    let mut out = Vec::new();
    let mut next = first;
    while out.len() < min_obs && next < first + max_runs {
        let batch: Vec<u64> = (next..(next + threads).min(first + max_runs)).collect();
        next += batch.len() as u64;
        let recorded: Vec<Vec<Observation>> = std::thread::scope(|sc| {
            let handles: Vec<_> = batch
                .iter()
                .map(|&s| {
                    std::thread::Builder::new()
                        .stack_size(64 << 20)
                        .spawn_scoped(sc, move || room::record(s, frames, 0.2))
                        .expect("spawn recorder")
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("recorder panicked"))
                .collect()
        });
        out.extend(recorded.into_iter().flatten());
    }
    (out, next - first)
}

/// Records VO runs of `frames` frames on rendered frames (`calib_runs`
/// calibration runs; test runs until `min_obs` observations or `max_runs`
/// runs) and checks int8 against f32 on them.
fn agreement(
    calib_runs: u64,
    max_runs: u64,
    min_obs: usize,
    frames: usize,
    min_rate: f64,
    threads: u64,
) {
    let t0 = std::time::Instant::now();
    let (calib, _) = record_runs(1000, calib_runs, usize::MAX, frames, threads);
    let (test, runs) = record_runs(0, max_runs, min_obs, frames, threads);
    assert!(
        test.len() >= min_obs,
        "{} observations from {runs} runs",
        test.len()
    );
    let kps: Vec<usize> = test.iter().map(|o| o.keypoints.len()).collect();
    println!(
        "recorded {} calibration + {} test observations ({runs} runs) in {:.1} s; keypoints min {} mean {:.1} max {}",
        calib.len(),
        test.len(),
        t0.elapsed().as_secs_f64(),
        kps.iter().min().unwrap_or(&0),
        kps.iter().sum::<usize>() as f64 / kps.len().max(1) as f64,
        kps.iter().max().unwrap_or(&0)
    );
    assert!(calib.len() > 40 && test.len() > 80, "VO tracked too little");
    assert!(test.iter().all(|o| o.stats.iter().all(|v| v.is_finite())));
    for seed in [51u64, 52] {
        let mut m = model(seed);
        m.header.normaliser = normaliser_of(&calib);
        let mut folded = Box::new(FoldedF32::zeroed());
        folded.fold_from(&m);
        let mut scratch = Box::new(Scratch::<180>::new());
        let cal = calibrate(&folded, &calib, &mut scratch).expect("calibrate");
        let mut int8 = Box::new(ModelInt8::zeroed());
        quantize_int8(&folded, &m.header, &cal, None, &mut int8).expect("quantise");
        let (mut same, mut max_err, mut sum_err, mut max_ref) = (0usize, 0.0f32, 0.0f64, 0.0f32);
        for obs in &test {
            let r = forward_f32_logits(&m, obs);
            let a = folded.logits(obs, &mut scratch);
            let b = int8.logits(obs, &mut scratch);
            for (x, y) in r.iter().zip(a) {
                max_ref = max_ref.max((x - y).abs());
            }
            same += usize::from(Action::argmax(&a) == Action::argmax(&b));
            for (p, q) in a.iter().zip(b) {
                max_err = max_err.max((p - q).abs());
                sum_err += f64::from((p - q).abs());
            }
        }
        let rate = same as f64 / test.len() as f64;
        println!(
            "model {seed}: int8 = f32 action on {:.2}% of {} VO observations; logit error max {max_err:.4} mean {:.5}; folded vs reference max {max_ref:e}",
            100.0 * rate,
            test.len(),
            sum_err / (7.0 * test.len() as f64)
        );
        assert!(max_ref < 1e-5);
        assert!(rate >= min_rate, "{rate}");
    }
}

/// A short recording (test runs of 100 frames until 80 observations, at
/// most 2; 5-25 s on the shared 2-core host), in the default test run. With so few
/// observations one disagreement is 1%, so the floor here is 97%; the
/// ignored test below checks 99% on 10,000.
#[test]
fn int8_agrees_on_recorded_vo_observations() {
    big_stack(|| agreement(1, 2, 80, 100, 0.97, 1));
}

/// The full agreement check: at least 10,000 recorded VO observations (runs
/// of 300 frames until 10,000 are recorded, about 70 runs; 6 calibration
/// runs), 99% bound. About 25 minutes on the shared 2-core host with 2
/// recording threads; `AGENT_VO_OBS` sets another observation count,
/// `AGENT_VO_THREADS` the threads (the result does not depend on them). Run
/// with `cargo test --release -p agent-core --test vo_fixture -- --ignored --nocapture`.
#[test]
#[ignore]
fn int8_agrees_on_10k_recorded_vo_observations() {
    let env = |k: &str, d: u64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let obs = env("AGENT_VO_OBS", 10_000) as usize;
    let threads = env("AGENT_VO_THREADS", 2).max(1);
    big_stack(move || agreement(6, 200, obs, 300, 0.99, threads));
}
