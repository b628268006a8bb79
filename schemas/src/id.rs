//! Validated identifiers: agent ids, fleet names and obstacle ids.
//!
//! Every identifier ends up as one chunk of a Zenoh key expression
//! (`flockmesh/v6/<fleet>/pose/<id>`), so it must be a chunk that cannot
//! change the meaning of the key: no `/` (a chunk separator), no `*`
//! (wildcards), no `$` (DSL), no `?` or `#` (selector and fragment syntax),
//! no `@` (Zenoh's reserved verbatim chunks). Rather than listing forbidden
//! characters, the rule is an allow-list: `[A-Za-z0-9_-]`, 1 to
//! [`MAX_ID_LEN`](crate::limits::MAX_ID_LEN) bytes.
//!
//! The newtypes can only hold a valid value: construction and
//! deserialisation (in any serde format, not just the wire) both validate.

use std::fmt;
use std::str::FromStr;

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::limits::MAX_ID_LEN;

/// Why a string is not a valid identifier.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IdError {
    /// The string is empty.
    #[error("invalid {what} \"\": must not be empty")]
    Empty {
        /// Which kind of identifier was being validated.
        what: &'static str,
    },
    /// The string is longer than [`MAX_ID_LEN`](crate::limits::MAX_ID_LEN) bytes.
    #[error("invalid {what} {shown:?}: {len} bytes exceeds the bound {max}")]
    TooLong {
        /// Which kind of identifier was being validated.
        what: &'static str,
        /// The first bytes of the string (truncated for display).
        shown: String,
        /// Its length in bytes.
        len: usize,
        /// The bound.
        max: usize,
    },
    /// The string holds a character outside `[A-Za-z0-9_-]`.
    #[error("invalid {what} {shown:?}: character {ch:?} at byte {index} is not in [A-Za-z0-9_-]")]
    BadChar {
        /// Which kind of identifier was being validated.
        what: &'static str,
        /// The string (truncated for display).
        shown: String,
        /// The offending character.
        ch: char,
        /// Its byte offset.
        index: usize,
    },
}

/// Keeps error messages short when a hostile peer sends a huge string.
fn shown(s: &str) -> String {
    const SHOW: usize = 80;
    if s.len() <= SHOW {
        return s.to_owned();
    }
    let mut end = SHOW;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}...", &s[..end])
}

/// Checks `s` against the identifier rule; `what` names the kind in errors.
fn check(what: &'static str, s: &str) -> Result<(), IdError> {
    if s.is_empty() {
        return Err(IdError::Empty { what });
    }
    if s.len() > MAX_ID_LEN {
        return Err(IdError::TooLong {
            what,
            shown: shown(s),
            len: s.len(),
            max: MAX_ID_LEN,
        });
    }
    if let Some((index, ch)) = s
        .char_indices()
        .find(|&(_, c)| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'))
    {
        return Err(IdError::BadChar {
            what,
            shown: shown(s),
            ch,
            index,
        });
    }
    Ok(())
}

macro_rules! identifier {
    ($(#[$doc:meta])* $name:ident, $what:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub struct $name(String);

        impl $name {
            /// Validates `s` (`[A-Za-z0-9_-]`, 1 to 64 bytes).
            pub fn new(s: impl Into<String>) -> Result<Self, IdError> {
                let s = s.into();
                check($what, &s)?;
                Ok(Self(s))
            }

            /// The identifier as a string slice.
            pub fn as_str(&self) -> &str {
                &self.0
            }

            /// The identifier as an owned string.
            pub fn into_string(self) -> String {
                self.0
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.0)
            }
        }

        impl AsRef<str> for $name {
            fn as_ref(&self) -> &str {
                &self.0
            }
        }

        impl FromStr for $name {
            type Err = IdError;
            fn from_str(s: &str) -> Result<Self, IdError> {
                Self::new(s)
            }
        }

        impl TryFrom<String> for $name {
            type Error = IdError;
            fn try_from(s: String) -> Result<Self, IdError> {
                Self::new(s)
            }
        }

        impl TryFrom<&str> for $name {
            type Error = IdError;
            fn try_from(s: &str) -> Result<Self, IdError> {
                Self::new(s)
            }
        }

        impl From<$name> for String {
            fn from(id: $name) -> String {
                id.0
            }
        }

        impl Serialize for $name {
            fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(&self.0)
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                struct V;
                impl Visitor<'_> for V {
                    type Value = $name;
                    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                        f.write_str(concat!("a ", $what, " matching [A-Za-z0-9_-]{1,64}"))
                    }
                    // Validates the borrowed text before allocating, so a
                    // hostile string costs no allocation.
                    fn visit_str<E: de::Error>(self, s: &str) -> Result<$name, E> {
                        check($what, s).map_err(E::custom)?;
                        Ok($name(s.to_owned()))
                    }
                }
                deserializer.deserialize_str(V)
            }
        }
    };
}

identifier!(
    /// The id of one agent (robot), e.g. `uav-1`. Used as the `<id>` chunk of
    /// per-agent keys and as the `sender` of every message header.
    AgentId,
    "agent id"
);

identifier!(
    /// The name of a fleet, the `<fleet>` chunk of every key. Two fleets on
    /// one Zenoh network never see each other's samples.
    FleetName,
    "fleet name"
);

identifier!(
    /// The id of one obstacle, the `<id>` chunk of `obstacle/<id>`.
    ObstacleId,
    "obstacle id"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_the_whole_alphabet_and_the_bounds() {
        assert_eq!(AgentId::new("a").unwrap().as_str(), "a");
        let all = "azAZ09_-";
        assert_eq!(AgentId::new(all).unwrap().to_string(), all);
        let longest = "x".repeat(64);
        assert_eq!(FleetName::new(longest.clone()).unwrap().as_str(), longest);
    }

    #[test]
    fn rejects_empty_long_and_bad_characters() {
        assert_eq!(AgentId::new(""), Err(IdError::Empty { what: "agent id" }));
        let err = ObstacleId::new("y".repeat(65)).unwrap_err();
        assert!(
            matches!(
                err,
                IdError::TooLong {
                    len: 65,
                    max: 64,
                    ..
                }
            ),
            "{err}"
        );
        for (bad, ch, index) in [
            ("a/b", '/', 1),
            ("*", '*', 0),
            ("ab$", '$', 2),
            ("q?x", '?', 1),
            ("#", '#', 0),
            ("@x", '@', 0),
            ("a b", ' ', 1),
            ("é", 'é', 0),
            ("a.b", '.', 1),
        ] {
            let err = AgentId::new(bad).unwrap_err();
            assert_eq!(
                err,
                IdError::BadChar {
                    what: "agent id",
                    shown: bad.to_owned(),
                    ch,
                    index
                },
                "{bad}"
            );
        }
    }

    #[test]
    fn error_message_names_the_value_and_truncates_huge_input() {
        let err = FleetName::new("a/b").unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid fleet name \"a/b\": character '/' at byte 1 is not in [A-Za-z0-9_-]"
        );
        let huge = "é".repeat(1000);
        let msg = AgentId::new(huge).unwrap_err().to_string();
        assert!(msg.len() < 200, "{msg}");
        assert!(msg.contains("2000 bytes exceeds the bound 64"), "{msg}");
    }
}
