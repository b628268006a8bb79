//! The crate's one encode/decode pair.
//!
//! Every Zenoh payload is one postcard-encoded [`Message`], nothing around
//! it (no length, no version byte: the version is in the key). [`encode`]
//! refuses a message that [`decode`] would refuse, so whatever one agent
//! sends, another accepts.

use crate::de::Reader;
use crate::error::{DecodeError, DecodeErrorKind, EncodeError};
use crate::limits::MAX_PAYLOAD_BYTES;
use crate::messages::Message;

/// Validates `message` and encodes it as one postcard payload.
///
/// Refuses a message that breaks a rule or whose encoding exceeds
/// [`MAX_PAYLOAD_BYTES`], so every payload this returns decodes.
pub fn encode<M: Message>(message: &M) -> Result<Vec<u8>, EncodeError> {
    message.validate()?;
    let bytes = postcard::to_allocvec(message).map_err(|e| EncodeError::Serialize {
        message: M::NAME,
        reason: e.to_string(),
    })?;
    if bytes.len() > MAX_PAYLOAD_BYTES {
        return Err(EncodeError::TooLarge {
            message: M::NAME,
            len: bytes.len(),
            max: MAX_PAYLOAD_BYTES,
        });
    }
    Ok(bytes)
}

/// Decodes one payload as `M` and validates it.
///
/// Refuses payloads over [`MAX_PAYLOAD_BYTES`], trailing bytes,
/// non-canonical varints, length prefixes beyond the input or the field's
/// bound, non-finite floats, bad ids, unknown enum tags, and anything
/// [`Message::validate`] refuses. Never panics. Allocation is bounded by a
/// small multiple of the payload length: a length prefix is checked against
/// the bytes left and the field's bound before anything is allocated, and
/// the worst case measured (a 1 MiB `Assignment` of one-character member
/// ids) peaked at about 13 bytes of heap per payload byte.
pub fn decode<M: Message>(bytes: &[u8]) -> Result<M, DecodeError> {
    if bytes.len() > MAX_PAYLOAD_BYTES {
        return Err(DecodeError {
            path: M::NAME.to_owned(),
            kind: DecodeErrorKind::TooLarge {
                len: bytes.len(),
                max: MAX_PAYLOAD_BYTES,
            },
        });
    }
    let mut reader = Reader::new(bytes, M::NAME);
    let message = M::deserialize(&mut reader).map_err(|e| reader.finish_error(e))?;
    if reader.remaining() != 0 {
        return Err(DecodeError {
            path: M::NAME.to_owned(),
            kind: DecodeErrorKind::TrailingBytes {
                count: reader.remaining(),
            },
        });
    }
    message.validate()?;
    Ok(message)
}
