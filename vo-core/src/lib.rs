//! `vo-core`: a monocular keyframe visual odometry for embedded targets.
//!
//! `#![no_std]`, no allocator: all state lives in fixed-capacity buffers the
//! caller owns. The VO exposes the per-frame decisions an agent may take
//! ([`decision::Decisions`]) and reports what an agent observes
//! ([`report::FrameReport`]); it knows nothing of agents itself.
//!
//! Transcendental maths goes through `libm` (never `std`), so the host and the
//! firmware produce bit-identical trajectories.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
// `!(x > t)` is deliberate throughout: it also rejects NaN, which input data may hold.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// numeric kernels index several arrays with one loop counter
#![allow(clippy::needless_range_loop)]

#[cfg(all(feature = "trace", not(test)))]
extern crate std;

/// Debug tracing to stderr with the `trace` feature (host only); nothing otherwise.
#[macro_export]
#[doc(hidden)]
macro_rules! trace {
    ($($t:tt)*) => {
        #[cfg(feature = "trace")]
        {
            std::eprintln!($($t)*);
        }
    };
}

pub mod align;
pub mod bearing;
pub mod camera;
pub mod capacity;
pub mod config;
pub mod decision;
pub mod depth_filter;
pub mod error;
pub mod essential;
pub mod fast;
pub mod geometry;
pub mod heuristic;
pub mod homography;
pub mod image;
pub mod linalg;
pub mod local_ba;
pub mod optimize;
pub mod patch;
pub mod pnp;
pub mod poly;
pub mod pyramid;
pub mod ransac;
pub mod report;
pub mod rng;
#[cfg(any(test, feature = "testscene"))]
pub mod testutil;
pub mod triangulation;
pub mod twoview;
pub mod umeyama;
pub mod vo;

#[cfg(any(test, feature = "testscene"))]
pub mod testscene;

pub use camera::{Camera, Distortion};
pub use config::{Allowed, Config, ConfigError, InitMode, KeyframeHeuristic};
pub use decision::{Decisions, GRID_CELL_SIZES};
pub use error::Error;
pub use geometry::{Se3, Sim3, So3, Vec2, Vec3};
pub use image::ImageView;
pub use report::{Failure, FrameReport, Keypoint, Stage, MAP_STATS};
pub use rng::Rng;
pub use umeyama::umeyama;
pub use vo::{storage_bytes, Vo, MAX_STORAGE_BYTES, STATE_BYTES};
