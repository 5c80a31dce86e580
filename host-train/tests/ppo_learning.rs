//! PPO learns: CartPole (the algorithm) and the keypoint task (the encoder,
//! the normaliser and the masked buffer).
#![cfg(feature = "train")]

use burn::tensor::Device;
use host_train::rl::env::cartpole::CartPole;
use host_train::rl::env::keypoint_task::KeypointTask;
use host_train::rl::env::{Action, Env, Observation, Step};
use host_train::rl::learn::ppo::{PpoConfig, Trainer};

fn cartpole_config(iterations: usize) -> PpoConfig {
    PpoConfig {
        n_steps: 128,
        gamma: 0.99,
        gae_lambda: 0.95,
        ent_coef: 0.0,
        lr_start: 1e-3,
        lr_end: 1e-4,
        epochs: 10,
        minibatch_size: 256,
        iterations,
        seed: 1,
        ..PpoConfig::default()
    }
}

fn cartpoles(n: usize, invalid: f64) -> Vec<CartPole> {
    (0..n)
        .map(|i| CartPole::new(100 + i as u64).with_invalid_probability(invalid))
        .collect()
}

/// Greedy-policy return averaged over `episodes` fresh CartPole episodes.
fn greedy_return(trainer: &Trainer<CartPole>, episodes: u64) -> f32 {
    let mut total = 0.0;
    for ep in 0..episodes {
        let mut env = CartPole::new(10_000 + ep);
        let mut obs = env.reset();
        loop {
            let a = trainer.act_greedy(std::slice::from_ref(&obs))[0];
            let s = env.step(a);
            total += s.reward;
            obs = s.observation;
            if s.done {
                break;
            }
        }
    }
    total / episodes as f32
}

/// Train `iterations` and return the mean training episode return of the
/// first and of the last iteration that finished an episode.
fn train_cartpole(iterations: usize, invalid: f64) -> (Trainer<CartPole>, f32, f32) {
    let mut trainer = Trainer::new(
        cartpole_config(iterations),
        cartpoles(8, invalid),
        Device::flex().autodiff(),
    );
    let mut first = None;
    let mut last = None;
    for _ in 0..iterations {
        let s = trainer.iterate();
        assert!(s.approx_kl.is_finite() && s.value_loss.is_finite());
        assert!(
            (s.valid_fraction - (1.0 - invalid as f32)).abs() < 0.05,
            "{}",
            s.valid_fraction
        );
        if first.is_none() {
            first = s.mean_episode_return;
        }
        last = s.mean_episode_return.or(last);
    }
    (trainer, first.unwrap_or(0.0), last.unwrap_or(0.0))
}

#[test]
fn cartpole_return_improves_quickly() {
    // 12 x 8 envs x 128 steps = 12k steps
    let (trainer, first, last) = train_cartpole(12, 0.0);
    let greedy = greedy_return(&trainer, 3);
    eprintln!("cartpole training return {first:.1} -> {last:.1}, greedy {greedy:.1}");
    assert!(last > 2.5 * first && last >= 60.0, "{first} -> {last}");
}

#[test]
fn cartpole_with_invalid_steps_still_learns() {
    // A fifth of the steps are decided by a random "heuristic": those are
    // masked out of the update but their rewards still reach the returns.
    let (_, first, last) = train_cartpole(12, 0.2);
    eprintln!("cartpole (20% invalid) training return {first:.1} -> {last:.1}");
    assert!(last > 2.5 * first && last >= 60.0, "{first} -> {last}");
}

#[test]
fn imitation_warm_up_clones_the_expert() {
    // Imitation only (cross-entropy to the env's expert, the balancing
    // rule): 4 x 8 envs x 128 steps. PPO needs ~40k steps to pass 300
    // (`cartpole_reaches_475_within_200k_steps`); cloning the rule gets
    // there in 4k.
    let config = PpoConfig {
        imitation_iterations: 4,
        imitation_epochs: 10,
        ..cartpole_config(4)
    };
    let mut trainer = Trainer::new(config, cartpoles(8, 0.0), Device::flex().autodiff());
    let untrained = greedy_return(&trainer, 5);
    for _ in 0..4 {
        let s = trainer.iterate();
        assert!(s.imitation);
        assert!(s.policy_loss.is_finite() && s.value_loss.is_finite());
    }
    assert!(!trainer.imitating(), "warm-up over: PPO from here");
    let cloned = greedy_return(&trainer, 5);
    eprintln!("cartpole greedy return: untrained {untrained:.1}, after imitation {cloned:.1}");
    assert!(
        cloned >= 300.0 && cloned > untrained,
        "{untrained} -> {cloned}"
    );
}

/// CartPole with a grid head: the expert always "detects" with cell 2, as
/// the VO's rule always uses its one configured cell.
struct GridCartPole(CartPole);

impl Env for GridCartPole {
    fn reset(&mut self) -> Observation {
        self.0.reset()
    }
    fn step(&mut self, action: Action) -> Step {
        self.0.step(action)
    }
    fn uses_grid_head(&self) -> bool {
        true
    }
    fn step_expert(&mut self) -> Option<(Step, Action)> {
        self.0
            .step_expert()
            .map(|(s, a)| (s, Action { grid: 2, ..a }))
    }
}

#[test]
fn imitation_clones_the_keyframe_decisions_not_the_experts_fixed_grid_cell() {
    let config = PpoConfig {
        imitation_iterations: 4,
        imitation_epochs: 10,
        ..cartpole_config(4)
    };
    let envs = (0..8).map(|i| GridCartPole(CartPole::new(i))).collect();
    let mut trainer = Trainer::new(config, envs, Device::flex().autodiff());
    let mut last = None;
    for _ in 0..4 {
        let s = trainer.iterate();
        assert!(s.imitation);
        last = Some(s);
    }
    let s = last.unwrap();
    // entropy of both heads: the grid head keeps its initial spread (ln 5 =
    // 1.61 for a uniform one); cloning the constant cell drove it to ~0
    let uniform_grid = (agent_core::dims::N_GRID as f32).ln();
    eprintln!(
        "entropy after imitation {:.3} (uniform grid head {uniform_grid:.3})",
        s.entropy
    );
    assert!(s.entropy > 0.9 * uniform_grid, "entropy {}", s.entropy);
}

#[test]
fn imitation_without_an_expert_falls_back_to_ppo() {
    // The keypoint task has no expert: a configured warm-up must not train
    // the policy on its own samples.
    let config = PpoConfig {
        n_steps: 16,
        minibatch_size: 64,
        epochs: 1,
        iterations: 2,
        imitation_iterations: 2,
        ..PpoConfig::default()
    };
    let envs: Vec<KeypointTask> = (0..4).map(|i| KeypointTask::new(900 + i)).collect();
    let mut trainer = Trainer::new(config, envs, Device::flex().autodiff());
    let s = trainer.iterate();
    assert!(!s.imitation);
    assert!(s.approx_kl.is_finite());
}

/// CartPole-v1 solved: mean training return >= 475 (last 20 episodes)
/// within 200k environment steps, the algorithm check of the trainer. Run with
/// `cargo test --release -p host-train --test ppo_learning -- --ignored --nocapture`.
#[test]
#[ignore = "long: about a minute in release"]
fn cartpole_reaches_475_within_200k_steps() {
    let iterations = 200_000 / (8 * 128);
    let mut trainer = Trainer::new(
        cartpole_config(iterations),
        cartpoles(8, 0.0),
        Device::flex().autodiff(),
    );
    let mut recent: Vec<f32> = Vec::new();
    let mut reached = None;
    for _ in 0..iterations {
        let s = trainer.iterate();
        // Mean return of the episodes finished in this iteration, weighted per episode.
        if let Some(r) = s.mean_episode_return {
            for _ in 0..s.episodes {
                recent.push(r);
            }
        }
        let tail = &recent[recent.len().saturating_sub(20)..];
        let mean = tail.iter().sum::<f32>() / tail.len().max(1) as f32;
        eprintln!("steps {:>7} mean return (last 20) {mean:.1}", s.env_steps);
        if tail.len() == 20 && mean >= 475.0 {
            reached = Some(s.env_steps);
            break;
        }
    }
    assert!(reached.is_some(), "never reached 475 within 200k steps");
    eprintln!(
        "reached 475 after {:?} steps; greedy {:.1}",
        reached,
        greedy_return(&trainer, 5)
    );
}

#[test]
fn keypoint_task_learns_through_encoder_and_normaliser() {
    let iterations = 15;
    let config = PpoConfig {
        n_steps: 64,
        gamma: 0.6,
        lr_start: 1e-3,
        lr_end: 3e-4,
        epochs: 6,
        minibatch_size: 256,
        iterations,
        seed: 2,
        ..PpoConfig::default()
    };
    let envs: Vec<KeypointTask> = (0..16).map(|i| KeypointTask::new(500 + i)).collect();
    let mut trainer = Trainer::new(config, envs, Device::flex().autodiff());
    let mut first = 0.0;
    let mut last = 0.0;
    for it in 0..iterations {
        let s = trainer.iterate();
        // reward per valid step
        let r = s.mean_reward / s.valid_fraction.max(1e-6);
        if it == 0 {
            first = r;
        }
        last = r;
    }
    // Greedy evaluation on fresh episodes, per head.
    let mut env = KeypointTask::new(99);
    let mut obs = env.reset();
    let (mut kf_ok, mut grid_ok, mut n) = (0, 0, 0);
    for _ in 0..400 {
        let a = trainer.act_greedy(std::slice::from_ref(&obs))[0];
        let t = env.target();
        if obs.valid {
            n += 1;
            kf_ok += usize::from(a.keyframe == t.keyframe);
            grid_ok += usize::from(a.grid == t.grid);
        }
        let s = env.step(a);
        obs = if s.done { env.reset() } else { s.observation };
    }
    let (kf, grid) = (kf_ok as f32 / n as f32, grid_ok as f32 / n as f32);
    eprintln!("keypoint task reward/valid step {first:.2} -> {last:.2}; greedy keyframe acc {kf:.2}, grid acc {grid:.2}");
    assert!(
        kf > 0.85,
        "keyframe head (needs the keypoint encoder): {kf}"
    );
    assert!(
        grid > 0.75,
        "grid head (needs the normalised stats): {grid}"
    );
}

/// The keypoint task with its keyframe head ablated (the env says it has
/// no effect, as a VO env whose rule inserts the keyframes).
struct NoKeyframeHead(KeypointTask);

impl Env for NoKeyframeHead {
    fn reset(&mut self) -> Observation {
        self.0.reset()
    }
    fn step(&mut self, action: Action) -> Step {
        self.0.step(action)
    }
    fn uses_keyframe_head(&self) -> bool {
        false
    }
}

/// A head out of the loss is not trained: its output layer rows stay as
/// initialised (zero gradient, so Adam leaves them), while the other head's
/// rows move.
#[test]
fn an_ablated_head_is_left_out_of_the_loss() {
    use agent_core::dims::N_KEYFRAME;
    use host_train::rl::learn::actor_params::ActorParams;
    let config = PpoConfig {
        n_steps: 16,
        minibatch_size: 64,
        epochs: 2,
        iterations: 2,
        ..PpoConfig::default()
    };
    let envs = (0..4)
        .map(|i| NoKeyframeHead(KeypointTask::new(700 + i)))
        .collect();
    let mut trainer = Trainer::new(config, envs, Device::flex().autodiff());
    let before = ActorParams::from_model(trainer.model());
    for _ in 0..2 {
        trainer.iterate();
    }
    let after = ActorParams::from_model(trainer.model());
    let rows = before.w3.len() / agent_core::dims::N_LOGITS;
    let kf = 0..N_KEYFRAME * rows;
    assert_eq!(before.w3[kf.clone()], after.w3[kf.clone()]);
    assert_eq!(before.b3[..N_KEYFRAME], after.b3[..N_KEYFRAME]);
    assert_ne!(
        before.w3[kf.end..],
        after.w3[kf.end..],
        "the grid head trains"
    );
}
