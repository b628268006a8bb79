//! Steps 1–5 of a tick: the plan every command is computed from.

use super::*;

impl<'s> Simulation<'s> {
    /// Steps 1–5 of a tick (module docs): events, measurements, the
    /// neighbour view, clustering and the UGV coupling inputs. Whoever
    /// computes the commands (the local controllers, or the mesh agents)
    /// reads the returned plan; [`Simulation::end_tick`] closes the tick.
    pub fn begin_tick(&mut self) -> Result<TickPlan, RunError> {
        let scenario = self.scenario;
        let tick = self.tick;
        let t = scenario.time_of(tick);

        // 0. The mission schedule's entries of this tick.
        let mut flight_orders = Vec::new();
        let mut estop = None;
        let schedule = scenario.mission();
        while self.mission_next < schedule.len() && schedule[self.mission_next].tick <= tick {
            let entry = &schedule[self.mission_next];
            self.mission_next += 1;
            let (command, ids) = match &entry.action {
                crate::scenario::MissionAction::Flight {
                    order,
                    name,
                    ids,
                    force,
                    ..
                } => {
                    for a in self.agents.iter_mut() {
                        if ids.is_empty() || ids.iter().any(|i| **i == *a.id) {
                            a.orders.push((order.clone(), *force));
                        }
                    }
                    flight_orders.push(entry.action.clone());
                    (name.to_string(), ids.clone())
                }
                crate::scenario::MissionAction::Goal { q, p } => {
                    self.mission_goal = Some(GoalPoint {
                        q: Vec3::from(*q),
                        p: Vec3::from(*p),
                    });
                    ("goal".to_string(), Vec::new())
                }
                crate::scenario::MissionAction::Estop => {
                    self.estopped = true;
                    estop = Some(true);
                    ("estop".to_string(), Vec::new())
                }
                crate::scenario::MissionAction::Clear => {
                    self.estopped = false;
                    estop = Some(false);
                    ("clear".to_string(), Vec::new())
                }
            };
            self.push_event(t, EventKind::Mission { command, ids });
        }

        // 1. Goal and obstacles at this instant.
        let scheduled_goal = scenario.goal().map(|g| {
            let (index, point) = g.at_tick(tick);
            if index != self.goal_index {
                if let Some(index) = index {
                    self.push_event(
                        t,
                        EventKind::Waypoint {
                            index,
                            q: arr(&point.q),
                            p: arr(&point.p),
                        },
                    );
                }
                self.goal_index = index;
            }
            point
        });
        // A goal from the schedule replaces the file's.
        let goal = self.mission_goal.or(scheduled_goal);
        let geometries: Vec<_> = scenario
            .obstacles()
            .iter()
            .map(|o| o.geometry_at(tick, t))
            .collect();
        for (n, o) in scenario.obstacles().iter().enumerate() {
            let Some(track) = &o.track else { continue };
            while self.knots_reached[n] < track.knots.len()
                && track.knots[self.knots_reached[n]].1 <= tick
            {
                let (_, _, centre) = track.knots[self.knots_reached[n]];
                let index = self.knots_reached[n] - 1;
                self.push_event(
                    t,
                    EventKind::ObstacleMoved {
                        id: o.id.clone(),
                        index,
                        centre: arr(&centre),
                    },
                );
                self.knots_reached[n] += 1;
            }
        }
        let law_obstacles: Vec<Obstacle> = geometries.iter().map(|g| g.to_law()).collect();

        // 2. Measurements.
        let truth: Vec<(Vec3, Vec3)> = self
            .agents
            .iter()
            .map(|a| (a.plant.position(), a.plant.velocity()))
            .collect();
        let yaw_rad: Vec<f64> = self.agents.iter().map(|a| a.plant.yaw_rad()).collect();
        let measured: Vec<(Vec3, Vec3)> = self
            .agents
            .iter_mut()
            .zip(&truth)
            .map(|(a, &(q, p))| match &mut a.noise {
                Some(noise) => noise.measure(q, p),
                None => (q, p),
            })
            .collect();

        // Where each robot starts decides its first phase (a UAV on the
        // floor is on the ground), as an agent decides on its first state.
        for (a, &(q, _)) in self.agents.iter_mut().zip(&measured) {
            if a.flight.is_none() {
                let f = Flight::new(a.kind, scenario.flight().clone(), q);
                a.phase = Some(f.phase());
                a.flight = Some(f);
            }
        }
        let phases: Vec<FlightPhase> = self
            .agents
            .iter()
            .map(|a| a.phase.unwrap_or(FlightPhase::Flying))
            .collect();
        let battery: Vec<Option<f64>> = self.agents.iter().map(|a| a.battery).collect();

        // 3. The neighbour view: `neighbour_delay_ticks` old (the oldest
        // kept while fewer ticks exist), and with `neighbour_loss` an
        // update lost for everyone keeps its last delivered state.
        let delay = scenario.neighbour_delay_ticks();
        let (delayed, view_phase): (Vec<(Vec3, Vec3)>, Vec<FlightPhase>) = if delay == 0 {
            (measured.clone(), phases)
        } else {
            self.history
                .front()
                .cloned()
                .unwrap_or_else(|| (measured.clone(), phases))
        };
        let loss = scenario.neighbour_loss();
        let view: Vec<(Vec3, Vec3)> = match self.delivered.take() {
            Some(last) if loss > 0.0 => delayed
                .iter()
                .zip(last)
                .zip(&mut self.stale_ticks)
                .map(|((&fresh, last), stale)| {
                    if rand::Rng::random_bool(&mut self.loss_rng, loss) {
                        *stale += 1;
                        last
                    } else {
                        *stale = 0;
                        fresh
                    }
                })
                .collect(),
            _ => delayed,
        };
        // How old each agent's view is (s): the delay (fewer ticks while
        // the history fills) plus the ticks its updates were lost.
        let delay_ticks = if delay == 0 { 0 } else { self.history.len() };
        let view_age_s: Vec<f64> = self
            .stale_ticks
            .iter()
            .map(|&s| (delay_ticks as u64 + s) as f64 * scenario.dt_s())
            .collect();
        // Obstacle velocities (moving spheres), by the track's next tick.
        let obstacle_velocities: Vec<Vec3> = scenario
            .obstacles()
            .iter()
            .map(|o| match &o.track {
                // A track that jumps has no velocity to predict with.
                Some(track) if track.interpolate => {
                    let next = track.centre_at(tick + 1, scenario.time_of(tick + 1));
                    (next - track.centre_at(tick, t)) / scenario.dt_s()
                }
                _ => Vec3::zeros(),
            })
            .collect();
        if loss > 0.0 {
            self.delivered = Some(view.clone());
        }

        // 5. Clustering (4., the UAV candidates, is the local controllers'
        // business: see `local_outputs`).
        let mut cluster_update = None;
        let period = scenario.ugv().map(|u| u.cluster_period_ticks);
        if let (Some(clusterer), Some(period)) = (&mut self.clusterer, period) {
            if tick.is_multiple_of(period) {
                let ugv_in: Vec<(String, Vec3)> = self
                    .ugvs
                    .iter()
                    .map(|u| (self.agents[u.agent].id.to_string(), view[u.agent].0))
                    .collect();
                let uav_in: Vec<(String, Vec3)> = self
                    .uavs
                    .iter()
                    .map(|&i| (self.agents[i].id.to_string(), view[i].0))
                    .collect();
                cluster_update = Some(clusterer.update(t, &ugv_in, &uav_in));
            }
        }
        let cluster_update = cluster_update.map(|update| {
            let first = !self.clustered_once;
            self.clustered_once = true;
            self.apply_cluster_update(&update);
            if update.reconfigured {
                let assignments = self
                    .ugvs
                    .iter()
                    .map(|u| EventAssignment {
                        ugv: self.agents[u.agent].id.to_string(),
                        members: u
                            .members
                            .iter()
                            .map(|&m| self.agents[m].id.to_string())
                            .collect(),
                    })
                    .collect();
                self.push_event(
                    t,
                    EventKind::ClusterReconfigured {
                        first,
                        e_maintain: update.e_maintain.is_finite().then_some(update.e_maintain),
                        e_change: update.e_change,
                        assignments,
                    },
                );
            }
            ClusterUpdateRecord {
                reconfigured: update.reconfigured,
                first,
                e_maintain: update.e_maintain,
                e_change: update.e_change,
            }
        });

        // The UGV coupling: what each UGV's step takes from its cluster.
        let mut clusters = Vec::with_capacity(self.ugvs.len());
        let mut ugv_inputs = Vec::with_capacity(self.ugvs.len());
        let mut range_events = Vec::new();
        if !self.ugvs.is_empty() {
            let spec = scenario
                .ugv()
                .ok_or_else(|| fail_setup(&self.agents[self.ugvs[0].agent].id))?;
            let coupling = coupling_of(spec);
            let r_ugv = scenario.gains_ugv().r;
            for n in 0..self.ugvs.len() {
                let i = self.ugvs[n].agent;
                let members = self.ugvs[n].members.clone();
                let member_states: Vec<(Vec3, Vec3)> = members.iter().map(|&m| view[m]).collect();
                let others: Vec<Vec3> = self
                    .ugvs
                    .iter()
                    .filter(|o| o.agent != i)
                    .map(|o| view[o.agent].0)
                    .collect();
                let inputs = coupling::ugv_step_inputs(
                    &self.agents[i].id,
                    measured[i].0,
                    &member_states,
                    &others,
                    &coupling,
                );
                if let Some(inputs) = &inputs {
                    let in_range = inputs.distance_m < r_ugv;
                    if in_range != self.ugvs[n].in_range {
                        self.ugvs[n].in_range = in_range;
                        let ugv = self.agents[i].id.to_string();
                        range_events.push(if in_range {
                            EventKind::UgvClusterInRange {
                                ugv,
                                distance_m: inputs.distance_m,
                            }
                        } else {
                            EventKind::UgvClusterOutOfRange {
                                ugv,
                                distance_m: inputs.distance_m,
                                r_m: r_ugv,
                            }
                        });
                    }
                }
                clusters.push(ClusterRecord {
                    ugv: i,
                    centre: inputs.as_ref().map(|x| x.centre),
                    members,
                });
                ugv_inputs.push(inputs);
            }
        }
        for kind in range_events {
            self.push_event(t, kind);
        }

        Ok(TickPlan {
            tick,
            t,
            truth,
            measured,
            yaw_rad,
            goal,
            obstacles: geometries,
            law_obstacles,
            clusters,
            cluster_update,
            view,
            view_age_s,
            obstacle_velocities,
            ugv_inputs,
            battery,
            view_phase,
            flight_orders,
            estop,
        })
    }
}
