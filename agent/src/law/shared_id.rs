//! Serde for shared ids (`Arc<str>`) as plain strings, without Serde's
//! `rc` feature (which would serialize every `Arc` in the dependency
//! tree by value, silently).

use std::sync::Arc;

use serde::{Deserialize, Deserializer, Serializer};

/// Serializes a shared id as a string.
pub fn serialize<S: Serializer>(id: &Arc<str>, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(id)
}

/// Deserializes a string into a shared id.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Arc<str>, D::Error> {
    String::deserialize(d).map(Arc::from)
}

/// Serializes a list of shared ids as a list of strings.
pub fn serialize_all<S: Serializer>(ids: &[Arc<str>], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(ids.iter().map(|id| &**id))
}

#[cfg(test)]
mod tests {
    use serde::Serialize;

    use super::*;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct One {
        #[serde(with = "super")]
        id: Arc<str>,
    }

    #[derive(Serialize)]
    struct Many {
        #[serde(serialize_with = "serialize_all")]
        ids: Vec<Arc<str>>,
    }

    #[test]
    fn ids_round_trip_as_plain_strings() {
        let one = One { id: "uav7".into() };
        let json = serde_json::to_string(&one).unwrap();
        assert_eq!(json, r#"{"id":"uav7"}"#);
        assert_eq!(serde_json::from_str::<One>(&json).unwrap(), one);
        let many = Many {
            ids: vec!["a".into(), "b".into()],
        };
        assert_eq!(
            serde_json::to_string(&many).unwrap(),
            r#"{"ids":["a","b"]}"#
        );
    }
}
