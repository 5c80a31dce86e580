//! Architecture dimensions: the compiled constants and their blob-header form.

use serde::{Deserialize, Serialize};

/// Number of fixed map statistics (`vo_core::MAP_STATS`).
pub const N_STATS: usize = vo_core::MAP_STATS;
/// Values per keypoint: (inverse depth or 0, u / W, v / H).
pub const KP_FEATURES: usize = 3;
/// Width of the keypoint encoder and of the attention (`D`).
pub const D_MODEL: usize = 64;
/// Number of learned query tokens (`M`).
pub const N_QUERIES: usize = 4;
/// Number of attention heads.
pub const N_HEADS: usize = 4;
/// Width of one attention head (`D / heads`).
pub const HEAD_DIM: usize = D_MODEL / N_HEADS;
/// Flattened encoder output (`M * D`).
pub const ENC_OUT: usize = N_QUERIES * D_MODEL;
/// Actor input (`24 + M * D`).
pub const ACTOR_IN: usize = N_STATS + ENC_OUT;
/// Width of both hidden actor layers.
pub const HIDDEN: usize = 256;
/// Logits of the keyframe head (0 = no keyframe, 1 = keyframe).
pub const N_KEYFRAME: usize = 2;
/// Logits of the grid-size head (index into the blob's grid table).
pub const N_GRID: usize = 5;
/// All logits: keyframe head first, then the grid head.
pub const N_LOGITS: usize = N_KEYFRAME + N_GRID;
/// Number of (query, head) pairs: one softmax each.
pub const N_QH: usize = N_QUERIES * N_HEADS;
/// Width of the folded first-layer input: the 24 statistics plus, per
/// (query, head), the attention-weighted mean of `(r x, r)` (4 values).
pub const FOLDED_IN: usize = N_STATS + N_QH * (KP_FEATURES + 1);
/// Keypoint capacity used by default (the reference's 180).
pub const DEFAULT_KEYPOINTS: usize = vo_core::report::DEFAULT_KEYPOINTS;

/// Architecture dimensions as stored in a blob header. A blob loads only
/// when they equal [`Dims::COMPILED`] (the model structs are fixed-size);
/// `max_keypoints` is the capacity the policy was trained with and only has
/// to be non-zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    /// Fixed map statistics (24).
    pub n_stats: u16,
    /// Values per keypoint (3).
    pub kp_features: u16,
    /// Encoder / attention width `D` (64).
    pub d_model: u16,
    /// Learned query tokens `M` (4).
    pub n_queries: u16,
    /// Attention heads (4).
    pub n_heads: u16,
    /// Hidden actor width (256).
    pub hidden: u16,
    /// Keyframe-head logits (2).
    pub n_keyframe: u16,
    /// Grid-head logits (5).
    pub n_grid: u16,
    /// Keypoint capacity of the training observations (180).
    pub max_keypoints: u16,
}

impl Dims {
    /// The dimensions this build is compiled for.
    pub const COMPILED: Dims = Dims {
        n_stats: N_STATS as u16,
        kp_features: KP_FEATURES as u16,
        d_model: D_MODEL as u16,
        n_queries: N_QUERIES as u16,
        n_heads: N_HEADS as u16,
        hidden: HIDDEN as u16,
        n_keyframe: N_KEYFRAME as u16,
        n_grid: N_GRID as u16,
        max_keypoints: DEFAULT_KEYPOINTS as u16,
    };

    /// True when every architecture dimension equals the compiled one
    /// (`max_keypoints` may differ but must be non-zero).
    pub fn matches_compiled(&self) -> bool {
        let c = Dims::COMPILED;
        self.n_stats == c.n_stats
            && self.kp_features == c.kp_features
            && self.d_model == c.d_model
            && self.n_queries == c.n_queries
            && self.n_heads == c.n_heads
            && self.hidden == c.hidden
            && self.n_keyframe == c.n_keyframe
            && self.n_grid == c.n_grid
            && self.max_keypoints > 0
    }
}
