//! JSON with infinities: every JSON document amfc writes goes through [`to_string_pretty`] or
//! [`to_string`], which write an infinite number as the string `"inf"` or `"-inf"` (and NaN as
//! `"nan"`) where serde_json alone writes `null`. `null` is kept for what does not exist (a
//! metric that is not defined, an absent option), so the two never look alike.
//!
//! ```
//! # use amfc_core::json;
//! #[derive(serde::Serialize)]
//! struct Row { ise: f64, rise_time_ms: Option<f64> }
//! let text = json::to_string(&Row { ise: f64::INFINITY, rise_time_ms: None }).unwrap();
//! assert_eq!(text, r#"{"ise":"inf","rise_time_ms":null}"#);
//! ```
//!
//! It works as a wrapper around any serde serializer ([`Finite`]): every value passes through
//! unchanged except a non-finite `f32` or `f64`.

use serde::ser::{
    Serialize, SerializeMap, SerializeSeq, SerializeStruct, SerializeStructVariant, SerializeTuple,
    SerializeTupleStruct, SerializeTupleVariant, Serializer,
};

/// `value` as pretty-printed JSON (two-space indent, struct fields in order), infinities as
/// `"inf"` and `"-inf"`.
pub fn to_string_pretty<T: Serialize + ?Sized>(value: &T) -> serde_json::Result<String> {
    serde_json::to_string_pretty(&Finite(value))
}

/// `value` as compact JSON, infinities as `"inf"` and `"-inf"`.
pub fn to_string<T: Serialize + ?Sized>(value: &T) -> serde_json::Result<String> {
    serde_json::to_string(&Finite(value))
}

/// The string a non-finite number is written as: `inf`, `-inf` or `nan`.
fn non_finite_name(x: f64) -> &'static str {
    if x.is_nan() {
        "nan"
    } else if x > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// A value, or a serializer, that writes non-finite floats as strings: `Finite(&value)` is
/// `Serialize`; `Finite(serializer)` is a `Serializer` (and each of its compound states
/// wraps what it is given again).
#[derive(Debug, Clone, Copy)]
pub struct Finite<T>(pub T);

impl<T: Serialize + ?Sized> Serialize for Finite<&T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(Finite(serializer))
    }
}

/// Forwards a scalar method unchanged.
macro_rules! forward {
    ($($method:ident($ty:ty)),* $(,)?) => {
        $(fn $method(self, v: $ty) -> Result<S::Ok, S::Error> {
            self.0.$method(v)
        })*
    };
}

impl<S: Serializer> Serializer for Finite<S> {
    type Ok = S::Ok;
    type Error = S::Error;
    type SerializeSeq = Finite<S::SerializeSeq>;
    type SerializeTuple = Finite<S::SerializeTuple>;
    type SerializeTupleStruct = Finite<S::SerializeTupleStruct>;
    type SerializeTupleVariant = Finite<S::SerializeTupleVariant>;
    type SerializeMap = Finite<S::SerializeMap>;
    type SerializeStruct = Finite<S::SerializeStruct>;
    type SerializeStructVariant = Finite<S::SerializeStructVariant>;

    forward!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_i128(i128),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_u128(u128),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
    );

    fn serialize_f32(self, v: f32) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            self.0.serialize_f32(v)
        } else {
            self.0.serialize_str(non_finite_name(f64::from(v)))
        }
    }

    fn serialize_f64(self, v: f64) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            self.0.serialize_f64(v)
        } else {
            self.0.serialize_str(non_finite_name(v))
        }
    }

    fn serialize_none(self) -> Result<S::Ok, S::Error> {
        self.0.serialize_none()
    }

    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<S::Ok, S::Error> {
        self.0.serialize_some(&Finite(value))
    }

    fn serialize_unit(self) -> Result<S::Ok, S::Error> {
        self.0.serialize_unit()
    }

    fn serialize_unit_struct(self, name: &'static str) -> Result<S::Ok, S::Error> {
        self.0.serialize_unit_struct(name)
    }

    fn serialize_unit_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
    ) -> Result<S::Ok, S::Error> {
        self.0.serialize_unit_variant(name, index, variant)
    }

    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        name: &'static str,
        value: &T,
    ) -> Result<S::Ok, S::Error> {
        self.0.serialize_newtype_struct(name, &Finite(value))
    }

    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<S::Ok, S::Error> {
        self.0
            .serialize_newtype_variant(name, index, variant, &Finite(value))
    }

    fn serialize_seq(self, len: Option<usize>) -> Result<Self::SerializeSeq, S::Error> {
        self.0.serialize_seq(len).map(Finite)
    }

    fn serialize_tuple(self, len: usize) -> Result<Self::SerializeTuple, S::Error> {
        self.0.serialize_tuple(len).map(Finite)
    }

    fn serialize_tuple_struct(
        self,
        name: &'static str,
        len: usize,
    ) -> Result<Self::SerializeTupleStruct, S::Error> {
        self.0.serialize_tuple_struct(name, len).map(Finite)
    }

    fn serialize_tuple_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Self::SerializeTupleVariant, S::Error> {
        self.0
            .serialize_tuple_variant(name, index, variant, len)
            .map(Finite)
    }

    fn serialize_map(self, len: Option<usize>) -> Result<Self::SerializeMap, S::Error> {
        self.0.serialize_map(len).map(Finite)
    }

    fn serialize_struct(
        self,
        name: &'static str,
        len: usize,
    ) -> Result<Self::SerializeStruct, S::Error> {
        self.0.serialize_struct(name, len).map(Finite)
    }

    fn serialize_struct_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Self::SerializeStructVariant, S::Error> {
        self.0
            .serialize_struct_variant(name, index, variant, len)
            .map(Finite)
    }

    fn is_human_readable(&self) -> bool {
        self.0.is_human_readable()
    }
}

/// The compound states: each element, field or entry is wrapped in [`Finite`] again.
macro_rules! elements {
    ($($trait:ident::$method:ident),* $(,)?) => {
        $(impl<S: $trait> $trait for Finite<S> {
            type Ok = S::Ok;
            type Error = S::Error;

            fn $method<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), S::Error> {
                self.0.$method(&Finite(value))
            }

            fn end(self) -> Result<S::Ok, S::Error> {
                self.0.end()
            }
        })*
    };
}

elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field,
);

macro_rules! fields {
    ($($trait:ident),* $(,)?) => {
        $(impl<S: $trait> $trait for Finite<S> {
            type Ok = S::Ok;
            type Error = S::Error;

            fn serialize_field<T: Serialize + ?Sized>(
                &mut self,
                key: &'static str,
                value: &T,
            ) -> Result<(), S::Error> {
                self.0.serialize_field(key, &Finite(value))
            }

            fn skip_field(&mut self, key: &'static str) -> Result<(), S::Error> {
                self.0.skip_field(key)
            }

            fn end(self) -> Result<S::Ok, S::Error> {
                self.0.end()
            }
        })*
    };
}

fields!(SerializeStruct, SerializeStructVariant);

impl<S: SerializeMap> SerializeMap for Finite<S> {
    type Ok = S::Ok;
    type Error = S::Error;

    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Result<(), S::Error> {
        self.0.serialize_key(&Finite(key))
    }

    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), S::Error> {
        self.0.serialize_value(&Finite(value))
    }

    fn end(self) -> Result<S::Ok, S::Error> {
        self.0.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[derive(serde::Serialize)]
    struct Inner {
        values: Vec<f64>,
        pair: (f32, Option<f64>),
    }

    #[derive(serde::Serialize)]
    enum Kind {
        Bound { max: f64 },
        Level(f64),
    }

    #[derive(serde::Serialize)]
    struct Doc {
        name: &'static str,
        finite: f64,
        up: f64,
        down: f64,
        missing: Option<f64>,
        nan: f64,
        inner: Inner,
        kinds: Vec<Kind>,
        map: BTreeMap<&'static str, f64>,
    }

    #[test]
    fn infinities_are_strings_everywhere_and_null_stays_absence() {
        let doc = Doc {
            name: "x",
            finite: 1.5,
            up: f64::INFINITY,
            down: f64::NEG_INFINITY,
            missing: None,
            nan: f64::NAN,
            inner: Inner {
                values: vec![1.0, f64::INFINITY],
                pair: (f32::NEG_INFINITY, Some(f64::INFINITY)),
            },
            kinds: vec![
                Kind::Bound { max: f64::INFINITY },
                Kind::Level(f64::NEG_INFINITY),
            ],
            map: BTreeMap::from([("a", f64::INFINITY), ("b", 2.0)]),
        };
        assert_eq!(
            to_string(&doc).unwrap(),
            r#"{"name":"x","finite":1.5,"up":"inf","down":"-inf","missing":null,"nan":"nan","inner":{"values":[1.0,"inf"],"pair":["-inf","inf"]},"kinds":[{"Bound":{"max":"inf"}},{"Level":"-inf"}],"map":{"a":"inf","b":2.0}}"#
        );
    }

    #[test]
    fn finite_documents_are_serde_jsons_own_bytes() {
        let doc = Inner {
            values: vec![0.1, 1e300, -2.24e-13],
            pair: (0.5, None),
        };
        assert_eq!(
            to_string_pretty(&doc).unwrap(),
            serde_json::to_string_pretty(&doc).unwrap()
        );
    }
}
