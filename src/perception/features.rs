//! The output of perception: what the controller sees of one frame.

/// The three markers of the scene (DESIGN.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    /// Red disc on the effector.
    Effector = 0,
    /// Green cube to reach.
    Object = 1,
    /// Fixed mark near the arm base (depth reference for joint 1).
    Fixed = 2,
}

pub const MARKERS: [Marker; 3] = [Marker::Effector, Marker::Object, Marker::Fixed];

/// One connected component of a marker's colour class.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Blob {
    /// Pixel count.
    pub area: u32,
    /// Sub-pixel centroid (first moments / area), pixel centres at integer coordinates.
    pub cx: f32,
    pub cy: f32,
    /// Inclusive bounding box.
    pub x_min: u16,
    pub y_min: u16,
    pub x_max: u16,
    pub y_max: u16,
}

/// Fixed-capacity structures that overflowed on this frame (counted, never a panic).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OverflowCounts {
    /// Runs that did not fit the run buffer (dropped).
    pub runs: u32,
    /// Components that did not fit the blob table (dropped).
    pub blobs: u32,
}

/// What the choice saw of the effector's colour on one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EffectorCandidates {
    /// Components that were candidates for the effector (its class, `min_area`, outside the
    /// other markers' ROIs), gate or not (saturating).
    pub seen: u8,
    /// Of those, refused by the gate (saturating).
    pub refused: u8,
}

/// Features of one frame: the chosen blob per marker (None = not seen), with frame identity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Features {
    pub seq: u32,
    pub t_us: u64,
    /// Indexed by `Marker as usize`.
    pub markers: [Option<Blob>; 3],
    pub overflow: OverflowCounts,
    /// The effector's candidates, and how many of them its gate refused.
    pub effector: EffectorCandidates,
}

impl Features {
    pub fn get(&self, m: Marker) -> Option<&Blob> {
        self.markers[m as usize].as_ref()
    }
    pub fn all_seen(&self) -> bool {
        self.markers.iter().all(|b| b.is_some())
    }
}
