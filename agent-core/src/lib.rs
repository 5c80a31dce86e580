//! `agent-core`: the onboard policy that steers `vo-core`.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
