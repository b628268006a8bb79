//! The node's side of the flight phases (crate::flight): taking the
//! mission station's orders (queued for the next control step, so lockstep
//! and pure apply them at the same tick, on the same state) and the phase
//! the pose and the telemetry carry.

use flockmesh_schemas::Flight as FlightMsg;

use super::{newer, Node};
use crate::flight::Flight;

impl Node {
    /// The flight phase (before the first own state: as the robot would
    /// start, on the ground for a UAV).
    pub fn phase(&self) -> flockmesh_schemas::FlightPhase {
        self.flight.as_ref().map_or(
            match self.config.kind {
                crate::step::RobotKind::Uav => flockmesh_schemas::FlightPhase::Ground,
                crate::step::RobotKind::Ugv => flockmesh_schemas::FlightPhase::Flying,
            },
            Flight::phase,
        )
    }

    /// A flight order: queued for the next control step if it is for
    /// this robot and newer than the last one taken.
    pub(super) fn flight_order(&mut self, key: &str, bytes: &[u8]) {
        let Some(order) = self.decode::<FlightMsg>(key, bytes) else {
            return;
        };
        let newest = self
            .orders
            .last()
            .map(|o| &o.header)
            .or(self.last_order.as_ref());
        if newest.is_some_and(|h| !newer(&order.header, h)) {
            return;
        }
        if order.ids.is_empty() {
            self.fleet_order = Some(order.clone());
        }
        if order.applies_to(self.config.id.as_str()) {
            self.orders.push(order);
        }
    }
}
