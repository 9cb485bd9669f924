//! Puts the MuJoCo library's folder on the run-time search path of this crate's test binaries,
//! so they run without LD_LIBRARY_PATH. (mujoco-rs links the library; it does not set an rpath.)

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
