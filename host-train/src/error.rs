//! The one error type of `host-train`.
//!
//! Every variant that comes from a file names the file, and the 1-based line
//! where there is one, so a bad dataset is reported precisely instead of
//! panicking somewhere downstream.

use std::path::PathBuf;

/// Result with the `host-train` [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in `host-train`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or directory is missing or cannot be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A line or field could not be parsed (not a number, unknown key, ...).
    #[error("{}:{line}: malformed: {msg}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when the problem is not tied to one line).
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// A line has the wrong number of columns.
    #[error("{}:{line}: expected {expected} columns, found {found}", path.display())]
    ColumnCount {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Columns the format requires (the minimum, for formats with extra columns).
        expected: usize,
        /// Columns found.
        found: usize,
    },
    /// A value is NaN or infinite.
    #[error("{}:{line}: non-finite value", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
    },
    /// A quaternion whose norm differs from 1 by more than [`crate::trajectory::QUATERNION_NORM_TOLERANCE`].
    #[error("{}:{line}: quaternion norm {norm} is not 1", path.display())]
    NonUnitQuaternion {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The norm found.
        norm: f64,
    },
    /// A rotation matrix that is not orthonormal with determinant +1.
    #[error("{}:{line}: rotation matrix is not a rotation", path.display())]
    NotARotation {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
    },
    /// A timestamp that is not strictly greater than the one before it.
    #[error("{}:{line}: timestamp {stamp} does not increase (previous {previous})", path.display())]
    NonMonotonicTimestamp {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The previous timestamp (s).
        previous: f64,
        /// This timestamp (s).
        stamp: f64,
    },
    /// Two files that must describe the same frames have different lengths.
    #[error("{}: {found} entries, but {expected} expected ({what})", path.display())]
    LengthMismatch {
        /// The file with the unexpected length.
        path: PathBuf,
        /// What the length must match.
        what: String,
        /// Entries expected.
        expected: usize,
        /// Entries found.
        found: usize,
    },
    /// A file or sequence that must hold at least one entry is empty.
    #[error("{}: empty", path.display())]
    Empty {
        /// The file or directory.
        path: PathBuf,
    },
    /// An image could not be decoded.
    #[error("{}: cannot decode image: {msg}", path.display())]
    ImageDecode {
        /// The image file.
        path: PathBuf,
        /// The decoder's message.
        msg: String,
    },
    /// An image whose size differs from the camera's.
    #[error("{}: image is {width}x{height}, camera expects {expected_width}x{expected_height}", path.display())]
    ImageSize {
        /// The image file.
        path: PathBuf,
        /// Width the camera expects.
        expected_width: u32,
        /// Height the camera expects.
        expected_height: u32,
        /// Width found.
        width: u32,
        /// Height found.
        height: u32,
    },
    /// Camera parameters that `vo_core::Camera::validate` or
    /// `firmware_sim::replay::camera_fault` rejects.
    #[error("{}: invalid camera: {msg}", path.display())]
    InvalidCamera {
        /// The calibration file (or sequence directory).
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A directory that matches none of the known dataset layouts.
    #[error("{}: unknown dataset layout ({msg})", path.display())]
    UnknownFormat {
        /// The directory.
        path: PathBuf,
        /// What was looked for.
        msg: String,
    },
    /// An image sequence whose frame numbers (file names) skip one: every
    /// later frame would get the wrong time and pose.
    #[error("{}: frame {missing} is missing (the images jump from {before} to {after})", path.display())]
    FrameGap {
        /// The image directory.
        path: PathBuf,
        /// The first missing frame number.
        missing: usize,
        /// The file name before the gap.
        before: String,
        /// The file name after the gap.
        after: String,
    },
    /// A trajectory whose positions do not determine an alignment (all the
    /// same point, or a spread too small for the numbers to mean anything).
    #[error("degenerate alignment: {0}")]
    DegenerateAlignment(String),
    /// A size or count (from a header, a configuration or a flag) above the
    /// limit this program accepts; checked before anything is allocated.
    #[error("{what} is {value}, the limit is {limit}")]
    Limit {
        /// The flag, key or header field, e.g. `--resize`, `ppo.n_envs`.
        what: String,
        /// The value given.
        value: u64,
        /// The largest value accepted.
        limit: u64,
    },
    /// An agent weight blob was rejected.
    #[error("{}: agent weight blob: {source}", path.display())]
    Blob {
        /// The blob file.
        path: PathBuf,
        /// The agent-core error.
        #[source]
        source: agent_core::Error,
    },
    /// A frame index past the end of a sequence.
    #[error("frame {index} out of range (sequence has {len} frames)")]
    FrameOutOfRange {
        /// The index asked for.
        index: usize,
        /// Frames in the sequence.
        len: usize,
    },
    /// Too few estimated poses could be associated with the ground truth.
    #[error("only {found} poses associated, at least {needed} needed")]
    TooFewAssociations {
        /// Associated pairs found.
        found: usize,
        /// Pairs needed.
        needed: usize,
    },
    /// A VO configuration setting that cannot be applied: `at` says where it
    /// came from (`--set NAME=VALUE`, `FILE:LINE` of a `--config` file, or a
    /// training configuration's `[vo.config]` key), `msg` why (the field,
    /// the value and what it accepts, from `vo_core::ConfigError`).
    #[error("{at}: {msg}")]
    Setting {
        /// Where the setting came from.
        at: String,
        /// What is wrong with it.
        msg: String,
    },
    /// An error of a computation over named inputs (e.g. an alignment of
    /// two trajectory files), with the inputs it is about.
    #[error("{at}: {source}")]
    Inputs {
        /// The inputs, e.g. `gt.txt (--gt) and est.txt (--est)`.
        at: String,
        /// The error.
        #[source]
        source: Box<Error>,
    },
    /// An invalid argument (option value, parameter).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A geometric computation failed in `vo-core` (alignment, ...).
    #[error("geometry: {0}")]
    Geometry(#[from] vo_core::Error),
    /// JSON (de)serialisation failed.
    #[error("{}: json: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The serde_json error.
        #[source]
        source: serde_json::Error,
    },
    /// A replay file (`firmware_sim::replay`) could not be written or read.
    #[error("{}: replay: {source}", path.display())]
    Replay {
        /// The replay file.
        path: PathBuf,
        /// The firmware-sim error.
        #[source]
        source: firmware_sim::Error,
    },
    /// Drawing or encoding a plot failed.
    #[error("{}: plot: {msg}", path.display())]
    Plot {
        /// The output file.
        path: PathBuf,
        /// What failed.
        msg: String,
    },
    /// A training checkpoint cannot be used (wrong format or version, or it
    /// does not match the configured network).
    #[error("{}: invalid checkpoint: {msg}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// Exporting an agent blob failed.
    #[error("export: {0}")]
    Export(String),
    /// Training cannot continue (e.g. the network produced non-finite values).
    #[error("training: {0}")]
    Training(String),
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// This error about the inputs `at` ([`Error::Inputs`]).
    pub fn about(self, at: impl Into<String>) -> Self {
        Error::Inputs {
            at: at.into(),
            source: Box::new(self),
        }
    }

    /// An [`Error::Malformed`] for `path` at `line`.
    pub fn malformed(path: impl Into<PathBuf>, line: usize, msg: impl Into<String>) -> Self {
        Error::Malformed {
            path: path.into(),
            line,
            msg: msg.into(),
        }
    }
}
