//! Links the learner binaries to libtorch so that they run without `LD_LIBRARY_PATH` and see a
//! GPU where there is one:
//! * an rpath to `$LIBTORCH/lib` (the PyPI torch package that `scripts/setup.sh` installs; see
//!   scripts/env.sh);
//! * `libtorch.so` linked with `--no-as-needed`: the learner calls no symbol of
//!   `libtorch_cuda.so` directly, so the linker's default `--as-needed` drops it and libtorch
//!   then reports no CUDA device even on a GPU machine (tch-rs issues #291 and #980). Loaded,
//!   it registers the CUDA backend; on a machine without a GPU it finds none and the learner
//!   runs on the CPU.

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    if let Ok(libtorch) = std::env::var("LIBTORCH") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{libtorch}/lib");
        if std::path::Path::new(&libtorch)
            .join("lib/libtorch_cuda.so")
            .exists()
        {
            println!(
                "cargo:rustc-link-arg=-Wl,--no-as-needed,-L{libtorch}/lib,-ltorch,--as-needed"
            );
        }
    }
}
