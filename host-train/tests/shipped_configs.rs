//! Every configuration file in the repository (`configs/*.toml`,
//! `configs/experiments/*.toml`, `models/*.toml`) loads: training configs
//! as `rlvo train` reads them (including their VO and synthetic-source
//! sections), VO override files
//! as `rlvo run --config` reads them. Docs and READMEs name these files in
//! commands, so one that no longer parses is a broken command.
#![cfg(feature = "train")]

use std::path::{Path, PathBuf};

use host_train::rl::env::synth_source::SynthEpisodes;
use host_train::rl::learn::train_config::TrainConfig;
use host_train::run_config::{config_and_policy, overrides};

fn tomls(dir: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("{}: {e}", root.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_shipped_config_loads() {
    let files: Vec<PathBuf> = tomls("configs")
        .into_iter()
        .chain(tomls("configs/experiments"))
        .chain(tomls("models"))
        .collect();
    assert!(
        files.len() >= 8,
        "expected the shipped configs, found {files:?}"
    );
    let (mut training, mut vo_files) = (0, 0);
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let doc: toml::Table = text
            .parse()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if doc.contains_key("study")
            || doc.contains_key("sets")
            || doc.contains_key("policies")
            || path.ends_with("study.toml")
        {
            // a study file (policies x held-out sets): resolved by the study's own tests
            continue;
        }
        if doc.contains_key("run") || doc.contains_key("ppo") {
            let (config, _) = TrainConfig::load(path).unwrap_or_else(|e| panic!("{e}"));
            let vo = &config.vo;
            vo.vo_config()
                .unwrap_or_else(|e| panic!("{}: [vo.config]: {e}", path.display()));
            if let Some(synth) = &vo.synth {
                SynthEpisodes::new(synth)
                    .unwrap_or_else(|e| panic!("{}: [vo.synth]: {e}", path.display()));
            }
            training += 1;
        } else {
            let set = overrides(Some(path), &[]).unwrap_or_else(|e| panic!("{e}"));
            config_and_policy("heuristic-svo", "gt", &set)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            vo_files += 1;
        }
    }
    eprintln!("{training} training configs, {vo_files} VO override files");
    assert!(training >= 6 && vo_files >= 2);
}
