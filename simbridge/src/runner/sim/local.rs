//! Steps 4 and 6 of a tick with the local controllers (the pure run; a
//! mesh run has its agents compute them instead).

use super::*;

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
                        .filter(|&j| j != me)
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
                    let out = agent
                        .controller
                        .step(&input, dt)
                        .map_err(|e| fail(&agent.id, e))?;
                    outputs.push(AgentOutput::of_step(out));
                }
                AgentKind::Ugv => {
                    let n = ugv_cursor;
                    ugv_cursor += 1;
                    let Some(coupled) = &plan.ugv_inputs[n] else {
                        // Nothing to follow: hold position.
                        outputs.push(AgentOutput::hold());
                        continue;
                    };
                    let mut obstacles = plan.law_obstacles.clone();
                    obstacles.extend(coupled.obstacles.iter().cloned());
                    // The other UGVs, as the filter's robots (the coupling's
                    // peer spheres are the law's obstacles).
                    let peers: Vec<flockmesh_agent::safety::Other> = ugv_others
                        .iter()
                        .filter(|(a, _)| *a != i)
                        .map(|(_, o)| *o)
                        .collect();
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
                    outputs.push(AgentOutput::of_step(out));
                }
            }
        }
        Ok(outputs)
    }
}
