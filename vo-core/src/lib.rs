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
// `!(x > limit)` is deliberate throughout: unlike `x <= limit` it also
// rejects NaN, which is how non-finite input is kept out of the maths.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bearing;
pub mod camera;
pub mod decision;
pub mod error;
pub mod essential;
pub mod geometry;
pub mod homography;
pub mod image;
pub mod pnp;
pub mod poly;
pub mod ransac;
pub mod report;
pub mod rng;
#[cfg(test)]
mod testutil;
pub mod triangulation;
pub mod twoview;
pub mod umeyama;

pub use camera::{Camera, Distortion};
pub use decision::{Decisions, GRID_CELL_SIZES};
pub use error::Error;
pub use geometry::{Se3, Sim3, So3, Vec2, Vec3};
pub use image::ImageView;
pub use report::{FrameReport, Keypoint, Stage, MAP_STATS};
pub use rng::Rng;
pub use umeyama::umeyama;
