//! The `gait` command as a user meets it: model inspection, forward simulation (torque- and
//! muscle-driven, with the metabolic summary), the round trip of its output through OpenSim,
//! benchmarks, and clear errors on bad input (issues 2 and 3).

mod common;

use std::path::Path;

use common::{run_gait as gait, scratch, stderr, stdout};

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// A one-link OpenSim 4 model whose joint is given by `joint`.
fn one_link_model(joint: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <Model name="one_link">
    <gravity>0 -9.80665 0</gravity>
    <BodySet name="bodyset"><objects>
      <Body name="link"><mass>1</mass><mass_center>0 -0.5 0</mass_center><inertia>0.1 0.1 0.1 0 0 0</inertia></Body>
    </objects></BodySet>
    <JointSet name="jointset"><objects>
{joint}
    </objects></JointSet>
  </Model>
</OpenSimDocument>
"#
    )
}

#[test]
fn inspect_prints_the_default_model() {
    let output = gait(&["model", "inspect", "default"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let text = stdout(&output);
    for needle in [
        "75.1646 kg",
        "9 free coordinates",
        "knee_angle_r",
        "[-120.00°, 10.00°]",
        "KneeLimit_r",
        "r_heel",
        "foot_r",
    ] {
        assert!(
            text.contains(needle),
            "inspect output lacks '{needle}':\n{text}"
        );
    }
}

#[test]
fn inspect_reads_opensim_files() {
    let path = common::shared_dir().join("data/models/Human0914.osim");
    let output = gait(&["model", "inspect", path.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    let text = stdout(&output);
    assert!(
        text.contains("75.1646 kg")
            && text.contains("Millard2012Equilibrium")
            && text.contains("vasti_r"),
        "{text}"
    );
}

#[test]
fn missing_model_file_is_named() {
    let output = gait(&["model", "inspect", "/nonexistent/model.osim"]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("/nonexistent/model.osim") && message.contains("cannot read"),
        "{message}"
    );
}

#[test]
fn malformed_xml_reports_file_and_line() {
    let dir = scratch("malformed");
    let path = write(
        &dir,
        "broken.osim",
        "<?xml version=\"1.0\"?>\n<OpenSimDocument Version=\"40000\">\n<Model name=\"x\">\n<BodySet>\n</Model>\n",
    );
    let output = gait(&["model", "inspect", &path]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains(&format!("{path}:")) && message.contains("malformed XML"),
        "{message}"
    );
}

#[test]
fn unsupported_joint_is_refused_by_name() {
    let dir = scratch("ball");
    let joint = r#"      <BallJoint name="shoulder">
        <socket_parent_frame>/ground</socket_parent_frame><socket_child_frame>/bodyset/link</socket_child_frame>
        <coordinates>
          <Coordinate name="q1"/><Coordinate name="q2"/><Coordinate name="q3"/>
        </coordinates>
      </BallJoint>"#;
    let path = write(&dir, "ball.osim", &one_link_model(joint));
    let output = gait(&["model", "inspect", &path]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("unsupported BallJoint 'shoulder'")
            && message.contains("more than one axis"),
        "{message}"
    );
    assert!(
        message.contains(&format!("{path}:9:")),
        "line of the <BallJoint> element: {message}"
    );
}

#[test]
fn non_planar_joint_is_refused_with_the_reason() {
    let dir = scratch("tilted");
    let joint = r#"      <CustomJoint name="hinge">
        <socket_parent_frame>/ground</socket_parent_frame><socket_child_frame>/bodyset/link</socket_child_frame>
        <coordinates><Coordinate name="roll"/></coordinates>
        <SpatialTransform>
          <TransformAxis name="rotation1"><coordinates>roll</coordinates><axis>1 0 0</axis><LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction></TransformAxis>
        </SpatialTransform>
      </CustomJoint>"#;
    let path = write(&dir, "tilted.osim", &one_link_model(joint));
    let output = gait(&["model", "inspect", &path]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("CustomJoint 'hinge' is not planar")
            && message.contains("only rotations about z"),
        "{message}"
    );
}

#[test]
fn a_real_3d_model_is_refused_as_non_planar() {
    let models = common::osim_rl_models();
    let output = gait(&[
        "model",
        "inspect",
        models
            .join("gait14dof22musc_20170320.osim")
            .to_str()
            .unwrap(),
    ]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("is not planar") && message.contains("ground_pelvis"),
        "{message}"
    );
}

#[test]
fn planar_one_link_model_simulates_like_a_pendulum() {
    // A 1 kg rod pivoting at its top: I_pivot = 0.1 + 0.25 = 0.35 kg·m², so the small-angle
    // period is 2π·√(I/(m·g·l)) = 2π·√(0.35/(9.80665·0.5)) = 1.6785 s.
    let dir = scratch("pendulum");
    let joint = r#"      <PinJoint name="pivot">
        <socket_parent_frame>/ground</socket_parent_frame><socket_child_frame>/bodyset/link</socket_child_frame>
        <coordinates><Coordinate name="swing"><default_value>0.01</default_value><range>-3 3</range></Coordinate></coordinates>
      </PinJoint>"#;
    let path = write(&dir, "pendulum.osim", &one_link_model(joint));
    let out = dir.join("swing.csv");
    let output = gait(&[
        "sim",
        "--model",
        &path,
        "--duration",
        "1.6785",
        "--control-dt",
        "0.0005",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let table = sim_core::Table::read(&out).unwrap();
    let swing = table.column("swing").unwrap();
    let last = table.rows.last().unwrap()[swing];
    assert!(
        (last - 0.01).abs() < 2e-5,
        "after one period the angle is {last}, expected 0.01"
    );
}

#[test]
fn sim_output_is_read_by_opensim() {
    let dir = scratch("roundtrip");
    let out = dir.join("walk.sto");
    let init = common::shared_dir().join("data/models/InitStateGait10.sto");
    let output = gait(&[
        "sim",
        "--model",
        "default",
        "--torque",
        "--init",
        init.to_str().unwrap(),
        "--controls",
        "0.05",
        "--duration",
        "0.3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let message = stderr(&output);
    assert!(
        message.contains("columns ignored") && message.contains("lumbar_extension"),
        "the ignored columns are listed once: {message}"
    );
    let ours = sim_core::Table::read(&out).unwrap();
    let report = common::run_python(&[
        "-c",
        "import sys, opensim as osim\nt = osim.TimeSeriesTable(sys.argv[1])\nlabels = list(t.getColumnLabels())\nprint(t.getNumRows(), len(labels), t.getIndependentColumn()[-1], t.getDependentColumn('knee_angle_r')[10], 'hip_flexion_r_speed' in labels)",
        out.to_str().unwrap(),
    ]);
    let fields: Vec<&str> = report.split_whitespace().collect();
    assert_eq!(
        fields[0].parse::<usize>().unwrap(),
        31,
        "rows at 100 Hz: {report}"
    );
    assert_eq!(
        fields[1].parse::<usize>().unwrap(),
        ours.labels.len() - 1,
        "{report}"
    );
    assert!(
        (fields[2].parse::<f64>().unwrap() - 0.3).abs() < 1e-9,
        "{report}"
    );
    let knee = ours.rows[10][ours.column("knee_angle_r").unwrap()];
    assert!(
        (fields[3].parse::<f64>().unwrap() - knee).abs() < 1e-9,
        "{report} vs {knee}"
    );
    assert_eq!(fields[4], "True");
}

#[test]
fn non_numeric_state_values_are_reported_with_line_and_column() {
    let dir = scratch("badstate");
    let path = write(
        &dir,
        "init.sto",
        "state\nversion=1\nendheader\ntime\thip_flexion_r\tknee_angle_r\n0\t0.1\tfast\n",
    );
    let output = gait(&[
        "sim",
        "--init",
        &path,
        "--duration",
        "0.1",
        "--out",
        dir.join("x.sto").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains(&format!(
            "{path}:5: column 'knee_angle_r' holds 'fast', expected a number"
        )),
        "{message}"
    );
}

#[test]
fn nan_controls_are_refused() {
    let dir = scratch("nan");
    let out = dir.join("x.sto");
    let output = gait(&[
        "sim",
        "--torque",
        "--controls",
        "NaN",
        "--duration",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("must be a finite number"),
        "{}",
        stderr(&output)
    );
    let controls = write(&dir, "controls.csv", "time,knee_angle_r\n0,0.1\n0.05,nan\n");
    let output = gait(&[
        "sim",
        "--torque",
        "--controls",
        &controls,
        "--duration",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains(&format!("{controls}:3: column 'knee_angle_r' is NaN")),
        "{message}"
    );
}

#[test]
fn bench_reports_the_realtime_factor() {
    let output = gait(&["bench", "sim", "--torque", "--duration", "0.5"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let text = stdout(&output);
    let last = text.lines().last().unwrap_or("");
    let factor: f64 = last
        .strip_prefix("realtime_factor=")
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    assert!(factor > 0.0);
}

/// Wang et al. 2012 activation heat of a muscle of mass `m` (kg) at constant excitation `u`
/// with slow-twitch fraction 0.5, W (model-spec §10).
fn activation_heat_w(m: f64, u: f64) -> f64 {
    let half_pi_u = std::f64::consts::FRAC_PI_2 * u;
    m * (40.0 * 0.5 * half_pi_u.sin() + 133.0 * 0.5 * (1.0 - half_pi_u.cos()))
}

#[test]
fn muscle_driven_sim_writes_muscle_states_and_prints_metabolics() {
    let dir = scratch("muscles");
    let out = dir.join("sim.sto");
    let outputs = dir.join("outputs.csv");
    let init = common::shared_dir().join("data/models/InitStateGait10.sto");
    let output = gait(&[
        "sim",
        "--init",
        init.to_str().unwrap(),
        "--controls",
        "0.05",
        "--duration",
        "0.3",
        "--out",
        out.to_str().unwrap(),
        "--outputs",
        outputs.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let table = sim_core::Table::read(&out).unwrap();
    let model = sim_core::Model::load("default").unwrap();
    assert_eq!(model.muscles().len(), 14);
    for muscle in model.muscles() {
        for quantity in ["activation", "fiber_length"] {
            assert!(
                table
                    .column(&format!("{}_{quantity}", muscle.name))
                    .is_some(),
                "{}_{quantity} missing from {:?}",
                muscle.name,
                table.labels
            );
        }
    }
    // The file's activations are read: iliopsoas_l starts at InitStateGait10's 0.399...
    let a0 = table.rows[0][table.column("iliopsoas_l_activation").unwrap()];
    assert!((a0 - 0.399).abs() < 1e-3, "initial activation {a0}");
    // ... and decays towards the excitation with the deactivation time constant (40 ms).
    let a_end = table.rows.last().unwrap()[table.column("iliopsoas_l_activation").unwrap()];
    assert!((a_end - 0.05).abs() < 0.01, "final activation {a_end}");

    let per_step = sim_core::Table::read(&outputs).unwrap();
    for label in [
        "soleus_r_tendon_force_n",
        "soleus_r_active_fiber_force_n",
        "soleus_r_fiber_velocity_m_per_s",
        "soleus_r_moment_arm_ankle_angle_r_m",
        "soleus_r_metabolic_work_w",
        "ankle_angle_r_muscle_moment_n_m",
        "metabolic_rate_w",
    ] {
        assert!(per_step.column(label).is_some(), "{label} missing");
    }
    // Soleus plantarflexes: a negative moment arm about ankle_angle_r (dorsiflexion positive).
    let arm = per_step.rows[0][per_step
        .column("soleus_r_moment_arm_ankle_angle_r_m")
        .unwrap()];
    assert!(arm < -0.02, "soleus moment arm {arm}");

    // The summary: one row per muscle with its four parts; at a constant excitation the
    // activation heat is exactly Wang's formula for the muscle's mass (model-spec §10).
    let text = stdout(&output);
    let hamstrings: Vec<f64> = text
        .lines()
        .find(|l| l.starts_with("hamstrings_r "))
        .unwrap_or_else(|| panic!("no hamstrings_r row in:\n{text}"))
        .split_whitespace()
        .skip(1)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(hamstrings.len(), 5, "{text}");
    let mass = sim_core::muscle::metabolics::muscle_mass_kg(2700.0, 0.109);
    let expected = activation_heat_w(mass, 0.05);
    assert!(
        (hamstrings[0] - expected).abs() < 2e-3,
        "activation heat {} W vs {expected} W",
        hamstrings[0]
    );
    assert!(hamstrings.iter().all(|&w| w >= 0.0));
    let sum: f64 = hamstrings[..4].iter().sum();
    assert!((sum - hamstrings[4]).abs() < 3e-3, "{hamstrings:?}");
    assert!(
        text.contains("whole body") && text.contains("W/kg"),
        "{text}"
    );
}

#[test]
fn excitations_are_read_by_muscle_name() {
    let dir = scratch("excitations");
    let out = dir.join("sim.sto");
    let controls = write(
        &dir,
        "excitations.sto",
        "excitations\nversion=1\nendheader\ntime\tsoleus_r\tgastroc_r.excitation\t/forceset/tib_ant_r\tbogus\n0\t1\t0.5\t0\t3\n1\t1\t0.5\t0\t3\n",
    );
    let output = gait(&[
        "sim",
        "--controls",
        &controls,
        "--duration",
        "0.2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let message = stderr(&output);
    assert!(
        message.contains("columns ignored") && message.contains("bogus"),
        "{message}"
    );
    assert!(
        message.contains("held at their defaults") && message.contains("vasti_r"),
        "{message}"
    );
    let table = sim_core::Table::read(&out).unwrap();
    let last = table.rows.last().unwrap();
    let activation = |m: &str| last[table.column(&format!("{m}_activation")).unwrap()];
    // 0.2 s is twenty activation time constants: the activations have reached their excitations.
    assert!(activation("soleus_r") > 0.99, "{}", activation("soleus_r"));
    assert!((activation("gastroc_r") - 0.5).abs() < 0.01);
    assert!(activation("tib_ant_r") < 0.02);
}

#[test]
fn excitations_outside_zero_one_are_refused() {
    let dir = scratch("excitation-range");
    let output = gait(&[
        "sim",
        "--controls",
        "1.5",
        "--duration",
        "0.1",
        "--out",
        dir.join("x.sto").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("excitation must lie in [0, 1]"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn bench_repeats_episodes_from_a_state_file() {
    let init = common::shared_dir().join("data/models/InitStateGait10.sto");
    let output = gait(&[
        "bench",
        "sim",
        "--init",
        init.to_str().unwrap(),
        "--controls",
        "0.05",
        "--duration",
        "0.1",
        "--episodes",
        "3",
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let text = stdout(&output);
    assert!(
        text.contains("muscles=14") && text.contains("episodes=3"),
        "{text}"
    );
    assert!(text.contains("simulated=0.300 s"), "{text}");
}

/// Every numeric flag out of its range is refused before anything runs: a usage error (exit 2)
/// that names the flag and the range, never a panic or a silent default (`--budget 0.5` used
/// to mean "no budget", `--watch inf` panicked).
#[test]
fn numeric_flags_out_of_range_are_refused_naming_the_flag() {
    let learner = ["status", "--learner", "http://127.0.0.1:9"];
    let sim = ["sim", "--torque", "--out", "x.sto"];
    let export = ["reference", "export", "walk", "--out", "x.mot"];
    let motion = ["--motion", "x.mot", "--out", "y.sto"];
    let id = [&["analyze", "inverse-dynamics"][..], &motion].concat();
    let so = [&["analyze", "static-optimization"][..], &motion].concat();
    let view = ["view", "x.mot", "--out", "y.svg"];
    let eval = ["eval", "--checkpoint", "runs/x"];
    let ingest = ["bench", "ingest", "--learner", "http://127.0.0.1:9"];
    let cases: Vec<(Vec<&str>, &str)> = vec![
        ([&learner[..], &["--watch", "inf"]].concat(), "--watch"),
        ([&learner[..], &["--watch", "0"]].concat(), "--watch"),
        ([&learner[..], &["--watch", "1e30"]].concat(), "--watch"),
        (vec!["train", "--budget", "0.5"], "--budget"),
        (vec!["train", "--budget", "0s"], "--budget"),
        (vec!["train", "--actors", "0"], "--actors"),
        (vec!["train", "--envs", "5000"], "--envs"),
        ([&eval[..], &["--episodes", "0"]].concat(), "--episodes"),
        ([&eval[..], &["--duration", "nan"]].concat(), "--duration"),
        ([&eval[..], &["--phase", "1"]].concat(), "--phase"),
        ([&sim[..], &["--duration", "1e30"]].concat(), "--duration"),
        (
            [&sim[..], &["--duration", "1", "--dt", "0"]].concat(),
            "--dt",
        ),
        (
            [&sim[..], &["--duration", "1", "--control-dt", "inf"]].concat(),
            "--control-dt",
        ),
        (vec!["bench", "sim", "--episodes", "0"], "--episodes"),
        (vec!["bench", "sim", "--duration=-1"], "--duration"),
        (vec!["bench", "env", "--envs", "0"], "--envs"),
        (vec!["bench", "env", "--steps", "0"], "--steps"),
        ([&ingest[..], &["--streams", "0"]].concat(), "--streams"),
        ([&ingest[..], &["--seconds", "inf"]].concat(), "--seconds"),
        ([&ingest[..], &["--warmup", "nan"]].concat(), "--warmup"),
        (
            [&ingest[..], &["--record-chunks", "0"]].concat(),
            "--record-chunks",
        ),
        ([&export[..], &["--cycles", "0"]].concat(), "--cycles"),
        ([&export[..], &["--rate-hz", "1e9"]].concat(), "--rate-hz"),
        (
            vec!["reference", "inspect", "x.mot", "--treadmill-speed", "inf"],
            "--treadmill-speed",
        ),
        ([&id[..], &["--filter-hz=-1"]].concat(), "--filter-hz"),
        ([&id[..], &["--start", "nan"]].concat(), "--start"),
        ([&so[..], &["--exponent", "1"]].concat(), "--exponent"),
        (
            [&so[..], &["--reserve-optimal-force", "0"]].concat(),
            "--reserve-optimal-force",
        ),
        ([&view[..], &["--frames", "0"]].concat(), "--frames"),
        ([&view[..], &["--frames", "201"]].concat(), "--frames"),
        ([&view[..], &["--end", "inf"]].concat(), "--end"),
    ];
    for (args, flag) in cases {
        let output = gait(&args);
        let message = stderr(&output);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {message}");
        // Ours say "expected …", clap's integer ranges "… is not in 1..=256".
        assert!(
            message.contains(&format!("'{flag} "))
                && (message.contains("expected") || message.contains("is not in")),
            "{args:?}: the error names {flag} and its range:\n{message}"
        );
        assert!(!message.contains("panicked"), "{args:?}: {message}");
    }
}
