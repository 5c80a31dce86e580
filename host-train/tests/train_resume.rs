//! `rlvo train` survives `kill -9`: at most one iteration is lost, `--resume`
//! continues from the checkpoint, and the metrics stay one row per iteration.
#![cfg(feature = "train")]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use host_train::rl::export::checkpoint::Checkpoint;
use host_train::rl::learn::ppo::IterationStats;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rlvo-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn iterations_logged(dir: &Path) -> Vec<usize> {
    std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<IterationStats>(l).ok())
        .map(|s| s.iteration)
        .collect()
}

#[test]
fn kill_9_loses_at_most_one_iteration_and_resume_continues() {
    let dir = scratch("resume");
    let run = dir.join("run");
    let config = dir.join("train.toml");
    std::fs::write(
        &config,
        format!(
            "[run]\nout_dir = {:?}\nenv = \"cartpole\"\nvalidate_every = 0\n\n[ppo]\nn_envs = 4\nn_steps = 32\ngamma = 0.99\nepochs = 2\nminibatch_size = 64\niterations = 100000\n",
            run.to_string_lossy()
        ),
    )
    .unwrap();
    let exe = env!("CARGO_BIN_EXE_rlvo");
    let mut child = Command::new(exe)
        .args(["train", "--quiet", "--config"])
        .arg(&config)
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while iterations_logged(&run).len() < 4 {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "training made no progress"
        );
        assert!(child.try_wait().unwrap().is_none(), "trainer exited early");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();

    let logged = iterations_logged(&run);
    let ckpt = Checkpoint::load(&run.join("checkpoint.postcard")).unwrap();
    let done = ckpt.state.iteration;
    // The checkpoint is at most one iteration behind the last logged one.
    assert!(
        done + 1 >= logged.len() && done >= 3,
        "checkpoint {done}, logged {logged:?}"
    );

    let status = Command::new(exe)
        .args([
            "train",
            "--quiet",
            "--resume",
            "--max-iterations",
            "2",
            "--config",
        ])
        .arg(&config)
        .status()
        .unwrap();
    assert!(status.success());
    let after = Checkpoint::load(&run.join("checkpoint.postcard")).unwrap();
    assert_eq!(after.state.iteration, done + 2);
    assert!(after.state.env_steps == (done as u64 + 2) * 4 * 32);
    let logged = iterations_logged(&run);
    assert_eq!(
        logged,
        (0..done + 2).collect::<Vec<_>>(),
        "one row per iteration"
    );
    assert!(run.join("curve.png").exists() && run.join("metrics.csv").exists());

    // The checkpoint exports to a blob agent-core loads.
    let blob_path = dir.join("agent.postcard");
    let status = Command::new(exe)
        .args(["export", "--quant", "f32", "--checkpoint"])
        .arg(run.join("checkpoint.postcard"))
        .arg("--out")
        .arg(&blob_path)
        .status()
        .unwrap();
    assert!(status.success());
    let blob = std::fs::read(&blob_path).unwrap();
    let mut model = Box::new(agent_core::ModelF32::zeroed());
    agent_core::decode_f32(&blob, &mut model).unwrap();
    assert_eq!(
        model.header.provenance.training_steps,
        after.state.env_steps
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_config_is_reported_with_its_line() {
    let dir = scratch("badcfg");
    let config = dir.join("train.toml");
    std::fs::write(
        &config,
        "[run]\nenv = \"cartpole\"\n\n[ppo]\nn_envs = \"many\"\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_rlvo"))
        .args(["train", "--quiet", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("train.toml:5:"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small CartPole `train.toml` in `dir` whose run directory is `dir/run`.
fn small_config(dir: &Path) -> PathBuf {
    let config = dir.join("train.toml");
    std::fs::write(
        &config,
        format!(
            "[run]\nout_dir = {:?}\nenv = \"cartpole\"\nvalidate_every = 0\n\n[ppo]\nn_envs = 2\nn_steps = 16\nepochs = 1\nminibatch_size = 16\niterations = 100\n",
            dir.join("run").to_string_lossy()
        ),
    )
    .unwrap();
    config
}

/// `rlvo ARGS` in `cwd`: (success, stderr).
fn rlvo_in(cwd: &Path, args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rlvo"))
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `rlvo export --checkpoint CKPT --out BLOB` run in `dir`.
fn export(dir: &Path, ckpt: &Path, blob: &Path) -> (bool, String) {
    rlvo_in(
        dir,
        &[
            "export",
            "--checkpoint",
            ckpt.to_str().unwrap(),
            "--out",
            blob.to_str().unwrap(),
        ],
    )
}

fn train(dir: &Path, extra: &[&str]) -> (bool, String) {
    let config = small_config(dir);
    let mut args = vec!["train", "--quiet", "--max-iterations", "1", "--config"];
    args.push(config.to_str().unwrap());
    args.extend_from_slice(extra);
    rlvo_in(dir, &args)
}

#[test]
fn train_refuses_an_existing_run_without_resume_or_overwrite() {
    // a second `train` used to truncate metrics.csv at start-up and replace
    // the checkpoint after one iteration, without a word
    let dir = scratch("refuse");
    let run = dir.join("run");
    assert!(train(&dir, &[]).0);
    let metrics = std::fs::read(run.join("metrics.jsonl")).unwrap();
    let ckpt = std::fs::read(run.join("checkpoint.postcard")).unwrap();
    let (ok, err) = train(&dir, &[]);
    assert!(!ok);
    assert!(
        err.contains("--resume") && err.contains("--overwrite"),
        "{err}"
    );
    assert_eq!(std::fs::read(run.join("metrics.jsonl")).unwrap(), metrics);
    assert_eq!(
        std::fs::read(run.join("checkpoint.postcard")).unwrap(),
        ckpt
    );
    // --resume continues, --overwrite starts over
    assert!(train(&dir, &["--resume"]).0);
    assert_eq!(iterations_logged(&run), [0, 1]);
    assert!(train(&dir, &["--overwrite"]).0);
    assert_eq!(iterations_logged(&run), [0]);
    // --resume without a checkpoint would restart at 0 and drop the metrics
    std::fs::remove_file(run.join("checkpoint.postcard")).unwrap();
    let metrics = std::fs::read(run.join("metrics.csv")).unwrap();
    let (ok, err) = train(&dir, &["--resume"]);
    assert!(!ok && err.contains("checkpoint.postcard"), "{err}");
    assert_eq!(std::fs::read(run.join("metrics.csv")).unwrap(), metrics);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_refuses_a_config_without_out_dir() {
    // an empty configuration used to train with defaults into ./runs/train
    let dir = scratch("noout");
    let config = dir.join("empty.toml");
    std::fs::write(&config, "").unwrap();
    let (ok, err) = rlvo_in(
        &dir,
        &["train", "--quiet", "--config", config.to_str().unwrap()],
    );
    assert!(!ok);
    assert!(
        err.contains("empty.toml") && err.contains("out_dir"),
        "{err}"
    );
    assert!(!dir.join("runs").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn huge_n_envs_is_refused_before_allocating() {
    // n_envs = 1e9 used to ask for 88 GB and abort
    let dir = scratch("nenvs");
    let config = dir.join("train.toml");
    std::fs::write(
        &config,
        format!(
            "[run]\nout_dir = {:?}\nenv = \"cartpole\"\n[ppo]\nn_envs = 1000000000\n",
            dir.join("run").to_string_lossy()
        ),
    )
    .unwrap();
    let (ok, err) = rlvo_in(
        &dir,
        &["train", "--quiet", "--config", config.to_str().unwrap()],
    );
    assert!(!ok);
    assert!(err.contains("n_envs") && err.contains("1024"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn corrupt_checkpoint_is_refused_by_resume_and_export() {
    // flipped weight bytes used to resume and export into a blob with a
    // valid CRC
    let dir = scratch("ckptcrc");
    let run = dir.join("run");
    assert!(train(&dir, &[]).0);
    let path = run.join("checkpoint.postcard");
    let mut bytes = std::fs::read(&path).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x04;
    std::fs::write(&path, &bytes).unwrap();
    let (ok, err) = train(&dir, &["--resume"]);
    assert!(
        !ok && err.contains("checksum") && err.contains("checkpoint.postcard"),
        "{err}"
    );
    let blob = dir.join("agent.postcard");
    let (ok, err) = export(&dir, &path, &blob);
    assert!(!ok && err.contains("checksum"), "{err}");
    assert!(!blob.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_with_missing_or_corrupt_metrics_is_refused() {
    // --resume with metrics.jsonl missing used to cut metrics.csv to its header
    let dir = scratch("metricscrc");
    let run = dir.join("run");
    assert!(train(&dir, &[]).0);
    assert!(train(&dir, &["--resume"]).0);
    let jsonl = run.join("metrics.jsonl");
    let good = std::fs::read_to_string(&jsonl).unwrap();
    let csv = std::fs::read(run.join("metrics.csv")).unwrap();
    std::fs::remove_file(&jsonl).unwrap();
    let (ok, err) = train(&dir, &["--resume"]);
    assert!(!ok && err.contains("metrics.jsonl"), "{err}");
    assert_eq!(std::fs::read(run.join("metrics.csv")).unwrap(), csv);
    // a changed value in a complete line fails its checksum
    let first = good.lines().next().unwrap();
    let at = first.find("\"mean_reward\":").unwrap() + "\"mean_reward\":".len();
    let mut bad = first.to_string();
    bad.insert(at, '9');
    std::fs::write(&jsonl, good.replacen(first, &bad, 1)).unwrap();
    let (ok, err) = train(&dir, &["--resume"]);
    assert!(
        !ok && err.contains("metrics.jsonl:1") && err.contains("checksum"),
        "{err}"
    );
    std::fs::write(&jsonl, &good).unwrap();
    assert!(train(&dir, &["--resume"]).0);
    assert_eq!(iterations_logged(&run), [0, 1, 2]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn version_1_checkpoint_is_refused_by_export_naming_the_file() {
    // version 1 checkpoints (no checksum) used to load and export unverified
    let dir = scratch("ckptv1");
    let path = dir.join("old.postcard");
    let mut bytes = b"RLVOCKPT".to_vec();
    bytes.extend_from_slice(&1u32.to_le_bytes());
    bytes.extend_from_slice(&[0u8; 64]);
    std::fs::write(&path, &bytes).unwrap();
    let blob = dir.join("agent.postcard");
    let (ok, err) = export(&dir, &path, &blob);
    assert!(!ok, "{err}");
    assert!(
        err.contains("old.postcard") && err.contains("format version 1"),
        "{err}"
    );
    assert!(err.contains("--overwrite"), "{err}");
    assert!(!blob.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rlvo train --ablation`: the ablated run trains in its own directory and
/// its checkpoint's configuration records the ablation; a bad name, or an
/// ablation on a configuration that already sets one, is refused.
#[test]
fn an_ablation_trains_in_its_own_directory_and_is_recorded() {
    let dir = scratch("ablation");
    let config = dir.join("train.toml");
    let text = format!(
        "[run]\nout_dir = {:?}\nenv = \"vo\"\nvalidate_every = 0\n\n[ppo]\nn_envs = 2\nn_steps = 4\nepochs = 1\nminibatch_size = 4\niterations = 10\n\n[vo.synth]\nworlds = [\"office\"]\nframes = 8\nscale = 0.25\nvalidation_sequences = 1\nvalidation_frames = 4\n",
        dir.join("run").to_string_lossy()
    );
    std::fs::write(&config, &text).unwrap();
    let cfg = config.to_str().unwrap();
    let args = |a: &'static str| {
        vec![
            "train",
            "--quiet",
            "--max-iterations",
            "1",
            "--config",
            cfg,
            "--ablation",
            a,
        ]
    };
    let (ok, err) = rlvo_in(&dir, &args("no-keypoints"));
    assert!(ok, "{err}");
    assert!(!dir.join("run").exists());
    let ckpt = Checkpoint::load(&dir.join("run-no-keypoints/checkpoint.postcard")).unwrap();
    assert!(
        ckpt.config_toml.contains("[vo.env.ablation]")
            && ckpt.config_toml.contains("keypoints = false"),
        "{}",
        ckpt.config_toml
    );
    let (ok, err) = rlvo_in(&dir, &args("no-critic"));
    assert!(!ok && err.contains("no-critic"), "{err}");
    std::fs::write(
        &config,
        format!("{text}\n[vo.env.ablation]\ngrid_action = false\n"),
    )
    .unwrap();
    let (ok, err) = rlvo_in(&dir, &args("no-keyframe"));
    assert!(!ok && err.contains("already sets"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
