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

pub mod camera;
pub mod decision;
pub mod error;
pub mod geometry;
pub mod image;
pub mod report;
pub mod umeyama;

pub use camera::{Camera, Distortion};
pub use decision::{Decisions, GRID_CELL_SIZES};
pub use error::Error;
pub use geometry::{Se3, Sim3, So3, Vec2, Vec3};
pub use image::ImageView;
pub use report::{FrameReport, Keypoint, Stage, MAP_STATS};
pub use umeyama::umeyama;
