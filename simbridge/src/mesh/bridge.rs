//! The simbridge's publishing side: the robots' states, the clock, the
//! mission, in the protocol's order.

use super::*;

/// The simbridge's publishing side: one session, every put blocking on
/// congestion, in the protocol's order.
pub(super) struct Bridge<'a> {
    pub(super) session: &'a Session,
    pub(super) keys: &'a Keys,
    pub(super) scenario: &'a Scenario,
    pub(super) me: AgentId,
    pub(super) ids: Vec<AgentId>,
    pub(super) obstacle_ids: Vec<ObstacleId>,
    pub(super) last_goal: Option<Option<crate::scenario::GoalPoint>>,
    pub(super) last_obstacles: Option<(Vec<ObstacleGeometry>, Vec<Vec3>)>,
    pub(super) seq: u64,
    /// The run's seal, attached to every sample (the agents take their
    /// clock and robot state only with it).
    pub(super) seal: Option<Seal>,
}

impl std::fmt::Debug for Bridge<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bridge")
            .field("seq", &self.seq)
            .finish_non_exhaustive()
    }
}

impl<'a> Bridge<'a> {
    pub(super) fn new(
        session: &'a Session,
        keys: &'a Keys,
        scenario: &'a Scenario,
        seal: Option<Seal>,
    ) -> Result<Self> {
        Ok(Bridge {
            seal,
            session,
            keys,
            scenario,
            me: id(SIMBRIDGE_ID)?,
            ids: scenario
                .agents()
                .iter()
                .map(|a| id(&a.id))
                .collect::<Result<_>>()?,
            obstacle_ids: scenario
                .obstacles()
                .iter()
                .map(|o| ObstacleId::new(&o.id).map_err(|e| anyhow!("obstacle {:?}: {e}", o.id)))
                .collect::<Result<_>>()?,
            last_goal: None,
            last_obstacles: None,
            seq: 0,
        })
    }

    pub(super) fn header(&mut self, stamp: Stamp) -> Header {
        self.seq += 1;
        Header::new(self.me.clone(), self.seq, stamp)
    }

    pub(super) async fn put_bytes(&self, key: String, bytes: Vec<u8>) -> Result<()> {
        self.session
            .put(key.as_str(), bytes)
            .attachment(self.seal.as_ref().map(|s| s.as_bytes().to_vec()))
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| anyhow!("publishing on {key}: {e}"))
    }

    pub(super) async fn put<M: flockmesh_schemas::Message>(
        &self,
        key: String,
        msg: &M,
    ) -> Result<()> {
        let bytes = encode(msg).map_err(|e| anyhow!("encoding for {key}: {e}"))?;
        self.put_bytes(key, bytes).await
    }

    /// Steps 1 and 2 of a lockstep tick (also every realtime tick): goal and
    /// obstacles when they change, then every robot's state. (Assignments
    /// come from the UGV agents' elected coordinator, not from here.)
    pub(super) async fn publish_tick(
        &mut self,
        sim: &Simulation<'_>,
        plan: &TickPlan,
        mode: MeshMode,
    ) -> Result<()> {
        let stamp = match mode {
            MeshMode::Lockstep => Stamp::Tick(plan.tick),
            MeshMode::Realtime => Stamp::UnixNanos(flockmesh_coordinator::net::unix_nanos()),
        };
        let scenario = self.scenario;
        // The schedule's orders of this tick, before the states and the
        // clock: an agent applies them at this tick's step.
        if let Some(engaged) = plan.estop {
            let msg = Estop {
                header: self.header(stamp),
                engaged,
                reason: if engaged {
                    "mission schedule: estop".into()
                } else {
                    "mission schedule: clear".into()
                },
            };
            self.put(self.keys.estop(), &msg).await?;
        }
        for action in &plan.flight_orders {
            if let crate::scenario::MissionAction::Flight {
                order, ids, force, ..
            } = action
            {
                let msg = flockmesh_schemas::Flight {
                    header: self.header(stamp),
                    order: order.clone(),
                    ids: ids.iter().map(|i| id(i)).collect::<Result<_>>()?,
                    force: *force,
                };
                self.put(self.keys.flight(), &msg).await?;
            }
        }
        if self.last_goal.as_ref() != Some(&plan.goal) {
            if let Some(goal) = &plan.goal {
                let orientation = scenario
                    .orientation()
                    .map(|o| -> Result<WireOrientation> {
                        Ok(WireOrientation {
                            reference_rad: o.reference_rad,
                            agent: id(&o.agent)?,
                        })
                    })
                    .transpose()?;
                let msg = WireGoal {
                    header: self.header(stamp),
                    q_r: arr(&goal.q),
                    p_r: arr(&goal.p),
                    waypoints: Vec::new(),
                    orientation,
                };
                self.put(self.keys.goal(), &msg).await?;
            }
            self.last_goal = Some(plan.goal);
        }
        let now = (plan.obstacles.clone(), plan.obstacle_velocities.clone());
        if self.last_obstacles.as_ref() != Some(&now) {
            let obstacles = plan
                .obstacles
                .iter()
                .zip(&self.obstacle_ids)
                .zip(&plan.obstacle_velocities)
                .map(|((g, oid), w)| WireObstacle {
                    id: oid.clone(),
                    shape: match g {
                        ObstacleGeometry::Sphere { centre, radius } => Shape::Sphere {
                            centre: arr(centre),
                            radius: *radius,
                        },
                        ObstacleGeometry::Wall { point, normal } => Shape::Wall {
                            point: arr(point),
                            normal: arr(normal),
                        },
                    },
                    velocity: arr(w),
                })
                .collect();
            let msg = WireObstacles {
                header: self.header(stamp),
                obstacles,
            };
            self.put(self.keys.obstacles(), &msg).await?;
            self.last_obstacles = Some(now);
        }
        let infos = sim.agent_infos();
        for (i, info) in infos.iter().enumerate() {
            let (q, p) = plan.measured[i];
            let msg = RobotState {
                header: self.header(stamp),
                kind: info.kind,
                q: arr(&q),
                p: arr(&p),
                yaw_rad: plan.yaw_rad[i],
                yaw_rate_rad_s: 0.0,
                battery: plan.battery[i],
                link: None,
                settled: true,
            };
            self.put(self.keys.robot_state(&self.ids[i]), &msg).await?;
        }
        Ok(())
    }

    /// Whether `agent`'s alive token is up now (asked of the mesh).
    pub(super) async fn token_alive(&self, agent: &str) -> Result<bool> {
        let replies = self
            .session
            .liveliness()
            .get(self.keys.alive(&id(agent)?))
            .await
            .map_err(|e| anyhow!("asking for {agent}'s alive token: {e}"))?;
        let mut alive = false;
        while let Ok(reply) = replies.recv_async().await {
            alive |= reply.result().is_ok();
        }
        Ok(alive)
    }

    /// Step 3 of a lockstep tick. In the sharded layout (`cell_m`) the
    /// clock names the cell each UAV's pose of the tick is published under:
    /// the cell of the measured position the simbridge just sent it, which
    /// is the position the agent publishes (a UGV's, on the flat key: `None`).
    pub(super) async fn publish_clock(
        &mut self,
        plan: &TickPlan,
        roster: &BTreeSet<String>,
        cell_m: Option<f64>,
    ) -> Result<()> {
        let cells = match cell_m {
            Some(size) => roster
                .iter()
                .map(|r| {
                    let i = self
                        .ids
                        .binary_search_by(|a| a.as_str().cmp(r))
                        .map_err(|_| anyhow!("roster member {r:?} is not in the scenario"))?;
                    Ok(match self.scenario.agents()[i].kind {
                        crate::scenario::AgentKind::Uav => {
                            Some(Cell::of(arr(&plan.measured[i].0), size))
                        }
                        crate::scenario::AgentKind::Ugv => None,
                    })
                })
                .collect::<Result<Vec<_>>>()?,
            None => Vec::new(),
        };
        let roster = roster.iter().map(|r| id(r)).collect::<Result<Vec<_>>>()?;
        let msg = SimClock {
            header: self.header(Stamp::Tick(plan.tick)),
            tick: plan.tick,
            dt_s: self.scenario.dt_s(),
            t_s: plan.t,
            roster,
            cells,
        };
        self.put(self.keys.sim_clock(), &msg).await
    }

    pub(super) async fn estop(&mut self, engaged: bool, tick: u64) -> Result<()> {
        let msg = Estop {
            header: self.header(Stamp::Tick(tick)),
            engaged,
            reason: if engaged {
                "scenario fault: estop".into()
            } else {
                "scenario fault: clear".into()
            },
        };
        self.put(self.keys.estop(), &msg).await
    }
}
