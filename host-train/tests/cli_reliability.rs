//! The `rlvo` binary on bad input: a clear error naming the culprit and a
//! non-zero exit, never a crash, a hang, a lost file or a silent result.

mod support;

use std::path::{Path, PathBuf};

use host_train::dataset::GrayImage;
use host_train::Trajectory;
use support::{rlvo, s, temp};
use vo_core::{Se3, So3, Vec3};

/// A KITTI-layout sequence of `n` textured `w x h` frames under `root`.
fn kitti_sequence(root: &Path, n: usize, w: u32, h: u32) -> PathBuf {
    let seq = root.join("sequences/00");
    std::fs::create_dir_all(seq.join("image_0")).unwrap();
    for i in 0..n {
        let data = (0..w * h)
            .map(|p| {
                let (x, y) = (p % w, p / w);
                ((x / 4 + y / 4 + i as u32) % 2 * 150 + 50) as u8
            })
            .collect();
        GrayImage {
            width: w,
            height: h,
            data,
        }
        .write_png(&seq.join(format!("image_0/{i:06}.png")))
        .unwrap();
    }
    let f = 0.9 * w as f64;
    std::fs::write(
        seq.join("calib.txt"),
        format!(
            "P0: {f} 0 {} 0 0 {f} {} 0 0 0 1 0\n",
            w as f64 / 2.0,
            h as f64 / 2.0
        ),
    )
    .unwrap();
    let times: String = (0..n).map(|i| format!("{}\n", i as f64 * 0.1)).collect();
    std::fs::write(seq.join("times.txt"), times).unwrap();
    // ground truth (GT initialisation): sliding sideways 5 cm a frame
    let poses: String = (0..n)
        .map(|i| format!("1 0 0 {} 0 1 0 0 0 0 1 0\n", 0.05 * i as f64))
        .collect();
    std::fs::create_dir_all(root.join("poses")).unwrap();
    std::fs::write(root.join("poses/00.txt"), poses).unwrap();
    seq
}

/// Names of the entries of `dir`.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn record_refuses_sizes_the_firmware_cannot_run() {
    let dir = temp("record_sizes");
    let seq = kitti_sequence(&dir, 2, 128, 100);
    let out = dir.join("out.replay");
    for (w, h) in [
        ("70000", "70000"),
        ("65536", "65536"),
        ("20000", "20000"),
        ("1", "1"),
        ("95", "95"),
        ("306", "92"),
        ("1226", "370"),
        ("0", "120"),
    ] {
        let (ok, _, err) = rlvo(&[
            "record",
            "--dataset",
            s(&seq),
            "--out",
            s(&out),
            "--resize",
            w,
            h,
        ]);
        assert!(!ok, "--resize {w} {h} was accepted");
        assert!(
            err.contains("--resize") && err.contains("96..=320"),
            "{w}x{h}: {err}"
        );
        assert!(!out.exists(), "--resize {w} {h} left a file");
    }
    // a native size the firmware cannot run needs --resize
    let big = kitti_sequence(&dir.join("big"), 1, 400, 120);
    let (ok, _, err) = rlvo(&["record", "--dataset", s(&big), "--out", s(&out)]);
    assert!(
        !ok && err.contains("400x120") && err.contains("--resize"),
        "{err}"
    );
    // and a size it runs is recorded, then runs on the host loop
    let (ok, stdout, err) = rlvo(&[
        "record",
        "--dataset",
        s(&seq),
        "--out",
        s(&out),
        "--resize",
        "120",
        "100",
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("120x100"), "{stdout}");
    let (ok, stdout, err) = rlvo(&["firmware", "--replay", s(&out), "--random-policy", "1"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("totals: frames=2"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn record_keeps_an_existing_replay_when_a_frame_is_bad() {
    // `record` used to empty its output before reading any frame: a bad PNG
    // half-way destroyed an existing replay and left a partial file
    let dir = temp("record_atomic");
    let seq = kitti_sequence(&dir, 4, 128, 100);
    let out = dir.join("seq.replay");
    let (ok, _, err) = rlvo(&["record", "--dataset", s(&seq), "--out", s(&out)]);
    assert!(ok, "{err}");
    let before = std::fs::read(&out).unwrap();
    // frame 2: a valid PNG header (so the size check passes), no image data
    let png = seq.join("image_0/000002.png");
    let bytes = std::fs::read(&png).unwrap();
    std::fs::write(&png, &bytes[..40]).unwrap();
    let (ok, _, err) = rlvo(&["record", "--dataset", s(&seq), "--out", s(&out)]);
    assert!(!ok);
    assert!(err.contains("000002.png"), "{err}");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the old replay was changed"
    );
    assert_eq!(
        entries(&dir),
        ["poses", "seq.replay", "sequences"],
        "a temporary file was left"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn firmware_names_the_blob_when_the_blob_is_bad() {
    let dir = temp("fw_blob");
    let blob = dir.join("bad.blob");
    std::fs::write(&blob, b"RLVA not really a blob").unwrap();
    let (ok, _, err) = rlvo(&["firmware", "--synthetic", "2", "--blob", s(&blob)]);
    assert!(!ok);
    assert!(err.contains("bad.blob") && err.contains("blob"), "{err}");
    assert!(!err.contains("synthetic: replay"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn firmware_refuses_a_synthetic_frame_count_beyond_its_limit() {
    // 100000 used to run "forever"
    let (ok, _, err) = rlvo(&["firmware", "--synthetic", "100000", "--random-policy", "1"]);
    assert!(!ok);
    assert!(
        err.contains("--synthetic") && err.contains("100000") && err.contains("1000"),
        "{err}"
    );
}

#[test]
fn firmware_refuses_a_replay_with_trailing_bytes() {
    let dir = temp("fw_trailing");
    let replay = dir.join("seq.replay");
    let (ok, _, err) = rlvo(&[
        "firmware",
        "--synthetic",
        "2",
        "--random-policy",
        "1",
        "--save-inputs",
        s(&dir),
    ]);
    assert!(ok, "{err}");
    let mut bytes = std::fs::read(&replay).unwrap();
    bytes.extend_from_slice(b"trailing garbage");
    std::fs::write(&replay, &bytes).unwrap();
    let (ok, _, err) = rlvo(&["firmware", "--replay", s(&replay), "--random-policy", "1"]);
    assert!(!ok);
    assert!(
        err.contains("seq.replay") && err.contains("record 3"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_of_a_trajectory_that_never_moves_is_an_error() {
    let dir = temp("eval_degenerate");
    let mut gt = Trajectory::default();
    let mut est = Trajectory::default();
    for i in 0..50 {
        let t = i as f64 * 0.1;
        gt.stamps.push(t);
        gt.poses
            .push(Se3::new(So3::identity(), Vec3::new(t, 0.1 * t, 0.0)));
        est.stamps.push(t);
        est.poses
            .push(Se3::new(So3::identity(), Vec3::new(1.0, 2.0, 3.0)));
    }
    let (g, e) = (dir.join("gt.txt"), dir.join("est.txt"));
    gt.write_tum(&g).unwrap();
    est.write_tum(&e).unwrap();
    let (ok, stdout, err) = rlvo(&["eval", "--gt", s(&g), "--est", s(&e)]);
    assert!(!ok, "reported a score: {stdout}");
    assert!(err.contains("degenerate alignment"), "{err}");
    // naming both files and which one does not move
    let files = format!("{} (--gt) and {} (--est): ", s(&g), s(&e));
    assert!(err.contains(&files), "{err}");
    assert!(
        err.contains("estimated positions are all the same point"),
        "{err}"
    );
    let out = dir.join("plot.png");
    let (ok, _, err) = rlvo(&["plot", "--gt", s(&g), "--est", s(&e), "--out", s(&out)]);
    assert!(!ok && err.contains(&files), "{err}");
    // no pose associated (times 100 s later): the files too
    let late = Trajectory::new(
        gt.stamps.iter().map(|t| t + 100.0).collect(),
        gt.poses.clone(),
    )
    .unwrap();
    late.write_tum(&e).unwrap();
    let (ok, _, err) = rlvo(&["eval", "--gt", s(&g), "--est", s(&e)]);
    assert!(!ok && err.contains(&files), "{err}");
    assert!(err.contains("only 0 poses associated"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_that_never_tracks_exits_non_zero() {
    // it used to exit 0 with an empty trajectory and no warning
    let dir = temp("run_notrack");
    let seq = kitti_sequence(&dir, 3, 128, 100);
    let out = dir.join("est.txt");
    let (ok, _, err) = rlvo(&[
        "run",
        "--dataset",
        s(&seq),
        "--out",
        s(&out),
        "--max-frames",
        "0",
    ]);
    assert!(!ok && err.contains("never tracked"), "{err}");
    assert!(err.contains("--allow-no-tracking"), "{err}");
    assert!(out.exists(), "the outputs are still written");
    let (ok, _, err) = rlvo(&[
        "run",
        "--dataset",
        s(&seq),
        "--out",
        s(&out),
        "--max-frames",
        "0",
        "--allow-no-tracking",
    ]);
    assert!(ok, "{err}");
    // identical frames: nothing to track either
    for i in 0..3 {
        GrayImage {
            width: 128,
            height: 100,
            data: vec![90; 128 * 100],
        }
        .write_png(&seq.join(format!("image_0/{i:06}.png")))
        .unwrap();
    }
    let (ok, _, err) = rlvo(&["run", "--dataset", s(&seq), "--out", s(&out)]);
    assert!(!ok && err.contains("never tracked"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ground_truth_init_without_ground_truth_names_the_dataset_and_the_alternative() {
    let dir = temp("run_nogt");
    let seq = kitti_sequence(&dir, 3, 128, 100);
    std::fs::remove_file(dir.join("poses/00.txt")).unwrap();
    let out = dir.join("est.txt");
    let (ok, _, err) = rlvo(&["run", "--dataset", s(&seq), "--out", s(&out)]);
    assert!(!ok);
    assert!(
        err.contains("sequences/00") && err.contains("--init own"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn config_file_errors_name_the_file_and_line_not_the_set_flag() {
    let dir = temp("config_file");
    let cfg = dir.join("best.toml");
    std::fs::write(
        &cfg,
        "# overrides\n[config]\nsvo_min_tracked = 60\nmin_tracked = -5\n",
    )
    .unwrap();
    let (ok, _, err) = rlvo(&["demo", "--config", s(&cfg)]);
    assert!(!ok);
    let at = format!(
        "{}:4: min_tracked = -5: must be a whole number in 0..=65535",
        s(&cfg)
    );
    assert!(err.contains(&at), "{err}");
    assert!(!err.contains("--set"), "{err}");
    // not a number, and not a table: the file and the line too
    std::fs::write(&cfg, "[config]\nsvo_min_tracked = \"sixty\"\n").unwrap();
    let (ok, _, err) = rlvo(&["demo", "--config", s(&cfg)]);
    assert!(!ok && err.contains(&format!("{}:2:", s(&cfg))), "{err}");
    assert!(err.contains("`svo_min_tracked` must be a number"), "{err}");
    std::fs::write(&cfg, "\nconfig = 3\n").unwrap();
    let (ok, _, err) = rlvo(&["demo", "--config", s(&cfg)]);
    assert!(!ok && err.contains(&format!("{}:2:", s(&cfg))), "{err}");
    // a --set value after a good file is blamed on the flag
    std::fs::write(&cfg, "[config]\nsvo_min_tracked = 60\n").unwrap();
    let (ok, _, err) = rlvo(&["demo", "--config", s(&cfg), "--set", "max_lost=1.5"]);
    assert!(!ok, "{err}");
    assert!(
        err.contains("--set max_lost=1.5: must be a whole number in 0..=65535"),
        "{err}"
    );
    assert!(!err.contains("best.toml"), "{err}");
}

#[test]
fn set_errors_name_the_key_the_value_and_what_is_allowed() {
    for (set, text) in [
        (
            "min_tracked=-5",
            "--set min_tracked=-5: must be a whole number in 0..=65535",
        ),
        (
            "grid_cell_px=31",
            "--set grid_cell_px=31: must be one of the grid cell sizes 20, 25, 30, 35, 40",
        ),
        (
            "grid_size=20",
            "--set grid_size=20: unknown VO configuration name (known: grid_cell_px,",
        ),
        ("huber_px=abc", "--set huber_px=abc: not a number"),
        ("huber_px", "--set huber_px: expected NAME=VALUE"),
    ] {
        let (ok, _, err) = rlvo(&["demo", "--set", set]);
        assert!(!ok && err.contains(text), "{set}: {err}");
    }
}
