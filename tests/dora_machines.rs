//! The simulated cell across two dora daemons, as on a GPU machine and the cell computer: one
//! `dora coordinator` and two `dora daemon --machine-id` (`gpu`, `cell`) on loopback, the
//! dataflow split by `garmentflow config deploy` (the segmenter on `gpu`, the rest on `cell`)
//! and started with `dora start`. The task must come to the same kind of verdict as in one
//! process, and the depth frames must cross to the other daemon: a timing recorder on each daemon
//! measures the hop of `sim/depth` to it, printed for the README (`--no-capture`).

#[path = "support/dora.rs"]
mod support;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use dora_node_api::Parameter;
use garmentflow_nodes::control::{ControlClient, Request};
use garmentflow_nodes::latency::hop_latencies;
use garmentflow_nodes::recording::{read_recording, Recorded};
use serde_yaml::Value;
use support::{sim_nodes, write_with_recorder};

/// A coordinator and its daemons, stopped when dropped (a failing test leaves no process).
struct Cluster {
    port: u16,
    dir: PathBuf,
    /// The coordinator, then one daemon per machine id.
    processes: Vec<Child>,
    machines: Vec<String>,
}

impl Cluster {
    /// A coordinator on a free loopback port and one daemon per machine id, each daemon dialling
    /// the others' zenoh listeners (no multicast: CI machines may have none), all running in
    /// `dir` with every node in cell `cell`.
    fn start(dir: &Path, machines: &[&str], cell: &str) -> Self {
        let port = free_port();
        let spawn = |args: &[String], log: &str| {
            let log = std::fs::File::create(dir.join(log)).unwrap();
            Command::new("dora")
                .args(args)
                .env("GARMENTFLOW_CELL", cell)
                .current_dir(dir)
                .stdout(log.try_clone().unwrap())
                .stderr(log)
                .stdin(Stdio::null())
                .spawn()
                .expect("the dora CLI (pip install dora-rs-cli==1.1.0; .ci/run installs it)")
        };
        let coordinator = ["coordinator", "--port", &port.to_string(), "--store", "memory", "--quiet"];
        let mut cluster = Self {
            port,
            dir: dir.to_path_buf(),
            processes: vec![spawn(&coordinator.map(String::from), "coordinator.log")],
            machines: machines.iter().map(|m| m.to_string()).collect(),
        };
        let zenoh: Vec<u16> = machines.iter().map(|_| free_port()).collect();
        for (i, machine) in machines.iter().enumerate() {
            let mut args: Vec<String> =
                ["daemon", "--machine-id", machine, "--coordinator-port", &port.to_string()].map(String::from).to_vec();
            args.extend(["--local-listen-port".into(), free_port().to_string(), "--zenoh-no-multicast".into()]);
            args.extend(["--zenoh-listen".into(), format!("127.0.0.1:{}", zenoh[i])]);
            for (_, z) in zenoh.iter().enumerate().filter(|(j, _)| *j != i) {
                args.extend(["--zenoh-connect".into(), format!("tcp/127.0.0.1:{z}")]);
            }
            cluster.processes.push(spawn(&args, &format!("daemon-{machine}.log")));
        }
        cluster.wait_for(machines);
        cluster
    }

    /// The process id of `machine`'s daemon.
    fn pid_of(&self, machine: &str) -> u32 {
        let k = self.machines.iter().position(|m| m == machine).expect("a daemon of the cluster");
        self.processes[1 + k].id()
    }

    /// `dora <args>` against this cluster's coordinator, in its folder.
    fn dora(&self, args: &[&str]) -> std::process::Output {
        Command::new("dora")
            .args(args)
            .args(["--coordinator-port", &self.port.to_string()])
            .current_dir(&self.dir)
            .output()
            .unwrap()
    }

    /// Waits until every daemon has registered with the coordinator.
    fn wait_for(&self, machines: &[&str]) {
        let start = Instant::now();
        loop {
            let out = self.dora(&["cluster", "status"]);
            let listed = String::from_utf8_lossy(&out.stdout).into_owned();
            if out.status.success() && machines.iter().all(|m| listed.contains(&format!("{m}-"))) {
                return;
            }
            assert!(start.elapsed() < Duration::from_secs(30), "daemons {machines:?} not up in 30 s:\n{listed}");
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Cluster {
    /// Waits (up to 30 s) until dataflow `name` no longer runs: `dora stop` returns before every
    /// node has finished (the recorders close their files as they end).
    fn wait_until_ended(&self, name: &str) {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(30) {
            let listed = String::from_utf8_lossy(&self.dora(&["list"]).stdout).into_owned();
            if !listed.lines().any(|l| l.contains(name) && l.contains("Running")) {
                return;
            }
            std::thread::sleep(Duration::from_millis(250));
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for p in self.processes.iter_mut().rev() {
            let _ = p.kill();
            let _ = p.wait();
        }
    }
}

/// The processes above `pid`, parent first (Linux: `/proc/<pid>/stat`, the field after the
/// state), up to the first that is gone or init.
fn ancestors_of(pid: u32) -> Vec<u32> {
    let parent = |pid: u32| -> Option<u32> {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // The command name, in parentheses, may hold spaces: count fields after its last `)`.
        stat.rsplit_once(')')?.1.split_whitespace().nth(1)?.parse().ok()
    };
    std::iter::successors(parent(pid), |&p| parent(p)).take_while(|&p| p > 1).collect()
}

/// A loopback port nothing listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A recorder of `sim/depth`'s timing on `machine` (placed by the test's `--machine` flags).
fn depth_timing(id: &str, dir: &Path) -> Value {
    let bin = env!("CARGO_BIN_EXE_garmentflow");
    let output = dir.join(format!("{id}.mcap"));
    serde_yaml::from_str(&format!(
        "id: {id}\npath: {bin}\nargs: node record --timing-only --output {}\ninputs:\n  sim.depth: sim/depth\n",
        output.display()
    ))
    .unwrap()
}

#[test]
fn the_simulated_cell_runs_across_two_daemons_with_the_segmenter_on_the_gpu_machine() {
    let dir = std::env::temp_dir().join(format!("gf-dora-machines-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cell = format!("test-dora-machines-{}", std::process::id());
    let mut nodes = sim_nodes();
    nodes.push(depth_timing("depth-on-gpu", &dir));
    nodes.push(depth_timing("depth-on-cell", &dir));
    let flow = write_with_recorder(nodes, &dir, &["executive/status", "sim/outcome"], "dataflow.sim.yml");

    // Split it as a user would, and hear what the split costs the control plane.
    let split = dir.join("dataflow.two-machines.yml");
    let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["config", "deploy"])
        .arg(&flow)
        .args(["--machine", "segmenter=gpu", "--machine", "depth-on-gpu=gpu", "--others", "cell", "--working-dir"])
        .arg(&dir)
        .arg("-o")
        .arg(&split)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "config deploy: {said}");
    assert!(said.contains("`segmenter` runs on `gpu`, away from the executive on `cell`"), "{said}");
    let placed: Value = serde_yaml::from_str(&std::fs::read_to_string(&split).unwrap()).unwrap();
    let machine_of = |id: &str| {
        let node = placed["nodes"].as_sequence().unwrap().iter().find(|n| n["id"] == id).unwrap();
        node["deploy"]["machine"].as_str().unwrap().to_string()
    };
    assert_eq!(
        (machine_of("segmenter"), machine_of("sim"), machine_of("executive")),
        ("gpu".into(), "cell".into(), "cell".into())
    );

    let cluster = Cluster::start(&dir, &["gpu", "cell"], &cell);
    let name = format!("machines-{}", std::process::id());
    let started = cluster.dora(&["start", split.to_str().unwrap(), "--name", &name, "--detach"]);
    let logs = |cluster: &Cluster| {
        let read = |f: &str| std::fs::read_to_string(cluster.dir.join(f)).unwrap_or_default();
        format!("daemon gpu:\n{}\ndaemon cell:\n{}", read("daemon-gpu.log"), read("daemon-cell.log"))
    };
    assert!(started.status.success(), "dora start: {}\n{}", String::from_utf8_lossy(&started.stderr), logs(&cluster));

    let verdict = wait_for_verdict(&cell, Duration::from_secs(120));
    // The segmenter runs under the `gpu` daemon: the process dora names for it is that daemon's
    // child.
    let nodes = cluster.dora(&["node", "info", "segmenter", "--dataflow", &name, "--format", "json"]);
    let info: serde_json::Value = serde_json::from_slice(&nodes.stdout).expect("dora node info --format json");
    let pid = info["metrics"]["pid"].as_u64().unwrap_or_else(|| panic!("no pid in {info}")) as u32;
    let ancestors = ancestors_of(pid);
    let stopped = cluster.dora(&["stop", "--name", &name]);
    assert!(stopped.status.success(), "dora stop: {}", String::from_utf8_lossy(&stopped.stderr));
    let verdict = verdict.unwrap_or_else(|e| panic!("{e}\n{}", logs(&cluster)));
    let (gpu, cell_daemon) = (cluster.pid_of("gpu"), cluster.pid_of("cell"));
    assert!(
        ancestors.contains(&gpu) && !ancestors.contains(&cell_daemon),
        "the segmenter (pid {pid}, ancestors {ancestors:?}) is not under the gpu daemon ({gpu})"
    );
    let gpu_log = std::fs::read_to_string(dir.join("daemon-gpu.log")).unwrap_or_default();
    cluster.wait_until_ended(&name);

    // The verdict rests on the physics, as in one process: the collar segmented on `gpu` was
    // held and lifted, and the shirt is on the peg when the tree says it succeeded.
    let messages = read_recording(&dir.join("run.mcap")).unwrap();
    let outcomes: Vec<_> = messages.iter().filter(|m| m.topic == "sim/outcome").collect();
    let flag = |m: &&Recorded, k: &str| matches!(m.metadata.get(k), Some(Parameter::Bool(true)));
    assert!(
        outcomes.iter().any(|o| flag(o, "grasped")),
        "the collar was never grasped ({verdict})\n{}",
        logs(&cluster)
    );
    let hung = outcomes.last().is_some_and(|o| flag(o, "hung"));
    assert!(verdict != "succeeded" || hung, "the tree succeeded, the shirt is not on the peg");
    eprintln!("across two daemons the tree said {verdict}; the shirt on the peg: {hung}");

    // The depth frames crossed to the `gpu` daemon as they reached the `cell` one (give or take
    // the first and last, which start and stop apart), and each hop is measured.
    let hops = |file: &str| {
        let recorded = read_recording(&dir.join(file)).unwrap();
        let latency = hop_latencies(&recorded).into_iter().find(|t| t.topic == "sim/depth").expect("sim/depth hops");
        (recorded.len(), latency)
    };
    let (on_gpu, gpu_hop) = hops("depth-on-gpu.mcap");
    let (on_cell, cell_hop) = hops("depth-on-cell.mcap");
    assert!(on_gpu > 100 && on_gpu + 2 >= on_cell, "frames on gpu {on_gpu}, on cell {on_cell}");
    for (machine, hop) in [("gpu", &gpu_hop), ("cell", &cell_hop)] {
        eprintln!(
            "sim/depth to a recorder on `{machine}`: {} frames, median {:.2} ms, p90 {:.2} ms, max {:.2} ms",
            hop.frames, hop.median_ms, hop.p90_ms, hop.max_ms
        );
    }
    eprintln!("{} daemon-forwarded notes on gpu", gpu_log.matches("over the daemon path").count());
    drop(cluster);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The executive's final phase, asked over the control plane until the task ends.
fn wait_for_verdict(cell: &str, within: Duration) -> Result<String, String> {
    let start = Instant::now();
    let mut client = None;
    let mut last = String::new();
    while start.elapsed() < within {
        if client.is_none() {
            client = ControlClient::connect(cell).ok();
        }
        if let Some(c) = &client {
            if let Ok(reply) = c.request(Request::Status, Duration::from_secs(5)) {
                last = reply.status.line();
                if matches!(reply.status.phase.as_str(), "succeeded" | "failed") {
                    return Ok(reply.status.phase);
                }
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    Err(format!("no verdict in {within:?}; last status: {last}"))
}
