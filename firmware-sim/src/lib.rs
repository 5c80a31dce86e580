//! `firmware-sim`: the flight-controller loop of rlvo, simulated on the host.
#![forbid(unsafe_code)]
