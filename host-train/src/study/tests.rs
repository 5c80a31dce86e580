use std::path::PathBuf;

use vo_core::{Se3, Stage, Vec3};

use super::hard::{hard_seed, hard_specs, hard_world, HARD_MAX, HARD_SEED_BASE};
use super::protocol::{frames_until_failure, prefix, ActionUsage};
use super::*;
use crate::runner::FrameRow;
use crate::synth::suites::SUITE_SEED_BASE;
use crate::synth::TRAIN_SEED_END;

fn data() -> Option<PathBuf> {
    ["../shared/data", "../../shared/data"]
        .iter()
        .map(PathBuf::from)
        .find(|d| d.join("trajectories").is_dir())
}

#[test]
fn hard_seeds_are_outside_training_and_validation() {
    for k in (0..64).chain([HARD_MAX - 1]) {
        let (w, seed) = (hard_world(k), hard_seed(k));
        assert!(seed >= HARD_SEED_BASE);
        assert!(
            SynthSpec::training(w, seed, 10).is_err(),
            "{seed}: training"
        );
        assert!(
            SynthSpec::validation(w, seed, 10).is_err(),
            "{seed}: validation"
        );
        assert!(!hard::is_training_or_validation_seed(seed));
    }
    assert!(hard_specs(HARD_MAX + 1, 100).is_err());
    // every training/validation range a shipped config names lies below
    let mut checked = 0;
    let mut dirs = vec![PathBuf::from("../configs"), PathBuf::from("../models")];
    let mut files = Vec::new();
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "toml") {
                files.push(path);
            }
        }
    }
    for path in files {
        let doc: toml::Table = std::fs::read_to_string(&path).unwrap().parse().unwrap();
        let Some(synth) = doc
            .get("vo")
            .and_then(|v| v.get("synth"))
            .and_then(|s| s.as_table())
        else {
            continue;
        };
        let int = |k: &str, d: i64| synth.get(k).and_then(|v| v.as_integer()).unwrap_or(d);
        let v0 = int("validation_seed", TRAIN_SEED_END as i64) as u64;
        let v1 = v0 + int("validation_sequences", 8) as u64;
        assert!(
            v1 <= HARD_SEED_BASE,
            "{}: validation reaches {v1}",
            path.display()
        );
        if let Some(t) = synth.get("train_seeds").and_then(|t| t.as_array()) {
            let end = t[1].as_integer().unwrap() as u64;
            assert!(end <= TRAIN_SEED_END, "{}", path.display());
        }
        checked += 1;
    }
    assert!(checked >= 3, "found only {checked} configs with [vo.synth]");
    // and every suite seed differs from every hard seed
    let hard: Vec<u64> = hard_specs(64, 10)
        .unwrap()
        .iter()
        .map(|(_, s)| s.seed)
        .collect();
    match data() {
        Some(d) => {
            for suite in Suite::ALL {
                for (name, spec) in suite.specs(&d).unwrap() {
                    assert!(spec.seed >= SUITE_SEED_BASE, "{name}");
                    assert!(
                        spec.seed < SUITE_SEED_BASE + hard::SUITE_SEED_SPAN,
                        "{name}"
                    );
                    assert!(!hard.contains(&spec.seed), "{name}");
                }
            }
        }
        None => eprintln!("suite seeds not listed: ../shared/data absent"),
    }
}

fn row(frame: usize, stage: Stage, keyframe: bool, cell: u16) -> FrameRow {
    FrameRow {
        frame,
        timestamp: frame as f64 * 0.1,
        stage,
        keyframe,
        grid_cell_px: cell,
        tracked: 0,
        inliers: 0,
        landmarks: 0,
        lost: 0,
        promoted: 0,
        seeds_dropped: 0,
        ms: 1.0,
        failure: None,
    }
}

#[test]
fn failure_prefix_and_usage_follow_the_rows() {
    let mut rows: Vec<FrameRow> = (0..10)
        .map(|i| row(i, Stage::Tracking, i % 3 == 0, [20, 25, 33][i % 3]))
        .collect();
    assert_eq!(frames_until_failure(&rows), 10);
    rows[6].stage = Stage::Lost;
    rows[8].stage = Stage::Lost;
    assert_eq!(frames_until_failure(&rows), 6, "the first reset counts");
    let stamps: Vec<f64> = rows.iter().map(|r| r.timestamp).collect();
    let est = Trajectory::new(
        vec![0.0, 0.1, 0.2, 0.5, 0.7, 0.9],
        (0..6)
            .map(|i| Se3::new(vo_core::So3::identity(), Vec3::new(i as f64, 0.0, 0.0)))
            .collect(),
    )
    .unwrap();
    assert_eq!(prefix(&est, &stamps, 6).stamps, vec![0.0, 0.1, 0.2, 0.5]);
    assert_eq!(prefix(&est, &stamps, 0).len(), 0);
    assert_eq!(prefix(&est, &stamps, 10).len(), 6);
    // agent steps at frames 1, 2, 3, 4 (and a stamp no row has)
    let t = |i: usize| rows[i].timestamp;
    let u = ActionUsage::of(&rows, &[t(1), t(2), t(3), 0.35, t(4)]);
    assert_eq!(u.steps, 4);
    assert_eq!(u.keyframe_yes, 1, "frame 3");
    assert_eq!(u.cells, [1, 2, 0, 0, 0]);
    assert_eq!(u.other_cell, 1, "33 px is no agent cell");
    let mut sum = u;
    sum.add(&u);
    assert_eq!((sum.steps, sum.cells[1]), (8, 4));
}

#[test]
fn study_files_are_checked() {
    let parse = |t: &str| -> std::result::Result<StudyConfig, String> {
        let c: StudyConfig = toml::from_str(t).map_err(|e| e.to_string())?;
        c.check().map(|()| c)
    };
    let one = "[[policy]]\nname = \"a\"\npolicy = \"never\"\n";
    assert!(parse(one).is_ok());
    assert!(parse("[study]\nhard_sequences = 1\n").is_err(), "no policy");
    let twice = format!("{one}{one}");
    assert!(parse(&twice).unwrap_err().contains("twice"));
    let agent = format!("[study]\nagent = \"b\"\n{one}");
    assert!(parse(&agent).unwrap_err().contains("`b`"));
    let suite = format!("[study]\nsuites = [\"nope\"]\n{one}");
    assert!(parse(&suite).unwrap_err().contains("nope"));
    let no_prefix = "[[policy]]\nname = \"a\"\npolicy = \"never\"\nprefix = false\n";
    assert!(parse(no_prefix).is_err());
    assert!(parse("[[policy]]\nname = \"a\"\npolicy = \"never\"\ntypo = 1\n").is_err());
    // policies resolve before anything runs: a bad one names itself
    let bad = parse("[[policy]]\nname = \"x\"\npolicy = \"sometimes\"\n").unwrap();
    let err = prepare(&bad).unwrap_err().to_string();
    assert!(err.contains("`x`") && err.contains("sometimes"), "{err}");
    // an ablation is checked when the file is read, and applies to blobs only
    let typo = parse("[[policy]]\nname = \"a\"\npolicy = \"never\"\nablation = \"no-critic\"\n");
    let e = typo.unwrap_err();
    assert!(e.contains("`a`") && e.contains("no-critic"), "{e}");
    let builtin =
        parse("[[policy]]\nname = \"a\"\npolicy = \"never\"\nablation = \"no-grid\"\n").unwrap();
    let e = prepare(&builtin).unwrap_err().to_string();
    assert!(e.contains("agent blobs only"), "{e}");
    // the shipped study file loads and names existing blobs and configs
    let shipped = StudyConfig::load(std::path::Path::new("../configs/study.toml")).unwrap();
    assert!(shipped.study.hard_sequences >= 16);
    for p in &shipped.policy {
        if let Some(c) = &p.config {
            assert!(PathBuf::from("..").join(c).is_file(), "{}", c.display());
        }
        if p.policy.contains('/') {
            assert!(
                PathBuf::from("..").join(&p.policy).is_file(),
                "{}",
                p.policy
            );
        }
    }
}

/// The shipped study file's policies on a short subset, through the CLI.
#[test]
fn study_end_to_end_on_a_tiny_subset() {
    let dir = std::env::temp_dir().join(format!("rlvo-study-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let data = data();
    let data_line = match &data {
        Some(d) => format!("data = {:?}\n", d.display().to_string()),
        None => {
            eprintln!("suites and KITTI 07 skipped: ../shared/data absent");
            "data = \"no-such-dir\"\n".into()
        }
    };
    let toml = format!(
        "[study]\n{data_line}suites = [\"euroc-motion\"]\nsequences_per_suite = 1\n\
         hard_sequences = 2\nhard_frames = 30\nmax_frames = 40\nagent = \"agent int8\"\n\
         reference = \"SVO grid\"\n\
         [[policy]]\nname = \"SVO defaults\"\npolicy = \"heuristic-svo\"\n\
         [[policy]]\nname = \"SVO grid\"\npolicy = \"heuristic-svo\"\nconfig = \"../configs/heuristic_svo_grid.toml\"\n\
         [[policy]]\nname = \"DSO defaults\"\npolicy = \"heuristic-dso\"\n\
         [[policy]]\nname = \"always\"\npolicy = \"always\"\nprefix = false\n\
         [[policy]]\nname = \"never\"\npolicy = \"never\"\nprefix = false\n\
         [[policy]]\nname = \"random\"\npolicy = \"random\"\nprefix = false\n\
         [[policy]]\nname = \"agent int8\"\npolicy = \"../models/agent_vo_int8.postcard\"\nconfig = \"../configs/heuristic_svo_grid.toml\"\n\
         [[policy]]\nname = \"no grid\"\npolicy = \"../models/agent_vo_int8.postcard\"\nconfig = \"../configs/heuristic_svo_grid.toml\"\nablation = \"no-grid\"\nprefix = false\n"
    );
    let cfg_path = dir.join("study.toml");
    std::fs::write(&cfg_path, toml).unwrap();
    let out = dir.join("docs/study.md");
    let json = dir.join("study.json");
    let args = crate::cli::study::StudyArgs {
        config: cfg_path.clone(),
        out: out.clone(),
        json: Some(json.clone()),
        jobs: 2,
        quiet: true,
    };
    crate::cli::study::run(&args).unwrap();
    let md = std::fs::read_to_string(&out).unwrap();
    let leftovers: Vec<_> = std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "only the document: {leftovers:?}");
    for h in [
        "## Summary",
        "## Targets: agent int8 against SVO grid",
        "## hard-random",
    ] {
        assert!(md.contains(h), "{h}\n{md}");
    }
    let cfg = StudyConfig::load(&cfg_path).unwrap();
    let r = super::run(&cfg, 1, false).unwrap();
    let set = |n: &str| r.sets.iter().find(|s| s.name == n).unwrap();
    let hard = set(HARD_SET);
    assert_eq!(hard.sequences.len(), 2);
    assert_eq!(r.hard_seeds, vec![HARD_SEED_BASE, HARD_SEED_BASE + 1]);
    if data.is_some() {
        assert!(md.contains("## euroc-motion") && md.contains("## kitti07-real"));
        assert_eq!(set("euroc-motion").sequences.len(), 1);
        assert_eq!(set(KITTI07_SET).sequences[0].frames, 40);
    } else {
        assert!(set(KITTI07_SET).skipped.is_some());
    }
    for s in r.sets.iter().filter(|s| s.skipped.is_none()) {
        for q in &s.sequences {
            assert!(q.frames <= 40);
            let prefix_min = q
                .runs
                .iter()
                .zip(&r.prefix)
                .filter(|(_, &p)| p)
                .map(|(run, _)| run.frames_until_failure)
                .min()
                .unwrap();
            assert_eq!(q.common_prefix_frames, prefix_min, "{}", q.name);
            for (p, run) in q.runs.iter().enumerate() {
                let name = &r.policies[p];
                if !run.result.completed {
                    assert!(run.result.resets > 0 || run.result.tracked == 0);
                }
                assert!(run.frames_until_failure <= q.frames);
                if run.result.completed {
                    assert_eq!(run.frames_until_failure, q.frames, "{name} {}", q.name);
                    assert_eq!(run.ate_to_failure_m.is_some(), run.result.tracked >= 3);
                }
                let u = run.usage;
                assert_eq!(u.cells.iter().sum::<usize>() + u.other_cell, u.steps);
                match name.as_str() {
                    "never" => assert_eq!(u.keyframe_yes, 0, "{}", q.name),
                    "always" => assert_eq!(u.keyframe_yes, u.steps, "{}", q.name),
                    // the rules keep their configured cell
                    "SVO grid" => assert_eq!(u.cells[1], u.steps),
                    _ => {}
                }
                // the paper's table prints "-" for every failed run
                let cell = if run.result.completed {
                    format!("{:.4}", run.ate_to_failure_m.unwrap_or(f64::NAN))
                } else {
                    "-".into()
                };
                let line = md
                    .lines()
                    .find(|l| l.starts_with(&format!("| {} |", q.name)))
                    .unwrap();
                let cols: Vec<&str> = line.split('|').map(str::trim).collect();
                if run.result.tracked >= 3 || !run.result.completed {
                    assert_eq!(cols[p + 2], cell, "{name} {}: {line}", q.name);
                }
            }
        }
    }
    // only the blob is learned; a constant learned grid head is called out
    assert_eq!(
        r.learned,
        [false, false, false, false, false, false, true, true]
    );
    assert_eq!(
        r.ablations[7].map(|a| a.label()).as_deref(),
        Some("no-grid")
    );
    assert!(r.ablations[..7].iter().all(Option::is_none));
    // the ablation without the grid action keeps the configured cell, and
    // its row says whether it is worse than the full agent, recomputed here
    assert!(
        md.contains("no grid: grid action removed by the ablation: the configured cell, 25 px"),
        "{md}"
    );
    assert!(!md.contains("no grid: the grid head is constant"), "{md}");
    let done = |p: usize| -> usize {
        r.sets
            .iter()
            .flat_map(|s| &s.sequences)
            .filter(|q| q.runs[p].result.completed)
            .count()
    };
    let pairs: Vec<(f64, f64)> = r
        .sets
        .iter()
        .flat_map(|s| &s.sequences)
        .filter_map(|q| q.pair_prefix_ate(7, 6))
        .collect();
    let m = |f: fn(&(f64, f64)) -> f64| pairs.iter().map(f).sum::<f64>() / pairs.len() as f64;
    let worse = done(7) < done(6) || (!pairs.is_empty() && m(|p| p.0) > m(|p| p.1));
    let row = md
        .lines()
        .find(|l| l.starts_with("| no grid | no-grid |"))
        .unwrap_or_else(|| panic!("{md}"));
    assert!(md.contains("## Ablations against agent int8"));
    assert!(
        row.contains(&format!("| {} vs {} |", done(7), done(6))),
        "{row}"
    );
    assert!(
        row.ends_with(if worse { "| yes |" } else { "| **no** |" }),
        "{row}"
    );
    let mut agent = ActionUsage::default();
    for q in r.sets.iter().flat_map(|s| &s.sequences) {
        agent.add(&q.runs[6].usage);
    }
    let constant = agent.cells.iter().any(|&c| c > 0 && c == agent.steps);
    assert_eq!(
        md.contains("agent int8: the grid head is constant"),
        constant,
        "{agent:?}"
    );
    // random draws both keyframe decisions and several cells over the study
    let mut u = ActionUsage::default();
    for s in &r.sets {
        for q in &s.sequences {
            u.add(&q.runs[5].usage);
        }
    }
    assert!(u.steps >= 20, "{u:?}");
    assert!(u.keyframe_yes > 0 && u.keyframe_yes < u.steps, "{u:?}");
    assert!(u.cells.iter().filter(|&&c| c > 0).count() >= 3, "{u:?}");
    // deterministic: the CLI's run (2 threads) scored the same (timings aside)
    fn untimed(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.remove("ms_per_frame");
                m.remove("decide_us");
                m.values_mut().for_each(untimed);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(untimed),
            _ => {}
        }
    }
    // (JSON text keeps f64 to about 1e-16 relative, not bit for bit)
    fn close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
        use serde_json::Value::{Array, Number, Object};
        match (a, b) {
            (Number(x), Number(y)) => {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                (x - y).abs() <= 1e-12 * x.abs().max(y.abs())
            }
            (Array(x), Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(p, q)| close(p, q)),
            (Object(x), Object(y)) => {
                x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
            }
            _ => a == b,
        }
    }
    let mut first: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let mut second = serde_json::to_value(&r).unwrap();
    untimed(&mut first);
    untimed(&mut second);
    assert!(close(&first, &second), "the two runs differ");
    let _ = std::fs::remove_dir_all(&dir);
}
