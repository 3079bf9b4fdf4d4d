//! Serde for the engine's closed sets (mode, prefetch order, kernel) by their names, as the
//! CLI, the keywords and the messages spell them (`"front-to-back"`).

use std::str::FromStr;

use brickcast_exec::{Mode, PrefetchOrder};
use brickcast_render::Simd;
use serde::{Deserialize, Deserializer, Serializer};

/// A closed set whose members have names.
pub trait Named: Copy + FromStr<Err = String> {
    fn name_of(self) -> &'static str;
}

impl Named for Mode {
    fn name_of(self) -> &'static str {
        self.name()
    }
}

impl Named for PrefetchOrder {
    fn name_of(self) -> &'static str {
        self.name()
    }
}

impl Named for Simd {
    fn name_of(self) -> &'static str {
        self.name()
    }
}

pub fn serialize<T: Named, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(v.name_of())
}

pub fn deserialize<'de, T: Named, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
    let s = String::deserialize(d)?;
    s.parse().map_err(serde::de::Error::custom)
}
