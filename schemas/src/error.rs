//! Why a message could not be encoded or a payload was refused: the
//! error types of [`crate::encode`] and [`crate::decode`], apart from both
//! so that the reader (`de.rs`) and the codec (`wire.rs`) share them
//! without importing each other.

use crate::validate::{ValidationError, Violation};

/// Why a message could not be encoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// A field breaks a rule (see [`Message::validate`](crate::Message::validate)).
    #[error("cannot encode: {0}")]
    Invalid(#[from] ValidationError),
    /// The encoding is larger than [`MAX_PAYLOAD_BYTES`](crate::limits::MAX_PAYLOAD_BYTES).
    #[error("cannot encode {message}: {len} bytes exceeds the maximum payload {max}")]
    TooLarge {
        /// The message type.
        message: &'static str,
        /// The encoded length.
        len: usize,
        /// [`MAX_PAYLOAD_BYTES`](crate::limits::MAX_PAYLOAD_BYTES).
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
    /// The payload is larger than [`MAX_PAYLOAD_BYTES`](crate::limits::MAX_PAYLOAD_BYTES); nothing was read.
    #[error("payload of {len} bytes exceeds the maximum {max}")]
    TooLarge {
        /// The payload length.
        len: usize,
        /// [`MAX_PAYLOAD_BYTES`](crate::limits::MAX_PAYLOAD_BYTES).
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
