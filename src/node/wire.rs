//! Decoding of SpeedBump samples exactly as the node's subscription does it: ros2-client's
//! subscriptions read through RustDDS's `CDRDeserializerAdapter`, so the property tests and
//! the corpus replay (`tests/reliability.rs`) exercise the same code a malformed sample from
//! the wire meets.

use crate::msgs::SpeedBump;
use ros2_client::dds::rustdds::no_key::DeserializerAdapter;
use ros2_client::dds::rustdds::{CDRDeserializerAdapter, RepresentationIdentifier};
use thiserror::Error;

/// Why a serialized payload is not a SpeedBump.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum WireError {
    /// Fewer than the 4 bytes of the encapsulation header.
    #[error("{0} bytes: shorter than the 4-byte encapsulation header")]
    Short(usize),
    /// An encapsulation RustDDS's CDR adapter does not read (e.g. PL_CDR, XCDR2).
    #[error("unsupported encapsulation {0:02x} {1:02x}")]
    Encapsulation(u8, u8),
    /// The body does not decode as a SpeedBump.
    #[error("cannot decode a SpeedBump: {0}")]
    Decode(String),
}

/// Decodes a serialized payload (4-byte encapsulation header, then the CDR body) as the
/// node's subscription would. RustDDS checks the encapsulation against the adapter's
/// supported encodings before decoding, so this does too.
pub fn decode_speed_bump(payload: &[u8]) -> Result<SpeedBump, WireError> {
    let (head, body) = match payload {
        [a, b, _, _, body @ ..] => ([*a, *b], body),
        _ => return Err(WireError::Short(payload.len())),
    };
    let encoding = RepresentationIdentifier::from_bytes(&head)
        .map_err(|e| WireError::Decode(e.to_string()))?;
    let supported =
        <CDRDeserializerAdapter<SpeedBump> as DeserializerAdapter<SpeedBump>>::supported_encodings(
        );
    if !supported.contains(&encoding) {
        return Err(WireError::Encapsulation(head[0], head[1]));
    }
    <CDRDeserializerAdapter<SpeedBump> as DeserializerAdapter<SpeedBump>>::from_bytes(
        body, encoding,
    )
    .map_err(|e| WireError::Decode(e.to_string()))
}
