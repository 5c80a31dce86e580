//! The decisions an outside decision maker (an agent) may take each frame.

use serde::{Deserialize, Serialize};

/// Feature-grid cell sizes (level-0 pixels) an agent may choose from, in the
/// order of the agent's grid-size head.
pub const GRID_CELL_SIZES: [u16; 5] = [20, 25, 30, 35, 40];

/// Per-frame decisions given to the VO. `None` fields fall back to the VO's
/// own heuristic for that frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Decisions {
    /// Insert a keyframe at this frame (`Some(true)`), do not (`Some(false)`),
    /// or let the heuristic decide (`None`).
    pub keyframe: Option<bool>,
    /// Feature-grid cell size in level-0 pixels for detection at this frame;
    /// `None` keeps the configured default.
    pub grid_cell_px: Option<u16>,
}

impl Decisions {
    /// No decision: the VO's heuristic runs.
    pub const HEURISTIC: Decisions = Decisions {
        keyframe: None,
        grid_cell_px: None,
    };
}
