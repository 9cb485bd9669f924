//! The executive's tree log, read back: a lockstep run of the simulated cell with
//! `--tree-log` leaves BehaviorTree.CPP's SQLite log (`.db3`), read here with SQLite, and its
//! FileLogger2 `.btlog`, parsed here byte by byte; both hold the same session, and the tree's
//! path through the task is in the transitions.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use rusqlite::Connection;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// (timestamp µs, node uid, duration µs, state) of every transition of `session`, in order.
fn transitions(db: &Connection, session: i64) -> Vec<(i64, i64, i64, i64)> {
    db.prepare("SELECT timestamp, node_uid, duration, state FROM Transitions WHERE session_id = ?1 ORDER BY timestamp")
        .unwrap()
        .query_map([session], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
        .unwrap()
        .map(Result::unwrap)
        .collect()
}

/// `garmentflow sim run` of the default scene (HSV on the blue collar) for `seconds`, its tree
/// logged to `db3`.
fn sim_run_logging_to(db3: &Path, seconds: &str) -> std::process::Output {
    let flow = repo().join("dataflow.sim.yml");
    let hsv = repo().join("config/regions/collar.yaml");
    Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["sim", "run", "--dataflow", flow.to_str().unwrap(), "--profile", hsv.to_str().unwrap()])
        .args(["--without", "viz", "--seconds", seconds, "--tree-log"])
        .arg(db3)
        .current_dir(repo())
        .output()
        .unwrap()
}

#[test]
fn a_run_leaves_a_tree_log_that_sqlite_reads_and_its_btlog_says_the_same() {
    let dir = std::env::temp_dir().join(format!("gf-tree-log-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let db3 = dir.join("logs/tree.db3");
    let out = sim_run_logging_to(&db3, "90");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let db = Connection::open(&db3).unwrap();
    let (session, xml): (i64, String) =
        db.query_row("SELECT session_id, xml_tree FROM Definitions", [], |r| Ok((r.get(0)?, r.get(1)?))).unwrap();
    assert!(xml.starts_with("<root BTCPP_format=\"4\">") && xml.contains("<TreeNodesModel>"), "{xml}");
    let nodes: HashMap<i64, String> = db
        .prepare("SELECT node_uid, fullpath FROM Nodes WHERE session_id = ?1")
        .unwrap()
        .query_map([session], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .map(Result::unwrap)
        .collect();
    // Every node is in the XML under its UID, and in the Nodes table.
    for (uid, path) in &nodes {
        assert!(xml.contains(&format!("_uid=\"{uid}\"")), "uid {uid} ({path}) not in the tree's XML");
    }
    assert_eq!(xml.matches("_uid=\"").count(), nodes.len());
    // BT.CPP's paths: a subtree's nodes under its instance, a node named by its type numbered.
    assert!(nodes.values().any(|p| p.ends_with("/Perceive") && p.contains("::")), "{nodes:?}");
    assert_eq!(nodes[&1], "Sequence::1", "{nodes:?}");

    let rows = transitions(&db, session);
    assert!(rows.len() > 100, "{} transitions", rows.len());
    assert!(rows.windows(2).all(|w| w[1].0 > w[0].0), "timestamps rise");
    assert!(rows.iter().all(|r| nodes.contains_key(&r.1) && (0..=3).contains(&r.3)), "known nodes, BT.CPP states");
    // The root starts running first, and a run's length is logged where it ends.
    assert_eq!((rows[0].1, rows[0].3), (1, 1), "the first transition: the root to RUNNING");
    let mut running_since = HashMap::new();
    for &(ts, uid, duration, state) in &rows {
        match state {
            1 => {
                running_since.entry(uid).or_insert(ts);
            }
            2 | 3 if duration > 0 => {
                let since = running_since.remove(&uid).expect("a duration without a run");
                assert!(duration <= ts - since, "uid {uid}: {duration} µs in {} µs", ts - since);
            }
            _ => {
                running_since.remove(&uid);
            }
        }
    }
    // The task's leaves ran in the task's order.
    let leaf = |uid: i64| nodes[&uid].rsplit('/').next().unwrap_or_default();
    let started: Vec<&str> = rows.iter().filter(|r| r.3 == 1).map(|r| leaf(r.1)).collect();
    let order = ["Perceive", "PreGrasp", "Insert", "Grasp", "Lift", "ToWaypoint", "OverHook", "Release"];
    let mut at = 0;
    for name in &started {
        if at < order.len() && *name == order[at] {
            at += 1;
        }
    }
    assert_eq!(at, order.len(), "the leaves that ran, in order: {started:?}");
    // The default scene's run (deterministic in lockstep) succeeds; then the run's end halts the
    // tree, which resets every node to IDLE.
    assert!(stdout.contains("tree succeeded"), "{stdout}");
    let root: Vec<i64> = rows.iter().filter(|r| r.1 == 1).map(|r| r.3).collect();
    assert_eq!(root[root.len() - 2..], [2, 0], "the root ends SUCCESS, then IDLE: {root:?}");

    // The .btlog: the header, the same XML, the first timestamp, then the same transitions.
    let bytes = std::fs::read(db3.with_extension("btlog")).unwrap();
    assert_eq!(&bytes[..19], b"BTCPP4-FileLogger2\x01");
    let len = i32::from_le_bytes(bytes[19..23].try_into().unwrap()) as usize;
    assert_eq!(std::str::from_utf8(&bytes[23..23 + len]).unwrap(), xml);
    let first = i64::from_le_bytes(bytes[23 + len..31 + len].try_into().unwrap());
    let records = &bytes[31 + len..];
    assert_eq!(records.len() % 9, 0);
    let logged: Vec<(i64, i64)> =
        records.chunks(9).map(|r| (u16::from_le_bytes([r[6], r[7]]) as i64, r[8] as i64)).collect();
    let from_db: Vec<(i64, i64)> = rows.iter().map(|r| (r.1, r.3)).collect();
    assert_eq!(logged, from_db, "the .btlog holds the .db3's transitions");
    let offset = |r: &[u8]| {
        let mut b = [0u8; 8];
        b[..6].copy_from_slice(&r[..6]);
        u64::from_le_bytes(b) as i64
    };
    let last = records.chunks(9).last().unwrap();
    assert!((first + offset(last) - rows.last().unwrap().0).abs() < 1_000, "the clocks of the two logs agree");

    // A second run appends a second session to the same file.
    let again = sim_run_logging_to(&db3, "2");
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let sessions: i64 = db.query_row("SELECT COUNT(*) FROM Definitions", [], |r| r.get(0)).unwrap();
    assert_eq!(sessions, 2);
    assert!(!transitions(&db, session + 1).is_empty());
    assert_eq!(transitions(&db, session), rows, "the first session is kept as it was");
    let _ = std::fs::remove_dir_all(&dir);
}
