//! (being written by H2)
