//! What the controller waits for: the markers a state needs and does not see, since when.
//!
//! Owns: [`MarkerSet`] (a set of markers, named as the config names them) and [`Waiting`]
//! (the missing markers and the frame time since which the controller has waited for them),
//! filled into the telemetry on every frame Acquire (or track mode's Watch) decides without
//! them, so the logger thread can say once a second what the run waits for (issue 14,
//! item 6).
//! Never: formats on the loop (the logger thread writes the line), allocates, or decides
//! (the Acquire timeout is the controller's).

use core::fmt;

use crate::perception::{Marker, MARKERS};

/// A set of markers: bit `Marker as usize`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MarkerSet(u8);

impl MarkerSet {
    pub const EMPTY: MarkerSet = MarkerSet(0);

    pub fn with(self, m: Marker) -> MarkerSet {
        MarkerSet(self.0 | 1 << (m as u8))
    }
    pub fn contains(self, m: Marker) -> bool {
        self.0 & 1 << (m as u8) != 0
    }
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The markers in index order (effector, object, fixed).
    pub fn iter(self) -> impl Iterator<Item = Marker> {
        MARKERS.into_iter().filter(move |&m| self.contains(m))
    }
}

/// A marker's name as the config spells it (`[markers.effector]` …).
pub fn marker_name(m: Marker) -> &'static str {
    match m {
        Marker::Effector => "effector",
        Marker::Object => "object",
        Marker::Fixed => "fixed",
    }
}

/// `object` or `effector,fixed`; `none` for the empty set.
impl fmt::Display for MarkerSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        for (k, m) in self.iter().enumerate() {
            if k > 0 {
                f.write_str(",")?;
            }
            f.write_str(marker_name(m))?;
        }
        Ok(())
    }
}

/// The controller waits for `missing` since `since_us` (frame time of the first decision
/// frame of this wait on which one of them was missing).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Waiting {
    pub missing: MarkerSet,
    pub since_us: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::string::ToString;

    #[test]
    fn sets_name_their_markers_in_index_order() {
        assert_eq!(MarkerSet::EMPTY.to_string(), "none");
        let s = MarkerSet::EMPTY.with(Marker::Fixed).with(Marker::Effector);
        assert_eq!(s.to_string(), "effector,fixed");
        assert!(s.contains(Marker::Fixed) && !s.contains(Marker::Object));
        assert_eq!(MarkerSet::EMPTY.with(Marker::Object).to_string(), "object");
    }
}
