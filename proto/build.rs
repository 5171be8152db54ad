//! Generates the gait.v1 messages and services, and the file descriptor set the learner's
//! reflection service serves. protoc comes from `protoc-bin-vendored`, so no system protoc is
//! needed.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    let mut config = prost_build::Config::new();
    config.protoc_executable(protoc_bin_vendored::protoc_bin_path()?);
    tonic_prost_build::configure()
        .file_descriptor_set_path(out.join("gait_v1_descriptor.bin"))
        .compile_with_config(config, &["gait.proto"], &["."])?;
    println!("cargo:rerun-if-changed=gait.proto");
    Ok(())
}
