//! ROS 2 CDR: the serialized form of a message as rmw and rosbag2 carry it.
//!
//! A 4-byte encapsulation header `00 01 00 00` (CDR, little endian, no options), then the
//! body in XCDR1 plain CDR: primitives aligned to their size relative to the start of the
//! body (the header does not count), strings as a uint32 length that includes the NUL, the
//! bytes and the NUL. The body comes from `cdr-encoding`, the serde codec ros2-client uses,
//! so this is the same byte stream the node puts on the wire.

use super::BagError;
use byteorder::LittleEndian;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// The encapsulation header of little-endian plain CDR (`CDR_LE`).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The CDR serialization (header + body) of `message`.
pub fn encode<M: Serialize>(message: &M) -> Result<Vec<u8>, BagError> {
    let body = cdr_encoding::to_vec::<M, LittleEndian>(message)
        .map_err(|e| BagError::Cdr(e.to_string()))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Checks that `data` starts with a plain-CDR encapsulation header (little or big endian).
pub fn check_header(data: &[u8]) -> Result<(), BagError> {
    match data {
        [0x00, 0x00 | 0x01, _, _, ..] => Ok(()),
        [a, b, _, _, ..] => Err(BagError::Cdr(format!(
            "unsupported encapsulation {a:02x} {b:02x} (want 00 01: CDR_LE)"
        ))),
        _ => Err(BagError::Cdr(format!(
            "{} bytes: shorter than the encapsulation header",
            data.len()
        ))),
    }
}

/// The message in a CDR serialization (header + body). Accepts little- and big-endian plain
/// CDR, as a rosbag2 file may hold either.
pub fn decode<M: DeserializeOwned>(data: &[u8]) -> Result<M, BagError> {
    check_header(data)?;
    let body = &data[4..];
    let decoded = if data[1] == 0x01 {
        cdr_encoding::from_bytes::<M, LittleEndian>(body)
    } else {
        cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body)
    };
    decoded
        .map(|(m, _)| m)
        .map_err(|e| BagError::Cdr(e.to_string()))
}
