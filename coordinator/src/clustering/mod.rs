//! UAV clustering for UAV–UGV coordination (thesis §3.3, Algorithm 1;
//! DESIGN §4).
//!
//! The UGVs are mobile charging or landing stations. The UAVs are split into
//! `k = N_ugv` clusters by k-means and every UGV follows one cluster's
//! centre. Each [`Clusterer::update`] computes an *alternative*
//! configuration from the current positions and decides, by comparing the
//! energy to change `E_c` with the energy to maintain `E_m`, whether to
//! adopt it.
//!
//! # Configurations and energies
//!
//! A configuration is a partition of the UAVs into `k` clusters plus a map
//! UGV → cluster. A cluster's centre is always the centroid of its members'
//! *current* positions (recomputed on every update, so centres follow the
//! UAVs even when nothing is reconfigured); an empty cluster's centre is the
//! position of the UGV that follows it, so that UGV holds still.
//!
//! * `E_m = Σ_n ‖c_k(n) − q_ugv,n‖` over the UGVs `n` of the current
//!   configuration, `c_k(n)` being the centre of UGV `n`'s cluster computed
//!   from its members' positions at this update (thesis eq. 3.45–3.46);
//!   an empty cluster contributes 0.
//! * `E_c` is the same sum for the alternative (eq. 3.47–3.48).
//!
//! Both sums run over the UGVs sorted by id.
//!
//! # Two rules
//!
//! [`ClusterRule::Thesis`] reproduces the thesis, weaknesses included: the
//! alternative is one k-means++ run (the RNG advances every call, so two
//! calls on the same positions may disagree: the flip-flop), each UGV takes
//! the cluster nearest to it (two UGVs may share one, leaving another
//! cluster unfollowed, see [`ClusterUpdate::unassigned`]), and the
//! alternative is adopted whenever `E_c ≤ E_m`.
//!
//! [`ClusterRule::Stable`] fixes them: the alternative is the lowest-inertia
//! run over a start seeded at the UGV positions plus
//! [`StableParams::restarts`] k-means++ restarts, UGVs and clusters are
//! matched by an optimal bijection (Kuhn–Munkres), and a switch needs
//! `E_c < E_m − margin_m` and `hold_time_s` elapsed since the last switch.
//!
//! # Reconfiguration
//!
//! Between calls the current configuration is carried over and *repaired*
//! for the new input: UAVs that left are dropped from their cluster, UAVs
//! that joined are attached to the cluster whose centre (after the drop) is
//! nearest (ties: lowest cluster index; unfollowed empty clusters are not
//! candidates). [`ClusterUpdate::reconfigured`] is true exactly when the
//! adopted UGV → member-set map differs from the repaired current one, so a
//! join or a departure alone is not a reconfiguration: no UAV changed UGV.
//!
//! When the set of UGV ids changes (a UGV appears, disappears, or is
//! rejected for a non-finite position), there is no current configuration
//! for the new set: `E_m` is reported as `+∞`, the alternative is adopted
//! whatever the rule, margin or hold time, `reconfigured` is true and the
//! hold timer restarts. The first update behaves the same way.
//!
//! # Determinism and input hygiene
//!
//! The RNG is a [`ChaCha8Rng`] seeded from [`ClusterConfig::seed`]; no
//! clock is read (time is `now_s`, handed in). Inputs are sorted by id
//! before use, so the result does not depend on the input order. An entity
//! with a non-finite position, a coordinate beyond
//! [`MAX_ABS_COORDINATE_M`], or an id already seen in the same list is
//! skipped and reported in [`ClusterUpdate::rejected`]; `update` never
//! panics.

mod config;
mod io;
mod kmeans;
mod matching;

pub use config::{ClusterConfig, ClusterConfigError, ClusterRule, StableParams};
pub use io::{ClusterAssignment, ClusterUpdate, InputError, Role};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub use matching::MATCHING_RESOLUTION_M;

use kmeans::{centroid, Partition, Start};

/// A position or vector in the world frame, metres.
pub type Vec3 = nalgebra::Vector3<f64>;

/// Positions with a coordinate beyond ±this many metres are rejected. It
/// keeps the integer matching weights (µm, [`MATCHING_RESOLUTION_M`]) far
/// from overflow; 1000 km is beyond any local field frame.
pub const MAX_ABS_COORDINATE_M: f64 = 1.0e6;

/// A configuration carried from one update to the next, by id.
#[derive(Clone, Debug)]
struct Configuration {
    /// Sorted UGV ids; the UGV set this configuration belongs to.
    ugv_ids: Vec<String>,
    /// The partition: member ids per cluster, sorted.
    clusters: Vec<Vec<String>>,
    /// `owner[n]`: the cluster of UGV `ugv_ids[n]`.
    owner: Vec<usize>,
}

/// A configuration during one update, by index into the sorted UAV list.
#[derive(Clone, Debug)]
struct Working {
    clusters: Vec<Vec<usize>>,
    owner: Vec<usize>,
}

impl Working {
    fn from_partition(partition: &Partition, owner: Vec<usize>) -> Self {
        Self {
            clusters: partition.clusters(),
            owner,
        }
    }

    /// Centre of UGV `n`'s cluster: members' centroid, or the UGV itself.
    fn centre_for(&self, n: usize, uavs: &[Vec3], ugvs: &[Vec3]) -> Vec3 {
        centroid(uavs, &self.clusters[self.owner[n]]).unwrap_or(ugvs[n])
    }

    /// `Σ_n ‖c_k(n) − q_ugv,n‖`, UGVs in sorted order.
    fn energy(&self, uavs: &[Vec3], ugvs: &[Vec3]) -> f64 {
        (0..ugvs.len())
            .map(|n| (self.centre_for(n, uavs, ugvs) - ugvs[n]).norm())
            .sum()
    }

    /// Σ over UAVs (sorted order) of the squared distance to their centroid.
    fn inertia(&self, uavs: &[Vec3]) -> f64 {
        let mut label = vec![0; uavs.len()];
        let centres: Vec<Option<Vec3>> = self
            .clusters
            .iter()
            .enumerate()
            .map(|(c, members)| {
                for &i in members {
                    label[i] = c;
                }
                centroid(uavs, members)
            })
            .collect();
        uavs.iter()
            .zip(&label)
            .map(|(p, &c)| centres[c].map_or(0.0, |m| (p - m).norm_squared()))
            .sum()
    }

    /// The member set of each UGV, sorted UGV order.
    fn membership(&self) -> Vec<&[usize]> {
        self.owner
            .iter()
            .map(|&c| self.clusters[c].as_slice())
            .collect()
    }
}

impl Configuration {
    /// Drops departed UAVs, attaches new ones to the nearest centre.
    fn repair(self, uav_ids: &[&str], uavs: &[Vec3], ugvs: &[Vec3]) -> Working {
        let mut placed = vec![false; uavs.len()];
        let mut clusters: Vec<Vec<usize>> = self
            .clusters
            .iter()
            .map(|members| {
                members
                    .iter()
                    .filter_map(|id| uav_ids.binary_search(&id.as_str()).ok())
                    .inspect(|&i| placed[i] = true)
                    .collect()
            })
            .collect();
        let centres: Vec<Option<Vec3>> = clusters
            .iter()
            .enumerate()
            .map(|(c, members)| {
                centroid(uavs, members)
                    .or_else(|| self.owner.iter().position(|&o| o == c).map(|n| ugvs[n]))
            })
            .collect();
        for (i, p) in uavs.iter().enumerate() {
            if placed[i] {
                continue;
            }
            let mut best = None;
            let mut best_d2 = f64::INFINITY;
            for (c, centre) in centres.iter().enumerate() {
                if let Some(centre) = centre {
                    let d2 = (p - centre).norm_squared();
                    if d2 < best_d2 {
                        best = Some(c);
                        best_d2 = d2;
                    }
                }
            }
            // Some cluster is always followed (k = N_ugv ≥ 1), so `best` is
            // set; the fallback only keeps this total.
            clusters[best.unwrap_or(self.owner[0])].push(i);
        }
        for members in &mut clusters {
            members.sort_unstable();
        }
        Working {
            clusters,
            owner: self.owner,
        }
    }
}

/// The clustering state machine: the current configuration, the RNG and
/// the time of the last switch. Feed it positions with [`Clusterer::update`].
#[derive(Debug, Clone)]
pub struct Clusterer {
    config: ClusterConfig,
    rng: ChaCha8Rng,
    current: Option<Configuration>,
    last_switch_s: Option<f64>,
}

impl Clusterer {
    /// A clusterer with no current configuration. `config` is not checked
    /// (see [`Clusterer::try_new`]); out-of-range values still behave in a
    /// defined way: `max_iterations = 0` keeps the initial assignment, a
    /// NaN margin or hold time blocks every switch after the first, a
    /// negative margin lets worse alternatives in.
    pub fn new(config: ClusterConfig) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(config.seed);
        Self {
            config,
            rng,
            current: None,
            last_switch_s: None,
        }
    }

    /// [`Clusterer::new`] after [`ClusterConfig::validate`].
    pub fn try_new(config: ClusterConfig) -> Result<Self, ClusterConfigError> {
        config.validate()?;
        Ok(Self::new(config))
    }

    /// The configuration this clusterer was built with.
    pub fn config(&self) -> &ClusterConfig {
        &self.config
    }

    /// `now_s` of the last update that reconfigured, if any.
    pub fn last_switch_s(&self) -> Option<f64> {
        self.last_switch_s
    }

    /// Takes `clusters` (UGV id → member UAV ids) as the current
    /// configuration, as if an update had adopted it: a newly elected
    /// coordinator continues from the assignment the fleet follows instead
    /// of starting over (which would count as a reconfiguration and could
    /// reshuffle every UGV). The hold timer and the RNG are kept. Duplicate
    /// UGV ids keep the first entry; a UAV listed twice stays in the first
    /// cluster that lists it.
    pub fn adopt(&mut self, clusters: &[(String, Vec<String>)]) {
        let mut by_ugv: std::collections::BTreeMap<&str, &[String]> =
            std::collections::BTreeMap::new();
        for (ugv, members) in clusters {
            by_ugv.entry(ugv.as_str()).or_insert(members.as_slice());
        }
        let mut placed = std::collections::BTreeSet::new();
        let mut ugv_ids = Vec::with_capacity(by_ugv.len());
        let mut parts = Vec::with_capacity(by_ugv.len());
        for (ugv, members) in by_ugv {
            ugv_ids.push(ugv.to_string());
            let mut m: Vec<String> = members
                .iter()
                .filter(|id| placed.insert(id.as_str()))
                .cloned()
                .collect();
            m.sort();
            parts.push(m);
        }
        let owner = (0..ugv_ids.len()).collect();
        self.current = Some(Configuration {
            ugv_ids,
            clusters: parts,
            owner,
        });
    }

    /// One step of Algorithm 1: repair the current configuration for the
    /// new input, compute an alternative, decide by the rule, and return
    /// the adopted configuration with both energies.
    ///
    /// `ugvs`/`uavs` are `(id, position)`. Deterministic for a given seed
    /// and input sequence, and independent of the order within each list.
    /// For the stable rule's hold time, `now_s` should not decrease; if it
    /// does (or is NaN), the hold time counts as not yet elapsed.
    pub fn update(
        &mut self,
        now_s: f64,
        ugvs: &[(String, Vec3)],
        uavs: &[(String, Vec3)],
    ) -> ClusterUpdate {
        let mut rejected = Vec::new();
        let ugv_order = accepted_sorted(Role::Ugv, ugvs, &mut rejected);
        let uav_order = accepted_sorted(Role::Uav, uavs, &mut rejected);
        let ugv_ids: Vec<&str> = ugv_order.iter().map(|&i| ugvs[i].0.as_str()).collect();
        let ugv_pos: Vec<Vec3> = ugv_order.iter().map(|&i| ugvs[i].1).collect();
        let uav_ids: Vec<&str> = uav_order.iter().map(|&i| uavs[i].0.as_str()).collect();
        let uav_pos: Vec<Vec3> = uav_order.iter().map(|&i| uavs[i].1).collect();
        let k = ugv_ids.len();

        let previous = self.current.take();

        if k == 0 {
            let reconfigured = previous.as_ref().is_none_or(|c| !c.ugv_ids.is_empty());
            if reconfigured {
                self.last_switch_s = Some(now_s);
            }
            self.current = Some(Configuration {
                ugv_ids: Vec::new(),
                clusters: Vec::new(),
                owner: Vec::new(),
            });
            return ClusterUpdate {
                assignments: Vec::new(),
                reconfigured,
                e_maintain: 0.0,
                e_change: 0.0,
                inertia: 0.0,
                unassigned: uav_ids.iter().map(|s| s.to_string()).collect(),
                rejected,
            };
        }

        let repaired = previous
            .filter(|c| {
                c.ugv_ids
                    .iter()
                    .map(String::as_str)
                    .eq(ugv_ids.iter().copied())
            })
            .map(|c| c.repair(&uav_ids, &uav_pos, &ugv_pos));

        let alternative = self.alternative(&uav_pos, &ugv_pos);
        let e_change = alternative.energy(&uav_pos, &ugv_pos);
        let e_maintain = repaired
            .as_ref()
            .map_or(f64::INFINITY, |c| c.energy(&uav_pos, &ugv_pos));

        let (adopted, reconfigured) = match (repaired, &self.config.rule) {
            (None, _) => (alternative, true),
            (Some(current), ClusterRule::Thesis) => {
                if e_change <= e_maintain {
                    let changed = current.membership() != alternative.membership();
                    (alternative, changed)
                } else {
                    (current, false)
                }
            }
            (Some(current), ClusterRule::Stable(p)) => {
                let hold_elapsed = self
                    .last_switch_s
                    .is_none_or(|t| now_s - t >= p.hold_time_s);
                if current.membership() == alternative.membership() {
                    // Same members: nothing to switch; centres are
                    // recomputed from the members below either way.
                    (current, false)
                } else if e_change < e_maintain - p.margin_m && hold_elapsed {
                    (alternative, true)
                } else {
                    (current, false)
                }
            }
        };
        if reconfigured {
            self.last_switch_s = Some(now_s);
        }

        let inertia = adopted.inertia(&uav_pos);
        let mut sorted_index = vec![0; ugvs.len()];
        for (n, &i) in ugv_order.iter().enumerate() {
            sorted_index[i] = n;
        }
        let mut input_order = ugv_order.clone();
        input_order.sort_unstable();
        let id_list = |members: &[usize]| -> Vec<String> {
            members.iter().map(|&i| uav_ids[i].to_string()).collect()
        };
        let assignments = input_order
            .iter()
            .map(|&i| {
                let n = sorted_index[i];
                let c = adopted.owner[n];
                ClusterAssignment {
                    ugv: ugv_ids[n].to_string(),
                    centre: adopted.centre_for(n, &uav_pos, &ugv_pos),
                    members: id_list(&adopted.clusters[c]),
                    cluster: c,
                }
            })
            .collect();
        let mut unassigned: Vec<usize> = adopted
            .clusters
            .iter()
            .enumerate()
            .filter(|(c, _)| !adopted.owner.contains(c))
            .flat_map(|(_, m)| m.iter().copied())
            .collect();
        unassigned.sort_unstable();

        self.current = Some(Configuration {
            ugv_ids: ugv_ids.iter().map(|s| s.to_string()).collect(),
            clusters: adopted.clusters.iter().map(|m| id_list(m)).collect(),
            owner: adopted.owner.clone(),
        });

        ClusterUpdate {
            assignments,
            reconfigured,
            e_maintain,
            e_change,
            inertia,
            unassigned: id_list(&unassigned),
            rejected,
        }
    }

    /// The alternative configuration under the configured rule.
    fn alternative(&mut self, uavs: &[Vec3], ugvs: &[Vec3]) -> Working {
        let k = ugvs.len();
        let max_it = self.config.max_iterations;
        match &self.config.rule {
            ClusterRule::Thesis => {
                let p = kmeans::run(uavs, k, Start::PlusPlus, max_it, &mut self.rng);
                let owner = matching::per_ugv_minimum(ugvs, &p.centres);
                Working::from_partition(&p, owner)
            }
            ClusterRule::Stable(params) => {
                let mut best = kmeans::run(uavs, k, Start::Centres(ugvs), max_it, &mut self.rng);
                for _ in 0..params.restarts {
                    let p = kmeans::run(uavs, k, Start::PlusPlus, max_it, &mut self.rng);
                    if p.inertia < best.inertia {
                        best = p;
                    }
                }
                let owner = matching::optimal_bijection(ugvs, &best.centres);
                Working::from_partition(&best, owner)
            }
        }
    }
}

/// Indices of the accepted entries of `list`, sorted by id; rejected ones
/// are appended to `rejected` in input order.
fn accepted_sorted(
    role: Role,
    list: &[(String, Vec3)],
    rejected: &mut Vec<InputError>,
) -> Vec<usize> {
    let mut seen = std::collections::BTreeSet::new();
    let mut accepted = Vec::with_capacity(list.len());
    for (i, (id, q)) in list.iter().enumerate() {
        let position = [q.x, q.y, q.z];
        if !seen.insert(id.as_str()) {
            rejected.push(InputError::DuplicateId {
                role,
                id: id.clone(),
            });
        } else if !position.iter().all(|c| c.is_finite()) {
            rejected.push(InputError::NonFinite {
                role,
                id: id.clone(),
                position,
            });
        } else if position.iter().any(|c| c.abs() > MAX_ABS_COORDINATE_M) {
            rejected.push(InputError::OutOfRange {
                role,
                id: id.clone(),
                position,
                limit_m: MAX_ABS_COORDINATE_M,
            });
        } else {
            accepted.push(i);
        }
    }
    accepted.sort_by(|&a, &b| list[a].0.cmp(&list[b].0));
    accepted
}
