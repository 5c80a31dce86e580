//! Ablations of the agent (the reference's ablation table): a part of its
//! input or of its action taken away, the same way where it is trained
//! (`[vo.env.ablation]` of a training configuration) and where it is
//! evaluated (a study policy's `ablation`, `rlvo run --ablation`), so an
//! ablated agent is always scored as it was trained.
//!
//! | field | `false` means |
//! | --- | --- |
//! | `keypoints` | the actor sees the map statistics only: no keypoint reaches the encoder (its output is zero) |
//! | `privileged` | the critic sees no privileged ground truth (its 7 inputs are zero) |
//! | `keyframe_action` | the VO's rule inserts keyframes at every step; the keyframe head is out of the loss |
//! | `grid_action` | the VO detects with its configured cell at every step; the grid head is out of the loss |

use serde::{Deserialize, Serialize};
use vo_core::Decisions;

/// What the agent sees and decides (all `true`: the full agent).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ablation {
    /// The actor sees the keypoints.
    pub keypoints: bool,
    /// The critic sees the privileged ground-truth values.
    pub privileged: bool,
    /// The agent decides keyframes.
    pub keyframe_action: bool,
    /// The agent picks the feature-grid cell.
    pub grid_action: bool,
}

impl Default for Ablation {
    fn default() -> Self {
        Ablation::FULL
    }
}

/// The names `Ablation::parse` reads, each removing one part.
const NAMES: [&str; 4] = ["no-keypoints", "no-privileged", "no-keyframe", "no-grid"];

impl Ablation {
    /// Nothing removed.
    pub const FULL: Ablation = Ablation {
        keypoints: true,
        privileged: true,
        keyframe_action: true,
        grid_action: true,
    };

    /// Whether nothing is removed.
    pub fn is_full(&self) -> bool {
        *self == Ablation::FULL
    }

    /// Whether the agent still decides something (an ablation without
    /// either action leaves nothing to learn).
    pub fn check(&self) -> Result<(), String> {
        if self.keyframe_action || self.grid_action {
            Ok(())
        } else {
            Err(
                "ablation: keyframe_action and grid_action are both false: the agent would \
                 decide nothing"
                    .into(),
            )
        }
    }

    /// A comma-separated list of `no-keypoints`, `no-privileged`,
    /// `no-keyframe`, `no-grid` (empty or `none`: the full agent).
    pub fn parse(list: &str) -> Result<Ablation, String> {
        let mut a = Ablation::FULL;
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            match name {
                "none" => {}
                "no-keypoints" => a.keypoints = false,
                "no-privileged" => a.privileged = false,
                "no-keyframe" => a.keyframe_action = false,
                "no-grid" => a.grid_action = false,
                other => {
                    return Err(format!(
                        "unknown ablation `{other}` (one of {}, or none)",
                        NAMES.join(", ")
                    ))
                }
            }
        }
        a.check()?;
        Ok(a)
    }

    /// [`Ablation::parse`] of a `--ablation` command-line value (errors
    /// name the flag).
    pub fn parse_flag(list: &str) -> crate::error::Result<Ablation> {
        Ablation::parse(list)
            .map_err(|e| crate::error::Error::InvalidArgument(format!("--ablation: {e}")))
    }

    /// The removed parts in [`Ablation::parse`]'s names ("none" for the
    /// full agent).
    pub fn label(&self) -> String {
        let removed: Vec<&str> = [
            !self.keypoints,
            !self.privileged,
            !self.keyframe_action,
            !self.grid_action,
        ]
        .iter()
        .zip(NAMES)
        .filter_map(|(&off, n)| off.then_some(n))
        .collect();
        if removed.is_empty() {
            "none".into()
        } else {
            removed.join(",")
        }
    }

    /// The `[vo.env.ablation]` section of a training configuration that
    /// sets this ablation (appended to a run's configuration text by
    /// `rlvo train --ablation`, so its checkpoint records it).
    pub fn toml_section(&self) -> String {
        format!(
            "\n[vo.env.ablation]\nkeypoints = {}\nprivileged = {}\nkeyframe_action = {}\ngrid_action = {}\n",
            self.keypoints, self.privileged, self.keyframe_action, self.grid_action
        )
    }

    /// The run directory of this ablation of a configuration's `out_dir`
    /// (`OUT_DIR-no-keypoints`; unchanged for the full agent).
    pub fn out_dir(&self, out_dir: &std::path::Path) -> std::path::PathBuf {
        if self.is_full() {
            return out_dir.to_path_buf();
        }
        let mut name = out_dir.as_os_str().to_owned();
        name.push(format!("-{}", self.label().replace(',', "-")));
        std::path::PathBuf::from(name)
    }

    /// The actor's observation with what it may not see removed.
    pub fn actor_observation(&self, obs: agent_core::Observation) -> agent_core::Observation {
        if self.keypoints {
            obs
        } else {
            agent_core::Observation::new(obs.stats)
        }
    }

    /// The agent's decisions with the removed actions handed to the VO's
    /// rule and configured cell.
    pub fn decisions(&self, d: Decisions) -> Decisions {
        Decisions {
            keyframe: if self.keyframe_action {
                d.keyframe
            } else {
                None
            },
            grid_cell_px: if self.grid_action {
                d.grid_cell_px
            } else {
                None
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_ones_are_named() {
        for list in [
            "none",
            "no-keypoints",
            "no-privileged",
            "no-keyframe",
            "no-grid",
        ] {
            assert_eq!(Ablation::parse(list).unwrap().label(), list);
        }
        let a = Ablation::parse("no-keypoints, no-grid").unwrap();
        assert!(!a.keypoints && !a.grid_action && a.privileged && a.keyframe_action);
        assert_eq!(a.label(), "no-keypoints,no-grid");
        assert!(Ablation::parse("").unwrap().is_full());
        let e = Ablation::parse("no-critic").unwrap_err();
        assert!(
            e.contains("no-critic") && e.contains("no-privileged"),
            "{e}"
        );
        let e = Ablation::parse("no-keyframe,no-grid").unwrap_err();
        assert!(e.contains("decide nothing"), "{e}");
    }

    #[test]
    fn the_toml_section_reads_back_and_names_the_run_directory() {
        #[derive(Deserialize)]
        struct Vo {
            vo: Env,
        }
        #[derive(Deserialize)]
        struct Env {
            env: Section,
        }
        #[derive(Deserialize)]
        struct Section {
            ablation: Ablation,
        }
        let a = Ablation::parse("no-privileged,no-grid").unwrap();
        let back: Vo = toml::from_str(&a.toml_section()).unwrap();
        assert_eq!(back.vo.env.ablation, a);
        let dir = std::path::Path::new("runs/vo_mixture");
        assert_eq!(
            a.out_dir(dir),
            std::path::PathBuf::from("runs/vo_mixture-no-privileged-no-grid")
        );
        assert_eq!(Ablation::FULL.out_dir(dir), dir);
    }

    #[test]
    fn removed_parts_reach_neither_the_actor_nor_the_vo() {
        let mut obs = agent_core::Observation::new([1.0; vo_core::report::MAP_STATS]);
        assert!(obs.push(0.5, 0.25, 0.75));
        let d = Decisions {
            keyframe: Some(true),
            grid_cell_px: Some(40),
        };
        let full = Ablation::FULL;
        assert_eq!(full.actor_observation(obs.clone()), obs);
        assert_eq!(full.decisions(d), d);
        let a = Ablation::parse("no-keypoints,no-keyframe").unwrap();
        let seen = a.actor_observation(obs.clone());
        assert_eq!(seen.keypoints.len(), 0);
        assert_eq!(seen.stats, obs.stats);
        assert_eq!(
            a.decisions(d),
            Decisions {
                keyframe: None,
                grid_cell_px: Some(40)
            }
        );
        let g = Ablation::parse("no-grid").unwrap().decisions(d);
        assert_eq!(g.keyframe, Some(true));
        assert_eq!(g.grid_cell_px, None);
    }
}
