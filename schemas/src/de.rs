//! A strict, path-tracking reader for the postcard format.
//!
//! Why not `postcard::from_bytes`: postcard drops the text of every custom
//! error (`Error::SerdeDeCustom` carries no message) and knows nothing of
//! field paths, so a rejected sample could only be logged as "bad". This
//! reader accepts exactly the postcard encoding of our message types
//! (`postcard::to_allocvec` writes them; the tests check that postcard reads
//! back everything this reader accepts) and is stricter where postcard is
//! lax:
//!
//! * varints must be canonical (no redundant `0x80 .. 0x00` padding), so
//!   every accepted payload re-encodes to the same bytes;
//! * a length prefix larger than the bytes left is refused before anything
//!   is allocated (every element of every sequence in the protocol takes at
//!   least one byte);
//! * floats must be finite;
//! * an enum tag must name a variant of the enum (checked here, with the
//!   path, rather than by the derived visitor).
//!
//! Recursion depth is bounded by the (non-recursive) message types, not by
//! the input. The path is a stack of [`Segment`]s pushed as the reader
//! descends; an error takes the path of the innermost frame it leaves.

use std::fmt;

use serde::de::{
    self, DeserializeSeed, EnumAccess, IntoDeserializer, SeqAccess, VariantAccess, Visitor,
};

use crate::error::{DecodeError, DecodeErrorKind};
use crate::validate::{render, Segment, Violation};

/// An error while reading, before its path is known.
#[derive(Debug)]
pub(crate) struct WireError {
    path: Option<String>,
    kind: DecodeErrorKind,
}

impl WireError {
    fn new(kind: DecodeErrorKind) -> Self {
        Self { path: None, kind }
    }
}

impl fmt::Display for WireError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.kind, f)
    }
}

impl std::error::Error for WireError {}

impl de::Error for WireError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self::new(DecodeErrorKind::Rejected {
            reason: msg.to_string(),
        })
    }
}

type Result<T> = std::result::Result<T, WireError>;

/// Reads one message from a byte slice.
pub(crate) struct Reader<'de> {
    input: &'de [u8],
    pos: usize,
    root: &'static str,
    path: Vec<Segment>,
}

impl<'de> Reader<'de> {
    /// A reader over `input`; `root` (the message name) starts every path.
    pub(crate) fn new(input: &'de [u8], root: &'static str) -> Self {
        Self {
            input,
            pos: 0,
            root,
            path: Vec::new(),
        }
    }

    /// Bytes not yet consumed.
    pub(crate) fn remaining(&self) -> usize {
        self.input.len() - self.pos
    }

    /// Gives `e` the current path unless an inner frame already did.
    fn fill(&self, mut e: WireError) -> WireError {
        if e.path.is_none() {
            e.path = Some(render(self.root, &self.path));
        }
        e
    }

    /// Converts a reading error into the public error, with its path.
    pub(crate) fn finish_error(&self, e: WireError) -> DecodeError {
        let e = self.fill(e);
        DecodeError {
            path: e.path.unwrap_or_else(|| self.root.to_owned()),
            kind: e.kind,
        }
    }

    fn take(&mut self, n: usize) -> Result<&'de [u8]> {
        if n > self.remaining() {
            return Err(WireError::new(DecodeErrorKind::UnexpectedEnd));
        }
        let bytes = &self.input[self.pos..self.pos + n];
        self.pos += n;
        Ok(bytes)
    }

    fn byte(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }

    /// An unsigned LEB128 varint of at most 64 bits, canonical form only.
    fn varint(&mut self) -> Result<u64> {
        let mut value: u64 = 0;
        for i in 0..10 {
            let b = self.byte()?;
            let low = u64::from(b & 0x7f);
            if i == 9 && b > 0x01 {
                // The tenth byte holds bit 63 only.
                return Err(WireError::new(DecodeErrorKind::BadVarint));
            }
            value |= low << (7 * i);
            if b & 0x80 == 0 {
                if i > 0 && b == 0 {
                    // A trailing zero group: an overlong encoding.
                    return Err(WireError::new(DecodeErrorKind::BadVarint));
                }
                return Ok(value);
            }
        }
        Err(WireError::new(DecodeErrorKind::BadVarint))
    }

    fn varint_u32(&mut self) -> Result<u32> {
        let value = self.varint()?;
        u32::try_from(value)
            .map_err(|_| WireError::new(DecodeErrorKind::IntegerOverflow { value, ty: "u32" }))
    }

    /// A sequence or string length, refused if larger than the bytes left.
    fn length(&mut self) -> Result<usize> {
        let len = self.varint()?;
        let remaining = self.remaining();
        match usize::try_from(len) {
            Ok(n) if n <= remaining => Ok(n),
            _ => Err(WireError::new(DecodeErrorKind::LengthExceedsInput {
                len,
                remaining,
            })),
        }
    }

    /// Runs `f` with `segment` pushed, giving errors inside it that path.
    fn within<T>(&mut self, segment: Segment, f: impl FnOnce(&mut Self) -> Result<T>) -> Result<T> {
        self.path.push(segment);
        let r = f(self).map_err(|e| self.fill(e));
        self.path.pop();
        r
    }
}

impl<'de> de::Deserializer<'de> for &mut Reader<'de> {
    type Error = WireError;

    fn is_human_readable(&self) -> bool {
        false
    }

    fn deserialize_any<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value> {
        Err(WireError::new(DecodeErrorKind::Unsupported {
            what: "a self-describing or unused serde type",
        }))
    }

    serde::forward_to_deserialize_any! {
        i8 i16 i64 i128 u8 u16 u128 f32 char bytes byte_buf unit unit_struct
        map identifier ignored_any
    }

    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        match self.byte()? {
            0 => visitor.visit_bool(false),
            1 => visitor.visit_bool(true),
            byte => Err(WireError::new(DecodeErrorKind::BadBool { byte })),
        }
    }

    fn deserialize_u32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        visitor.visit_u32(self.varint_u32()?)
    }

    fn deserialize_u64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        visitor.visit_u64(self.varint()?)
    }

    /// Postcard's zigzag varint (`Cell` coordinates).
    fn deserialize_i32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let z = self.varint_u32()?;
        let value = ((z >> 1) as i32) ^ -((z & 1) as i32);
        visitor.visit_i32(value)
    }

    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let mut raw = [0u8; 8];
        raw.copy_from_slice(self.take(8)?);
        let value = f64::from_le_bytes(raw);
        if !value.is_finite() {
            return Err(WireError::new(DecodeErrorKind::Invalid(
                Violation::NotFinite { value },
            )));
        }
        visitor.visit_f64(value)
    }

    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let len = self.length()?;
        let bytes = self.take(len)?;
        let s = std::str::from_utf8(bytes).map_err(|_| WireError::new(DecodeErrorKind::BadUtf8))?;
        visitor.visit_borrowed_str(s)
    }

    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.deserialize_str(visitor)
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        match self.byte()? {
            0 => visitor.visit_none(),
            1 => visitor.visit_some(self),
            byte => Err(WireError::new(DecodeErrorKind::BadOptionTag { byte })),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let len = self.length()?;
        visitor.visit_seq(Elements {
            de: self,
            len,
            index: 0,
        })
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, visitor: V) -> Result<V::Value> {
        visitor.visit_seq(Elements {
            de: self,
            len,
            index: 0,
        })
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value> {
        self.deserialize_tuple(len, visitor)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value> {
        visitor.visit_seq(Fields {
            de: self,
            fields,
            index: 0,
        })
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value> {
        let tag = self.varint_u32()?;
        let Some(&variant) = usize::try_from(tag).ok().and_then(|i| variants.get(i)) else {
            return Err(WireError::new(DecodeErrorKind::UnknownVariant {
                enum_name: name,
                tag,
                variants: variants.len(),
            }));
        };
        visitor.visit_enum(Variant {
            de: self,
            tag,
            variant,
        })
    }
}

/// Elements of a sequence or tuple; each is at path `[i]`.
struct Elements<'a, 'de> {
    de: &'a mut Reader<'de>,
    len: usize,
    index: usize,
}

impl<'de> SeqAccess<'de> for Elements<'_, 'de> {
    type Error = WireError;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>> {
        if self.index == self.len {
            return Ok(None);
        }
        let i = self.index;
        self.index += 1;
        self.de
            .within(Segment::Index(i), |de| seed.deserialize(de))
            .map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.len - self.index)
    }
}

/// Fields of a struct or struct variant, in declaration order; each is at
/// path `.name`.
struct Fields<'a, 'de> {
    de: &'a mut Reader<'de>,
    fields: &'static [&'static str],
    index: usize,
}

impl<'de> SeqAccess<'de> for Fields<'_, 'de> {
    type Error = WireError;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>> {
        let Some(&name) = self.fields.get(self.index) else {
            return Ok(None);
        };
        self.index += 1;
        self.de
            .within(Segment::Field(name), |de| seed.deserialize(de))
            .map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.fields.len() - self.index)
    }
}

/// An enum value whose tag has been read and checked; its payload is at
/// path `.Variant`.
struct Variant<'a, 'de> {
    de: &'a mut Reader<'de>,
    tag: u32,
    variant: &'static str,
}

impl<'de, 'a> EnumAccess<'de> for Variant<'a, 'de> {
    type Error = WireError;
    type Variant = Self;

    fn variant_seed<V: DeserializeSeed<'de>>(self, seed: V) -> Result<(V::Value, Self)> {
        let tag: de::value::U32Deserializer<WireError> = self.tag.into_deserializer();
        let value = seed.deserialize(tag)?;
        Ok((value, self))
    }
}

impl<'de> VariantAccess<'de> for Variant<'_, 'de> {
    type Error = WireError;

    fn unit_variant(self) -> Result<()> {
        Ok(())
    }

    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value> {
        self.de
            .within(Segment::Variant(self.variant), |de| seed.deserialize(de))
    }

    fn tuple_variant<V: Visitor<'de>>(self, len: usize, visitor: V) -> Result<V::Value> {
        self.de.within(Segment::Variant(self.variant), |de| {
            de::Deserializer::deserialize_tuple(de, len, visitor)
        })
    }

    fn struct_variant<V: Visitor<'de>>(
        self,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value> {
        self.de.within(Segment::Variant(self.variant), |de| {
            visitor.visit_seq(Fields {
                de,
                fields,
                index: 0,
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn varint(bytes: &[u8]) -> std::result::Result<u64, DecodeErrorKind> {
        let mut r = Reader::new(bytes, "T");
        let v = r.varint().map_err(|e| e.kind)?;
        assert_eq!(r.remaining(), 0, "varint left bytes in {bytes:02x?}");
        Ok(v)
    }

    #[test]
    fn varints_decode_canonical_leb128() {
        assert_eq!(varint(&[0x00]), Ok(0));
        assert_eq!(varint(&[0x7f]), Ok(127));
        assert_eq!(varint(&[0x80, 0x01]), Ok(128));
        assert_eq!(varint(&[0xac, 0x02]), Ok(300));
        let max = [0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01];
        assert_eq!(varint(&max), Ok(u64::MAX));
    }

    #[test]
    fn varints_reject_overlong_overflowing_and_unterminated() {
        assert_eq!(varint(&[0x80, 0x00]), Err(DecodeErrorKind::BadVarint));
        assert_eq!(varint(&[0xff, 0x80, 0x00]), Err(DecodeErrorKind::BadVarint));
        let overflow = [0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x02];
        assert_eq!(varint(&overflow), Err(DecodeErrorKind::BadVarint));
        let eleven = [0x80; 11];
        assert_eq!(varint(&eleven), Err(DecodeErrorKind::BadVarint));
        assert_eq!(varint(&[0x80]), Err(DecodeErrorKind::UnexpectedEnd));
        assert_eq!(varint(&[]), Err(DecodeErrorKind::UnexpectedEnd));
    }

    #[test]
    fn u32_varint_overflow_names_the_value() {
        // 2^32 = 0x1_0000_0000.
        let mut r = Reader::new(&[0x80, 0x80, 0x80, 0x80, 0x10], "T");
        assert_eq!(
            r.varint_u32().map_err(|e| e.kind).unwrap_err(),
            DecodeErrorKind::IntegerOverflow {
                value: 1 << 32,
                ty: "u32"
            }
        );
    }

    #[test]
    fn length_prefix_is_checked_against_the_bytes_left() {
        let mut r = Reader::new(&[0x03, 0xaa, 0xbb], "T");
        assert_eq!(
            r.length().map_err(|e| e.kind).unwrap_err(),
            DecodeErrorKind::LengthExceedsInput {
                len: 3,
                remaining: 2
            }
        );
        let mut r = Reader::new(&[0x02, 0xaa, 0xbb], "T");
        assert_eq!(r.length().map_err(|e| e.kind).unwrap(), 2);
    }
}
