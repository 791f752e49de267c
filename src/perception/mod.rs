//! Perception: one YUYV frame → the three markers' blob features.
//!
//! Owns: the class lookup table (built once from per-marker HSV ranges), the run-length +
//! union-find connected components of fixed capacity, and the choice of one blob per marker.
//! Never: allocates, panics on any frame content, or keeps a reference to a frame.

mod features;

pub use features::{Blob, Features, Marker, OverflowCounts, MARKERS};
