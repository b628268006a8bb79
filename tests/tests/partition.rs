//! Partitions between hosts: UGV agents on separate network namespaces
//! ("hosts" with their own network stack, joined by veth pairs to a bridge
//! on the simbridge's host), a link cut and healed with `ip link set down`
//! / `up` (a real cut: nothing crosses it). The simbridge runs with
//! `--agents external` and the test starts every agent itself, each in its
//! host's namespace, as a field fleet would be started.
//!
//! Needs root and iproute2 (`ip netns`); without them the test says so and
//! returns (CI runs as root, so it runs there).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use flockmesh_tests::netns::{unavailable, Hosts};
use flockmesh_tests::{
    bin, launch_external, read_events, workspace_root, write_file, Event, EventKind, Process,
};

/// Failover bound after the heal (s), as for kills and pauses.
const HEAL_BOUND_S: f64 = 2.0;

/// One UAV triangle and three UGVs: ugv1 on host `a`, ugv2 and ugv3 on
/// host `b`, the UAVs with the simbridge on the hub.
fn scenario(duration_s: f64) -> String {
    let base = std::fs::read_to_string(workspace_root().join("scenarios/6.1.5-uav-ugv.toml"))
        .expect("6.1.5");
    let text = base
        .replace(
            "[[agents]]\nid = \"ugv2\"\nkind = \"ugv\"\nq = [-1.9, -0.8, 0.0]\n",
            "[[agents]]\nid = \"ugv2\"\nkind = \"ugv\"\nq = [-1.9, -0.8, 0.0]\n\n\
             [[agents]]\nid = \"ugv3\"\nkind = \"ugv\"\nq = [-2.2, 0.0, 0.0]\n",
        )
        .replace("duration_s = 90.0", &format!("duration_s = {duration_s:?}"));
    assert!(
        text.contains("id = \"ugv3\"") && text.contains(&format!("duration_s = {duration_s:?}"))
    );
    text
}

/// The leader's host is cut off for 4 s, then healed, `FLOCKMESH_PARTITION_CYCLES`
/// times (default 2). While cut, the UGVs that still reach the router
/// elect their own leader with a higher term (the isolated leader keeps
/// leading its side of one); after each heal exactly one leader remains
/// within the bound and every UGV follows its term; no UGV ever goes back
/// to a lower epoch.
#[test]
fn a_partitioned_leader_is_replaced_and_one_leader_remains_after_the_heal() {
    let cycles: usize = std::env::var("FLOCKMESH_PARTITION_CYCLES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2);
    if let Some(why) = unavailable() {
        flockmesh_tests::skip(
            "a_partitioned_leader_is_replaced_and_one_leader_remains_after_the_heal",
            &why,
        );
        return;
    }
    let hosts = Hosts::new(&["a", "b"]).unwrap_or_else(|e| panic!("setting up namespaces: {e}"));
    let dir = tempfile::tempdir().unwrap();
    let duration = 8.0 + 9.0 * cycles as f64;
    let scenario = write_file(dir.path(), "part.toml", &scenario(duration)).unwrap();
    // Reconnect quickly once the link is back (Zenoh's default back-off
    // starts at 1 s and grows to 4 s).
    let zcfg = write_file(
        dir.path(),
        "zenoh.json5",
        "{ connect: { retry: { period_init_ms: 200, period_max_ms: 400, period_increase_factor: 1.5 } } }",
    )
    .unwrap();
    let port = flockmesh_tests::free_port().unwrap();
    let endpoint = format!("tcp/{}:{port}", hosts.hub_ip());
    let run = dir.path().join("run");
    let mut sim = launch_external(&scenario, &run, &endpoint, "ugv3").unwrap();
    // The run writes its folder under a partial name until it is complete.
    let staged = flockmesh_tests::partial_run_dir(&run).expect("the run in progress");
    let agent = bin("flockmesh-agent").unwrap();
    let placement: BTreeMap<&str, Option<&str>> = [
        ("uav1", None),
        ("uav2", None),
        ("uav3", None),
        ("ugv1", Some("a")),
        ("ugv2", Some("b")),
        ("ugv3", Some("b")),
    ]
    .into();
    let mut agents = Vec::new();
    for (id, host) in &placement {
        let file: PathBuf = staged.join("agents").join(format!("{id}.toml"));
        let mut cmd = match host {
            Some(h) => hosts.command(h, &agent),
            None => Command::new(&agent),
        };
        cmd.arg("run").arg(&file).args([
            "--mode",
            "client",
            "--connect",
            &endpoint,
            "--no-multicast-scouting",
            "--lease-ms",
            "1000",
            // Plain TCP between test hosts: a lab mesh.
            "--lab",
        ]);
        cmd.arg("--config").arg(&zcfg);
        agents.push(Process::spawn(cmd, &dir.path().join("logs"), id, None).unwrap());
    }

    // Let the fleet elect and settle; then cut ugv1's host off for 4 s and
    // heal it, every 9 s.
    std::thread::sleep(Duration::from_secs(7));
    for _ in 0..cycles {
        hosts.link("a", false).unwrap();
        std::thread::sleep(Duration::from_secs(4));
        hosts.link("a", true).unwrap();
        std::thread::sleep(Duration::from_secs(5));
    }
    let status = sim.wait(Duration::from_secs(120)).unwrap();
    assert!(status.success(), "{status}\n{}", sim.logs());
    drop(agents);

    let events = read_events(&run).unwrap();
    let t = |e: &Event| e.t;
    // The UGV, term and leader of a `ugv_assignment` event.
    let assignment = |e: &Event| match &e.kind {
        EventKind::UgvAssignment { ugv, term, leader } => {
            Some((ugv.clone(), *term, leader.clone()))
        }
        _ => None,
    };
    let leaves = |e: &Event, who: &str| matches!(&e.kind, EventKind::AgentLeft { id } if id == who);
    let joins =
        |e: &Event, who: &str| matches!(&e.kind, EventKind::AgentJoined { id } if id == who);
    // Per UGV, epochs only grow.
    let mut last: BTreeMap<String, (u64, String)> = BTreeMap::new();
    for e in &events {
        let Some((ugv, term, leader)) = assignment(e) else {
            continue;
        };
        let now = (term, leader);
        if let Some(prev) = last.get(&ugv) {
            assert!(
                now.0 > prev.0 || (now.0 == prev.0 && now.1 < prev.1),
                "{ugv} went from {prev:?} to {now:?} at t = {}",
                t(e)
            );
        }
        last.insert(ugv, now);
    }
    // Each cut: ugv1 leaves (its lease expires), ugv2 takes over; each
    // heal: ugv1 rejoins and within the bound every UGV follows one epoch,
    // ugv1's again, above ugv2's, until the next cut.
    let mut from = 0;
    let mut follows: BTreeMap<String, (u64, String)> = BTreeMap::new();
    let mut heals = Vec::new();
    for cycle in 1..=cycles {
        let find = |from: usize, what: &dyn Fn(&Event) -> bool| {
            events[from..]
                .iter()
                .position(what)
                .map(|i| from + i)
                .unwrap_or_else(|| panic!("cycle {cycle}: event missing after #{from}: {events:?}"))
        };
        let left = find(from, &|e| leaves(e, "ugv1"));
        let take = find(
            left,
            &|e| matches!(&e.kind, EventKind::Coordinator { leader, .. } if leader == "ugv2"),
        );
        let took_s = t(&events[take]) - t(&events[left]);
        assert!(
            took_s <= HEAL_BOUND_S,
            "cycle {cycle}: takeover after {took_s} s"
        );
        let EventKind::Coordinator {
            term: takeover_term,
            ..
        } = events[take].kind
        else {
            unreachable!("found as a coordinator event")
        };
        let joined = find(take, &|e| joins(e, "ugv1"));
        let t_join = t(&events[joined]);
        let next_cut = events[joined..]
            .iter()
            .position(|e| leaves(e, "ugv1"))
            .map_or(events.len(), |i| joined + i);
        let mut settled_at = None;
        for e in &events[from..next_cut] {
            let Some((ugv, term, leader)) = assignment(e) else {
                continue;
            };
            follows.insert(ugv, (term, leader));
            if t(e) < t_join {
                continue;
            }
            let first = follows.values().next().cloned();
            let one = follows.len() == 3 && follows.values().all(|f| Some(f) == first.as_ref());
            settled_at = if one { settled_at.or(Some(t(e))) } else { None };
        }
        let settled = settled_at
            .unwrap_or_else(|| panic!("cycle {cycle}: UGVs disagree after the heal: {follows:?}"));
        let heal_s = settled - t_join;
        assert!(
            heal_s <= HEAL_BOUND_S,
            "cycle {cycle}: the heal took {heal_s} s to settle"
        );
        let (term, leader) = follows.values().next().unwrap().clone();
        assert_eq!(
            leader, "ugv1",
            "cycle {cycle}: the best-ranked UGV leads again"
        );
        assert!(
            term > takeover_term,
            "cycle {cycle}: term {term} after {takeover_term}"
        );
        heals.push((took_s, heal_s));
        from = next_cut.min(events.len());
    }
    eprintln!(
        "partition: {cycles} cut/heal cycles of ugv1's host; (takeover after the cut, one epoch \
         after the rejoin) in s: {heals:.2?}"
    );
}
