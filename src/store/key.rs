//! Content keys: blake3 over a canonical encoding of a serialisable key struct.
//!
//! # The canonical encoding (version 1)
//!
//! The value is first serialised with serde to a [`serde_json::Value`], then written as compact
//! JSON text by these rules:
//!
//! - objects: members sorted by key, comparing the keys' UTF-8 bytes; written `{"a":1,"b":2}`
//!   with no whitespace;
//! - arrays: in order, `[1,2]`; strings: as `serde_json` escapes them; `null`, `true`, `false`;
//! - numbers are compared by value, so `1`, `1.0` and `1u8` encode alike:
//!   - a number whose value is an integer of magnitude below 2^53 is written as that integer in
//!     decimal (`1`, `-42`, `0`; `-0.0` is written `0`);
//!   - any other number that an `f64` holds exactly is written as Rust's `{:?}` of that `f64`
//!     (shortest round-trip digits, always containing `.` or `e`: `0.1`, `5e-6`, `1e16`);
//!   - an integer too large for an `f64` to hold exactly (beyond 2^53, e.g. a 64-bit seed) is
//!     written in decimal, exactly; it cannot collide with the forms above.
//!
//! NaN and infinities cannot appear: serde_json serialises them as `null`.
//! A golden test pins the text of tricky numbers, so a change of Rust's float formatting would be
//! caught and answered by bumping [`ENCODING_PREFIX`].
//!
//! The key is `blake3(ENCODING_PREFIX ++ canonical text)` in lowercase hex (64 characters).
//! What goes into a key struct (stage kind, parameters, input content digests, format versions)
//! and what stays out (paths, mtimes, thread counts, verbosity) is the caller's contract; see the
//! crate's study and stage modules.

use std::fmt;
use std::fmt::Write as _;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::StoreError;

/// Hashed before the canonical text; bumping it changes every key.
pub const ENCODING_PREFIX: &str = "whirl-key-v1\n";

/// A content key: 64 lowercase hex digits of a blake3 hash.
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Key(String);

impl Key {
    /// The key of `value`: blake3 of [`ENCODING_PREFIX`] followed by [`canonical_json`] of it.
    ///
    /// Fails only if serde cannot turn `value` into JSON (e.g. a map with non-string keys).
    pub fn of<T: Serialize + ?Sized>(value: &T) -> Result<Key, StoreError> {
        Ok(Key::of_canonical(&canonical_json(value)?))
    }

    /// The key of an already canonical text (as produced by [`canonical_json`]).
    pub fn of_canonical(canonical: &str) -> Key {
        let mut h = blake3::Hasher::new();
        h.update(ENCODING_PREFIX.as_bytes());
        h.update(canonical.as_bytes());
        Key(h.finalize().to_hex().to_string())
    }

    /// The 64 hex digits.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The first 12 hex digits, for display.
    pub fn short(&self) -> &str {
        &self.0[..12]
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({})", self.short())
    }
}

impl FromStr for Key {
    type Err = StoreError;

    /// Parses 64 lowercase hex digits.
    fn from_str(s: &str) -> Result<Key, StoreError> {
        if s.len() == 64
            && s.bytes()
                .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
        {
            Ok(Key(s.to_string()))
        } else {
            Err(StoreError::BadInput(format!(
                "`{s}` is not a store key: expected 64 lowercase hex digits"
            )))
        }
    }
}

impl TryFrom<String> for Key {
    type Error = StoreError;
    fn try_from(s: String) -> Result<Key, StoreError> {
        s.parse()
    }
}

impl From<Key> for String {
    fn from(k: Key) -> String {
        k.0
    }
}

/// The canonical text of `value` (see the module docs for the rules).
pub fn canonical_json<T: Serialize + ?Sized>(value: &T) -> Result<String, StoreError> {
    let v = serde_json::to_value(value).map_err(|e| StoreError::KeyEncoding(e.to_string()))?;
    Ok(canonical_json_value(&v))
}

/// The canonical text of a JSON value (see the module docs for the rules).
pub fn canonical_json_value(value: &Value) -> String {
    let mut out = String::new();
    write_value(&mut out, value);
    out
}

fn write_value(out: &mut String, v: &Value) {
    match v {
        Value::Null => out.push_str("null"),
        Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        Value::Number(n) => write_number(out, n),
        Value::String(s) => write_string(out, s),
        Value::Array(items) => {
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_value(out, item);
            }
            out.push(']');
        }
        Value::Object(map) => {
            let mut members: Vec<(&String, &Value)> = map.iter().collect();
            members.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
            out.push('{');
            for (i, (k, item)) in members.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_string(out, k);
                out.push(':');
                write_value(out, item);
            }
            out.push('}');
        }
    }
}

fn write_string(out: &mut String, s: &str) {
    // serde_json's escaping of a plain string cannot fail.
    out.push_str(&serde_json::to_string(s).unwrap_or_default());
}

/// 2^53: below this magnitude every integer is exactly an f64.
const EXACT_INT: f64 = 9_007_199_254_740_992.0;

fn write_number(out: &mut String, n: &serde_json::Number) {
    // Integers: exact as f64?
    let int: Option<i128> = n
        .as_i64()
        .map(i128::from)
        .or_else(|| n.as_u64().map(i128::from));
    let f = match int {
        Some(i) => {
            let f = i as f64;
            // `f as i128` is exact for |f| <= 2^64, which covers every i64/u64.
            if f as i128 != i {
                let _ = write!(out, "{i}");
                return;
            }
            f
        }
        None => match n.as_f64() {
            Some(f) => f,
            None => {
                // Arbitrary-precision numbers are not enabled; keep the text as a last resort.
                out.push_str(&n.to_string());
                return;
            }
        },
    };
    write_f64(out, f);
}

fn write_f64(out: &mut String, f: f64) {
    if f == 0.0 {
        out.push('0'); // also -0.0
    } else if f.fract() == 0.0 && f.abs() < EXACT_INT {
        let _ = write!(out, "{}", f as i64);
    } else {
        let _ = write!(out, "{f:?}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn golden_number_text() {
        let cases: &[(Value, &str)] = &[
            (json!(1), "1"),
            (json!(1.0), "1"),
            (json!(-0.0), "0"),
            (json!(0.1), "0.1"),
            (json!(5e-6), "5e-6"),
            (json!(2.2e-12), "2.2e-12"),
            (json!(1.5), "1.5"),
            (json!(1e16), "1e16"),
            (json!(1e300), "1e300"),
            (json!(9007199254740992u64), "9007199254740992.0"),
            (json!(9007199254740993u64), "9007199254740993"),
            (json!(u64::MAX), "18446744073709551615"),
            (json!(i64::MIN), "-9.223372036854776e18"),
            (json!(-3), "-3"),
        ];
        for (v, want) in cases {
            assert_eq!(canonical_json_value(v), *want, "for {v}");
        }
    }

    #[test]
    fn objects_sorted_compact() {
        let v = json!({"b": [1, 2.5, "x"], "a": {"z": null, "y": true}});
        assert_eq!(
            canonical_json_value(&v),
            r#"{"a":{"y":true,"z":null},"b":[1,2.5,"x"]}"#
        );
    }

    #[test]
    fn key_parse() {
        let k = Key::of(&json!({"a": 1})).unwrap();
        assert_eq!(k.as_str().len(), 64);
        assert_eq!(k.as_str().parse::<Key>().unwrap(), k);
        assert!("xyz".parse::<Key>().is_err());
        assert!(k.as_str().to_uppercase().parse::<Key>().is_err());
    }
}
