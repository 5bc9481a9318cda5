//! Serialized FMU state: a fixed header that lets a foreign, truncated, padded or
//! corrupted blob be rejected with `fmi2Error` instead of being trusted.
//!
//! Layout (little endian), format 2: magic `ETQFMI2S` (8) | format version u32 (4) |
//! model GUID, 38 ASCII bytes | payload length u64 (8) | FMI state bit u16 (2) |
//! time f64 bits (8) | checksum u64 (8) | model payload (`Model::save_state`,
//! payload length bytes). The checksum is FNV-1a 64 over every other byte of the
//! blob, header and payload. Format 1 (JSON payload, no checksum) is refused.

use crate::state::FmiState;
use serde::{de::DeserializeOwned, Serialize};

const MAGIC: &[u8; 8] = b"ETQFMI2S";
/// 2: MessagePack payload and a checksum (1 had JSON, which lost non-finite f64s).
const FORMAT: u32 = 2;
const GUID_LEN: usize = 38;
const LEN_AT: usize = 8 + 4 + GUID_LEN;
const STATE_AT: usize = LEN_AT + 8;
const TIME_AT: usize = STATE_AT + 2;
const CHECKSUM_AT: usize = TIME_AT + 8;
pub const HEADER_LEN: usize = CHECKSUM_AT + 8;

/// The glue's part of a saved state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Header {
    pub state: FmiState,
    pub time: f64,
}

/// FNV-1a 64 (Fowler, Noll, Vo) of `parts` in order. Each step, `h = (h ^ b) * P`
/// with `P` odd, is a bijection of `h` and injective in `b`, so a change confined
/// to one byte (any bit flips in it) always changes the sum; wider corruption goes
/// unnoticed with odds of about 2^-64. An integrity check, not an authentication:
/// whoever rewrites a blob can recompute it, so `load_state` still validates.
fn fnv1a(parts: &[&[u8]]) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    parts
        .iter()
        .flat_map(|p| p.iter())
        .fold(OFFSET, |h, &b| (h ^ b as u64).wrapping_mul(PRIME))
}

/// The checksum of a whole blob: everything but the checksum field itself.
fn checksum(blob: &[u8]) -> u64 {
    fnv1a(&[&blob[..CHECKSUM_AT], &blob[HEADER_LEN..]])
}

/// Writes the checksum of `blob` (at least `HEADER_LEN` bytes) into its header.
fn seal(blob: &mut [u8]) {
    let sum = checksum(blob);
    blob[CHECKSUM_AT..HEADER_LEN].copy_from_slice(&sum.to_le_bytes());
}

/// The blob of `header` and `payload`. Writes any header as given: `decode` is
/// where a state the glue never saves in is refused.
pub fn encode(guid: &str, header: Header, payload: &[u8]) -> Vec<u8> {
    debug_assert_eq!(guid.len(), GUID_LEN);
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&header.state.bit().to_le_bytes());
    out.extend_from_slice(&header.time.to_bits().to_le_bytes());
    out.extend_from_slice(&[0; 8]);
    out.extend_from_slice(payload);
    seal(&mut out);
    out
}

fn u64_at(head: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(head[at..at + 8].try_into().unwrap_or_default())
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
    if &head[12..LEN_AT] != guid.as_bytes() {
        return Err(format!(
            "serialized state belongs to model {}, not {guid}",
            String::from_utf8_lossy(&head[12..LEN_AT])
        ));
    }
    let len = u64_at(head, LEN_AT);
    if len != payload.len() as u64 {
        return Err(format!(
            "serialized state is truncated or padded: header says {len} payload bytes, got {}",
            payload.len()
        ));
    }
    let (stored, sum) = (u64_at(head, CHECKSUM_AT), checksum(blob));
    if stored != sum {
        return Err(format!(
            "serialized state is corrupted: checksum {stored:#018x}, its bytes give {sum:#018x}"
        ));
    }
    let bit = u16::from_le_bytes(head[STATE_AT..TIME_AT].try_into().unwrap_or_default());
    let state = FmiState::from_bit(bit)
        .filter(|s| s.can_be_saved())
        .ok_or_else(|| {
            let name = FmiState::from_bit(bit).map_or("no state".into(), |s| format!("{s:?}"));
            let saved: Vec<String> = FmiState::ALL
                .iter()
                .filter(|s| s.can_be_saved())
                .map(|s| format!("{s:?}"))
                .collect();
            format!(
                "serialized state has FMI state {bit} ({name}); this FMU saves only in {}",
                saved.join(", ")
            )
        })?;
    // Any finite time is one: fmi2SetupExperiment takes any finite startTime
    // (negative too) and fmi2DoStep refuses a step whose end is not finite.
    let time = f64::from_bits(u64_at(head, TIME_AT));
    if !time.is_finite() {
        return Err(format!(
            "serialized state has time {time}; a saved time is finite"
        ));
    }
    Ok((Header { state, time }, payload))
}

/// serde helper for [`crate::Model::save_state`]: MessagePack (`rmp-serde`),
/// structs as maps with their field names.
///
/// Why MessagePack: a state must restore every f64 bit for bit, NaN (with its
/// payload) and infinities included, because a model may hold them legitimately
/// (a non-finite input is kept as set, and fmi2GetReal returns it; the acoustic
/// link starts its channel's busy time at -inf). JSON has no such numbers
/// (serde_json writes `null` and refuses it back: format 1's bug); MessagePack
/// stores an f64 as its 8 IEEE bytes. It also describes itself, so every serde
/// shape reads back: bincode does not, and cannot read an internally tagged enum
/// such as `controller::link::LossModel` (`#[serde(tag = "model")]`), which is in
/// the controller FMU's state.
pub fn to_bytes<T: Serialize>(value: &T) -> Result<Vec<u8>, String> {
    rmp_serde::to_vec_named(value).map_err(|e| format!("cannot serialize model state: {e}"))
}

/// serde helper for [`crate::Model::load_state`]: the inverse of [`to_bytes`];
/// bytes after the value are refused.
pub fn from_bytes<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    // A reader over a cursor, for its position (the slice reader does not tell
    // where it stopped). A forged length cannot make it allocate much: it grows
    // a string's buffer as bytes arrive, serde preallocates at most 1 MiB for a
    // sequence, and nesting stops at depth 1024.
    let mut de = rmp_serde::Deserializer::new(std::io::Cursor::new(bytes));
    let value =
        T::deserialize(&mut de).map_err(|e| format!("cannot deserialize model state: {e}"))?;
    let rest = bytes.len() as u64 - de.position();
    if rest != 0 {
        return Err(format!("model state has {rest} bytes after its end"));
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    const G: &str = "{01234567-89ab-cdef-0123-456789abcdef}";

    fn blob(state: FmiState, time: f64, payload: &[u8]) -> Vec<u8> {
        encode(G, Header { state, time }, payload)
    }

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
        // truncated anywhere, padded, foreign GUID, bad magic, old format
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
        let mut old = b.clone();
        old[8..12].copy_from_slice(&1u32.to_le_bytes());
        seal(&mut old);
        assert!(decode(G, &old)
            .unwrap_err()
            .contains("format 1, expected 2"));
    }

    /// A state holding NaN (any payload), infinities, -0.0 or
    /// subnormals must restore bit for bit (JSON wrote them as `null`), in any
    /// serde shape a model uses, an internally tagged enum included (which a
    /// format that does not describe itself, bincode, cannot read back).
    #[test]
    fn payload_helpers_keep_every_f64_bit() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind", rename_all = "snake_case")]
        enum Tagged {
            Off,
            Gain { k: f64 },
        }
        #[derive(Debug, Serialize, Deserialize)]
        struct State {
            xs: Vec<f64>,
            pair: [f64; 2],
            maybe: Option<f64>,
            tagged: Vec<Tagged>,
        }
        let specials = [
            f64::NAN,
            -f64::NAN,
            f64::from_bits(0x7ff8_dead_beef_0001), // quiet NaN with a payload
            f64::from_bits(0x7ff0_0000_0000_0001), // signalling NaN
            f64::from_bits(0xfff4_0000_0000_abcd), // negative signalling NaN
            f64::INFINITY,
            f64::NEG_INFINITY,
            -0.0,
            0.0,
            f64::from_bits(1),                      // smallest subnormal
            -f64::from_bits(0x000f_ffff_ffff_ffff), // largest subnormal, negative
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
        ];
        let sweep = (0..2000).map(|i| (i as f64 * 0.7311).sin() * 10f64.powi(i % 40 - 20));
        let xs: Vec<f64> = specials.iter().copied().chain(sweep).collect();
        let state = State {
            xs: xs.clone(),
            pair: [f64::NEG_INFINITY, specials[2]],
            maybe: Some(f64::from_bits(0x7ff8_0000_0000_0042)),
            tagged: vec![Tagged::Off, Tagged::Gain { k: f64::NAN }],
        };
        let back: State = from_bytes(&to_bytes(&state).unwrap()).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.xs), bits(&xs));
        assert_eq!(bits(&back.pair), bits(&state.pair));
        assert_eq!(back.maybe.map(f64::to_bits), Some(0x7ff8_0000_0000_0042));
        assert_eq!(back.tagged[0], Tagged::Off);
        assert!(matches!(back.tagged[1], Tagged::Gain { k } if k.to_bits() == f64::NAN.to_bits()));
    }

    #[test]
    fn payload_helpers_refuse_truncated_and_trailing_bytes() {
        let b = to_bytes(&vec![1.5f64, -2.0]).unwrap();
        for n in 0..b.len() {
            assert!(from_bytes::<Vec<f64>>(&b[..n]).is_err(), "truncated at {n}");
        }
        let mut long = b.clone();
        long.push(0xc0);
        let e = from_bytes::<Vec<f64>>(&long).unwrap_err();
        assert!(e.contains("1 bytes after its end"), "{e}");
    }

    /// A corrupted byte anywhere in a blob, payload included,
    /// is refused by decode (before the checksum a payload flip was accepted
    /// and handed to the model).
    #[test]
    fn a_flipped_bit_anywhere_is_refused() {
        let payload: Vec<u8> = (0..=255u8).collect();
        let b = blob(FmiState::StepComplete, 1.25, &payload);
        assert!(decode(G, &b).is_ok());
        for k in 0..b.len() {
            for bit in 0..8 {
                let mut bad = b.clone();
                bad[k] ^= 1 << bit;
                let e = decode(G, &bad).unwrap_err();
                if k >= STATE_AT {
                    assert!(e.contains("checksum"), "byte {k} bit {bit}: {e}");
                }
            }
        }
    }

    /// A saved time is finite (a NaN time would make every later
    /// communication-point check pass vacuously), and the state is one this glue
    /// can have saved in.
    #[test]
    fn header_refuses_non_finite_times_and_states_never_saved_in() {
        for t in [
            f64::NAN,
            f64::from_bits(0xfff8_0000_0000_0001),
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            let e = decode(G, &blob(FmiState::StepComplete, t, b"")).unwrap_err();
            assert!(e.contains("time"), "{t}: {e}");
        }
        // fmi2SetupExperiment accepts a negative startTime: such a state restores.
        for t in [-5.0, -0.0, 0.0, 1e300] {
            let (h, _) = decode(G, &blob(FmiState::StepComplete, t, b"")).unwrap();
            assert_eq!(h.time.to_bits(), t.to_bits());
        }
        use FmiState::*;
        for s in [Instantiated, InitializationMode, StepComplete, Terminated] {
            assert_eq!(decode(G, &blob(s, 0.0, b"")).unwrap().0.state, s);
        }
        for s in [
            StartAndEnd,
            StepInProgress,
            StepFailed,
            StepCanceled,
            Error,
            Fatal,
        ] {
            let e = decode(G, &blob(s, 0.0, b"")).unwrap_err();
            assert!(e.contains("FMI state"), "{s:?}: {e}");
        }
        // A bit that is no state at all, with a valid checksum.
        let mut b = blob(StepComplete, 0.0, b"");
        b[STATE_AT..TIME_AT].copy_from_slice(&3u16.to_le_bytes());
        seal(&mut b);
        assert!(decode(G, &b).unwrap_err().contains("FMI state 3"));
    }
}
