//! Hostile input: arbitrary and mutated bytes, decoded as every message
//! type. Decoding must never panic; whatever it accepts must be the
//! canonical encoding of what it returned (re-encoding gives the same
//! bytes) and postcard must read the same value from it.

use flockmesh_schemas::{
    decode, encode, Assignment, DecodeErrorKind, Estop, Flight, Goal, Message, Obstacles, Pose,
    RobotCmd, RobotState, SimClock, Telemetry,
};
use proptest::prelude::*;

use crate::common;

/// Decodes `bytes` as `M`; on success checks the canonical-form property.
fn probe<M: Message + PartialEq>(bytes: &[u8]) -> bool {
    match decode::<M>(bytes) {
        Ok(m) => {
            let again = encode(&m)
                .unwrap_or_else(|e| panic!("{}: accepted but not re-encodable: {e}", M::NAME));
            assert_eq!(
                again,
                bytes,
                "{}: accepted a non-canonical encoding",
                M::NAME
            );
            let via_postcard: M = postcard::from_bytes(bytes)
                .unwrap_or_else(|e| panic!("{}: we accept, postcard refuses: {e}", M::NAME));
            assert_eq!(via_postcard, m, "{}: postcard reads another value", M::NAME);
            true
        }
        Err(e) => {
            // Every error names its message first.
            assert!(
                e.path.starts_with(M::NAME),
                "{}: error path {:?} does not start with the message name",
                M::NAME,
                e.path
            );
            false
        }
    }
}

/// Decodes `bytes` as every message type; returns how many accepted it.
fn probe_all(bytes: &[u8]) -> usize {
    [
        probe::<Pose>(bytes),
        probe::<RobotState>(bytes),
        probe::<RobotCmd>(bytes),
        probe::<Goal>(bytes),
        probe::<Obstacles>(bytes),
        probe::<Assignment>(bytes),
        probe::<Estop>(bytes),
        probe::<Flight>(bytes),
        probe::<Telemetry>(bytes),
        probe::<SimClock>(bytes),
    ]
    .into_iter()
    .filter(|&ok| ok)
    .count()
}

fn goldens() -> Vec<(&'static str, Vec<u8>)> {
    vec![
        ("Pose", encode(&common::pose()).unwrap()),
        ("RobotState", encode(&common::robot_state()).unwrap()),
        ("RobotCmd", encode(&common::robot_cmd_velocity()).unwrap()),
        ("RobotCmd", encode(&common::robot_cmd_wheels()).unwrap()),
        ("Goal", encode(&common::goal()).unwrap()),
        ("Obstacles", encode(&common::obstacles()).unwrap()),
        ("Assignment", encode(&common::assignment()).unwrap()),
        ("Estop", encode(&common::estop()).unwrap()),
        ("Flight", encode(&common::flight()).unwrap()),
        ("Telemetry", encode(&common::telemetry()).unwrap()),
        ("SimClock", encode(&common::sim_clock()).unwrap()),
    ]
}

/// Decodes `bytes` as the type named `name`.
fn decode_as(name: &str, bytes: &[u8]) -> Result<(), DecodeErrorKind> {
    fn d<M: Message>(b: &[u8]) -> Result<(), DecodeErrorKind> {
        decode::<M>(b).map(|_| ()).map_err(|e| e.kind)
    }
    match name {
        "Pose" => d::<Pose>(bytes),
        "RobotState" => d::<RobotState>(bytes),
        "RobotCmd" => d::<RobotCmd>(bytes),
        "Goal" => d::<Goal>(bytes),
        "Obstacles" => d::<Obstacles>(bytes),
        "Assignment" => d::<Assignment>(bytes),
        "Estop" => d::<Estop>(bytes),
        "Flight" => d::<Flight>(bytes),
        "Telemetry" => d::<Telemetry>(bytes),
        "SimClock" => d::<SimClock>(bytes),
        other => panic!("unknown type {other}"),
    }
}

#[test]
fn every_proper_prefix_of_a_golden_vector_is_refused() {
    for (name, bytes) in goldens() {
        for len in 0..bytes.len() {
            let kind = decode_as(name, &bytes[..len]).unwrap_err();
            assert!(
                matches!(
                    kind,
                    DecodeErrorKind::UnexpectedEnd | DecodeErrorKind::LengthExceedsInput { .. }
                ),
                "{name} cut at {len}: {kind:?}"
            );
            probe_all(&bytes[..len]);
        }
    }
}

#[test]
fn any_appended_byte_is_a_trailing_byte() {
    for (name, bytes) in goldens() {
        for extra in [0x00u8, 0x01, 0x7f, 0x80, 0xff] {
            let mut b = bytes.clone();
            b.push(extra);
            assert_eq!(
                decode_as(name, &b),
                Err(DecodeErrorKind::TrailingBytes { count: 1 }),
                "{name} + {extra:#04x}"
            );
        }
    }
}

#[test]
fn single_bit_flips_deletions_and_insertions_never_panic() {
    let mut accepted = 0usize;
    let mut tried = 0usize;
    for (_, bytes) in goldens() {
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                accepted += probe_all(&b);
                tried += 1;
            }
            let mut b = bytes.clone();
            b.remove(i);
            accepted += probe_all(&b);
            for ins in [0x00u8, 0x80, 0xff] {
                let mut b = bytes.clone();
                b.insert(i, ins);
                accepted += probe_all(&b);
            }
            tried += 4;
        }
    }
    // Most flips land in float bytes and give another valid float, so many
    // are accepted: the point is that none panics and every accepted one
    // passed the canonical-form check in `probe`. The count shows both
    // outcomes happen.
    assert!(
        accepted > 0 && accepted < tried * 9,
        "{accepted} of {tried}"
    );
}

/// A small deterministic generator (xorshift64*), so the test is repeatable.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
}

#[test]
fn random_buffers_are_refused_by_every_type() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut accepted = 0;
    let buffers = 20_000;
    for _ in 0..buffers {
        let len = (rng.next() % 200) as usize;
        let b: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        accepted += probe_all(&b);
    }
    // Uniform bytes almost never form a valid message: an id needs a small
    // length byte and id characters, enum tags must be tiny, and the
    // length must come out exact.
    assert!(accepted <= buffers * 9 / 1000, "{accepted} accepted");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        probe_all(&bytes);
    }

    /// Structured garbage: a valid-looking id header followed by noise gets
    /// further into the decoder than uniform bytes.
    #[test]
    fn plausible_prefix_then_noise_never_panics(
        id in common::id_string(),
        noise in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        let mut bytes = vec![id.len() as u8];
        bytes.extend_from_slice(id.as_bytes());
        bytes.extend(noise);
        probe_all(&bytes);
    }

    #[test]
    fn mutated_golden_vectors_never_panic(
        which in 0usize..10,
        edits in proptest::collection::vec((any::<usize>(), any::<u8>(), 0u8..3), 1..6),
    ) {
        let goldens = goldens();
        let mut b = goldens[which].1.clone();
        for (pos, byte, op) in edits {
            let at = pos % (b.len() + 1);
            match op {
                0 if at < b.len() => b[at] = byte,
                1 => b.insert(at, byte),
                _ if at < b.len() => { b.remove(at); }
                _ => b.push(byte),
            }
        }
        probe_all(&b);
    }
}
