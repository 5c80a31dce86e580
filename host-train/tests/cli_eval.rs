//! End-to-end tests of `rlvo eval`, `rlvo plot`, `rlvo demo`, `rlvo run --suite`
//! and `rlvo grid-search` (the binary).

mod support;

use std::path::PathBuf;

use host_train::perturb::{perturbed_copy, Perturbation};
use host_train::Trajectory;
use support::{rlvo, temp};
use vo_core::{Se3, So3, Vec3};

fn drive() -> Trajectory {
    let mut t = Trajectory::default();
    for i in 0..120 {
        let a = i as f64 * 0.05;
        t.stamps.push(i as f64 * 0.1);
        t.poses.push(Se3::new(
            So3::exp(&Vec3::new(0.0, 0.3 * a, 0.0)),
            Vec3::new(20.0 * a.sin(), 0.2 * a, 15.0 * a),
        ));
    }
    t
}

#[test]
fn eval_writes_json_matching_the_library_and_plot_writes_png() {
    let dir = temp("eval");
    let gt = drive();
    let est = perturbed_copy(&gt, &Perturbation::default(), 3);
    let (g, e, j) = (dir.join("gt.txt"), dir.join("est.txt"), dir.join("r.json"));
    gt.write_tum(&g).unwrap();
    est.write_tum(&e).unwrap();
    let (ok, stdout, stderr) = rlvo(&[
        "eval",
        "--gt",
        g.to_str().unwrap(),
        "--est",
        e.to_str().unwrap(),
        "--align",
        "se3",
        "--json",
        j.to_str().unwrap(),
        "--drift-lengths",
        "5,10",
    ]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("ATE trans (m)") && stdout.contains("drift over"),
        "{stdout}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&j).unwrap()).unwrap();
    let cfg = host_train::eval::EvalConfig {
        alignment: host_train::eval::Alignment::Se3,
        drift_lengths: host_train::eval::DriftLengths::Fixed(vec![5.0, 10.0]),
        ..Default::default()
    };
    let gt_back = Trajectory::read_tum(&g).unwrap();
    let est_back = Trajectory::read_tum(&e).unwrap();
    let lib = host_train::eval::evaluate(&gt_back, &est_back, &cfg).unwrap();
    // serde_json parses floats to within an ulp or so
    assert!((json["ate"]["rmse"].as_f64().unwrap() - lib.ate.rmse).abs() < 1e-12 * lib.ate.rmse);
    assert_eq!(json["alignment"]["kind"], "se3");
    assert_eq!(json["associated"].as_u64().unwrap() as usize, est.len());
    assert_eq!(json["drift"]["lengths"][1].as_f64().unwrap(), 10.0);

    // the same pair as KITTI files, associated by frame index
    let (gk, ek) = (dir.join("gt_kitti.txt"), dir.join("est_kitti.txt"));
    gt.write_kitti(&gk).unwrap();
    gt.write_kitti(&ek).unwrap();
    let (ok, stdout, stderr) = rlvo(&[
        "eval",
        "--gt",
        gk.to_str().unwrap(),
        "--est",
        ek.to_str().unwrap(),
        "--format",
        "kitti",
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("completion 100.0 %"), "{stdout}");

    let png = dir.join("p.png");
    let (ok, _, stderr) = rlvo(&[
        "plot",
        "--gt",
        g.to_str().unwrap(),
        "--est",
        e.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(image::open(&png).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_fails_with_file_and_line() {
    let dir = temp("bad");
    let g = dir.join("gt.txt");
    std::fs::write(&g, "0 0 0 0 0 0 0 1\n0.1 0 0 0 0 0 1\n").unwrap();
    let (ok, _, stderr) = rlvo(&[
        "eval",
        "--gt",
        g.to_str().unwrap(),
        "--est",
        g.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        stderr.contains("gt.txt:2: expected 8 columns, found 7"),
        "{stderr}"
    );
    let (ok, _, stderr) = rlvo(&["eval", "--gt", "missing.txt", "--est", "missing.txt"]);
    assert!(!ok && stderr.contains("missing.txt"), "{stderr}");
    let (ok, _, stderr) = rlvo(&["eval", "--gt", "a", "--est", "b", "--align", "affine"]);
    assert!(!ok && stderr.contains("affine"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_runs_the_vo_on_the_built_in_scene() {
    let dir = temp("demo");
    let (ok, stdout, stderr) =
        rlvo(&["demo", "--frames", "30", "--out-dir", dir.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    // one table: the heuristic and the shipped agents (f32, int8)
    assert!(
        stdout.contains("| policy | ATE Sim3 (m) |") && stdout.contains("agent us/decision"),
        "{stdout}"
    );
    let row = |name: &str| {
        stdout
            .lines()
            .find(|l| l.starts_with(&format!("| {name}")))
            .unwrap_or_else(|| panic!("no row {name}:\n{stdout}"))
            .to_string()
    };
    assert!(row("heuristic-svo").ends_with("| - |"), "{stdout}");
    for kind in ["f32", "int8"] {
        let r = row(&format!("agent agent_vo_{kind} ({kind})"));
        let us: f64 = r
            .trim_end_matches(" |")
            .rsplit("| ")
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(us > 0.0, "{r}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
    assert!(json["ate"]["rmse"].as_f64().unwrap() < 0.2);
    for stem in [
        "estimate",
        "estimate_agent_vo_f32",
        "estimate_agent_vo_int8",
    ] {
        let stats = std::fs::read_to_string(dir.join(format!("{stem}.stats.csv"))).unwrap();
        assert_eq!(stats.lines().count(), 31, "{stem}");
        assert!(stats.contains("Tracking"), "{stem}");
    }
    assert!(image::open(dir.join("trajectory.png")).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

fn shared_data() -> Option<PathBuf> {
    ["../shared/data", "../../shared/data"]
        .iter()
        .map(PathBuf::from)
        .find(|d| d.join("trajectories").is_dir())
        .or_else(|| {
            eprintln!("skipping: ../shared/data not found");
            None
        })
}

#[test]
fn run_suite_tables_every_sequence_for_each_policy() {
    let Some(data) = shared_data() else { return };
    let dir = temp("suite");
    let (ok, stdout, stderr) = rlvo(&[
        "run",
        "--suite",
        "tum-motion",
        "--data",
        data.to_str().unwrap(),
        "--policy",
        "heuristic-svo,never,../models/agent_vo_int8.postcard",
        "--max-frames",
        "30",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("| tum-fr1_xyz |"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("suite.json")).unwrap()).unwrap();
    let policies = json["policies"].as_array().unwrap();
    assert_eq!(policies.len(), 3);
    // an agent blob is a policy too, labelled by its file stem
    assert_eq!(policies[2]["policy"], "agent_vo_int8");
    for p in policies {
        let seqs = p["sequences"].as_array().unwrap();
        assert_eq!(seqs.len(), 2);
        let completed = seqs.iter().filter(|s| s["completed"] == true).count();
        assert_eq!(
            p["summary"]["completed"].as_u64().unwrap() as usize,
            completed
        );
        for s in seqs {
            assert_eq!(s["frames"], 30);
            let name = s["sequence"].as_str().unwrap();
            let policy = p["policy"].as_str().unwrap();
            let tum = Trajectory::read_tum(dir.join(policy).join(format!("{name}.tum"))).unwrap();
            assert_eq!(tum.len() as u64, s["tracked"].as_u64().unwrap());
            let stats = std::fs::read_to_string(dir.join(policy).join(format!("{name}.stats.csv")))
                .unwrap();
            assert_eq!(stats.lines().count(), 31);
        }
    }
    // `never` inserts no keyframe after initialisation
    let never = &policies[1]["summary"]["keyframes"];
    let svo = &policies[0]["summary"]["keyframes"];
    assert!(never.as_u64() <= svo.as_u64(), "{never} vs {svo}");
    let md = std::fs::read_to_string(dir.join("suite.md")).unwrap();
    assert!(md.contains("| policy |") && md.contains("## never"), "{md}");
    let (ok, _, stderr) = rlvo(&["run", "--suite", "nope", "--out", dir.to_str().unwrap()]);
    assert!(!ok && stderr.contains("unknown suite"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn grid_search_writes_a_best_config_that_run_reads_back() {
    let dir = temp("grid");
    let (ok, stdout, stderr) = rlvo(&[
        "grid-search",
        "--worlds",
        "office",
        "--seeds",
        "3",
        "--frames",
        "30",
        "--param",
        "svo_min_tracked=60,120",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("| rank |"), "{stdout}");
    let grid: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("grid.json")).unwrap()).unwrap();
    // the base (svo_min_tracked 90) and the two grid values
    assert_eq!(grid["ranked"].as_array().unwrap().len(), 3);
    let toml = std::fs::read_to_string(dir.join("best.toml")).unwrap();
    assert!(toml.contains("[config]"), "{toml}");
    let (ok, stdout, stderr) = rlvo(&[
        "demo",
        "--frames",
        "12",
        "--config",
        dir.join("best.toml").to_str().unwrap(),
        "--out-dir",
        dir.join("demo").to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("demo:"), "{stdout}");
    // validation and suite seeds are not training seeds
    let (ok, _, stderr) = rlvo(&[
        "grid-search",
        "--seeds",
        "1000000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!ok && stderr.contains("training range"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rlvo rl-eval --blob`: the exported network (here the shipped int8
/// blob) scored on a config's held-out synthetic sequences; a corrupt blob
/// is a clear error.
#[test]
fn rl_eval_scores_an_exported_blob() {
    let dir = temp("rl_eval_blob");
    let config = dir.join("eval.toml");
    std::fs::write(
        &config,
        "[run]\nout_dir = \"unused\"\nenv = \"vo\"\n\n[vo.synth]\nworlds = [\"office\"]\nframes = 40\nscale = 0.5\nvalidation_sequences = 1\nvalidation_frames = 40\n",
    )
    .unwrap();
    let blob = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/agent_vo_int8.postcard"
    );
    let cfg = config.to_str().unwrap();
    let (ok, out, err) = rlvo(&["rl-eval", "--config", cfg, "--blob", blob, "--agent-only"]);
    assert!(ok, "{out}\n{err}");
    let line = out.lines().find(|l| l.starts_with("agent")).unwrap_or("");
    assert!(
        line.contains("reward/step") && line.contains("failures"),
        "{out}"
    );
    assert!(line.contains("/1"), "one validation sequence: {line}");

    let bad = dir.join("bad.postcard");
    std::fs::write(&bad, b"not a blob").unwrap();
    let (ok, _, err) = rlvo(&["rl-eval", "--config", cfg, "--blob", bad.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains("bad.postcard"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
