//! How the config's f32 keys are printed: as a person wrote them (`--print-config`).
//!
//! Owns: [`as_written`], the serializer every f32 field of the schema is marked with.
//! Never: changes a value (the shortest decimal reads back to the same f32).
use std::prelude::rust_2021::*;

use serde::Serialize;

/// Serializes the f32 settings (every f32 field of the schema is marked with it) as a person wrote
/// them: the shortest decimal that reads back to the same f32, which is what `{}` of an f32
/// prints. toml 0.8 widens an f32 to f64 and prints every digit of that (`0.46` came out as
/// `0.46000000834465027`); the f64 of the shortest decimal prints as that decimal.
pub(super) fn as_written<T: AsWritten, S: serde::Serializer>(
    v: &T,
    s: S,
) -> Result<S::Ok, S::Error> {
    v.as_written().serialize(s)
}

/// f32 values, arrays and options of them, as [`as_written`] prints them.
pub(super) trait AsWritten {
    type Written: Serialize;
    fn as_written(&self) -> Self::Written;
}

impl AsWritten for f32 {
    type Written = f64;
    fn as_written(&self) -> f64 {
        // Display of an f32 never fails to parse as f64 ("NaN" and "inf" included).
        self.to_string().parse().unwrap_or(f64::from(*self))
    }
}

impl<T: AsWritten, const N: usize> AsWritten for [T; N]
where
    [T::Written; N]: Serialize,
{
    type Written = [T::Written; N];
    fn as_written(&self) -> Self::Written {
        self.each_ref().map(T::as_written)
    }
}

impl<T: AsWritten> AsWritten for Option<T> {
    type Written = Option<T::Written>;
    fn as_written(&self) -> Self::Written {
        self.as_ref().map(T::as_written)
    }
}
