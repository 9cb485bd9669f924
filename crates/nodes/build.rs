//! Puts the MuJoCo library's folder (the simulated cell's engine) on the run-time search path of
//! this crate's test and bench binaries, which run the sim node in process.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
