//! Shared helpers of the integration tests: paths, the Python of the setup step, and the
//! OpenSim reference values.

#![allow(dead_code)] // each test binary uses a different subset

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use serde::Deserialize;

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repository")
        .to_path_buf()
}

/// `../shared` next to the repository (or `GAIT_SHARED_DIR`).
pub fn shared_dir() -> PathBuf {
    std::env::var_os("GAIT_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared"))
}

/// The cache of the setup step (`GAIT_CACHE_DIR`, default `~/.cache/gait-rl`).
pub fn cache_dir() -> PathBuf {
    std::env::var_os("GAIT_CACHE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(std::env::var_os("HOME").expect("HOME is set")).join(".cache/gait-rl")
        })
}

/// The Python with `opensim` installed by `scripts/setup.sh`.
pub fn python() -> PathBuf {
    let python = std::env::var_os("GAIT_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| cache_dir().join("venv/bin/python"));
    assert!(
        python.exists(),
        "{} not found: run scripts/setup.sh (it creates the Python environment with opensim), or set GAIT_PYTHON",
        python.display()
    );
    python
}

/// Runs a Python script of the repository with the setup step's Python; panics with its output
/// on failure.
pub fn run_python(args: &[&str]) -> String {
    let output = Command::new(python())
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("python starts");
    assert!(
        output.status.success(),
        "python {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// The `gait` binary, built (once per test binary, cargo skips it when up to date) from the
/// current sources with the profile of the tests, so a test never runs a stale binary.
pub fn gait() -> PathBuf {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT
        .get_or_init(|| {
            let target = std::env::var_os("CARGO_TARGET_DIR")
                .map(PathBuf::from)
                .unwrap_or_else(|| repo_root().join("target"));
            let release = !cfg!(debug_assertions);
            let mut build = Command::new(env!("CARGO"));
            // The learner and actor too: `gait train` starts them from beside `gait`.
            build.args([
                "build",
                "--quiet",
                "-p",
                "gait-cli",
                "-p",
                "gait-learner",
                "-p",
                "gait-actor",
            ]);
            if release {
                build.arg("--release");
            }
            let status = build.current_dir(repo_root()).status().expect("cargo runs");
            assert!(status.success(), "building gait failed");
            target
                .join(if release { "release" } else { "debug" })
                .join("gait")
        })
        .clone()
}

/// Runs `gait` with `args`.
pub fn run_gait(args: &[&str]) -> Output {
    Command::new(gait()).args(args).output().expect("gait runs")
}

/// The standard error of a run, as text.
pub fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// The standard output of a run, as text.
pub fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// A fresh directory for one test's files, named after the test binary and `name`.
pub fn scratch(name: &str) -> PathBuf {
    let binary = std::env::current_exe()
        .ok()
        .and_then(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_default();
    let dir = std::env::temp_dir().join(format!("gait-{binary}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// OpenSim reference values (`scripts/opensim_reference.py`).
#[derive(Debug, Deserialize)]
pub struct Reference {
    pub opensim_version: String,
    pub models: BTreeMap<String, ModelReference>,
}

#[derive(Debug, Deserialize)]
pub struct ModelReference {
    pub path: String,
    pub path_v4: String,
    pub coordinates: Vec<String>,
    pub poses: Vec<Pose>,
    pub contact: Vec<ContactCase>,
    pub passive: Passive,
}

#[derive(Debug, Deserialize)]
pub struct Pose {
    pub q: BTreeMap<String, f64>,
    pub u: BTreeMap<String, f64>,
    pub mass_matrix: Vec<Vec<f64>>,
    pub gravity_minus_coriolis: Vec<f64>,
    pub gravity: Vec<f64>,
    pub bodies: BTreeMap<String, BodyReference>,
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
}

#[derive(Debug, Deserialize)]
pub struct BodyReference {
    pub origin: [f64; 3],
    pub origin_velocity: [f64; 3],
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
}

#[derive(Debug, Deserialize)]
pub struct ContactCase {
    pub q: BTreeMap<String, f64>,
    pub u: BTreeMap<String, f64>,
    /// Per force, per body: force x, force y, moment z about the body origin.
    pub forces: BTreeMap<String, BTreeMap<String, [f64; 3]>>,
}

#[derive(Debug, Deserialize)]
pub struct Passive {
    pub init: StateReference,
    pub times: Vec<f64>,
    pub q: BTreeMap<String, Vec<f64>>,
    /// Largest difference of each coordinate between OpenSim at accuracy 1e-5 and 1e-6.
    pub convergence: BTreeMap<String, f64>,
}

#[derive(Debug, Deserialize)]
pub struct StateReference {
    pub q: BTreeMap<String, f64>,
    pub u: BTreeMap<String, f64>,
}

/// The reference, computed on first use (minutes) and cached.
pub fn reference() -> &'static Reference {
    static REFERENCE: OnceLock<Reference> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = cache_dir().join("opensim-reference");
        let dir_arg = dir.display().to_string();
        run_python(&[
            "scripts/opensim_reference.py",
            "--out",
            &dir_arg,
            "--if-stale",
        ]);
        let text =
            std::fs::read_to_string(dir.join("reference.json")).expect("reference.json written");
        let mut reference: Reference = serde_json::from_str(&text).expect("reference.json parses");
        // Paths of files the script wrote are relative to its output folder.
        for entry in reference.models.values_mut() {
            for path in [&mut entry.path, &mut entry.path_v4] {
                if std::path::Path::new(path.as_str()).is_relative() {
                    *path = dir.join(path.as_str()).display().to_string();
                }
            }
        }
        reference
    })
}

/// The osim-rl 3.0.11 model folder (downloaded from PyPI by the reference script).
pub fn osim_rl_models() -> PathBuf {
    reference();
    cache_dir().join("opensim-reference/osim-rl/osim-rl-3.0.11/osim/models")
}

/// OpenSim muscle reference values (`scripts/opensim_muscle_reference.py`).
#[derive(Debug, Deserialize)]
pub struct MuscleReference {
    pub excitation: f64,
    pub models: BTreeMap<String, MuscleModelReference>,
}

#[derive(Debug, Deserialize)]
pub struct MuscleModelReference {
    pub path: String,
    pub geometry: Vec<GeometryPose>,
    #[serde(default)]
    pub millard: Option<ContractionReference>,
    pub millard_rigid_tendon: Option<VariantContractionReference>,
    pub millard_undamped: Option<VariantContractionReference>,
    pub forward: ForwardReference,
}

#[derive(Debug, Deserialize)]
pub struct GeometryPose {
    pub q: BTreeMap<String, f64>,
    pub u: BTreeMap<String, f64>,
    pub muscles: BTreeMap<String, MuscleGeometry>,
}

#[derive(Debug, Deserialize)]
pub struct MuscleGeometry {
    pub length: f64,
    pub lengthening_speed: f64,
    pub moment_arms: BTreeMap<String, f64>,
}

#[derive(Debug, Deserialize)]
pub struct ContractionReference {
    pub properties: BTreeMap<String, BTreeMap<String, f64>>,
    pub states: Vec<ContractionState>,
    pub equilibrium: Vec<EquilibriumState>,
}

/// Contraction samples of Human0914 with every muscle's formulation changed.
#[derive(Debug, Deserialize)]
pub struct VariantContractionReference {
    pub properties: BTreeMap<String, BTreeMap<String, f64>>,
    pub states: Vec<ContractionState>,
}

#[derive(Debug, Deserialize)]
pub struct ContractionState {
    pub muscles: BTreeMap<String, MuscleSampleReference>,
}

#[derive(Debug, Deserialize)]
pub struct MuscleSampleReference {
    pub activation: f64,
    pub fiber_length_state: f64,
    pub path_length: f64,
    pub lengthening_speed: f64,
    pub fiber_length: f64,
    pub fiber_velocity: f64,
    pub tendon_force: f64,
    pub fiber_force: f64,
    pub active_fiber_force: f64,
    pub passive_fiber_force: f64,
    pub pennation_angle: f64,
}

#[derive(Debug, Deserialize)]
pub struct EquilibriumState {
    pub activation: BTreeMap<String, f64>,
    pub fiber_length: BTreeMap<String, f64>,
    /// Per muscle: path length (m) and lengthening speed (m/s).
    pub path: BTreeMap<String, [f64; 2]>,
}

#[derive(Debug, Deserialize)]
pub struct ForwardReference {
    pub times: Vec<f64>,
    pub q: BTreeMap<String, Vec<f64>>,
    pub activation: BTreeMap<String, Vec<f64>>,
    pub fiber_length: BTreeMap<String, Vec<f64>>,
    pub init: ForwardInit,
    pub convergence: ForwardConvergence,
}

#[derive(Debug, Deserialize)]
pub struct ForwardInit {
    pub q: BTreeMap<String, f64>,
    pub u: BTreeMap<String, f64>,
    pub activation: BTreeMap<String, f64>,
    pub fiber_length: BTreeMap<String, f64>,
}

#[derive(Debug, Deserialize)]
pub struct ForwardConvergence {
    pub q: f64,
    pub activation: f64,
}

/// The muscle reference, computed on first use and cached.
pub fn muscle_reference() -> &'static MuscleReference {
    static REFERENCE: OnceLock<MuscleReference> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = cache_dir().join("opensim-reference");
        let dir_arg = dir.display().to_string();
        run_python(&[
            "scripts/opensim_muscle_reference.py",
            "--out",
            &dir_arg,
            "--if-stale",
        ]);
        let text = std::fs::read_to_string(dir.join("muscles.json")).expect("muscles.json written");
        let mut reference: MuscleReference =
            serde_json::from_str(&text).expect("muscles.json parses");
        for entry in reference.models.values_mut() {
            if std::path::Path::new(entry.path.as_str()).is_relative() {
                entry.path = dir.join(entry.path.as_str()).display().to_string();
            }
        }
        reference
    })
}

/// Starts the `gait-learner` binary on `config` with run directory `run`, a free loopback port
/// and `GAIT_TOKEN` = `token` (stderr to `log`), and waits for its `learner.addr`; returns the
/// process and its `http://` address.
pub fn start_learner(
    config: &std::path::Path,
    run: &std::path::Path,
    log: &std::path::Path,
    token: &str,
) -> (Child, String) {
    let learner = Command::new(gait().with_file_name("gait-learner"))
        .arg(config)
        .arg("--run-dir")
        .arg(run)
        .args(["--listen", "127.0.0.1:0", "--quiet"])
        .env("GAIT_TOKEN", token)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .expect("gait-learner starts");
    let address_file = run.join("learner.addr");
    let start = Instant::now();
    while !std::fs::read_to_string(&address_file).is_ok_and(|t| !t.trim().is_empty()) {
        assert!(start.elapsed() < Duration::from_secs(60), "no learner.addr");
        std::thread::sleep(Duration::from_millis(200));
    }
    let address = std::fs::read_to_string(&address_file).unwrap();
    (learner, format!("http://{}", address.trim()))
}
