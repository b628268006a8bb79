//! The coordinator (issue: election, failover, fencing, stable clustering)
//! over real processes: every UGV agent carries the election, the leader
//! clusters and publishes, the others follow the highest epoch they have
//! seen. Checked from the run folder's `events.jsonl` (`coordinator` and
//! `ugv_assignment` events, which the simbridge derives from each UGV's
//! telemetry: what it actually applied) and `trajectory.csv`.
//!
//! The fault loop's length is `FLOCKMESH_FAULT_CYCLES` (default 4 in CI;
//! the documented long run is 20, see docs/thesis-reproduction.md).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Duration;

use flockmesh_tests::{launch, read_events, workspace_root, write_file, EventKind};

const RUN_TIMEOUT: Duration = Duration::from_secs(300);

/// Failover bound: a killed or paused leader is replaced and every other
/// UGV follows the new term within this (simulated = wall time in
/// realtime runs).
const FAILOVER_BOUND_S: f64 = 2.0;

fn run_to_end(scenario: &Path, mode: &str, run: &Path, extra: &[&str]) {
    let mut sim = launch(scenario, mode, run, extra).expect("launching the simbridge");
    let status = sim
        .wait(RUN_TIMEOUT)
        .unwrap_or_else(|e| panic!("{mode} run: {e:#}"));
    assert!(status.success(), "{mode} run: {status}\n{}", sim.logs());
}

fn read(path: PathBuf) -> String {
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// An epoch as the events carry it; ordered like the agents' fencing.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Epoch {
    term: u64,
    leader: String,
}

impl Epoch {
    fn greater(&self, other: &Epoch) -> bool {
        self.term > other.term || (self.term == other.term && self.leader < other.leader)
    }
}

#[derive(Clone, Debug)]
enum Ev {
    Follows {
        t: f64,
        ugv: String,
        epoch: Epoch,
    },
    Left {
        t: f64,
        id: String,
    },
    Joined {
        t: f64,
        id: String,
    },
    Fault {
        t: f64,
        fault: String,
        agent: String,
    },
}

impl Ev {
    fn t(&self) -> f64 {
        match self {
            Ev::Follows { t, .. }
            | Ev::Left { t, .. }
            | Ev::Joined { t, .. }
            | Ev::Fault { t, .. } => *t,
        }
    }
}

fn events_of(run: &Path) -> Vec<Ev> {
    read_events(run)
        .unwrap()
        .into_iter()
        .filter_map(|e| {
            let t = e.t;
            Some(match e.kind {
                EventKind::UgvAssignment { ugv, term, leader } => Ev::Follows {
                    t,
                    ugv,
                    epoch: Epoch { term, leader },
                },
                EventKind::AgentLeft { id } => Ev::Left { t, id },
                EventKind::AgentJoined { id } => Ev::Joined { t, id },
                EventKind::Fault { fault, agent, .. } => Ev::Fault {
                    t,
                    fault,
                    agent: agent.unwrap_or_default(),
                },
                _ => return None,
            })
        })
        .collect()
}

/// The state of the fleet's coordination after each event.
#[derive(Clone, Debug, Default)]
struct View {
    alive: BTreeSet<String>,
    follows: BTreeMap<String, Epoch>,
}

impl View {
    fn apply(&mut self, e: &Ev) {
        match e {
            Ev::Follows { ugv, epoch, .. } => {
                self.follows.insert(ugv.clone(), epoch.clone());
            }
            Ev::Left { id, .. } => {
                self.alive.remove(id);
                self.follows.remove(id);
            }
            Ev::Joined { id, .. } => {
                self.alive.insert(id.clone());
            }
            Ev::Fault { .. } => {}
        }
    }

    /// The distinct epochs followed by alive UGVs.
    fn epochs(&self) -> Vec<&Epoch> {
        let mut v: Vec<&Epoch> = Vec::new();
        for (ugv, e) in &self.follows {
            if self.alive.contains(ugv) && !v.contains(&e) {
                v.push(e);
            }
        }
        v
    }
}

fn ugvs(n: usize) -> BTreeSet<String> {
    (1..=n).map(|i| format!("ugv{i}")).collect()
}

/// The default demo through the mesh: the UGVs elect ugv1 (term 1) at
/// tick 0 and every UGV follows it, and the elected coordinator's
/// clustering is the pure runner's, byte for byte (the many-UGV scenario,
/// shortened).
#[test]
fn the_election_shows_in_the_events_and_the_lockstep_run_equals_pure() {
    election_equals_pure(&[]);
}

/// The same with the 15 agents in hosts of 4 (the last host carries the
/// three UGVs: the candidates see each other inside it).
#[test]
fn the_election_shows_in_the_events_and_the_lockstep_run_equals_pure_hosted() {
    election_equals_pure(&["--agents-per-process", "4"]);
}

fn election_equals_pure(layout: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let scenario = workspace_root().join("scenarios/coord-3ugv-12uav.toml");
    let pure = dir.path().join("pure");
    let mesh = dir.path().join("mesh");
    run_to_end(&scenario, "pure", &pure, &["--duration", "3"]);
    let args: Vec<&str> = ["--duration", "3"].iter().chain(layout).copied().collect();
    run_to_end(&scenario, "lockstep", &mesh, &args);
    for file in ["trajectory.csv", "clusters.csv"] {
        let (a, b) = (read(pure.join(file)), read(mesh.join(file)));
        assert!(a.lines().count() > 100, "{file} too short");
        assert!(a == b, "{file}: the mesh run differs from the pure run");
    }
    let events = read_events(&mesh).unwrap();
    let first: Vec<(u64, &EventKind)> = events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Coordinator { .. }))
        .map(|e| (e.tick, &e.kind))
        .collect();
    assert_eq!(
        first,
        [(
            0,
            &EventKind::Coordinator {
                leader: "ugv1".into(),
                term: 1
            }
        )],
        "one election in a fault-free run, ugv1's at tick 0"
    );
    for ugv in ugvs(3) {
        assert!(
            events.iter().any(|e| e.tick == 0
                && e.kind
                    == EventKind::UgvAssignment {
                        ugv: ugv.clone(),
                        term: 1,
                        leader: "ugv1".into()
                    }),
            "{ugv} does not follow term 1 from tick 0"
        );
    }
}

/// Cluster shares from `clusters.csv`: ticks in which two UGVs follow the
/// same member set (one cluster left unfollowed).
fn shared_ticks(run: &Path) -> usize {
    let mut by_tick: BTreeMap<u64, Vec<String>> = BTreeMap::new();
    for line in read(run.join("clusters.csv")).lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        by_tick
            .entry(f[0].parse().unwrap())
            .or_default()
            .push(f[6].to_string());
    }
    by_tick
        .values()
        .filter(|members| {
            let set: BTreeSet<&String> = members.iter().filter(|m| !m.is_empty()).collect();
            set.len() < members.iter().filter(|m| !m.is_empty()).count()
        })
        .count()
}

fn metrics(run: &Path) -> serde_json::Value {
    serde_json::from_str(&read(run.join("metrics.json"))).unwrap()
}

/// The many-UGV scenario under both rules (pure runs, 60 s): the thesis
/// rule's per-UGV nearest cluster sends ugv1 and ugv2 to the same group,
/// leaves one group unfollowed and leaves a UGV off its station; the
/// stable rule's optimal matching does not. The figures are printed for
/// the reproduction doc.
#[test]
fn the_stable_rule_beats_the_thesis_rule_with_three_ugvs() {
    let dir = tempfile::tempdir().unwrap();
    let stable = workspace_root().join("scenarios/coord-3ugv-12uav.toml");
    let thesis_text =
        read(stable.clone()).replace("cluster_rule = \"stable\"", "cluster_rule = \"thesis\"");
    assert!(thesis_text.contains("cluster_rule = \"thesis\""));
    let thesis = write_file(dir.path(), "thesis.toml", &thesis_text).unwrap();
    let (rs, rt) = (dir.path().join("stable"), dir.path().join("thesis"));
    run_to_end(&stable, "pure", &rs, &[]);
    run_to_end(&thesis, "pure", &rt, &[]);

    let figures = |run: &Path| {
        let m = metrics(run);
        let per_minute = m["clusters"]["per_minute"].as_f64().unwrap();
        let ugv_err: Vec<f64> = m["ugvs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|u| u["mean_error_second_half_m"].as_f64().unwrap())
            .collect();
        let mean = ugv_err.iter().sum::<f64>() / ugv_err.len() as f64;
        (per_minute, mean, shared_ticks(run))
    };
    let (s_rpm, s_err, s_shared) = figures(&rs);
    let (t_rpm, t_err, t_shared) = figures(&rt);
    eprintln!(
        "coord-3ugv-12uav, 60 s: stable: {s_rpm:.2} reconfigurations/min, mean UGV station error \
         {s_err:.4} m, {s_shared} ticks with a shared cluster; thesis: {t_rpm:.2}/min, {t_err:.4} m, \
         {t_shared} ticks"
    );
    assert_eq!(s_shared, 0, "the stable rule shared a cluster");
    assert!(
        t_shared > 2000,
        "the thesis rule shared a cluster in only {t_shared} ticks"
    );
    assert!(s_err < 0.01, "stable: UGVs {s_err} m off their stations");
    assert!(t_err > 10.0 * s_err, "thesis {t_err} m vs stable {s_err} m");
    assert!(s_rpm <= t_rpm, "stable {s_rpm}/min vs thesis {t_rpm}/min");
}

/// A small realtime fleet for the fault loop: one UAV triangle, three
/// UGVs, and per cycle (5 s): kill the leader, restart it, pause it past
/// its lease (1 s), resume it.
fn fault_loop_scenario(cycles: usize) -> String {
    let base = read(workspace_root().join("scenarios/6.1.5-uav-ugv.toml"));
    let mut text = base.replace(
        "[[agents]]\nid = \"ugv2\"\nkind = \"ugv\"\nq = [-1.9, -0.8, 0.0]\n",
        "[[agents]]\nid = \"ugv2\"\nkind = \"ugv\"\nq = [-1.9, -0.8, 0.0]\n\n\
         [[agents]]\nid = \"ugv3\"\nkind = \"ugv\"\nq = [-2.2, 0.0, 0.0]\n",
    );
    assert!(
        text.contains("id = \"ugv3\""),
        "6.1.5 changed: adapt the fault loop"
    );
    let duration = 5.0 * cycles as f64 + 1.0;
    text = text.replace("duration_s = 90.0", &format!("duration_s = {duration:?}"));
    assert!(text.contains(&format!("duration_s = {duration:?}")));
    for c in 0..cycles {
        let t0 = 5.0 * c as f64;
        for (dt, kind) in [
            (0.5, "kill"),
            (1.5, "restart"),
            (2.5, "pause"),
            (4.2, "resume"),
        ] {
            text.push_str(&format!(
                "\n[[faults]]\nt_s = {:?}\nkind = \"{kind}\"\nagent = \"ugv1\"\n",
                t0 + dt
            ));
        }
    }
    text
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Kill / pause-past-lease cycles of the leader in a realtime run, checked
/// from events.jsonl:
///
/// 1. no UGV ever follows an epoch lower than one it followed before;
/// 2. alive UGVs never disagree on the epoch for longer than the failover
///    bound;
/// 3. after every kill and every pause, each other UGV follows a new
///    leader within the bound (the distribution is printed);
/// 4. the paused leader's old term is never followed again after it was
///    replaced (it is ignored when it resumes, and it steps down);
/// 5. every cycle ends with one epoch followed by every alive UGV, its
///    leader alive.
#[test]
fn the_fleet_survives_repeated_leader_kills_and_pauses() {
    let cycles: usize = std::env::var("FLOCKMESH_FAULT_CYCLES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4);
    fleet_survives_kills_and_pauses(cycles, &[]);
}

/// The same with hosts of two (uav3 + ugv1, ugv2 + ugv3): the leader is
/// killed, restarted, paused past its lease and resumed inside a host
/// whose other agent flies on; two cycles (a kill and a pause-past-lease
/// failover each) keep the suite's time down.
#[test]
fn the_fleet_survives_repeated_leader_kills_and_pauses_hosted() {
    fleet_survives_kills_and_pauses(2, &["--agents-per-process", "2"]);
}

fn fleet_survives_kills_and_pauses(cycles: usize, layout: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let scenario = write_file(dir.path(), "loop.toml", &fault_loop_scenario(cycles)).unwrap();
    let run = dir.path().join("run");
    run_to_end(&scenario, "realtime", &run, layout);
    let events = events_of(&run);

    // 1. Per UGV, epochs only grow.
    let mut last: BTreeMap<String, Epoch> = BTreeMap::new();
    let mut follow_events = 0;
    for e in &events {
        if let Ev::Follows { t, ugv, epoch } = e {
            follow_events += 1;
            if let Some(prev) = last.get(ugv) {
                assert!(
                    epoch.greater(prev),
                    "{ugv} went from {prev:?} to {epoch:?} at t = {t}"
                );
            }
            last.insert(ugv.clone(), epoch.clone());
        }
    }

    // 2. Disagreement episodes, and 5. the state at each cycle's end.
    let mut view = View {
        alive: ugvs(3),
        ..View::default()
    };
    let mut disagree_since: Option<f64> = None;
    let mut longest_disagreement: f64 = 0.0;
    let cycle_ends: Vec<f64> = (1..=cycles).map(|c| 5.0 * c as f64 + 0.45).collect();
    let settled = |view: &View, cycle: usize| {
        let epochs = view.epochs();
        assert_eq!(epochs.len(), 1, "cycle {cycle} ends with epochs {epochs:?}");
        assert!(
            view.alive.contains(&epochs[0].leader),
            "cycle {cycle} ends following {:?}, whose leader is not alive",
            epochs[0]
        );
        assert_eq!(
            view.follows.len(),
            view.alive.len(),
            "cycle {cycle}: not every alive UGV is assigned: {view:?}"
        );
        assert_eq!(view.alive.len(), 3, "cycle {cycle} ends with {view:?}");
    };
    let mut next_end = 0;
    for e in &events {
        while next_end < cycle_ends.len() && e.t() > cycle_ends[next_end] {
            settled(&view, next_end + 1);
            next_end += 1;
        }
        view.apply(e);
        let split = view.epochs().len() > 1;
        match (split, disagree_since) {
            (true, None) => disagree_since = Some(e.t()),
            (false, Some(t0)) => {
                longest_disagreement = longest_disagreement.max(e.t() - t0);
                disagree_since = None;
            }
            _ => {}
        }
    }
    for c in next_end..cycle_ends.len() {
        settled(&view, c + 1);
    }
    assert!(
        disagree_since.is_none(),
        "the run ends with UGVs disagreeing"
    );
    assert!(
        longest_disagreement <= FAILOVER_BOUND_S,
        "alive UGVs disagreed for {longest_disagreement} s"
    );

    // 3. Failover after each kill and pause; 4. the replaced epoch is dead.
    let mut failovers = Vec::new();
    let mut view = View {
        alive: ugvs(3),
        ..View::default()
    };
    for (i, e) in events.iter().enumerate() {
        view.apply(e);
        let Ev::Fault { t, fault, agent } = e else {
            continue;
        };
        if fault != "kill" && fault != "pause" {
            continue;
        }
        // The epoch the fleet followed when its leader failed.
        let old = view
            .follows
            .iter()
            .find(|(u, e)| *u != agent && e.leader == *agent)
            .map(|(_, e)| e.clone());
        let mut v = view.clone();
        let mut done = None;
        for later in &events[i + 1..] {
            v.apply(later);
            let others: Vec<&Epoch> = v
                .follows
                .iter()
                .filter(|(u, _)| *u != agent && v.alive.contains(*u))
                .map(|(_, e)| e)
                .collect();
            if others.len() == 2 && others.iter().all(|ep| ep.leader != *agent) {
                done = Some(later.t() - t);
                break;
            }
        }
        let d = done.unwrap_or_else(|| panic!("no failover after the {fault} at t = {t}"));
        assert!(
            d <= FAILOVER_BOUND_S,
            "failover after the {fault} at t = {t} took {d} s"
        );
        failovers.push(d);
        if let (Some(old), "pause") = (old, fault.as_str()) {
            // Once replaced, the paused leader's epoch never comes back.
            let replaced_at = t + d;
            for later in &events[i + 1..] {
                if let Ev::Follows { t: tl, ugv, epoch } = later {
                    assert!(
                        !(*tl > replaced_at && *epoch == old),
                        "{ugv} followed the paused leader's old {old:?} again at t = {tl}"
                    );
                }
            }
        }
    }
    assert_eq!(
        failovers.len(),
        2 * cycles,
        "a kill or a pause was not seen"
    );
    let mut sorted = failovers.clone();
    sorted.sort_by(f64::total_cmp);
    // Faults alternate: kill, pause, kill, pause, ...
    let max_of = |parity: usize| {
        failovers
            .iter()
            .enumerate()
            .filter(|(i, _)| i % 2 == parity)
            .map(|(_, d)| *d)
            .fold(0.0, f64::max)
    };
    eprintln!(
        "fault loop: {cycles} cycles, {} faults, {follow_events} ugv_assignment events; failover \
         p50 {:.3} s, max {:.3} s (kills max {:.3} s, pauses max {:.3} s); longest disagreement \
         {longest_disagreement:.3} s",
        failovers.len(),
        percentile(&sorted, 0.5),
        sorted[sorted.len() - 1],
        max_of(0),
        max_of(1),
    );
}

/// `flockmesh-coordinator status --json` against a live realtime fleet, and
/// a ground station standing for election with `candidate`: named so that
/// it outranks the UGVs, it takes over (the UGVs follow its term); when it
/// stops, ugv1 takes over again with a higher term.
#[test]
fn status_reports_the_leader_and_a_ground_station_can_lead() {
    use flockmesh_tests::{command, describe, router_endpoint, run, Process};
    let dir = tempfile::tempdir().unwrap();
    let text = read(workspace_root().join("scenarios/6.1.5-uav-ugv.toml"))
        .replace("duration_s = 90.0", "duration_s = 20.0");
    let scenario = write_file(dir.path(), "rt.toml", &text).unwrap();
    let run_dir = dir.path().join("run");
    let mut sim = launch(&scenario, "realtime", &run_dir, &[]).unwrap();
    let endpoint = router_endpoint(&run_dir, Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("{e:#}\n{}", sim.logs()));
    let zenoh = [
        "--mode",
        "client",
        "--connect",
        endpoint.as_str(),
        "--no-multicast-scouting",
    ];
    let status = || -> serde_json::Value {
        let mut cmd = command("flockmesh-coordinator").unwrap();
        cmd.args(zenoh).args(["status", "--json"]);
        let out = run(cmd, Duration::from_secs(20)).unwrap();
        assert!(out.status.success(), "{}", describe(&out));
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", describe(&out)))
    };
    std::thread::sleep(Duration::from_secs(3));
    let s = status();
    assert_eq!(s["candidates"], serde_json::json!(["ugv1", "ugv2"]), "{s}");
    assert_eq!(s["assignment"]["leader"], "ugv1", "{s}");
    assert_eq!(s["following"]["ugv2"]["leader"], "ugv1", "{s}");
    assert_eq!(s["problems"], serde_json::json!([]), "{s}");

    let mut cmd = command("flockmesh-coordinator").unwrap();
    cmd.args(zenoh)
        .args(["candidate", "--id", "a-ground", "--period-s", "0.2"]);
    let ground = Process::spawn(cmd, dir.path(), "ground", None).unwrap();
    std::thread::sleep(Duration::from_secs(4));
    let s = status();
    assert_eq!(
        s["assignment"]["leader"],
        "a-ground",
        "{s}\n{}",
        ground.logs()
    );
    let ground_term = s["assignment"]["term"].as_u64().unwrap();
    assert!(ground_term >= 2, "{s}");
    for ugv in ["ugv1", "ugv2"] {
        assert_eq!(s["following"][ugv]["leader"], "a-ground", "{s}");
    }
    drop(ground); // SIGINT, then reaped
    std::thread::sleep(Duration::from_secs(3));
    let s = status();
    assert_eq!(s["assignment"]["leader"], "ugv1", "{s}");
    assert!(
        s["assignment"]["term"].as_u64().unwrap() > ground_term,
        "{s}"
    );
    assert_eq!(s["problems"], serde_json::json!([]), "{s}");
    sim.interrupt().unwrap();
    let _ = sim.wait(Duration::from_secs(15));
}
