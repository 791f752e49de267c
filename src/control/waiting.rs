//! What the controller waits for: the markers a state needs and does not see, since when.
//!
//! Owns: [`MarkerSet`] (a set of markers, named as the config names them) and [`Waiting`]
//! (the missing markers and the frame time since which the controller has waited for them),
//! filled into the telemetry on every frame Acquire (or track mode's Watch) decides without
//! them, so the logger thread can say once a second what the run waits for (issue 14,
//! item 6).
//! Also [`AcquireAdvice`]: what an operator reads when Acquire timed out (what to check,
//! told apart for a marker never seen and an effector seen twice), built from the fault.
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
    pub fn without(self, m: Marker) -> MarkerSet {
        MarkerSet(self.0 & !(1 << (m as u8)))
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

/// The message of Fault `acquire_timeout` (`FaultReason::AcquireTimeout`'s fields and the
/// timeout it waited): which markers, and what to check for each kind of miss.
#[derive(Clone, Copy, Debug)]
pub struct AcquireAdvice {
    pub missing: MarkerSet,
    /// Blobs of the effector's colour seen on the last frame while the effector was not.
    pub effector_candidates: u8,
}

impl fmt::Display for AcquireAdvice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "acquire_timeout: marker(s) {} not found within control.acquire_timeout_ms (frame \
             time), nothing was moved",
            self.missing
        )?;
        let crowded = self.missing.contains(Marker::Effector) && self.effector_candidates > 0;
        if crowded {
            write!(
                f,
                "; the effector's colour WAS seen, as {} blobs, but not as one marker: something \
                 else in view has its colour (a second object of that colour, a reflection, a \
                 lamp): take it out of view or narrow [markers.effector]",
                self.effector_candidates
            )?;
        }
        let never = if crowded {
            self.missing.without(Marker::Effector)
        } else {
            self.missing
        };
        if !never.is_empty() {
            write!(
                f,
                "; {never} never seen: check that it is in the camera's view (not covered, \
                 not outside the image) and that its colour falls in its [markers.*] range \
                 under this light"
            )?;
        }
        f.write_str(
            ". `servo-tools camera grab --config FILE --out frame.png` draws and names what \
             perception finds (other blobs of the marker colours in white); `servo-tools \
             console` shows it live and tunes the ranges. control.acquire_timeout_ms = 0 (or \
             control.mode = \"track\") waits for ever",
        )
    }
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
        assert_eq!(s.without(Marker::Effector).to_string(), "fixed");
    }

    #[test]
    fn acquire_advice_tells_a_marker_never_seen_from_an_effector_seen_twice() {
        let advice = |missing: MarkerSet, effector_candidates| {
            AcquireAdvice {
                missing,
                effector_candidates,
            }
            .to_string()
        };
        let object = MarkerSet::EMPTY.with(Marker::Object);
        let never = advice(object, 0);
        assert!(
            never.contains("marker(s) object not found within control.acquire_timeout_ms")
                && never.contains("object never seen: check that it is in the camera's view")
                && never.contains("camera grab")
                && never.contains("console")
                && !never.contains("WAS seen"),
            "{never}"
        );
        let effector = MarkerSet::EMPTY.with(Marker::Effector);
        let twice = advice(effector, 2);
        assert!(
            twice.contains("the effector's colour WAS seen, as 2 blobs, but not as one marker")
                && !twice.contains("never seen"),
            "{twice}"
        );
        // Its colour not seen at all: the effector is "never seen" like any other.
        let both = advice(effector.with(Marker::Object), 0);
        assert!(both.contains("effector,object never seen"), "{both}");
    }
}
