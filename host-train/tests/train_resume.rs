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
