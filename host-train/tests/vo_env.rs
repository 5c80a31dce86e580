//! The VO environment on the real KITTI 07 slice: ground-truth
//! initialisation reaches valid (tracking) steps, rewards and privileged
//! inputs are filled, episodes end at the clip end, and agent decisions
//! reach the VO.
use std::path::Path;
use std::sync::Arc;

use host_train::dataset::Sequence;
use host_train::rl::env::vo_env::{Frames, VoEnv, VoEnvConfig};
use host_train::rl::env::{Action, Env};

#[test]
fn vo_env_tracks_rewards_and_ends_on_kitti() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/kitti/sequences/07");
    if !root.exists() {
        eprintln!("skipping: ../shared/data not found");
        return;
    }
    let seq = Sequence::open(&root, None).unwrap();
    let frames = Frames::from_sequence(&seq, 0..30, false).unwrap();
    let pool = Arc::new(vec![frames]);
    let config = VoEnvConfig {
        clip_frames: 30,
        ..VoEnvConfig::default()
    };
    let mut env = VoEnv::new(pool, config, vo_core::Config::default(), 1);
    let first = env.reset();
    assert!(!first.valid, "the first frame is initialising");
    let (mut valid, mut steps, mut rewarded, mut kf) = (0, 0, 0, 0);
    loop {
        // Always ask for a keyframe: at valid steps the VO must insert one.
        let s = env.step(Action {
            keyframe: 1,
            grid: 4,
        });
        steps += 1;
        assert!(s.reward.is_finite());
        if s.observation.valid {
            valid += 1;
            assert!(!s.observation.keypoints.is_empty());
            assert!(s.observation.privileged[1..4].iter().any(|v| *v != 0.0) || s.done);
        }
        if s.info.e_tran.is_some() {
            rewarded += 1;
        }
        kf += usize::from(s.info.keyframe_inserted);
        if s.done {
            break;
        }
    }
    eprintln!("steps {steps} valid {valid} rewarded {rewarded} keyframes {kf}");
    assert!(steps <= 29);
    assert!(valid >= 10, "VO should track most of the clip: {valid}");
    assert!(rewarded >= 5);
    assert!(
        kf >= valid / 2,
        "keyframe requests must reach the VO: {kf} of {valid}"
    );
}

/// The synthetic source: every episode is a new random world and trajectory
/// (rendered frame by frame), ground-truth initialisation reaches valid
/// steps, and episodes end at the sequence end or at a VO loss.
#[test]
fn synthetic_env_draws_a_new_sequence_per_episode_and_tracks() {
    use host_train::rl::env::synth_source::{SynthEnvConfig, SynthEpisodes};
    let config = SynthEnvConfig {
        worlds: vec!["office".into()],
        frames: 25,
        scale: 1.0,
        validation_sequences: 1,
        validation_frames: 10,
        ..SynthEnvConfig::default()
    };
    let episodes = Arc::new(SynthEpisodes::new(&config).unwrap());
    let mut env = VoEnv::synthetic(
        episodes,
        VoEnvConfig::default(),
        vo_core::Config::default(),
        3,
    );
    env.reset();
    let mut per_episode: Vec<Vec<[f64; 3]>> = vec![Vec::new()];
    let (mut valid, mut steps) = (0, 0);
    while per_episode.len() < 3 && steps < 200 {
        let s = env.step(Action {
            keyframe: 0,
            grid: 2,
        });
        steps += 1;
        valid += usize::from(s.observation.valid);
        if let Some((_, _, gt)) = env.current() {
            let t = gt.translation;
            per_episode.last_mut().unwrap().push([t.x, t.y, t.z]);
        }
        if s.done {
            assert!(
                steps <= 24 * per_episode.len(),
                "episodes are at most 24 steps"
            );
            per_episode.push(Vec::new());
            env.reset();
        }
    }
    eprintln!("steps {steps} valid {valid}");
    assert!(per_episode.len() >= 3, "episodes end");
    assert!(
        valid >= 10,
        "the VO tracks synthetic frames: {valid} valid steps"
    );
    assert_ne!(
        per_episode[0], per_episode[1],
        "a new trajectory per episode"
    );
}

fn kitti_frames(n: usize) -> Option<Frames> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/kitti/sequences/07");
    if !root.exists() {
        eprintln!("skipping: ../shared/data not found");
        return None;
    }
    let seq = Sequence::open(&root, None).unwrap();
    Some(Frames::from_sequence(&seq, 0..n, false).unwrap())
}

/// A VO failure ends the episode with the configured failure penalty (here
/// a frame of the wrong size, which the VO rejects).
#[test]
fn failure_ends_the_episode_with_the_failure_penalty() {
    let Some(mut frames) = kitti_frames(8) else {
        return;
    };
    frames.images[5].truncate(100);
    let mut config = VoEnvConfig {
        clip_frames: 8,
        ..VoEnvConfig::default()
    };
    config.reward.failure = 0.25;
    let mut env = VoEnv::new(
        Arc::new(vec![frames]),
        config,
        vo_core::Config::default(),
        1,
    );
    env.reset();
    let mut steps = Vec::new();
    loop {
        let s = env.step(Action::default());
        let done = s.done;
        steps.push(s);
        if done {
            break;
        }
    }
    let last = steps.last().unwrap();
    assert_eq!(steps.len(), 5, "frame 5 is rejected");
    assert!(last.info.failed);
    assert_eq!(last.reward, -0.25);
    assert!(steps[..4]
        .iter()
        .all(|s| s.reward > -0.25 && !s.info.failed));
}

/// In evaluation, `None` lets the VO's heuristic decide at valid steps (the
/// baseline), which is not the same as the agent's "never": the heuristic
/// inserts keyframes at agent steps and its reward is charged for them.
#[test]
fn evaluation_baseline_is_the_heuristic_not_never() {
    use host_train::rl::env::vo_eval::evaluate;
    let Some(frames) = kitti_frames(60) else {
        return;
    };
    let pool = Arc::new(vec![frames]);
    let clips = [(0, 0, 60)];
    let config = VoEnvConfig::default();
    let vo = vo_core::Config::default();
    let heuristic = evaluate(&pool, &clips, &config, vo, &mut |_| None);
    let never = evaluate(&pool, &clips, &config, vo, &mut |_| Some(Action::default()));
    let always = evaluate(&pool, &clips, &config, vo, &mut |_| {
        Some(Action {
            keyframe: 1,
            grid: 2,
        })
    });
    eprintln!(
        "keyframes per 100: never {:.1}, heuristic {:.1}, always {:.1}",
        never.keyframes_per_100, heuristic.keyframes_per_100, always.keyframes_per_100
    );
    assert!(heuristic.valid_fraction > 0.5);
    assert!(never.keyframes_per_100 < heuristic.keyframes_per_100);
    assert!(heuristic.keyframes_per_100 < always.keyframes_per_100);
}

/// The first synthetic validation sequence of an office-only
/// configuration (40 frames of 640x480 with training photometrics).
fn office_validation_sequence() -> Arc<host_train::synth::SynthSequence> {
    use host_train::rl::env::synth_source::{SynthEnvConfig, SynthEpisodes};
    let config = SynthEnvConfig {
        worlds: vec!["office".into()],
        frames: 10,
        scale: 1.0,
        validation_sequences: 1,
        validation_frames: 40,
        validation_seed: 1_000_003,
        ..SynthEnvConfig::default()
    };
    SynthEpisodes::new(&config).unwrap().validation().unwrap()[0].clone()
}

/// `privileged_horizon`: the privileged ground-truth motion reaches
/// `h` frames ahead (clamped at the episode end), at every tracked step.
#[test]
fn privileged_motion_looks_the_configured_horizon_ahead() {
    use host_train::rl::env::vo_env::Episode;
    let seq = office_validation_sequence();
    let poses = seq.poses().to_vec();
    let n = poses.len();
    for horizon in [1usize, 4] {
        let env_config = VoEnvConfig {
            privileged_horizon: horizon,
            ..VoEnvConfig::default()
        };
        let mut env = VoEnv::replaying(
            Episode::Rendered(seq.clone()),
            env_config,
            vo_core::Config::default(),
        );
        env.reset();
        let mut checked = 0;
        for _ in 0..n {
            let s = env.step_with(None);
            if let Some((t, _, _)) = env.current() {
                let ahead = (t + horizon).min(n - 1);
                let rel = poses[t].inverse() * poses[ahead];
                let p = s.observation.privileged;
                for k in 0..3 {
                    assert!(
                        (f64::from(p[1 + k]) - rel.translation[k]).abs() < 1e-5,
                        "horizon {horizon}, frame {t}: {p:?} vs {:?}",
                        rel.translation
                    );
                }
                checked += 1;
            }
            if s.done {
                break;
            }
        }
        assert!(
            checked >= 10,
            "horizon {horizon}: only {checked} tracked steps"
        );
    }
}

/// The action of a step is the keyframe decision of the frame its
/// observation showed (tracked, not yet decided): a keyframe requested
/// there is inserted at that frame, so the next observation counts one
/// frame since the keyframe, and an observation before the decision never
/// shows a keyframe of its own frame.
#[test]
fn the_action_decides_on_the_frame_the_observation_showed() {
    let Some(frames) = kitti_frames(40) else {
        return;
    };
    let config = VoEnvConfig {
        clip_frames: 40,
        ..VoEnvConfig::default()
    };
    let mut env = VoEnv::new(
        Arc::new(vec![frames]),
        config,
        vo_core::Config::default(),
        1,
    );
    let mut obs = env.reset();
    let mut checked = 0;
    for k in 0..39 {
        // keyframes on every other valid step
        let action = Action {
            keyframe: k % 2,
            grid: 1,
        };
        let was_valid = obs.valid;
        let s = env.step(action);
        if was_valid {
            assert_eq!(s.info.keyframe_inserted, action.keyframe == 1, "step {k}");
            if s.observation.valid {
                // map_stats[1]: frames since the last keyframe, this one included
                let since = s.observation.stats[1];
                if action.keyframe == 1 {
                    assert_eq!(since, 1.0, "step {k}");
                } else {
                    assert!(since >= 2.0, "step {k}: {since}");
                }
                checked += 1;
            }
        }
        if s.done {
            break;
        }
        obs = s.observation;
    }
    assert!(checked >= 15, "{checked} checked steps");
}

/// Ablations (`[vo.env.ablation]`): without keypoints the observations
/// carry none, without the privileged critic its inputs are zero, and an
/// ablated action changes nothing: the episode (keyframes, rewards,
/// estimated poses) is the same whatever the agent outputs on that head,
/// the keyframes charged being the rule's.
#[test]
fn an_ablated_input_is_empty_and_an_ablated_action_changes_nothing() {
    use host_train::ablation::Ablation;
    use host_train::rl::env::vo_env::Episode;
    let seq = office_validation_sequence();
    type Trace = Vec<(bool, f32, Option<[f64; 3]>, usize, [f32; 7])>;
    let run = |ablation: Ablation, action: Action| -> Trace {
        let env_config = VoEnvConfig {
            ablation,
            ..VoEnvConfig::default()
        };
        let mut env = VoEnv::replaying(
            Episode::Rendered(seq.clone()),
            env_config,
            vo_core::Config::default(),
        );
        env.reset();
        let mut trace = Vec::new();
        for _ in 0..seq.len() {
            let s = env.step(action);
            let pose = env.current().map(|(_, p, _)| {
                let t = p.translation;
                [t.x, t.y, t.z]
            });
            trace.push((
                s.info.keyframe_inserted,
                s.reward,
                pose,
                s.observation.keypoints.len(),
                s.observation.privileged,
            ));
            if s.done {
                break;
            }
        }
        trace
    };
    let act = |keyframe, grid| Action { keyframe, grid };
    let full = Ablation::FULL;
    let (never, always) = (run(full, act(0, 2)), run(full, act(1, 2)));
    let keyframes = |t: &Trace| t.iter().filter(|s| s.0).count();
    let tracked = always.iter().filter(|s| s.2.is_some()).count();
    eprintln!("{} steps, {tracked} tracked", always.len());
    assert!(
        keyframes(&always) > keyframes(&never) + 3,
        "the full agent's keyframe action acts: {} vs {}",
        keyframes(&always),
        keyframes(&never)
    );
    assert!(always.iter().any(|s| s.3 > 0), "keypoints are observed");
    assert!(
        always.iter().any(|s| s.4.iter().any(|&p| p != 0.0)),
        "privileged values are observed"
    );

    let no_kf = Ablation::parse("no-keyframe").unwrap();
    assert_eq!(run(no_kf, act(0, 2)), run(no_kf, act(1, 2)));
    let no_grid = Ablation::parse("no-grid").unwrap();
    assert_eq!(run(no_grid, act(1, 0)), run(no_grid, act(1, 4)));
    assert_ne!(
        run(full, act(1, 0)),
        run(full, act(1, 4)),
        "the full agent's grid action acts"
    );

    let blind = run(Ablation::parse("no-keypoints").unwrap(), act(1, 2));
    assert!(
        blind.iter().all(|s| s.3 == 0),
        "no keypoint reaches the actor"
    );
    let no_priv = run(Ablation::parse("no-privileged").unwrap(), act(1, 2));
    assert!(no_priv.iter().all(|s| s.4 == [0.0; 7]));
    // what the actor sees does not change what the VO does
    let vo_part = |t: &Trace| t.iter().map(|s| (s.0, s.2)).collect::<Vec<_>>();
    assert_eq!(vo_part(&blind), vo_part(&always));
    assert_eq!(vo_part(&no_priv), vo_part(&always));
}
