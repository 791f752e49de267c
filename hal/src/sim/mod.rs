//! The simulated rig (being written).
