//! Canonical encoding of JSON values for hashing: independent of map insertion order, of
//! serde_json features, and of float formatting.
//!
//! Encoding (every item starts with a one-byte tag):
//! - `n` null; `t` / `f` booleans;
//! - `u` u64, `i` i64 (negative integers only), little-endian 8 bytes;
//! - `d` f64: its IEEE-754 bit pattern, little-endian 8 bytes (so `0.1` is the exact double
//!   that parsed, `-0.0` differs from `0.0`; NaN never reaches here, validation rejects it);
//! - `s` string: u64 byte length then UTF-8 bytes;
//! - `[` array: u64 length then items; `{` object: u64 length then (key string, value) pairs
//!   sorted by key bytes.

use serde_json::Value;

/// Append the canonical encoding of `v` to `out`.
pub fn encode_into(v: &Value, out: &mut Vec<u8>) {
    match v {
        Value::Null => out.push(b'n'),
        Value::Bool(true) => out.push(b't'),
        Value::Bool(false) => out.push(b'f'),
        Value::Number(n) => {
            if let Some(u) = n.as_u64() {
                out.push(b'u');
                out.extend_from_slice(&u.to_le_bytes());
            } else if let Some(i) = n.as_i64() {
                out.push(b'i');
                out.extend_from_slice(&i.to_le_bytes());
            } else {
                out.push(b'd');
                out.extend_from_slice(&n.as_f64().unwrap_or(f64::NAN).to_bits().to_le_bytes());
            }
        }
        Value::String(s) => string(s, out),
        Value::Array(a) => {
            out.push(b'[');
            out.extend_from_slice(&(a.len() as u64).to_le_bytes());
            for x in a {
                encode_into(x, out);
            }
        }
        Value::Object(m) => {
            out.push(b'{');
            out.extend_from_slice(&(m.len() as u64).to_le_bytes());
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            for k in keys {
                string(k, out);
                encode_into(&m[k], out);
            }
        }
    }
}

fn string(s: &str, out: &mut Vec<u8>) {
    out.push(b's');
    out.extend_from_slice(&(s.len() as u64).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// The canonical encoding of `v`.
pub fn encode(v: &Value) -> Vec<u8> {
    let mut out = Vec::new();
    encode_into(v, &mut out);
    out
}

/// blake3 of a domain tag and the canonical encoding, hex.
pub fn hash(domain: &str, v: &Value) -> String {
    let mut h = blake3::Hasher::new();
    h.update(domain.as_bytes());
    h.update(&[0]);
    h.update(&encode(v));
    h.finalize().to_hex().to_string()
}

/// A task's identity: kind and canonical params (32 hex chars).
pub fn identity(kind: &str, params: &Value) -> String {
    let mut s =
        hash("jamflow-task-identity", &serde_json::json!({ "kind": kind, "params": params }));
    s.truncate(32);
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn key_order_does_not_matter_but_float_bits_do() {
        let a: Value = serde_json::from_str(r#"{"a": 1, "b": [0.1, "x"]}"#).unwrap();
        let b: Value = serde_json::from_str(r#"{"b": [0.1, "x"], "a": 1}"#).unwrap();
        assert_eq!(encode(&a), encode(&b));
        assert_ne!(encode(&json!({"x": 0.0})), encode(&json!({"x": -0.0})));
        assert_ne!(encode(&json!({"x": 1})), encode(&json!({"x": 1.0})));
        assert_ne!(encode(&json!(0.1)), encode(&json!(f64::from_bits(0.1f64.to_bits() + 1))));
    }

    #[test]
    fn encoding_is_stable() {
        // Guard against accidental format changes: they would silently invalidate every cache.
        let v = json!({"k": [1, -2, 0.5, "s", null, true]});
        assert_eq!(hash("t", &v), {
            let mut bytes = b"t\0".to_vec();
            bytes.extend_from_slice(b"{");
            bytes.extend_from_slice(&1u64.to_le_bytes());
            bytes.extend_from_slice(b"s");
            bytes.extend_from_slice(&1u64.to_le_bytes());
            bytes.extend_from_slice(b"k[");
            bytes.extend_from_slice(&6u64.to_le_bytes());
            bytes.push(b'u');
            bytes.extend_from_slice(&1u64.to_le_bytes());
            bytes.push(b'i');
            bytes.extend_from_slice(&(-2i64).to_le_bytes());
            bytes.push(b'd');
            bytes.extend_from_slice(&0.5f64.to_bits().to_le_bytes());
            bytes.push(b's');
            bytes.extend_from_slice(&1u64.to_le_bytes());
            bytes.push(b's');
            bytes.extend_from_slice(b"nt");
            blake3::hash(&bytes).to_hex().to_string()
        });
    }
}
