//! Robot drivers: how the own robot's state arrives and where commands go.
//!
//! Why a trait: the control loop must not care whether the robot is the
//! simbridge or a hardware bridge; it hands a [`RobotCmd`] to a driver and
//! learns the robot's state from the key the driver names. Both drivers of
//! this version speak the same keys, `robot/<id>/state` (in) and
//! `robot/<id>/cmd` (out), so they differ only in what they promise:
//!
//! - [`DriverKind::Sim`]: the simbridge plays the robot. It may run
//!   lockstep (states stamped with ticks, one command per `SimClock`).
//! - [`DriverKind::External`]: a bridge process on the robot (Crazyflie
//!   radio, omni-wheel motor controller) translates the same messages. It
//!   runs on the wall clock and never lockstep (the config refuses it).

use std::future::Future;

use flockmesh_coordinator::seal::Seal;
use flockmesh_schemas::{encode, AgentId, Keys, RobotCmd};
use zenoh::qos::CongestionControl;

use crate::config::DriverKind;

/// How state arrives and commands leave.
pub trait RobotDriver: Send + Sync {
    /// The driver kind.
    fn kind(&self) -> DriverKind;
    /// The key the robot's measured [`RobotState`](flockmesh_schemas::RobotState) arrives on.
    fn state_key(&self) -> &str;
    /// Whether this driver can run lockstep.
    fn lockstep_capable(&self) -> bool {
        self.kind() == DriverKind::Sim
    }
    /// Sends one command to the robot, sealed with a launched run's seal.
    fn send(
        &self,
        cmd: &RobotCmd,
        seal: Option<&Seal>,
    ) -> impl Future<Output = anyhow::Result<()>> + Send;
}

/// The Zenoh driver behind both kinds: `robot/<id>/state` in,
/// `robot/<id>/cmd` out (congestion control Block: a command is never
/// dropped silently by the local queue).
#[derive(Debug)]
pub struct ZenohDriver {
    kind: DriverKind,
    state_key: String,
    publisher: zenoh::pubsub::Publisher<'static>,
}

impl ZenohDriver {
    /// Declares the command publisher of robot `id`.
    pub async fn new(
        session: &zenoh::Session,
        keys: &Keys,
        id: &AgentId,
        kind: DriverKind,
    ) -> anyhow::Result<Self> {
        let publisher = session
            .declare_publisher(keys.robot_cmd(id))
            .congestion_control(CongestionControl::Block)
            .express(true)
            .await
            .map_err(|e| anyhow::anyhow!("declaring the command publisher: {e}"))?;
        Ok(Self {
            kind,
            state_key: keys.robot_state(id),
            publisher,
        })
    }

    /// Undeclares the publisher.
    pub async fn close(self) -> anyhow::Result<()> {
        self.publisher
            .undeclare()
            .await
            .map_err(|e| anyhow::anyhow!("undeclaring the command publisher: {e}"))
    }
}

impl RobotDriver for ZenohDriver {
    fn kind(&self) -> DriverKind {
        self.kind
    }

    fn state_key(&self) -> &str {
        &self.state_key
    }

    async fn send(&self, cmd: &RobotCmd, seal: Option<&Seal>) -> anyhow::Result<()> {
        let bytes = encode(cmd)?;
        self.publisher
            .put(bytes)
            .attachment(seal.map(|s| s.as_bytes().to_vec()))
            .await
            .map_err(|e| anyhow::anyhow!("publishing the command: {e}"))
    }
}
