//! Fixed capacities of the VO's state (features, keyframes, observations,
//! relocalisation store): shared by the pipeline and the configuration's
//! validation, so neither imports the other.

/// Capacity of tracked features (landmarks plus depth seeds).
pub const MAX_FEATURES: usize = 400;
/// Capacity of the local keyframe map.
pub const MAX_KEYFRAMES: usize = 16;
/// Keyframe observations kept per landmark (the refinement window).
pub const MAX_OBS: usize = 4;
/// Recent keyframes kept for relocalisation.
pub const RELOC_KEYFRAMES: usize = 3;
/// Landmarks stored per relocalisation keyframe.
pub const RELOC_FEATURES: usize = 80;

/// Largest bundle adjustment window (keyframe poses, fixed and free).
pub const BA_MAX_POSES: usize = 5;
/// Largest number of free poses in a bundle adjustment window (the
/// reduced system is `6 * BA_MAX_FREE` wide, on the stack).
pub const BA_MAX_FREE: usize = 2;
