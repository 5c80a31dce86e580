//! `firmware-sim`: the flight-controller loop of rlvo.
//!
//! The core (replay format, telemetry, the loop) is `no_std` without an
//! allocator so the same code runs on the host and, built without the
//! default `std` feature, in the Cortex-M7 image of `m7/`.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod error;
pub mod firmware;
#[cfg(feature = "std")]
pub mod host;
pub mod replay;
pub mod telemetry;

pub use error::Error;
