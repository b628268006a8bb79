//! The lockstep clock, decoded once per process.
//!
//! Why: the clock names the whole roster (and, sharded, every member's
//! cell), so at a thousand agents it is kilobytes that every agent would
//! decode and validate every tick: a thousand agents' worth of work a tick
//! for each process that hosts many. Every agent of a process receives the
//! same payload, so the first decodes it and the rest share the result
//! ([`Input::Clock`]). What fails to decode goes to the node as the raw
//! sample, which drops and counts it as for any other message.

use std::sync::{Arc, Mutex};

use flockmesh_schemas::SimClock;

use crate::runtime::node::{Input, Source};

/// The last clock payload this process decoded.
static LAST: Mutex<Option<(Vec<u8>, Arc<SimClock>)>> = Mutex::new(None);

/// The node input for a clock sample with `key` and `bytes`.
pub(crate) fn input(key: String, bytes: &[u8]) -> Input {
    let mut last = LAST.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((b, clock)) = last.as_ref() {
        if b.as_slice() == bytes {
            return Input::Clock(clock.clone());
        }
    }
    match flockmesh_schemas::decode::<SimClock>(bytes) {
        Ok(clock) => {
            let clock = Arc::new(clock);
            *last = Some((bytes.to_vec(), clock.clone()));
            Input::Clock(clock)
        }
        Err(_) => Input::Sample {
            source: Source::Clock,
            key,
            bytes: bytes.to_vec(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flockmesh_schemas::{encode, AgentId, Header, Stamp};

    #[test]
    fn the_same_payload_is_decoded_once_and_garbage_reaches_the_node() {
        let clock = SimClock {
            header: Header::new(AgentId::new("simbridge").unwrap(), 3, Stamp::Tick(3)),
            tick: 3,
            dt_s: 0.02,
            t_s: 0.06,
            roster: vec![AgentId::new("a").unwrap()],
            cells: Vec::new(),
        };
        let bytes = encode(&clock).unwrap();
        let (Input::Clock(a), Input::Clock(b)) =
            (input("k".into(), &bytes), input("k".into(), &bytes))
        else {
            panic!("not decoded");
        };
        assert!(Arc::ptr_eq(&a, &b), "decoded twice");
        assert_eq!(*a, clock);
        assert!(matches!(
            input("k".into(), &[0xff, 0x01]),
            Input::Sample {
                source: Source::Clock,
                ..
            }
        ));
    }
}
