//! TOML into a serde type with fixed-length arrays read exactly: the one parser of every
//! configuration file (`servo`'s, the rig's, collect's, the camera files of `eval`).
//!
//! Owns: [`from_str`], `toml::from_str` with one rule added: an array read into a fixed-length
//! Rust array (`[f32; 5]`, `[[f32; 2]; 5]`, a tuple) must have exactly that many entries.
//! serde's arrays refuse a short TOML array ("invalid length 4, expected an array of length
//! 5"), but toml's deserializer never says how many entries are left, so a long one was read
//! as its first N entries and the rest dropped without a word (`step_bound_deg =
//! [1,1,1,1,1,99]` ran with 1° steps). Here a long one is refused with the same words ("invalid
//! length 6, expected an array of length 5"); the error is toml's own, so it carries the
//! array's line and key like every other error of the file.
//! Also [`suggest`]: serde's "unknown field `gian`, expected one of `gain`, … (44 names)"
//! becomes "unknown key `gian`: did you mean `gain`?" (the nearest name by edit distance), or
//! names the file's reference (`servo --print-config`) when no name is near.
//! Never: changes anything else of toml's reading (types, spans, messages).
//!
//! How: a transparent wrapper around the deserializer, its visitors and their accesses
//! (serde's usual adapter pattern); the only thing it does besides forwarding is, where a
//! fixed-length array is asked for (`deserialize_tuple`), to look for one more element after
//! the array's own visitor is done.
use serde::de::{
    self, DeserializeOwned, DeserializeSeed, Deserializer, EnumAccess, IgnoredAny, MapAccess,
    SeqAccess, VariantAccess, Visitor,
};
use std::string::{String, ToString};
use std::{fmt, format};

/// serde's message for an unknown key, with the list of every allowed name replaced by the
/// nearest one (`did you mean gain?`) or, with none near (more than a third of the letters
/// differ), by `reference` (where every key is listed). Other messages are returned as they
/// are.
pub fn suggest(message: &str, reference: &str) -> String {
    let Some(rest) = message.strip_prefix("unknown field `") else {
        return message.to_string();
    };
    let Some((key, names)) = rest.split_once('`') else {
        return message.to_string();
    };
    let nearest = names
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|name| (strsim::damerau_levenshtein(key, name), name))
        .min_by_key(|&(d, _)| d)
        .filter(|&(d, name)| 3 * d <= key.chars().count().max(name.chars().count()));
    match nearest {
        Some((_, name)) => format!("unknown key `{key}`: did you mean `{name}`?"),
        None => format!("unknown key `{key}` ({reference} lists every key)"),
    }
}

/// Parses `text` into `T` as `toml::from_str` does, and refuses an array longer than the
/// fixed-length array it is read into.
pub fn from_str<T: DeserializeOwned>(text: &str) -> Result<T, toml::de::Error> {
    T::deserialize(Exact(toml::Deserializer::new(text)))
}

/// A deserializer whose every nested deserializer is wrapped too.
struct Exact<D>(D);

/// A visitor whose nested deserializers are wrapped; `len` is set where a fixed-length array
/// of that length was asked for.
struct Wrap<V> {
    inner: V,
    len: Option<usize>,
}

impl<V> Wrap<V> {
    fn any(inner: V) -> Self {
        Wrap { inner, len: None }
    }
}

macro_rules! forward_deserialize {
    ($($method:ident)*) => {$(
        fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, D::Error> {
            self.0.$method(Wrap::any(visitor))
        }
    )*};
}

impl<'de, D: Deserializer<'de>> Deserializer<'de> for Exact<D> {
    type Error = D::Error;

    forward_deserialize! {
        deserialize_any deserialize_bool deserialize_i8 deserialize_i16 deserialize_i32
        deserialize_i64 deserialize_i128 deserialize_u8 deserialize_u16 deserialize_u32
        deserialize_u64 deserialize_u128 deserialize_f32 deserialize_f64 deserialize_char
        deserialize_str deserialize_string deserialize_bytes deserialize_byte_buf
        deserialize_option deserialize_unit deserialize_seq deserialize_map
        deserialize_identifier deserialize_ignored_any
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        visitor: V,
    ) -> Result<V::Value, D::Error> {
        self.0.deserialize_unit_struct(name, Wrap::any(visitor))
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        visitor: V,
    ) -> Result<V::Value, D::Error> {
        self.0.deserialize_newtype_struct(name, Wrap::any(visitor))
    }

    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, D::Error> {
        let wrap = Wrap {
            inner: visitor,
            len: Some(len),
        };
        self.0.deserialize_tuple(len, wrap)
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, D::Error> {
        let wrap = Wrap {
            inner: visitor,
            len: Some(len),
        };
        self.0.deserialize_tuple_struct(name, len, wrap)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, D::Error> {
        self.0.deserialize_struct(name, fields, Wrap::any(visitor))
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, D::Error> {
        self.0.deserialize_enum(name, variants, Wrap::any(visitor))
    }

    fn is_human_readable(&self) -> bool {
        self.0.is_human_readable()
    }
}

macro_rules! forward_visit {
    ($($method:ident($ty:ty))*) => {$(
        fn $method<E: de::Error>(self, v: $ty) -> Result<V::Value, E> {
            self.inner.$method(v)
        }
    )*};
}

impl<'de, V: Visitor<'de>> Visitor<'de> for Wrap<V> {
    type Value = V::Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.inner.expecting(f)
    }

    forward_visit! {
        visit_bool(bool) visit_i8(i8) visit_i16(i16) visit_i32(i32) visit_i64(i64)
        visit_i128(i128) visit_u8(u8) visit_u16(u16) visit_u32(u32) visit_u64(u64)
        visit_u128(u128) visit_f32(f32) visit_f64(f64) visit_char(char) visit_str(&str)
        visit_borrowed_str(&'de str) visit_string(std::string::String) visit_bytes(&[u8])
        visit_borrowed_bytes(&'de [u8]) visit_byte_buf(std::vec::Vec<u8>)
    }

    fn visit_none<E: de::Error>(self) -> Result<V::Value, E> {
        self.inner.visit_none()
    }

    fn visit_unit<E: de::Error>(self) -> Result<V::Value, E> {
        self.inner.visit_unit()
    }

    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<V::Value, D::Error> {
        self.inner.visit_some(Exact(d))
    }

    fn visit_newtype_struct<D: Deserializer<'de>>(self, d: D) -> Result<V::Value, D::Error> {
        self.inner.visit_newtype_struct(Exact(d))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<V::Value, A::Error> {
        let Some(len) = self.len else {
            return self.inner.visit_seq(Seq(seq));
        };
        let mut seq = Seq(seq);
        let value = self.inner.visit_seq(&mut seq)?;
        // The array's own visitor took its `len` entries (fewer is its own error): any more
        // were written in the file and would be dropped.
        let mut found = len;
        while seq.0.next_element::<IgnoredAny>()?.is_some() {
            found += 1;
        }
        if found > len {
            return Err(de::Error::invalid_length(
                found,
                &format!("an array of length {len}").as_str(),
            ));
        }
        Ok(value)
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<V::Value, A::Error> {
        self.inner.visit_map(Map(map))
    }

    fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<V::Value, A::Error> {
        self.inner.visit_enum(Enum(data))
    }
}

/// A seed whose deserializer is wrapped.
struct Seed<S>(S);

impl<'de, S: DeserializeSeed<'de>> DeserializeSeed<'de> for Seed<S> {
    type Value = S::Value;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<S::Value, D::Error> {
        self.0.deserialize(Exact(d))
    }
}

struct Seq<A>(A);

impl<'de, A: SeqAccess<'de>> SeqAccess<'de> for Seq<A> {
    type Error = A::Error;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, A::Error> {
        self.0.next_element_seed(Seed(seed))
    }

    fn size_hint(&self) -> Option<usize> {
        self.0.size_hint()
    }
}

struct Map<A>(A);

impl<'de, A: MapAccess<'de>> MapAccess<'de> for Map<A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, A::Error> {
        self.0.next_key_seed(Seed(seed))
    }

    fn next_value_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<T::Value, A::Error> {
        self.0.next_value_seed(Seed(seed))
    }

    fn size_hint(&self) -> Option<usize> {
        self.0.size_hint()
    }
}

struct Enum<A>(A);

impl<'de, A: EnumAccess<'de>> EnumAccess<'de> for Enum<A> {
    type Error = A::Error;
    type Variant = Variant<A::Variant>;

    fn variant_seed<S: DeserializeSeed<'de>>(
        self,
        seed: S,
    ) -> Result<(S::Value, Self::Variant), A::Error> {
        let (value, variant) = self.0.variant_seed(Seed(seed))?;
        Ok((value, Variant(variant)))
    }
}

struct Variant<A>(A);

impl<'de, A: VariantAccess<'de>> VariantAccess<'de> for Variant<A> {
    type Error = A::Error;

    fn unit_variant(self) -> Result<(), A::Error> {
        self.0.unit_variant()
    }

    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value, A::Error> {
        self.0.newtype_variant_seed(Seed(seed))
    }

    fn tuple_variant<V: Visitor<'de>>(self, len: usize, visitor: V) -> Result<V::Value, A::Error> {
        let wrap = Wrap {
            inner: visitor,
            len: Some(len),
        };
        self.0.tuple_variant(len, wrap)
    }

    fn struct_variant<V: Visitor<'de>>(
        self,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, A::Error> {
        self.0.struct_variant(fields, Wrap::any(visitor))
    }
}

#[cfg(test)]
mod tests {
    use super::{from_str, suggest};
    use serde::Deserialize;
    use std::{format, string::String, string::ToString, vec::Vec};

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Doc {
        pose: [f32; 5],
        limits: Option<[[f32; 2]; 3]>,
        pair: Option<(u8, u8)>,
        list: Option<Vec<u8>>,
        #[serde(default)]
        inner: Inner,
    }

    #[derive(Debug, Default, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Inner {
        xyz: [f64; 3],
        kind: Kind,
    }

    #[derive(Debug, Default, Deserialize, PartialEq)]
    #[serde(rename_all = "lowercase")]
    enum Kind {
        #[default]
        Plain,
        Fancy,
    }

    /// The message and the 1-based line of the error.
    fn refused(text: &str) -> (String, usize) {
        let e = from_str::<Doc>(text).expect_err(text);
        let start = e.span().expect("the error has a span").start;
        let line = text[..start].matches('\n').count() + 1;
        (e.message().trim().to_string(), line)
    }

    /// A misspelt key gets the nearest name, not the list of all of them.
    #[test]
    fn an_unknown_key_suggests_the_nearest_name() {
        let (m, _) = refused("[inner]\nxzy = [1, 2, 3]\n");
        assert_eq!(
            suggest(&m, "the reference"),
            "unknown key `xzy`: did you mean `xyz`?"
        );
        let (m, _) = refused("pos = [1, 1, 1, 1, 1]\n");
        assert_eq!(suggest(&m, "R"), "unknown key `pos`: did you mean `pose`?");
        let (m, _) = refused("pose = [1, 1, 1, 1, 1]\ncompletely_else = 1\n");
        assert_eq!(
            suggest(&m, "`servo --print-config`"),
            "unknown key `completely_else` (`servo --print-config` lists every key)"
        );
        // Any other message is kept as toml wrote it.
        let (m, _) = refused("pose = [1, 1, 1, 1]\n");
        assert_eq!(suggest(&m, "R"), m);
    }

    #[test]
    fn an_array_longer_than_its_fixed_length_is_refused_like_a_short_one_with_its_line() {
        let short = refused("pose = [1, 1, 1, 1]\n");
        assert_eq!(
            short,
            ("invalid length 4, expected an array of length 5".into(), 1)
        );
        let long = refused("pose = [1, 1, 1, 1, 1, 99]\n");
        assert_eq!(
            long,
            ("invalid length 6, expected an array of length 5".into(), 1)
        );
        // Nested: a sixth row, a third entry in a row, a tuple, a table's array.
        let (m, line) = refused("pose = [0,0,0,0,0]\nlimits = [[0,1],[0,1],[0,1],[0,1]]\n");
        assert_eq!(
            (m.as_str(), line),
            ("invalid length 4, expected an array of length 3", 2)
        );
        let (m, _) = refused("pose = [0,0,0,0,0]\nlimits = [[0,1],[0,1,2],[0,1]]\n");
        assert_eq!(m, "invalid length 3, expected an array of length 2");
        let (m, _) = refused("pose = [0,0,0,0,0]\npair = [1, 2, 3]\n");
        assert_eq!(m, "invalid length 3, expected an array of length 2");
        let (m, line) = refused("pose = [0,0,0,0,0]\n[inner]\nkind = \"fancy\"\nxyz = [1,2,3,4]\n");
        assert_eq!(
            (m.as_str(), line),
            ("invalid length 4, expected an array of length 3", 4)
        );
        // A million entries: refused, every one counted.
        let big = format!("pose = [{}1]\n", "1,".repeat(999_999));
        let (m, _) = refused(&big);
        assert_eq!(m, "invalid length 1000000, expected an array of length 5");
    }

    #[test]
    fn everything_else_reads_as_toml_reads_it() {
        let text = "pose = [1, 2, 3, 4, 5]\nlimits = [[0,1],[2,3],[4,5]]\npair = [7, 8]\nlist = [1, 2, 3, 4, 5, 6, 7]\n[inner]\nxyz = [1, 2, 3]\nkind = \"fancy\"\n";
        let ours: Doc = from_str(text).unwrap();
        let theirs: Doc = toml::from_str(text).unwrap();
        assert_eq!(ours, theirs);
        assert_eq!(ours.list.as_deref(), Some(&[1, 2, 3, 4, 5, 6, 7][..]));
        // Unknown keys and wrong types: toml's own errors, unchanged.
        for bad in [
            "pose = [1,2,3,4,5]\nposes = 1\n",
            "pose = [1,2,3,4,\"x\"]\n",
            "pose = [1,2,3,4,5]\n[inner]\nkind = \"odd\"\n",
            "pose = [1,2,3,4,5\n",
        ] {
            let ours = from_str::<Doc>(bad).unwrap_err();
            let theirs = toml::from_str::<Doc>(bad).unwrap_err();
            assert_eq!(ours.to_string(), theirs.to_string(), "{bad}");
        }
    }
}
