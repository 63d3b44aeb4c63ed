//! JSON form of the C ABI's structs: one schema for the CLI, C and Python.
//!
//! A C struct (e.g. `tsk_controller_config`, `tsk_control_input`) is written as a JSON object
//! whose keys are the struct's field names — nested structs as nested objects, arrays as lists —
//! exactly what Python's `ControllerConfig.to_dict()` produces. Reading is an overlay onto a
//! base value (the defaults, or the previous input): every key present replaces the base's
//! field, absent keys keep it, and a key the struct does not have is an error naming it and the
//! accepted keys at that level. Nothing is hand-listed: the schema follows the struct's fields
//! through serde's derive, so a field added to the C struct is accepted here at once.
//!
//! Value conventions: truth-value fields (`tsk_bool`) take `true`/`false` or 0/1; `null` in a
//! floating-point field means NaN (JSON has no NaN; used for fault injection and written for
//! non-finite outputs).

use serde::de::{self, DeserializeOwned, IntoDeserializer, MapAccess, SeqAccess, Visitor};
use serde::Serialize;
use serde_json::Value;

/// The JSON object of `value` (struct field names as keys; NaN written as `null`).
pub fn to_json<T: Serialize>(value: &T) -> Value {
    serde_json::to_value(value).unwrap_or(Value::Null)
}

/// `base` with the keys of `patch` applied (see the module doc); `what` names the source in errors.
pub fn overlay<T: Serialize + DeserializeOwned>(base: &T, patch: &Value, what: &str) -> Result<T, String> {
    let mut merged = to_json(base);
    merge(&mut merged, patch, what)?;
    T::deserialize(NanAware(&merged)).map_err(|e| format!("{what}: {e}"))
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a truth value",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "an object",
    }
}

/// Applies `patch` onto `base` in place, checking keys, list lengths and value kinds.
pub fn merge(base: &mut Value, patch: &Value, path: &str) -> Result<(), String> {
    match (base, patch) {
        (Value::Object(b), Value::Object(p)) => {
            for (k, v) in p {
                let sub = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                if !b.contains_key(k) {
                    let accepted: Vec<&str> = b.keys().map(String::as_str).collect();
                    return Err(format!("{path}: unknown key \"{k}\" (accepted: {})", accepted.join(", ")));
                }
                if let Some(slot) = b.get_mut(k) {
                    merge(slot, v, &sub)?;
                }
            }
            Ok(())
        }
        (Value::Object(_), other) => Err(format!("{path}: expected an object, got {}", kind(other))),
        (Value::Array(b), Value::Array(p)) => {
            if b.len() != p.len() {
                return Err(format!("{path}: expected {} values, got {}", b.len(), p.len()));
            }
            for (i, (slot, v)) in b.iter_mut().zip(p).enumerate() {
                merge(slot, v, &format!("{path}[{i}]"))?;
            }
            Ok(())
        }
        (Value::Array(b), other) => Err(format!("{path}: expected a list of {} values, got {}", b.len(), kind(other))),
        // scalars: a number slot (or a NaN float, serialised as null) takes a number, a truth
        // value (tsk_bool is an integer) or null (NaN); the typed read below checks the rest
        (slot @ (Value::Number(_) | Value::Null | Value::Bool(_)), v @ (Value::Number(_) | Value::Null | Value::Bool(_))) => {
            *slot = v.clone();
            Ok(())
        }
        (_, other) => Err(format!("{path}: expected a number or a truth value, got {}", kind(other))),
    }
}

/// A `serde_json::Value` deserializer that reads `null` as NaN in floating-point fields and
/// `true`/`false` as 1/0 in integer fields (the C ABI's `tsk_bool` is a `uint8_t`).
struct NanAware<'a>(&'a Value);

type DeError = de::value::Error;

impl<'de, 'a> de::Deserializer<'de> for NanAware<'a> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Null => visitor.visit_unit(),
            Value::Bool(b) => visitor.visit_bool(*b),
            Value::Number(n) => {
                if let Some(u) = n.as_u64() {
                    visitor.visit_u64(u)
                } else if let Some(i) = n.as_i64() {
                    visitor.visit_i64(i)
                } else {
                    visitor.visit_f64(n.as_f64().unwrap_or(f64::NAN))
                }
            }
            Value::String(s) => visitor.visit_str(s),
            Value::Array(a) => visitor.visit_seq(Seq(a.iter())),
            Value::Object(o) => visitor.visit_map(Map { it: o.iter(), value: None }),
        }
    }

    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Null => visitor.visit_f64(f64::NAN),
            Value::Number(n) => visitor.visit_f64(n.as_f64().unwrap_or(f64::NAN)),
            other => Err(de::Error::custom(format!("expected a number, got {}", kind(other)))),
        }
    }

    fn deserialize_u8<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Bool(b) => visitor.visit_u8(*b as u8),
            _ => self.deserialize_any(visitor),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u16 u32 u64 u128 f32 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

struct Seq<'a>(std::slice::Iter<'a, Value>);

impl<'de, 'a> SeqAccess<'de> for Seq<'a> {
    type Error = DeError;
    fn next_element_seed<T: de::DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, DeError> {
        match self.0.next() {
            Some(v) => seed.deserialize(NanAware(v)).map(Some),
            None => Ok(None),
        }
    }
}

struct Map<'a> {
    it: serde_json::map::Iter<'a>,
    value: Option<&'a Value>,
}

impl<'de, 'a> MapAccess<'de> for Map<'a> {
    type Error = DeError;
    fn next_key_seed<K: de::DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, DeError> {
        match self.it.next() {
            Some((k, v)) => {
                self.value = Some(v);
                let key: de::value::StrDeserializer<'_, DeError> = k.as_str().into_deserializer();
                seed.deserialize(key).map(Some)
            }
            None => Ok(None),
        }
    }
    fn next_value_seed<V: de::DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        match self.value.take() {
            Some(v) => seed.deserialize(NanAware(v)),
            None => Err(de::Error::custom("value without a key")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Serialize, Deserialize, Debug, PartialEq, Clone, Copy)]
    struct Inner {
        gain: [f64; 2],
        on: u8,
    }
    #[derive(Serialize, Deserialize, Debug, Clone, Copy)]
    struct Outer {
        inner: Inner,
        period: f64,
        mode: i32,
    }

    fn base() -> Outer {
        Outer { inner: Inner { gain: [1.0, 2.0], on: 0 }, period: 1e-3, mode: 0 }
    }

    #[test]
    fn overlay_keeps_absent_fields_and_reads_bools_and_null() {
        let patch = serde_json::json!({"inner": {"on": true, "gain": [3.0, null]}, "mode": 1});
        let o = overlay(&base(), &patch, "cfg").unwrap();
        assert_eq!(o.inner.on, 1);
        assert_eq!(o.inner.gain[0], 3.0);
        assert!(o.inner.gain[1].is_nan());
        assert_eq!((o.period, o.mode), (1e-3, 1));
        // round trip: what to_json writes, overlay reads back to the same struct
        let again = overlay(&base(), &to_json(&o), "cfg").unwrap();
        assert_eq!(again.inner.on, 1);
        assert!(again.inner.gain[1].is_nan());
    }

    #[test]
    fn overlay_names_unknown_keys_wrong_lengths_and_kinds() {
        let e = overlay(&base(), &serde_json::json!({"inner": {"gian": [1, 2]}}), "cfg").unwrap_err();
        assert!(e.contains("inner: unknown key \"gian\" (accepted: gain, on)"), "{e}");
        let e = overlay(&base(), &serde_json::json!({"perio": 1}), "cfg").unwrap_err();
        assert!(e.contains("unknown key \"perio\"") && e.contains("accepted: inner, mode, period"), "{e}");
        let e = overlay(&base(), &serde_json::json!({"inner": {"gain": [1]}}), "cfg").unwrap_err();
        assert!(e.contains("inner.gain: expected 2 values, got 1"), "{e}");
        let e = overlay(&base(), &serde_json::json!({"period": "fast"}), "cfg").unwrap_err();
        assert!(e.contains("period: expected a number or a truth value, got a string"), "{e}");
        let e = overlay(&base(), &serde_json::json!({"mode": 1.5}), "cfg").unwrap_err();
        assert!(e.starts_with("cfg: "), "{e}");
        let e = overlay(&base(), &serde_json::json!({"inner": {"on": 300}}), "cfg").unwrap_err();
        assert!(e.starts_with("cfg: "), "{e}");
        let e = overlay(&base(), &serde_json::json!([1]), "cfg").unwrap_err();
        assert!(e.contains("expected an object"), "{e}");
    }
}
