//! An output is written whole or not at all: `garmentflow grasp --overlay` killed with SIGKILL at
//! moments spread over its run (reading, perceiving, encoding, writing the PNG) always leaves
//! the overlay of a finished run — the one before or the one being written — never part of one.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// `garmentflow grasp` on the sample scene with `strategy`, its overlay at `out` (replaced).
fn grasp(strategy: &str, out: &Path) -> Command {
    let data = repo().join("tests/data/sample");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_garmentflow"));
    cmd.args(["grasp", "--strategy", strategy, "--depth"])
        .arg(data.join("depth.png"))
        .arg("--mask")
        .arg(data.join("mask.png"))
        .arg("--camera")
        .arg(data.join("camera.yaml"))
        .arg("--overlay")
        .arg(out)
        .arg("--force")
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    cmd
}

#[test]
fn an_output_killed_mid_write_is_the_previous_one_or_the_whole_new_one() {
    let dir = std::env::temp_dir().join(format!("gf-atomic-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("overlay.png");
    // The two overlays a finished run can leave (two strategies, two different pictures), and
    // how long a run takes at its quickest.
    let mut whole = Vec::new();
    let mut run_time = Duration::MAX;
    for strategy in ["ours", "centroid", "ours", "centroid"] {
        let start = Instant::now();
        assert!(grasp(strategy, &out).status().unwrap().success());
        run_time = run_time.min(start.elapsed());
        whole.push(std::fs::read(&out).unwrap());
    }
    assert_ne!(whole[0], whole[1], "the strategies draw different overlays");

    // Kills until 24 came mid-run (a run that finished first is no test), at moments spread over
    // the run, its last moments (the PNG's encoding and write) most densely.
    let (wanted, mut killed, mut tries) = (24, 0, 0);
    while killed < wanted && tries < 4 * wanted {
        let mut child = grasp(["ours", "centroid"][tries % 2], &out).spawn().unwrap();
        let at = run_time.mul_f64(((killed % 12) as f64 / 12.0).sqrt());
        std::thread::sleep(at);
        if child.try_wait().unwrap().is_none() {
            killed += 1;
        }
        let _ = child.kill();
        let _ = child.wait();
        let now = std::fs::read(&out).unwrap();
        assert!(now == whole[0] || now == whole[1], "kill at {at:?} left {} bytes of neither overlay", now.len());
        garmentflow_types::png_io::read_png(&out).unwrap();
        tries += 1;
    }
    assert_eq!(killed, wanted, "only {killed} of {tries} kills came mid-run");
    // What a kill leaves besides: at most the killed write's temporary, which no reader opens.
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(name == "overlay.png" || name.starts_with(".overlay.png.partial-"), "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
