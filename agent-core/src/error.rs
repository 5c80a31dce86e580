//! The one error type of `agent-core`.

/// Everything that can go wrong in `agent-core`; input data never panics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error {
    /// The blob does not start with [`crate::blob::MAGIC`]: not an agent blob.
    BadMagic,
    /// The blob's format version is not [`crate::blob::FORMAT_VERSION`].
    UnsupportedVersion(u16),
    /// The byte slice ends before the length its preamble declares.
    Truncated,
    /// The CRC32 stored after the payload differs from the payload's CRC32.
    CrcMismatch,
    /// Bytes follow the CRC32 (a blob is exactly preamble, payload, CRC).
    TrailingBytes,
    /// The payload passed its CRC but cannot be decoded (bad header encoding,
    /// a tensor length that disagrees with the header, trailing bytes).
    Malformed,
    /// The architecture dimensions in the header differ from the dimensions
    /// this build was compiled for ([`crate::dims::Dims::COMPILED`]).
    DimensionMismatch,
    /// The blob holds a different quantisation kind than the decoder expects.
    WrongQuantisation,
    /// A weight, scale or normaliser value is NaN or infinite.
    NonFinite,
    /// A finite value is out of its domain (negative variance, non-positive
    /// epsilon or scale, a grid cell size the VO does not accept).
    InvalidValue,
    /// A caller-provided slice (parameter tensor or output buffer) has the
    /// wrong length or is too small.
    BufferSize,
    /// Calibration saw no observation.
    NoCalibrationData,
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::BadMagic => f.write_str("bad magic: not an agent weight blob"),
            Error::UnsupportedVersion(v) => write!(f, "unsupported blob format version {v}"),
            Error::Truncated => f.write_str("blob truncated"),
            Error::CrcMismatch => f.write_str("blob CRC32 mismatch"),
            Error::TrailingBytes => f.write_str("bytes after the blob's CRC32"),
            Error::Malformed => f.write_str("malformed blob payload"),
            Error::DimensionMismatch => {
                f.write_str("blob dimensions differ from the compiled capacities")
            }
            Error::WrongQuantisation => f.write_str("blob has a different quantisation kind"),
            Error::NonFinite => f.write_str("non-finite value in blob or parameters"),
            Error::InvalidValue => f.write_str("value out of range in blob or parameters"),
            Error::BufferSize => f.write_str("buffer has the wrong size"),
            Error::NoCalibrationData => f.write_str("calibration saw no observation"),
        }
    }
}

impl core::error::Error for Error {}
