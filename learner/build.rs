//! Lets the learner binaries find libtorch at run time without `LD_LIBRARY_PATH`: an rpath to
//! `$LIBTORCH/lib` (the PyPI torch package that `scripts/setup.sh` installs; see scripts/env.sh).

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    if let Ok(libtorch) = std::env::var("LIBTORCH") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{libtorch}/lib");
    }
}
