//! The rig's configuration (being written by H2).

use std::prelude::rust_2021::*;

/// A field of a configuration section that is wrong, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct InvalidField {
    /// The offending field inside its section, e.g. `fx` or `object.size`.
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

impl core::fmt::Display for InvalidField {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.field, self.problem)
    }
}

impl std::error::Error for InvalidField {}
