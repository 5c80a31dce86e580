//! End-to-end tests of `rlvo eval`, `rlvo plot` and `rlvo demo` (the binary).

use std::path::PathBuf;
use std::process::Command;

use host_train::perturb::{perturbed_copy, Perturbation};
use host_train::Trajectory;
use vo_core::{Se3, So3, Vec3};

fn temp(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("rlvo_cli_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

fn rlvo(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rlvo"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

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
    assert!(
        stdout.contains("ATE (Sim3)") && stdout.contains("ms/frame"),
        "{stdout}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
    assert!(json["ate"]["rmse"].as_f64().unwrap() < 0.2);
    let stats = std::fs::read_to_string(dir.join("stats.csv")).unwrap();
    assert_eq!(stats.lines().count(), 31);
    assert!(stats.contains("Tracking"));
    assert!(image::open(dir.join("trajectory.png")).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}
