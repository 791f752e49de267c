//! The `servo` Linux program (being written).
fn main() {}
