//! The key parser, and its inverse.
//!
//! `parse_key` reads the key of every received sample, so it must never
//! panic on any text; and a key it accepts must be exactly the key the
//! builders spell for the parsed fleet and topic, so one topic has one key
//! and no key is read as another.

#![no_main]

use flockmesh_schemas::{parse_key, Keys};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(key) = std::str::from_utf8(data) else {
        return;
    };
    match parse_key(key) {
        Ok(parsed) => {
            let rebuilt = Keys::new(&parsed.fleet).topic(&parsed.topic);
            assert_eq!(rebuilt, key, "parsed as {parsed:?}");
        }
        Err(e) => {
            // The error is logged: it must format, and stay short whatever
            // the key's length. It quotes at most 160 bytes of the key and of
            // its topic and 80 of an id, and `{:?}` escapes a byte to at most
            // six characters (`\u{12}`), so 4 KiB bounds it.
            let shown = e.to_string();
            assert!(shown.len() <= 4096, "a {}-byte error", shown.len());
        }
    }
});
