//! Serialized FMU state: a fixed header that lets a foreign, truncated or padded
//! blob be rejected with `fmi2Error` instead of being trusted.
//!
//! Layout (little endian): magic `ETQFMI2S` (8) | format version u32 (4) |
//! model GUID, 38 ASCII bytes | payload length u64 (8) | FMI state bit u16 (2) |
//! time f64 bits (8) | model payload (`Model::save_state`, payload length bytes).

use crate::state::FmiState;
use serde::{de::DeserializeOwned, Serialize};

const MAGIC: &[u8; 8] = b"ETQFMI2S";
const FORMAT: u32 = 1;
const GUID_LEN: usize = 38;
pub const HEADER_LEN: usize = 8 + 4 + GUID_LEN + 8 + 2 + 8;

/// The glue's part of a saved state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Header {
    pub state: FmiState,
    pub time: f64,
}

pub fn encode(guid: &str, header: Header, payload: &[u8]) -> Vec<u8> {
    debug_assert_eq!(guid.len(), GUID_LEN);
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&header.state.bit().to_le_bytes());
    out.extend_from_slice(&header.time.to_bits().to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// Checks the header and returns it with the model payload.
pub fn decode<'a>(guid: &str, blob: &'a [u8]) -> Result<(Header, &'a [u8]), String> {
    if blob.len() < HEADER_LEN {
        return Err(format!(
            "serialized state has {} bytes, less than the {HEADER_LEN}-byte header",
            blob.len()
        ));
    }
    let (head, payload) = blob.split_at(HEADER_LEN);
    if &head[..8] != MAGIC {
        return Err("serialized state does not come from this FMU glue (bad magic)".into());
    }
    let format = u32::from_le_bytes(head[8..12].try_into().unwrap_or_default());
    if format != FORMAT {
        return Err(format!(
            "serialized state has format {format}, expected {FORMAT}"
        ));
    }
    if &head[12..12 + GUID_LEN] != guid.as_bytes() {
        return Err(format!(
            "serialized state belongs to model {}, not {guid}",
            String::from_utf8_lossy(&head[12..12 + GUID_LEN])
        ));
    }
    let mut at = 12 + GUID_LEN;
    let mut take = |n: usize| {
        let s = &head[at..at + n];
        at += n;
        s
    };
    let len = u64::from_le_bytes(take(8).try_into().unwrap_or_default());
    let bit = u16::from_le_bytes(take(2).try_into().unwrap_or_default());
    let time = f64::from_bits(u64::from_le_bytes(take(8).try_into().unwrap_or_default()));
    if len != payload.len() as u64 {
        return Err(format!(
            "serialized state is truncated or padded: header says {len} payload bytes, got {}",
            payload.len()
        ));
    }
    let state = FmiState::from_bit(bit)
        .filter(|s| !matches!(s, FmiState::StartAndEnd | FmiState::Fatal))
        .ok_or_else(|| format!("serialized state has an invalid FMI state {bit}"))?;
    Ok((Header { state, time }, payload))
}

/// serde helper for [`crate::Model::save_state`]: JSON with exact f64 round trip.
pub fn to_bytes<T: Serialize>(value: &T) -> Result<Vec<u8>, String> {
    serde_json::to_vec(value).map_err(|e| format!("cannot serialize model state: {e}"))
}

/// serde helper for [`crate::Model::load_state`].
pub fn from_bytes<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    serde_json::from_slice(bytes).map_err(|e| format!("cannot deserialize model state: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: &str = "{01234567-89ab-cdef-0123-456789abcdef}";

    #[test]
    fn round_trip_and_rejections() {
        let h = Header {
            state: FmiState::StepComplete,
            time: 0.1 + 0.2,
        };
        let b = encode(G, h, b"payload");
        let (h2, p) = decode(G, &b).unwrap();
        assert_eq!(h2, h);
        assert_eq!(h2.time.to_bits(), h.time.to_bits());
        assert_eq!(p, b"payload");
        // truncated anywhere, padded, foreign GUID, bad magic, bad state
        for n in 0..b.len() {
            assert!(decode(G, &b[..n]).is_err(), "truncated at {n}");
        }
        let mut padded = b.clone();
        padded.push(0);
        assert!(decode(G, &padded).is_err());
        let other = G.replace('0', "f");
        assert!(decode(&other, &b).unwrap_err().contains("belongs to"));
        let mut bad = b.clone();
        bad[0] = b'X';
        assert!(decode(G, &bad).unwrap_err().contains("magic"));
        let mut bad = b.clone();
        bad[12 + GUID_LEN + 8] = 3;
        assert!(decode(G, &bad).is_err());
    }

    #[test]
    fn json_helper_is_bit_exact() {
        let xs: Vec<f64> = (0..2000)
            .map(|i| (i as f64 * 0.7311).sin() * 10f64.powi(i % 40 - 20))
            .collect();
        let back: Vec<f64> = from_bytes(&to_bytes(&xs).unwrap()).unwrap();
        for (a, b) in xs.iter().zip(&back) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert!(from_bytes::<Vec<f64>>(b"[1,").is_err());
    }
}
