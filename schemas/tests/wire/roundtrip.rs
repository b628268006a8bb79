//! Round trips of generated valid messages, and conformance with postcard:
//! what `encode` writes, both this crate's decoder and `postcard::from_bytes`
//! read back unchanged.

use flockmesh_schemas::{decode, encode, Message};
use proptest::prelude::*;

use crate::common;

fn round_trip<M: Message + PartialEq>(m: &M) -> Result<(), TestCaseError> {
    let bytes =
        encode(m).map_err(|e| TestCaseError::fail(format!("valid message refused: {e}")))?;
    let back: M =
        decode(&bytes).map_err(|e| TestCaseError::fail(format!("own encoding refused: {e}")))?;
    prop_assert_eq!(&back, m);
    // Bit-exact: re-encoding gives the same bytes (catches -0.0 vs 0.0).
    prop_assert_eq!(encode(&back).unwrap(), bytes.clone());
    let via_postcard: M = postcard::from_bytes(&bytes)
        .map_err(|e| TestCaseError::fail(format!("postcard refuses our bytes: {e}")))?;
    prop_assert_eq!(&via_postcard, m);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn pose(m in common::pose_s()) { round_trip(&m)?; }

    #[test]
    fn robot_state(m in common::robot_state_s()) { round_trip(&m)?; }

    #[test]
    fn robot_cmd(m in common::robot_cmd_s()) { round_trip(&m)?; }

    #[test]
    fn goal(m in common::goal_s()) { round_trip(&m)?; }

    #[test]
    fn obstacles(m in common::obstacles_s()) { round_trip(&m)?; }

    #[test]
    fn assignment(m in common::assignment_s()) { round_trip(&m)?; }

    #[test]
    fn estop(m in common::estop_s()) { round_trip(&m)?; }

    #[test]
    fn flight(m in common::flight_s()) { round_trip(&m)?; }

    #[test]
    fn telemetry(m in common::telemetry_s()) { round_trip(&m)?; }

    #[test]
    fn sim_clock(m in common::sim_clock_s()) { round_trip(&m)?; }

    /// The header is reachable through the trait for every type.
    #[test]
    fn header_accessor_returns_the_header(m in common::telemetry_s()) {
        prop_assert_eq!(Message::header(&m), &m.header);
    }
}

#[test]
fn messages_at_their_bounds_round_trip() {
    use flockmesh_schemas::limits::{MAX_NEIGHBOURS, MAX_STRING_BYTES};
    let mut t = common::telemetry();
    t.neighbours = (0..MAX_NEIGHBOURS)
        .map(|i| common::id(&format!("{i:0>64}")))
        .collect();
    let bytes = encode(&t).unwrap();
    // 4096 ids of 1 + 64 bytes each, plus the rest of the sample.
    assert!(bytes.len() > MAX_NEIGHBOURS * 65, "{}", bytes.len());
    assert_eq!(decode::<flockmesh_schemas::Telemetry>(&bytes).unwrap(), t);

    let mut e = common::estop();
    e.reason = "é".repeat(MAX_STRING_BYTES / 2);
    assert_eq!(e.reason.len(), MAX_STRING_BYTES);
    let bytes = encode(&e).unwrap();
    assert_eq!(decode::<flockmesh_schemas::Estop>(&bytes).unwrap(), e);
}
