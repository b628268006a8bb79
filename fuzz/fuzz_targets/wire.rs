//! Every wire decoder, and the round trip.
//!
//! The first byte picks the message type (its value modulo the number of
//! types, in the order of `TYPES`), the rest is the payload. A decoder must
//! never panic, hang or allocate without bound, whatever the bytes; and
//! what it accepts must re-encode (every decoded message is valid, so
//! `encode` may not refuse it) to the very bytes it came from (the wire is
//! canonical: one encoding per value), which decode to the same value.

#![no_main]

use flockmesh_schemas::{
    decode, encode, Assignment, Estop, Flight, Goal, Message, Obstacles, Pose, RobotCmd,
    RobotState, SimClock, Telemetry,
};
use libfuzzer_sys::fuzz_target;

/// The decoders, in the order the first byte selects them.
const TYPES: &[fn(&[u8])] = &[
    round_trip::<Pose>,
    round_trip::<RobotState>,
    round_trip::<RobotCmd>,
    round_trip::<Goal>,
    round_trip::<Obstacles>,
    round_trip::<Assignment>,
    round_trip::<Estop>,
    round_trip::<Telemetry>,
    round_trip::<SimClock>,
    round_trip::<Flight>,
];

fn round_trip<M: Message + PartialEq>(bytes: &[u8]) {
    let Ok(message) = decode::<M>(bytes) else {
        return;
    };
    let again = encode(&message)
        .unwrap_or_else(|e| panic!("{}: decoded but does not encode: {e}", M::NAME));
    assert_eq!(again, bytes, "{}: re-encodes to other bytes", M::NAME);
    let back = decode::<M>(&again)
        .unwrap_or_else(|e| panic!("{}: its own encoding does not decode: {e}", M::NAME));
    assert_eq!(back, message, "{}: decodes to another value", M::NAME);
}

fuzz_target!(|data: &[u8]| {
    if let Some((&which, payload)) = data.split_first() {
        TYPES[usize::from(which) % TYPES.len()](payload);
    }
});
