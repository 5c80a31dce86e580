//! The one error type of `firmware-sim`; bad input never panics or hangs.

/// Everything that can go wrong reading a replay, loading a blob or running
/// the loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Error {
    /// The file does not start with the replay magic `RLVOREPL`.
    BadMagic,
    /// The replay format version is not the one this build reads.
    UnsupportedVersion {
        /// Version found in the file.
        found: u16,
    },
    /// The data ended inside the magic, a record, or before the header's frame count.
    Truncated {
        /// Record index where it ended (0 = header, `i + 1` = frame `i`).
        record: u32,
    },
    /// A record's CRC-32 does not match its payload.
    Checksum {
        /// Record index (0 = header, `i + 1` = frame `i`).
        record: u32,
    },
    /// A record's payload is not valid postcard for its type.
    Malformed {
        /// Record index (0 = header, `i + 1` = frame `i`).
        record: u32,
    },
    /// A frame's pixel count differs from the header's frame size, or the
    /// header's frame size differs from what this firmware is built for.
    FrameSize {
        /// Frame index.
        frame: u32,
        /// Pixels expected (header width x height, or the firmware's maximum).
        expected: u32,
        /// Pixels found.
        found: u32,
    },
    /// A record is larger than the reader's buffer (a corrupt length, or a
    /// frame bigger than the firmware's frame buffer).
    FrameTooLarge {
        /// Record index (0 = header, `i + 1` = frame `i`).
        record: u32,
        /// Payload bytes the record declares.
        needed: u32,
        /// Buffer bytes available.
        capacity: u32,
    },
    /// A frame's index is not the next one in sequence.
    FrameOrder {
        /// Index expected.
        expected: u32,
        /// Index found.
        found: u32,
    },
    /// The header's calibration is unusable (zero size, non-finite or
    /// non-positive focal length).
    InvalidCamera,
    /// The host file system or the semihosting channel failed.
    Io,
    /// The agent weight blob was rejected by agent-core.
    Blob(agent_core::Error),
    /// The VO rejected a frame or its configuration.
    Vo(vo_core::Error),
    /// The agent weight blob is larger than the space for it (the Cortex-M7
    /// image's model flash partition, or the largest blob of its kind).
    BlobTooLarge {
        /// Bytes of the blob (at least; reading stops past the capacity).
        needed: u32,
        /// Bytes available.
        capacity: u32,
    },
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Error::BadMagic => f.write_str("not a replay file (bad magic)"),
            Error::UnsupportedVersion { found } => {
                write!(f, "unsupported replay version {found}")
            }
            Error::Truncated { record } => write!(f, "replay truncated in record {record}"),
            Error::Checksum { record } => write!(f, "checksum mismatch in record {record}"),
            Error::Malformed { record } => write!(f, "malformed record {record}"),
            Error::FrameSize {
                frame,
                expected,
                found,
            } => write!(f, "frame {frame} has {found} pixels, expected {expected}"),
            Error::FrameTooLarge {
                record,
                needed,
                capacity,
            } => write!(
                f,
                "record {record} needs {needed} bytes, buffer has {capacity}"
            ),
            Error::FrameOrder { expected, found } => {
                write!(f, "frame index {found} out of order, expected {expected}")
            }
            Error::InvalidCamera => f.write_str("invalid calibration in replay header"),
            Error::Io => f.write_str("I/O error"),
            Error::Blob(e) => write!(f, "agent weight blob rejected: {e}"),
            Error::Vo(e) => write!(f, "VO error: {e}"),
            Error::BlobTooLarge { needed, capacity } => write!(
                f,
                "agent weight blob of {needed} bytes does not fit {capacity} bytes"
            ),
        }
    }
}

impl core::error::Error for Error {}

impl From<vo_core::Error> for Error {
    fn from(e: vo_core::Error) -> Self {
        Error::Vo(e)
    }
}
