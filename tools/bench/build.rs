//! Links this package's binaries with an rpath to libmujoco (the folder mujoco-rs links
//! against, `MUJOCO_DYNAMIC_LINK_DIR`, which `.env.sh` sets for every build): they start
//! without `LD_LIBRARY_PATH`, from a fresh shell or a `dora up` daemon started from one.

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR").filter(|d| !d.is_empty()) {
        println!(
            "cargo:rustc-link-arg-bins=-Wl,-rpath,{}",
            std::path::Path::new(&dir).display()
        );
    }
}
