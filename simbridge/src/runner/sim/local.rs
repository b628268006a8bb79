//! Steps 4 and 6 of a tick with the local controllers (the pure run; a
//! mesh run has its agents compute them instead).

use super::*;
use flockmesh_schemas::FlightPhase;

/// The fleet as the flight phases see it at one tick.
struct FleetView<'a> {
    ugvs: &'a [(&'a str, Vec3)],
    uavs: &'a [(Vec3, FlightPhase)],
}

impl<'s> Simulation<'s> {
    /// Steps 4 and 6 of a tick: every local controller, in id order, on the
    /// plan's inputs.
    pub fn local_outputs(&mut self, plan: &TickPlan) -> Result<Vec<AgentOutput>, RunError> {
        let scenario = self.scenario;
        let dt = scenario.dt_s();
        let (tick, t) = (plan.tick, plan.t);
        let view = &plan.view;

        // 4. UAV neighbour candidates over the view, and for the safety
        // filter every UAV within its horizon (it guards against robots
        // the law does not count, e.g. of another group).
        let uav_points: Vec<Vec3> = self.uavs.iter().map(|&i| view[i].0).collect();
        let r_uav = scenario.gains_uav().r;
        let grid = SpatialGrid::build(r_uav, &uav_points);
        let max_age = plan.view_age_s.iter().copied().fold(0.0, f64::max);
        let horizon_uav = scenario.safety(AgentKind::Uav).horizon_m(
            RobotKind::Uav,
            scenario.limits(AgentKind::Uav).max_speed,
            max_age,
        );
        let other = |a: usize| flockmesh_agent::safety::Other {
            q: view[a].0,
            p: view[a].1,
            age_s: plan.view_age_s[a],
            // Lost updates keep the last delivered state, never for a
            // staleness bound at the study's loss rates (0.3^25 per tick).
            lost: false,
        };
        let ugv_others: Vec<(usize, flockmesh_agent::safety::Other)> = self
            .ugvs
            .iter()
            .map(|u| (u.agent, other(u.agent)))
            .collect();

        // What the flight phases read of the fleet, once per tick: the
        // UGVs (a UAV's rendezvous) and the UAVs with their phases (a UGV's
        // hold). Neither list holds the agent reading it.
        let ugv_ids: Vec<(Arc<str>, Vec3)> = self
            .ugvs
            .iter()
            .map(|u| (self.agents[u.agent].id.clone(), view[u.agent].0))
            .collect();
        let ugv_view: Vec<(&str, Vec3)> = ugv_ids.iter().map(|(id, q)| (&**id, *q)).collect();
        let uav_view: Vec<(Vec3, FlightPhase)> = self
            .uavs
            .iter()
            .map(|&a| (view[a].0, plan.view_phase[a]))
            .collect();
        let fleet = FleetView {
            ugvs: &ugv_view,
            uavs: &uav_view,
        };

        // 6. Controllers, in id order, on this instant's inputs.
        let orientation = scenario.orientation().map(|o| OrientationRef {
            reference_rad: o.reference_rad,
            agent: o.agent.clone(),
        });
        let law_goal = plan.goal.map(|g| Goal { q_r: g.q, p_r: g.p });
        let mut outputs: Vec<AgentOutput> = Vec::with_capacity(self.agents.len());
        let mut ugv_cursor = 0;
        let mut uav_cursor = 0;
        for i in 0..self.agents.len() {
            let (mq, mp) = plan.measured[i];
            let yaw_rad = plan.yaw_rad[i];
            let fail = |agent: &str, error| RunError::Law {
                tick,
                t_s: t,
                agent: agent.to_string(),
                error,
            };
            let guidance = self.flight_guidance(i, plan, &fleet);
            match self.agents[i].kind {
                AgentKind::Uav => {
                    let me = uav_cursor;
                    uav_cursor += 1;
                    // Shared ids: no allocation per neighbour pair (at
                    // N = 10,000 with 136 neighbours each, allocating and
                    // freeing the ids was a quarter of a tick).
                    let neighbours: Vec<Neighbour> = grid
                        .query(&uav_points, mq, r_uav)
                        .into_iter()
                        .filter(|&j| {
                            j != me && plan.view_phase[self.uavs[j]] == FlightPhase::Flying
                        })
                        .map(|j| {
                            let a = self.uavs[j];
                            Neighbour {
                                id: self.agents[a].id.clone(),
                                q: view[a].0,
                                p: view[a].1,
                            }
                        })
                        .collect();
                    let others: Vec<flockmesh_agent::safety::Other> =
                        match scenario.safety(AgentKind::Uav).enabled {
                            true => grid
                                .query(&uav_points, mq, horizon_uav)
                                .into_iter()
                                .filter(|&j| j != me)
                                .map(|j| other(self.uavs[j]))
                                .collect(),
                            false => Vec::new(),
                        };
                    let agent = &mut self.agents[i];
                    let input = StepInput {
                        id: &agent.id,
                        q: mq,
                        p: mp,
                        yaw_rad,
                        neighbours: &neighbours,
                        obstacles: &plan.law_obstacles,
                        goal: law_goal.as_ref(),
                        orientation: orientation.as_ref(),
                        safety: SafetyView {
                            others: &others,
                            obstacles: None,
                            obstacle_velocities: &plan.obstacle_velocities,
                        },
                    };
                    let out = match guidance {
                        Guidance::Law => agent.controller.step(&input, dt),
                        Guidance::Velocity(v) | Guidance::Land(v) => agent.controller.guided(
                            &StepInput {
                                neighbours: &[],
                                goal: None,
                                orientation: None,
                                safety: SafetyView {
                                    obstacles: Some(&plan.law_obstacles),
                                    ..input.safety
                                },
                                ..input
                            },
                            v,
                            matches!(guidance, Guidance::Land(_)),
                            dt,
                        ),
                        Guidance::Idle => {
                            agent.controller.idle();
                            outputs.push(self.finish_output(i, AgentOutput::idle()));
                            continue;
                        }
                    }
                    .map_err(|e| fail(&agent.id, e))?;
                    let out = AgentOutput::of_step(out);
                    outputs.push(self.finish_output(i, out));
                }
                AgentKind::Ugv => {
                    let n = ugv_cursor;
                    ugv_cursor += 1;
                    let peers: Vec<flockmesh_agent::safety::Other> = ugv_others
                        .iter()
                        .filter(|(a, _)| *a != i)
                        .map(|(_, o)| *o)
                        .collect();
                    if let Guidance::Velocity(v) | Guidance::Land(v) = guidance {
                        // Holding (an order, or a UAV landing on its deck).
                        let agent = &mut self.agents[i];
                        let input = StepInput {
                            id: &agent.id,
                            q: mq,
                            p: mp,
                            yaw_rad,
                            neighbours: &[],
                            obstacles: &plan.law_obstacles,
                            goal: None,
                            orientation: None,
                            safety: SafetyView {
                                others: &peers,
                                obstacles: Some(&plan.law_obstacles),
                                obstacle_velocities: &plan.obstacle_velocities,
                            },
                        };
                        let out = agent
                            .controller
                            .guided(&input, v, false, dt)
                            .map_err(|e| fail(&agent.id, e))?;
                        let out = AgentOutput::of_step(out);
                        outputs.push(self.finish_output(i, out));
                        continue;
                    }
                    let Some(coupled) = &plan.ugv_inputs[n] else {
                        // Nothing to follow: hold position.
                        outputs.push(self.finish_output(i, AgentOutput::hold()));
                        continue;
                    };
                    let mut obstacles = plan.law_obstacles.clone();
                    obstacles.extend(coupled.obstacles.iter().cloned());
                    // The other UGVs (`peers`) are the filter's robots (the
                    // coupling's peer spheres are the law's obstacles).
                    let agent = &mut self.agents[i];
                    let input = StepInput {
                        id: &agent.id,
                        q: mq,
                        p: mp,
                        yaw_rad,
                        neighbours: &coupled.neighbours,
                        obstacles: &obstacles,
                        goal: None,
                        orientation: Some(&coupled.orientation),
                        safety: SafetyView {
                            others: &peers,
                            obstacles: Some(&plan.law_obstacles),
                            obstacle_velocities: &plan.obstacle_velocities,
                        },
                    };
                    let out = agent
                        .controller
                        .step(&input, dt)
                        .map_err(|e| fail(&agent.id, e))?;
                    let out = AgentOutput::of_step(out);
                    outputs.push(self.finish_output(i, out));
                }
            }
        }
        Ok(outputs)
    }

    /// Agent `i`'s flight at this tick, as its mesh agent decides it: the
    /// orders of the tick on its measured state, then the phase's
    /// guidance on what it hears (the view).
    fn flight_guidance(&mut self, i: usize, plan: &TickPlan, fleet: &FleetView<'_>) -> Guidance {
        let (mq, _) = plan.measured[i];
        let battery = plan.battery[i];
        let fence_z = self
            .scenario
            .limits(self.agents[i].kind)
            .geofence
            .as_ref()
            .map(|g| (g.min[2], g.max[2]));
        let agent = &mut self.agents[i];
        let Some(flight) = agent.flight.as_mut() else {
            return Guidance::Law;
        };
        let not_ready = flight.not_ready(true, true, battery, None);
        for (order, force) in std::mem::take(&mut agent.orders) {
            // Changes show in the phase the step reports; refusals are the
            // agent's log, not the run's record (a mesh run cannot see them).
            let _ = flight.order(&order, force, mq, &not_ready, fence_z);
        }
        let (guidance, _) = flight.step(&Surroundings {
            q: mq,
            battery,
            ugvs: fleet.ugvs,
            uavs: fleet.uavs,
        });
        guidance
    }

    /// The phase after the step, and a pure run's estop (every robot
    /// stopped, the law's terms kept, as the mesh agent's failsafe does).
    fn finish_output(&self, i: usize, mut out: AgentOutput) -> AgentOutput {
        out.phase = self.agents[i].flight.as_ref().map(|f| f.phase());
        if self.estopped {
            out.world_velocity = Vec3::zeros();
            out.stopped = true;
        }
        out
    }
}
