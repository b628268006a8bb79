//! The crate's one encode/decode pair.
//!
//! Every Zenoh payload is one postcard-encoded [`Message`], nothing around
//! it (no length, no version byte: the version is in the key). [`encode`]
//! refuses a message that [`decode`] would refuse, so whatever one agent
//! sends, another accepts.

use crate::de::Reader;
use crate::limits::MAX_PAYLOAD_BYTES;
use crate::messages::Message;
use crate::validate::{ValidationError, Violation};

/// Why a message could not be encoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// A field breaks a rule (see [`Message::validate`]).
    #[error("cannot encode: {0}")]
    Invalid(#[from] ValidationError),
    /// The encoding is larger than [`MAX_PAYLOAD_BYTES`].
    #[error("cannot encode {message}: {len} bytes exceeds the maximum payload {max}")]
    TooLarge {
        /// The message type.
        message: &'static str,
        /// The encoded length.
        len: usize,
        /// [`MAX_PAYLOAD_BYTES`].
        max: usize,
    },
    /// The serialiser failed (not expected for this crate's types).
    #[error("cannot encode {message}: {reason}")]
    Serialize {
        /// The message type.
        message: &'static str,
        /// The serialiser's error.
        reason: String,
    },
}

/// Why a payload was refused.
///
/// Displays as `<path>: <kind>`, e.g.
/// `Assignment.clusters[2].centre[1]: not finite (NaN)`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {kind}")]
pub struct DecodeError {
    /// Where the problem is: the message name, then the field path
    /// (`.field`, `[index]`, `.Variant`). Just the message name for
    /// whole-payload problems (size, trailing bytes).
    pub path: String,
    /// What the problem is.
    pub kind: DecodeErrorKind,
}

/// What was wrong with a payload.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeErrorKind {
    /// The payload is larger than [`MAX_PAYLOAD_BYTES`]; nothing was read.
    #[error("payload of {len} bytes exceeds the maximum {max}")]
    TooLarge {
        /// The payload length.
        len: usize,
        /// [`MAX_PAYLOAD_BYTES`].
        max: usize,
    },
    /// The payload ends in the middle of a field.
    #[error("unexpected end of input")]
    UnexpectedEnd,
    /// Bytes are left after a complete message.
    #[error("{count} trailing byte(s) after the message")]
    TrailingBytes {
        /// How many.
        count: usize,
    },
    /// A varint is overlong (non-canonical) or overflows 64 bits.
    #[error("malformed varint (overlong or overflowing)")]
    BadVarint,
    /// A varint does not fit the field's integer type.
    #[error("integer {value} does not fit in {ty}")]
    IntegerOverflow {
        /// The decoded value.
        value: u64,
        /// The field's type.
        ty: &'static str,
    },
    /// A length prefix claims more bytes than the payload has left.
    #[error("length prefix {len} exceeds the {remaining} byte(s) left")]
    LengthExceedsInput {
        /// The claimed length.
        len: u64,
        /// Bytes left after the prefix.
        remaining: usize,
    },
    /// An enum tag names no variant.
    #[error("unknown variant tag {tag} for {enum_name} ({variants} variants)")]
    UnknownVariant {
        /// The enum type.
        enum_name: &'static str,
        /// The tag read.
        tag: u32,
        /// How many variants the enum has.
        variants: usize,
    },
    /// A bool byte is neither 0 nor 1.
    #[error("invalid bool byte {byte:#04x} (expected 0x00 or 0x01)")]
    BadBool {
        /// The byte read.
        byte: u8,
    },
    /// An option tag is neither 0 nor 1.
    #[error("invalid option tag {byte:#04x} (expected 0x00 or 0x01)")]
    BadOptionTag {
        /// The byte read.
        byte: u8,
    },
    /// A string is not UTF-8.
    #[error("string is not valid UTF-8")]
    BadUtf8,
    /// A value breaks a rule (non-finite float, bound, radius, ...).
    #[error("{0}")]
    Invalid(Violation),
    /// A field's own check refused the value (a bad id, an over-long
    /// sequence); the reason names the value.
    #[error("{reason}")]
    Rejected {
        /// The check's message.
        reason: String,
    },
    /// The reader met a serde type that is not part of the wire format
    /// (a bug in this crate if it ever happens).
    #[error("unsupported serde type: {what}")]
    Unsupported {
        /// What was asked for.
        what: &'static str,
    },
}

impl From<ValidationError> for DecodeError {
    fn from(e: ValidationError) -> Self {
        Self {
            path: e.path,
            kind: DecodeErrorKind::Invalid(e.violation),
        }
    }
}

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
