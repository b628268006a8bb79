//! Golden byte vectors: the exact encoding of one instance of every message
//! type (and of every variant of the data-carrying enums). A failure here
//! means the layout changed: if that was deliberate, bump
//! `keys::WIRE_VERSION`, paste the printed hex, and update the README.

use flockmesh_schemas::{decode, encode, Message};

use crate::common;

/// (case name, pinned hex)
const PINNED: &[(&str, &str)] = &[
    (
        "Pose",
        "057561762d312a000700000000000000f03f00000000000004c0000000000000e83f000000000000d03f0000000000000000000000000000c0bf000000000000f83f02",
    ),
    (
        "RobotState",
        "057567762d31e807018080a8b1e39fe7cb1701000000000000084000000000000010400000000000000000000000000000e0bf000000000000e03f0000000000000000000000000000f0bf000000000000c03f01000000000000e83f0001",
    ),
    (
        "RobotCmd/Velocity",
        "057561762d312b0007070000000000000000e03f000000000000d0bf0000000000000000000000000000d03f000000000000e03f00000000000000000000000000000000",
    ),
    (
        "RobotCmd/WheelSpeeds",
        "057567762d31090008080101000000000000f83f000000000000e8bf000000000000e8bf",
    ),
    (
        "Goal",
        "0773746174696f6e03018094ebdc0300000000000024400000000000000000000000000000f83f00000000000000000000000000000000000000000000000002000000000000000000000000000000000000000000000000000000000000f83f000000000000e03f00000000000000000000000000000000000000000000344000000000000024400000000000000000000000000000f83f00000000000000000000000000000000000000000000000001000000000000e03f057561762d32",
    ),
    (
        "Obstacles",
        "0773746174696f6e040000020670696c6c6172000000000000001440000000000000f03f0000000000000000000000000000e03f0000000000000000000000000000000000000000000000000a6e6f7274682d77616c6c010000000000000000000000000000204000000000000000000000000000000000000000000000f0bf0000000000000000000000000000000000000000000000000000000000000000",
    ),
    (
        "Assignment",
        "057567762d310c006403057567762d3102057567762d31000000000000f03f0000000000000040000000000000f83f02057561762d31057561762d32057567762d3200000000000010c0000000000000e03f000000000000f83f01057561762d33",
    ),
    (
        "Estop",
        "0773746174696f6e05018080a8b1e39fe7cb1701086f70657261746f72",
    ),
    (
        "Flight",
        "0773746174696f6e06018080a8b1e39fe7cb1700000000000000f03f02057561762d31057561762d3200",
    ),
    (
        "Telemetry",
        "057561762d312c000700000000000000c03f000000000000000000000000000000000000000000000000000000000000d03f000000000000000000000000000000000000000000000000000000000000e03f000000000000e0bf000000000000000000000000000000000000000000000000000000000000f0bf000000000000000000000000000000000000000000000000000000000000b03f000000000000d8bf000000000000e8bf000000000000e23f000000000000d8bf000000000000e8bf000000000000e23f0000000000000000000000000000c03f00000000000000000002057561762d32057561762d33a09c019601020103057567762d31020201057561762d39010000010201000000000000e03f01000000000000f03f0102",
    ),
    (
        "SimClock",
        "0973696d627269646765070007077b14ae47e17a943fec51b81e85ebc13f03057561762d31057561762d32057567762d310301000101020000",
    ),
];

fn pinned(case: &str) -> &'static str {
    PINNED
        .iter()
        .find(|(name, _)| *name == case)
        .map(|(_, hex)| *hex)
        .unwrap_or_else(|| panic!("no pinned vector for {case}"))
}

/// Checks one case; returns a description of any mismatch.
fn check<M: Message + PartialEq>(case: &str, sample: &M, problems: &mut Vec<String>) {
    let bytes = encode(sample).unwrap_or_else(|e| panic!("{case}: sample does not encode: {e}"));
    let actual = hex::encode(&bytes);
    let expected = pinned(case);
    if actual != expected {
        problems.push(format!("(\"{case}\", \"{actual}\"),"));
        return;
    }
    match decode::<M>(&bytes) {
        Ok(back) if back == *sample => {}
        Ok(back) => problems.push(format!("{case}: decodes to {back:?}")),
        Err(e) => problems.push(format!("{case}: pinned bytes do not decode: {e}")),
    }
}

#[test]
fn every_message_type_has_its_pinned_bytes() {
    let mut problems = Vec::new();
    check("Pose", &common::pose(), &mut problems);
    check("RobotState", &common::robot_state(), &mut problems);
    check(
        "RobotCmd/Velocity",
        &common::robot_cmd_velocity(),
        &mut problems,
    );
    check(
        "RobotCmd/WheelSpeeds",
        &common::robot_cmd_wheels(),
        &mut problems,
    );
    check("Goal", &common::goal(), &mut problems);
    check("Obstacles", &common::obstacles(), &mut problems);
    check("Assignment", &common::assignment(), &mut problems);
    check("Estop", &common::estop(), &mut problems);
    check("Flight", &common::flight(), &mut problems);
    check("Telemetry", &common::telemetry(), &mut problems);
    check("SimClock", &common::sim_clock(), &mut problems);
    assert!(
        problems.is_empty(),
        "golden vectors changed; actual encodings (paste into PINNED if deliberate):\n{}",
        problems.join("\n")
    );
}

#[test]
fn readme_shows_every_pinned_vector() {
    let readme = include_str!("../../README.md");
    for (case, hex) in PINNED {
        assert!(
            readme.contains(hex),
            "schemas/README.md must show the {case} golden vector {hex}"
        );
    }
    // The worked example is the Pose vector.
    assert!(readme.contains(&format!("bytes.fromhex(\"{}\")", pinned("Pose"))));
}
