//! The keyframe heuristics an agent replaces: SVO's rule and DSO's rule.
//! Pure functions of a few per-frame measurements, so they are testable alone.

use crate::config::Config;

/// What the SVO rule looks at.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SvoInputs {
    /// Tracked landmarks in this frame.
    pub tracked: u16,
    /// Frames since the last keyframe.
    pub frames_since_keyframe: u32,
    /// Median pixel disparity of features since the last keyframe.
    pub median_disparity_px: f64,
    /// Whether some keyframe of the map is both nearer than the minimum
    /// distance and seen under less than the minimum angle.
    pub near_keyframe: bool,
}

/// SVO's keyframe rule, in the reference order.
pub fn svo_keyframe(cfg: &Config, i: &SvoInputs) -> bool {
    if i.tracked > cfg.svo_max_tracked {
        return false;
    }
    if i.frames_since_keyframe < cfg.svo_min_frames as u32 {
        return false;
    }
    if i.tracked < cfg.svo_min_tracked {
        return true;
    }
    if i.median_disparity_px < cfg.svo_min_disparity_px {
        return false;
    }
    !i.near_keyframe
}

/// What the DSO rule looks at.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DsoInputs {
    /// Mean squared pixel shift of the landmarks under the translation alone.
    pub flow_t_sq: f64,
    /// Mean squared pixel shift under the full motion.
    pub flow_rt_sq: f64,
    /// Relative exposure (brightness ratio) to the last keyframe.
    pub exposure_ratio: f64,
    /// Tracking residual now and at the first frame after the last keyframe.
    pub residual: f64,
    /// Residual right after the last keyframe.
    pub residual_ref: f64,
    /// Frames since the last keyframe.
    pub frames_since_keyframe: u32,
    /// Image width plus height.
    pub wh: f64,
}

/// DSO's rule: `w_t sqrt(f_t)/(W+H) + w_rt sqrt(f_rt)/(W+H) + w_a |ln a| > threshold`,
/// or the tracking residual grew by the configured factor.
pub fn dso_keyframe(cfg: &Config, i: &DsoInputs) -> bool {
    if i.frames_since_keyframe < cfg.dso_min_frames as u32 {
        return false;
    }
    dso_score(cfg, i) > cfg.dso_threshold
        || (i.residual_ref > 0.0 && i.residual > cfg.dso_residual_factor * i.residual_ref)
}

/// The weighted motion score of the DSO rule.
pub fn dso_score(cfg: &Config, i: &DsoInputs) -> f64 {
    let wh = i.wh.max(1.0);
    let a = if i.exposure_ratio > 0.0 && i.exposure_ratio.is_finite() {
        libm::log(i.exposure_ratio).abs()
    } else {
        0.0
    };
    cfg.dso_w_t * libm::sqrt(i.flow_t_sq.max(0.0)) / wh
        + cfg.dso_w_rt * libm::sqrt(i.flow_rt_sq.max(0.0)) / wh
        + cfg.dso_w_a * a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svo_rule_order() {
        let cfg = Config::default();
        let base = SvoInputs {
            tracked: 120,
            frames_since_keyframe: 5,
            median_disparity_px: 100.0,
            near_keyframe: false,
        };
        assert!(svo_keyframe(&cfg, &base));
        assert!(!svo_keyframe(
            &cfg,
            &SvoInputs {
                tracked: 200,
                ..base
            }
        ));
        assert!(!svo_keyframe(
            &cfg,
            &SvoInputs {
                frames_since_keyframe: 0,
                ..base
            }
        ));
        // few tracked wins over small disparity and nearby keyframes
        let few = SvoInputs {
            tracked: 50,
            median_disparity_px: 1.0,
            near_keyframe: true,
            ..base
        };
        assert!(svo_keyframe(&cfg, &few));
        assert!(!svo_keyframe(
            &cfg,
            &SvoInputs {
                median_disparity_px: 10.0,
                ..base
            }
        ));
        assert!(!svo_keyframe(
            &cfg,
            &SvoInputs {
                near_keyframe: true,
                ..base
            }
        ));
    }

    #[test]
    fn dso_rule_thresholds() {
        let cfg = Config::default();
        let wh = 752.0 + 480.0;
        let still = DsoInputs {
            exposure_ratio: 1.0,
            residual: 1.0,
            residual_ref: 1.0,
            frames_since_keyframe: 3,
            wh,
            ..Default::default()
        };
        assert!(!dso_keyframe(&cfg, &still));
        // translation flow of sqrt(f) = (W+H)/44.8 px reaches the threshold alone
        let d = wh / 44.8 * 1.01;
        assert!(dso_keyframe(
            &cfg,
            &DsoInputs {
                flow_t_sq: d * d,
                ..still
            }
        ));
        assert!(dso_keyframe(
            &cfg,
            &DsoInputs {
                exposure_ratio: 2.0,
                ..still
            }
        ));
        assert!(dso_keyframe(
            &cfg,
            &DsoInputs {
                residual: 2.5,
                ..still
            }
        ));
        assert!(!dso_keyframe(
            &cfg,
            &DsoInputs {
                residual: 2.5,
                frames_since_keyframe: 0,
                ..still
            }
        ));
    }
}
