//! Telemetry: what the firmware sends per frame, as COBS-framed postcard
//! (each frame ends in a 0 byte, so a receiver resynchronises after a lost
//! byte, as on a serial link).
//!
//! Only deterministic fields are sent (no timings), so the host loop, the
//! `rlvo run` runner and the QEMU firmware can be compared byte for byte.

use serde::{Deserialize, Serialize};
use vo_core::Stage;

use crate::error::Error;

/// Upper bound on one encoded telemetry frame (COBS included).
pub const TELEMETRY_MAX: usize = 128;

/// One frame's output.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Frame index in the replay.
    pub frame: u32,
    /// Frame timestamp (seconds).
    pub timestamp: f64,
    /// VO stage after the frame.
    pub stage: Stage,
    /// Estimated `T_world_cam` as `[tx ty tz qx qy qz qw]`.
    pub pose: [f64; 7],
    /// Whether a keyframe was inserted.
    pub keyframe: bool,
    /// Grid cell size used (pixels).
    pub grid_cell_px: u16,
    /// The agent's action `(keyframe head, grid head)` when the agent
    /// decided this frame; `None` when the VO's heuristic ran.
    pub action: Option<(u8, u8)>,
    /// Features tracked.
    pub tracked: u16,
}

impl Telemetry {
    /// Encode into `buf` (at least [`TELEMETRY_MAX`] bytes); returns the frame.
    pub fn encode<'b>(&self, buf: &'b mut [u8]) -> Result<&'b mut [u8], Error> {
        postcard::to_slice_cobs(self, buf).map_err(|_| Error::Io)
    }

    /// Decode one COBS frame (with its 0 terminator) in place.
    pub fn decode(frame: &mut [u8]) -> Result<Self, Error> {
        postcard::from_bytes_cobs(frame).map_err(|_| Error::Malformed { record: 0 })
    }
}

/// Where telemetry goes: a UART, a host file, a vector.
pub trait TelemetrySink {
    /// Send one encoded frame.
    fn send(&mut self, frame: &[u8]) -> Result<(), Error>;
}

#[cfg(feature = "std")]
impl TelemetrySink for std::vec::Vec<u8> {
    fn send(&mut self, frame: &[u8]) -> Result<(), Error> {
        self.extend_from_slice(frame);
        Ok(())
    }
}

/// Split a telemetry stream into records (std: host-side receiver).
#[cfg(feature = "std")]
pub fn decode_stream(bytes: &[u8]) -> Result<std::vec::Vec<Telemetry>, Error> {
    let mut out = std::vec::Vec::new();
    for chunk in bytes.split_inclusive(|&b| b == 0) {
        let mut frame = chunk.to_vec();
        out.push(Telemetry::decode(&mut frame)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_stream() {
        let t = Telemetry {
            frame: 3,
            timestamp: 1.25,
            stage: Stage::Tracking,
            pose: [1.0, -2.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            keyframe: true,
            grid_cell_px: 30,
            action: Some((1, 2)),
            tracked: 170,
        };
        let mut stream = std::vec::Vec::new();
        let mut buf = [0u8; TELEMETRY_MAX];
        for i in 0..3 {
            let mut ti = t;
            ti.frame = i;
            stream.send(ti.encode(&mut buf).unwrap()).unwrap();
        }
        assert_eq!(stream.iter().filter(|&&b| b == 0).count(), 3);
        let back = decode_stream(&stream).unwrap();
        assert_eq!(back.len(), 3);
        assert_eq!(back[2], Telemetry { frame: 2, ..t });
    }
}
