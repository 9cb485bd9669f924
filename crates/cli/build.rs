//! Puts the MuJoCo library's folder (the simulated cell's engine) on the binary's run-time search
//! path, so `dora run dataflow.sim.yml` starts the nodes without LD_LIBRARY_PATH.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
