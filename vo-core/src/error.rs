//! The one error type of `vo-core`.

/// Everything that can go wrong in `vo-core`; input data never panics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error {
    /// Fewer point pairs than the estimator needs, or mismatched lengths.
    NotEnoughPoints,
    /// A value that must be finite (pose, point, parameter) is NaN or infinite.
    NonFinite,
    /// The input is geometrically degenerate (all points equal, SVD failed).
    Degenerate,
    /// Camera parameters are invalid (non-positive focal length, zero size).
    InvalidCamera,
    /// An image buffer is smaller than its declared size, or has zero size.
    InvalidImage,
    /// The image size differs from the one the VO was configured for, or
    /// exceeds the compiled capacity.
    ImageSizeMismatch,
    /// A configuration value is out of range (e.g. an unknown grid cell size).
    InvalidConfig,
    /// Parallel input slices or caller-provided output buffers differ in length.
    LengthMismatch,
    /// More correspondences than the compiled capacity of an estimator.
    CapacityExceeded,
    /// RANSAC found no model with enough inliers to be trusted.
    TooFewInliers,
    /// The two views see the scene from (almost) the same centre: pure
    /// rotation or too short a baseline to triangulate.
    InsufficientParallax,
    /// Too few correspondences triangulate in front of both cameras.
    TooFewTriangulated,
    /// The candidate poses of a decomposition are not clearly separated
    /// (two hypotheses explain the points about equally well).
    AmbiguousPose,
    /// Ground-truth initialisation is configured but the frame came without
    /// a ground-truth pose.
    MissingGroundTruth,
    /// The storage buffer given to the VO is smaller than it needs.
    StorageTooSmall,
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = match self {
            Error::NotEnoughPoints => "not enough points",
            Error::NonFinite => "non-finite value",
            Error::Degenerate => "degenerate geometry",
            Error::InvalidCamera => "invalid camera parameters",
            Error::InvalidImage => "invalid image buffer",
            Error::ImageSizeMismatch => "image size does not match the configured camera",
            Error::InvalidConfig => "invalid configuration value",
            Error::LengthMismatch => "input or output slices differ in length",
            Error::CapacityExceeded => "more correspondences than the compiled capacity",
            Error::TooFewInliers => "too few RANSAC inliers",
            Error::InsufficientParallax => "not enough parallax (pure rotation or short baseline)",
            Error::TooFewTriangulated => "too few points triangulate in front of both cameras",
            Error::AmbiguousPose => "ambiguous pose: candidate decompositions not separable",
            Error::MissingGroundTruth => "ground-truth initialisation needs a ground-truth pose",
            Error::StorageTooSmall => "storage buffer too small for the image size",
        };
        f.write_str(s)
    }
}

impl core::error::Error for Error {}
