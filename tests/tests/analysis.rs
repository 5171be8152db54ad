//! Inverse dynamics and static optimisation of a real walking recording (issue 3, check 3), and
//! the `gait analyze` commands.
//!
//! The recording is OpenSim's `subject01_walk_IK.mot` (treadmill, about 1.1 m/s, 60 Hz; see
//! `shared/data/gaits/README.md` §1), analysed with the built-in default model (Human0914,
//! 75.16 kg). Moments are in OpenSim's signs: hip > 0 flexor, knee > 0 extensor (knee_angle > 0
//! is extension), ankle < 0 plantarflexor (ankle_angle > 0 is dorsiflexion).

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::{run_gait as gait, scratch, stderr};

use sim_core::Model;
use sim_core::analysis::{
    ContactEstimate, ForefootLoad, InverseDynamicsOptions, InverseDynamicsResult,
    KinematicTrajectory, StaticOptimizationOptions, StaticOptimizationResult, TrajectoryOptions,
    feet, ground_offset, inverse_dynamics, root_residuals, static_optimization,
};
use sim_core::storage::Table;
use sim_core::task::reference::builtin::{
    HIGH_JUMP_LOWEST_S, HIGH_JUMP_TAKE_OFF_S, REPEATED_JUMPS_PERIOD_S, builtin_motion,
};
use sim_core::task::reference::{ReferenceMotion, ReferenceOptions};

/// Belt speed of the recording, m/s (the README's estimate from the markers).
const TREADMILL_SPEED_M_PER_S: f64 = 1.1;
/// OpenSim's usual inverse-dynamics cutoff for walking kinematics, Hz.
const FILTER_HZ: f64 = 6.0;

fn recording() -> PathBuf {
    common::shared_dir().join("data/gaits/subject01_walk_IK.mot")
}

struct Walk {
    model: Model,
    trajectory: KinematicTrajectory,
    moments: InverseDynamicsResult,
    activations: StaticOptimizationResult,
}

/// The analysis of the recording, computed once for all tests of this file.
fn walk() -> &'static Walk {
    static WALK: OnceLock<Walk> = OnceLock::new();
    WALK.get_or_init(|| {
        let model = Model::load("default").unwrap();
        let table = Table::read(&recording()).unwrap();
        let mut trajectory = KinematicTrajectory::from_table(
            &model,
            &table,
            TrajectoryOptions {
                filter_hz: Some(FILTER_HZ),
                treadmill_speed_m_per_s: Some(TREADMILL_SPEED_M_PER_S),
            },
        )
        .unwrap();
        assert!(
            trajectory.defaulted.is_empty(),
            "{:?}",
            trajectory.defaulted
        );
        let offset = ground_offset(&model, &trajectory).unwrap();
        trajectory.shift(model.state_index("pelvis_ty").unwrap(), offset);
        let moments =
            inverse_dynamics(&model, &trajectory, &InverseDynamicsOptions::default()).unwrap();
        let activations = static_optimization(
            &model,
            &trajectory,
            &moments,
            &StaticOptimizationOptions::default(),
        )
        .unwrap();
        Walk {
            model,
            trajectory,
            moments,
            activations,
        }
    })
}

/// (min, max) over the frames of generalized force `c`, N·m.
fn extremes(moments: &InverseDynamicsResult, c: usize) -> (f64, f64) {
    moments
        .generalized_forces
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), f| {
            (l.min(f[c]), h.max(f[c]))
        })
}

/// The published normal walking of Schwartz, Rozumalski & Trost (2008), "The effect of walking
/// speed on the gait of typically developing children", J. Biomech. 41(8):1639–1650 (83
/// children and adolescents, 4–17 years, moments in N·m/kg and forces in body weights, so
/// comparable across body sizes): one speed group's mean and SD curves at 0, 2, …, 100 % of
/// the cycle, fetched by `scripts/normative_gait.py`. The free-speed (self-selected) group is
/// the reference, as subject01 walks at a comfortable 1.1 m/s.
#[derive(serde::Deserialize)]
struct NormativeGroup {
    percent: Vec<f64>,
    hip_extensor_moment_n_m_per_kg: Vec<f64>,
    hip_extensor_moment_n_m_per_kg_sd: Vec<f64>,
    knee_extensor_moment_n_m_per_kg: Vec<f64>,
    knee_extensor_moment_n_m_per_kg_sd: Vec<f64>,
    ankle_plantarflexor_moment_n_m_per_kg: Vec<f64>,
    ankle_plantarflexor_moment_n_m_per_kg_sd: Vec<f64>,
    vertical_force_bw: Vec<f64>,
    anterior_force_bw: Vec<f64>,
    foot_off_percent: f64,
}

fn free_speed_walking() -> NormativeGroup {
    let text = common::run_python(&["scripts/normative_gait.py"]);
    let mut groups: std::collections::BTreeMap<String, NormativeGroup> =
        serde_json::from_str(&text).expect("normative_gait.py prints its groups as JSON");
    groups.remove("free").expect("a free-speed group")
}

/// A peak of the stance moments: which moment, the sign that makes it positive in the model's
/// convention and in the published one, and the part of the cycle it lies in, %.
struct Peak {
    name: &'static str,
    coordinate: &'static str,
    published: fn(&NormativeGroup) -> (&[f64], &[f64]),
    sign: f64,
    published_sign: f64,
    window_percent: (f64, f64),
}

/// The peaks compared. Model signs: hip_flexion moment > 0 flexor, knee_angle moment > 0
/// extensor, ankle_angle moment < 0 plantarflexor.
const PEAKS: [Peak; 4] = [
    Peak {
        name: "hip extensor, early stance",
        coordinate: "hip_flexion",
        published: |g| {
            (
                &g.hip_extensor_moment_n_m_per_kg,
                &g.hip_extensor_moment_n_m_per_kg_sd,
            )
        },
        sign: -1.0,
        published_sign: 1.0,
        window_percent: (0.0, 30.0),
    },
    Peak {
        name: "hip flexor, late stance",
        coordinate: "hip_flexion",
        published: |g| {
            (
                &g.hip_extensor_moment_n_m_per_kg,
                &g.hip_extensor_moment_n_m_per_kg_sd,
            )
        },
        sign: 1.0,
        published_sign: -1.0,
        window_percent: (30.0, 70.0),
    },
    Peak {
        name: "knee extensor, loading",
        coordinate: "knee_angle",
        published: |g| {
            (
                &g.knee_extensor_moment_n_m_per_kg,
                &g.knee_extensor_moment_n_m_per_kg_sd,
            )
        },
        sign: 1.0,
        published_sign: 1.0,
        window_percent: (0.0, 30.0),
    },
    Peak {
        name: "ankle plantarflexor",
        coordinate: "ankle_angle",
        published: |g| {
            (
                &g.ankle_plantarflexor_moment_n_m_per_kg,
                &g.ankle_plantarflexor_moment_n_m_per_kg_sd,
            )
        },
        sign: -1.0,
        published_sign: 1.0,
        window_percent: (30.0, 70.0),
    },
];

/// One complete stride of each side, between that foot's heel strikes on the force plates
/// (`shared/data/gaits/README.md` §1), s: inside the recording, away from its ends where
/// filtering and differentiation are least accurate.
const STRIDES: [(&str, f64, f64); 2] = [("r", 0.623, 1.857), ("l", 1.250, 2.463)];
/// Toe-off of each of those strides on the force plates, s.
const TOE_OFF_S: [f64; 2] = [1.405, 2.012];

/// The largest value of `sign · values` (values at `times`) over the part `window` (%) of the
/// stride from `start` to `end`, and where it is (% of the stride).
fn peak_in(
    times: &[f64],
    values: impl Iterator<Item = f64>,
    sign: f64,
    (start, end): (f64, f64),
    window: (f64, f64),
) -> (f64, f64) {
    times
        .iter()
        .zip(values)
        .map(|(&t, v)| (100.0 * (t - start) / (end - start), sign * v))
        .filter(|(p, _)| (window.0..=window.1).contains(p))
        .fold((f64::NEG_INFINITY, 0.0), |best, (p, v)| {
            if v > best.0 { (v, p) } else { best }
        })
}

/// Check 3, inverse dynamics: the peak hip, knee and ankle moments of each complete stride of
/// the recording are inside the published normal range, mean ± 2 SD of the free-speed group at
/// its peak; the estimated ground forces follow the published curves and leave the ground when
/// the force plates say the foot did.
#[test]
#[allow(
    clippy::too_many_lines,
    reason = "one table of published ranges checked joint by joint, side by side"
)]
fn inverse_dynamics_of_walking_is_in_the_published_range() {
    let walk = walk();
    let (model, moments) = (&walk.model, &walk.moments);
    let normal = free_speed_walking();
    let mass = model.total_mass_kg();
    let weight = -mass * model.gravity().y;
    let index = |name: &str| model.state_index(name).unwrap();
    let times = &moments.times_s;
    // Pelvis translation residuals are zero by construction of the whole-body contact estimate.
    for name in ["pelvis_tx", "pelvis_ty"] {
        let (low, high) = extremes(moments, index(name));
        println!("residual {name}: [{low:.2e}, {high:.2e}] N");
        assert!(low.abs().max(high.abs()) < 1e-6, "{name} residual");
    }
    let (tilt_low, tilt_high) = extremes(moments, index("pelvis_tilt"));
    println!("residual pelvis_tilt: [{tilt_low:.1}, {tilt_high:.1}] N·m (not balanced)");
    for peak in &PEAKS {
        let (mean, sd) = (peak.published)(&normal);
        let (published, at) = peak_in(
            &normal.percent,
            mean.iter().copied(),
            peak.published_sign,
            (0.0, 100.0),
            peak.window_percent,
        );
        let k = normal.percent.iter().position(|&p| p == at).unwrap();
        let range = [published - 2.0 * sd[k], published + 2.0 * sd[k]];
        for &(side, start, end) in &STRIDES {
            let c = index(&format!("{}_{side}", peak.coordinate));
            let (value, percent) = peak_in(
                times,
                moments.generalized_forces.iter().map(|f| f[c] / mass),
                peak.sign,
                (start, end),
                peak.window_percent,
            );
            println!(
                "{:<27} {side}: {value:5.2} N·m/kg at {percent:3.0} % (published {published:.2} at {at:.0} %, normal range {:.2}–{:.2})",
                peak.name, range[0], range[1]
            );
            assert!(
                (range[0]..=range[1]).contains(&value),
                "{} {side}: {value:.2} N·m/kg outside the published normal range {range:.2?}",
                peak.name
            );
        }
    }
    let (feet, foot_of) = feet(model);
    for (&(side, start, end), &toe_off) in STRIDES.iter().zip(&TOE_OFF_S) {
        let foot = feet
            .iter()
            .position(|f| *f == format!("foot_{side}"))
            .unwrap();
        let force = |k: usize, axis: usize| -> f64 {
            moments.contact_forces[k]
                .iter()
                .zip(&foot_of)
                .filter(|(_, f)| **f == foot)
                .map(|(c, _)| c.force_n[axis])
                .sum::<f64>()
                / weight
        };
        let (mut vertical, mut anterior) = (0.0, 0.0);
        for (i, &p) in normal.percent.iter().enumerate() {
            let t = start + (end - start) * p / 100.0;
            let k = times.partition_point(|&x| x < t).min(times.len() - 1);
            vertical += (force(k, 1) - normal.vertical_force_bw[i]).powi(2);
            anterior += (force(k, 0) - normal.anterior_force_bw[i]).powi(2);
        }
        let n = normal.percent.len() as f64;
        let (vertical, anterior) = ((vertical / n).sqrt(), (anterior / n).sqrt());
        // The force plates' event threshold: 30 N (README §1).
        let lift_off = (0..times.len())
            .filter(|&k| times[k] > start && times[k] < end && force(k, 1) * weight > 30.0)
            .map(|k| times[k])
            .fold(f64::NEG_INFINITY, f64::max);
        let percent = |t: f64| 100.0 * (t - start) / (end - start);
        println!(
            "ground force {side} vs the published free-speed curves: RMSE vertical {vertical:.3} BW, anterior {anterior:.3} BW; foot off at {:.1} % (force plates {:.1} %, published mean {:.0} %)",
            percent(lift_off),
            percent(toe_off),
            normal.foot_off_percent
        );
        // The curves of one adult on a treadmill against a group mean: within 0.2 body weights
        // RMS (measured 0.13–0.16 vertical, 0.04–0.05 anterior).
        assert!(
            vertical < 0.2 && anterior < 0.1,
            "{side}: {vertical}, {anterior}"
        );
        // Foot-off within two frames (60 Hz) of the force plates' 30 N threshold.
        assert!(
            (lift_off - toe_off).abs() <= 2.0 / 60.0 + 1e-9,
            "{side}: foot off at {lift_off:.3} s, force plates {toe_off:.3} s"
        );
    }
}

/// The forefoot load's point of application is what sets the plantarflexor peak: under the toe
/// sphere (as a forward simulation of the locked-toe model applies it) the ankle needs more,
/// by about the vertical force times the 4 cm between the toe sphere and the joint.
#[test]
fn forefoot_load_under_the_toe_sphere_raises_the_ankle_peak() {
    let walk = walk();
    let model = &walk.model;
    let toe_sphere = inverse_dynamics(
        model,
        &walk.trajectory,
        &InverseDynamicsOptions {
            contact: ContactEstimate::whole_body(ForefootLoad::ToeSphere),
        },
    )
    .unwrap();
    let mass = model.total_mass_kg();
    for &(side, start, end) in &STRIDES {
        let c = model.state_index(&format!("ankle_angle_{side}")).unwrap();
        let peak = |moments: &InverseDynamicsResult| {
            peak_in(
                &moments.times_s,
                moments.generalized_forces.iter().map(|f| f[c] / mass),
                -1.0,
                (start, end),
                (30.0, 70.0),
            )
            .0
        };
        let (heads, toe) = (peak(&walk.moments), peak(&toe_sphere));
        println!(
            "ankle plantarflexor peak {side}: {heads:.2} N·m/kg under the metatarsal heads, {toe:.2} under the toe sphere"
        );
        // 4 cm × about 1.1 body weights ≈ 0.43 N·m/kg.
        assert!(
            (0.3..0.6).contains(&(toe - heads)),
            "{side}: {heads} vs {toe}"
        );
    }
}

/// Check 3, static optimisation: the muscles reproduce the inverse-dynamics moments of the
/// recording with activations in [0, 1].
#[test]
fn static_optimization_reproduces_the_walking_moments() {
    let walk = walk();
    let (model, moments, so) = (&walk.model, &walk.moments, &walk.activations);
    // Interior-point solutions honour the bounds to ~1e-9 and are clamped into them.
    for (k, a) in so.activations.iter().enumerate() {
        for (m, &value) in a.iter().enumerate() {
            assert!(
                (0.0..=1.0).contains(&value),
                "{} activation {value} at t = {}",
                model.muscles()[m].name,
                so.times_s[k]
            );
        }
    }
    for (m, muscle) in model.muscles().iter().enumerate() {
        println!(
            "max activation {:<14} {:.3}",
            muscle.name,
            so.max_activation(m)
        );
    }
    for (j, &c) in so.coordinates.iter().enumerate() {
        let name = &model.free_coordinate(c).name;
        // Over that side's complete stride, as the inverse-dynamics check.
        let &(_, start, end) = STRIDES
            .iter()
            .find(|(side, _, _)| name.ends_with(&format!("_{side}")))
            .unwrap_or_else(|| panic!("{name} is on no side"));
        let frames: Vec<usize> = (0..so.times_s.len())
            .filter(|&k| (start..=end).contains(&so.times_s[k]))
            .collect();
        let count = frames.len() as f64;
        let peak = frames.iter().fold(0.0f64, |m, &k| {
            m.max(moments.generalized_forces[k][c].abs())
        });
        let rms = (frames
            .iter()
            .map(|&k| so.moment_errors[k][j].powi(2))
            .sum::<f64>()
            / count)
            .sqrt();
        let reserves: Vec<f64> = frames.iter().map(|&k| so.reserves[k][j].abs()).collect();
        let max_reserve = reserves.iter().copied().fold(0.0, f64::max);
        // Hicks et al. (2015), "Is my model good enough? Best practices for verification and
        // validation of musculoskeletal models and simulations of movement", J. Biomech. Eng.
        // 137(2):020905, ask for reserves small against the net joint moment; 5 % of the peak is
        // the bound used here per frame.
        let large = reserves.iter().filter(|&&r| r > 0.05 * peak).count() as f64 / count;
        println!(
            "{name:<14} peak |τ| {peak:6.1} N·m, RMS error {rms:6.3} N·m ({:4.1} % of peak), max |reserve| {max_reserve:6.2} N·m, frames with reserve > 5 % of peak: {:4.1} %",
            100.0 * rms / peak,
            100.0 * large
        );
        // RMS reproduction error under 2 % of the peak moment: the moments are reproduced
        // through the stride; measured 0.1 % at the right hip, under 0.01 % elsewhere.
        assert!(rms < 0.02 * peak, "{name}: RMS error {rms} N·m");
        // Reserves above 5 % of the peak on at most 5 % of the frames (measured: none). The
        // model's iliopsoas at full activation gives about 78 N·m (F = F_max·a, no passive hip
        // structures), just above the late-stance hip flexor peak of these strides (72 N·m
        // right, 66 N·m left); frames outside them, at the recording's ends, need more.
        assert!(large <= 0.05, "{name}: {:.0} % of frames", 100.0 * large);
        // No reserve reaches a tenth of the peak moment (measured: 1.2 % at the right hip).
        assert!(
            max_reserve < 0.1 * peak,
            "{name}: reserve {max_reserve} N·m"
        );
    }
}

fn path_str(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The root residuals say how far a motion is from one a body can make: none on the pelvis
/// translations of the recorded walk (a foot is always down and the whole-body estimate gives
/// the ground force Newton's law asks for), and little on SCONE's predictive high jump, a
/// simulation of this very model with its own contact (its push-off and flight, away from the
/// record's ends where the derivatives are one-sided); and the built-in jumps, authored so
/// that the ground can produce them. The pelvis-tilt residual of the walk is this model's
/// rigid trunk (no lumbar joint, no arms).
#[test]
fn recorded_and_simulated_motions_leave_small_root_residuals() {
    let walk = walk();
    let weight = walk.model.total_mass_kg() * walk.model.gravity().norm();
    let residuals = root_residuals(&walk.model, &walk.moments);
    let rms = |residuals: &[sim_core::analysis::RootResidual], name: &str| {
        residuals
            .iter()
            .find(|r| r.coordinate == name)
            .unwrap_or_else(|| panic!("no {name} residual: {residuals:?}"))
            .rms
    };
    println!("subject01 walk: {residuals:?}");
    assert_eq!(residuals.len(), 3, "{residuals:?}");
    assert!(rms(&residuals, "pelvis_tx") < 1e-6 * weight);
    assert!(rms(&residuals, "pelvis_ty") < 1e-6 * weight);
    assert!((20.0..150.0).contains(&rms(&residuals, "pelvis_tilt")));

    let model = &walk.model;
    let path = common::shared_dir().join("data/gaits/f0914m.FC2.HighJump.D2.sto");
    let jump = residuals_on_the_ground(model, &Table::read(&path).unwrap(), 0.05, 1.08);
    println!("SCONE high jump 0.05–1.08 s: {jump:?}");
    assert!(rms(&jump, "pelvis_ty") < 0.1 * weight, "{jump:?}");
    assert!(rms(&jump, "pelvis_tx") < 0.1 * weight, "{jump:?}");

    // The built-in high jump's push-off is one the ground can give: the feet push and never
    // pull (the reference authored before this check needed 434 N rms, 59 % of body weight,
    // from 0.7 s to its take-off).
    let push_off = residuals_on_the_ground(
        model,
        &builtin_table(model, "high_jump", 1),
        HIGH_JUMP_LOWEST_S,
        HIGH_JUMP_TAKE_OFF_S - 0.01,
    );
    println!("built-in high jump, push-off: {push_off:?}");
    assert!(rms(&push_off, "pelvis_ty") < 0.01 * weight, "{push_off:?}");
    assert!(rms(&push_off, "pelvis_tx") < 0.01 * weight, "{push_off:?}");

    // The built-in repeated jumps, contact and flight, over their second cycle of three (the
    // reference authored before this check needed 265 N rms on pelvis_tx, 36 % of body weight,
    // and 142 N on pelvis_ty, 19 %).
    let cycle = residuals_on_the_ground(
        model,
        &builtin_table(model, "repeated_jumps", 3),
        REPEATED_JUMPS_PERIOD_S,
        2.0 * REPEATED_JUMPS_PERIOD_S,
    );
    println!("built-in repeated jumps, one cycle: {cycle:?}");
    assert!(rms(&cycle, "pelvis_tx") < 0.02 * weight, "{cycle:?}");
    assert!(rms(&cycle, "pelvis_ty") < 0.05 * weight, "{cycle:?}");
}

/// The built-in motion `name` as the task samples it, over `repeats` clips.
fn builtin_table(model: &Model, name: &str, repeats: usize) -> Table {
    ReferenceMotion::from_builtin(
        model,
        builtin_motion(name).unwrap(),
        &ReferenceOptions::default(),
    )
    .unwrap()
    .to_table(model, repeats)
}

/// Root residuals of a motion from `start_s` to `end_s` (s), its feet placed on the model's
/// ground as `gait analyze inverse-dynamics` places them.
fn residuals_on_the_ground(
    model: &Model,
    motion: &Table,
    start_s: f64,
    end_s: f64,
) -> Vec<sim_core::analysis::RootResidual> {
    let mut trajectory =
        KinematicTrajectory::from_table(model, motion, TrajectoryOptions::default()).unwrap();
    let offset = ground_offset(model, &trajectory).unwrap();
    trajectory.shift(model.state_index("pelvis_ty").unwrap(), offset);
    let mut moments =
        inverse_dynamics(model, &trajectory, &InverseDynamicsOptions::default()).unwrap();
    moments.keep_window(start_s, end_s);
    root_residuals(model, &moments)
}

/// `gait analyze inverse-dynamics` writes the library's moments as OpenSim-style columns.
#[test]
fn cli_inverse_dynamics_writes_moments() {
    let dir = scratch("id");
    let out = dir.join("id.sto");
    let motion = recording();
    let run_inverse_dynamics = |out: &Path, window: &[&str]| {
        let mut args = vec![
            "analyze",
            "inverse-dynamics",
            "--motion",
            path_str(&motion),
            "--out",
            path_str(out),
            "--treadmill-speed",
            "1.1",
        ];
        args.extend(window);
        gait(&args)
    };
    let output = run_inverse_dynamics(&out, &[]);
    let text = stderr(&output);
    println!("{text}");
    assert!(output.status.success(), "{text}");
    assert!(
        text.contains("151 frames") && text.contains("/kg)"),
        "{text}"
    );
    let table = Table::read(&out).unwrap();
    assert_eq!(table.rows.len(), 151);
    for label in [
        "pelvis_tilt_moment",
        "pelvis_tx_force",
        "hip_flexion_r_moment",
        "knee_angle_l_moment",
        "ankle_angle_r_moment",
        "contact_force_y",
        "foot_r_force_y",
        "foot_l_cop_x",
    ] {
        assert!(table.column(label).is_some(), "no column {label}");
    }
    // Same numbers as the library (the .sto keeps 11 significant digits).
    let walk = walk();
    let column = table.column("ankle_angle_r_moment").unwrap();
    let ankle = walk.model.state_index("ankle_angle_r").unwrap();
    for (row, f) in table.rows.iter().zip(&walk.moments.generalized_forces) {
        assert!((row[column] - f[ankle]).abs() < 1e-6 * (1.0 + f[ankle].abs()));
    }
    // A window (the right stride) reports the same frames of the whole motion's analysis.
    let (_, start, end) = STRIDES[0];
    let windowed = dir.join("stride.sto");
    let (start_s, end_s) = (start.to_string(), end.to_string());
    let output = run_inverse_dynamics(&windowed, &["--start", &start_s, "--end", &end_s]);
    assert!(output.status.success(), "{}", stderr(&output));
    let table = Table::read(&windowed).unwrap();
    let inside: Vec<usize> = (0..walk.moments.times_s.len())
        .filter(|&k| (start..=end).contains(&walk.moments.times_s[k]))
        .collect();
    assert_eq!(table.rows.len(), inside.len());
    for (row, &k) in table.rows.iter().zip(&inside) {
        let f = walk.moments.generalized_forces[k][ankle];
        assert!((row[column] - f).abs() < 1e-6 * (1.0 + f.abs()));
    }
}

/// With a torque-driven model, `gait analyze inverse-dynamics` says where its PD actuators cannot
/// give the moments: the built-in high jump's last push-off needs more plantarflexion at the
/// left ankle (range ±60°, K_P 50 N·m/rad) than the study's PD law can give.
#[test]
fn cli_inverse_dynamics_says_where_the_pd_actuators_fall_short() {
    let dir = scratch("pd_reach");
    let motion = dir.join("high_jump.mot");
    let export = gait(&[
        "reference",
        "export",
        "high_jump",
        "--out",
        path_str(&motion),
    ]);
    assert!(export.status.success(), "{}", stderr(&export));
    let out = dir.join("id.sto");
    let analyse = |model: &str| {
        let output = gait(&[
            "analyze",
            "inverse-dynamics",
            "--model",
            model,
            "--motion",
            path_str(&motion),
            "--out",
            path_str(&out),
            "--start",
            "0",
            "--end",
            "1.0",
        ]);
        let text = stderr(&output);
        assert!(output.status.success(), "{text}");
        text
    };
    let torque = analyse("torque");
    println!("{torque}");
    assert!(torque.contains("PD actuators' reach"), "{torque}");
    let line = |name: &str| {
        torque
            .lines()
            .find(|l| l.trim_start().starts_with(name) && !l.contains("/kg"))
            .unwrap_or_else(|| panic!("no reach line for {name}: {torque}"))
            .to_string()
    };
    assert!(line("ankle_angle_l").contains("out of reach"), "{torque}");
    let residuals = torque
        .split("root residuals")
        .nth(1)
        .unwrap_or_else(|| panic!("no root residuals: {torque}"));
    for name in ["pelvis_tilt_moment", "pelvis_tx_force", "pelvis_ty_force"] {
        assert!(residuals.contains(name), "{name}: {torque}");
    }
    assert!(
        !torque.contains("pelvis_tilt  "),
        "the root residual is not a joint: {torque}"
    );
    let muscles = analyse("default");
    assert!(!muscles.contains("PD actuators' reach"), "{muscles}");
}

/// `gait analyze static-optimization` writes activations per muscle (and forces, reserves).
#[test]
fn cli_static_optimization_writes_activations_and_forces() {
    let dir = scratch("so");
    let (out, forces) = (dir.join("so.sto"), dir.join("so_force.sto"));
    let motion = recording();
    let output = gait(&[
        "analyze",
        "static-optimization",
        "--motion",
        path_str(&motion),
        "--out",
        path_str(&out),
        "--forces",
        path_str(&forces),
        "--treadmill-speed",
        "1.1",
    ]);
    let text = stderr(&output);
    println!("{text}");
    assert!(output.status.success(), "{text}");
    assert!(text.contains("max activation") && text.contains("max |reserve|"));
    let activations = Table::read(&out).unwrap();
    let model = &walk().model;
    assert_eq!(activations.labels.len(), 1 + model.muscles().len());
    for muscle in model.muscles() {
        let c = activations.column(&muscle.name).unwrap();
        assert!(activations.rows.iter().all(|r| (0.0..=1.0).contains(&r[c])));
    }
    let forces = Table::read(&forces).unwrap();
    assert!(forces.column("vasti_r").is_some());
    assert!(forces.column("hip_flexion_r_reserve").is_some());
    // What the activations cost: the printed gross rate is the file's per-muscle rates
    // averaged, per kg, plus the basal 1.51 W/kg, and near what people spend walking at this
    // speed: Waters & Mulroy 1999 (Gait Posture 9:207–231), 12.1 mL O₂/(kg·min) at 80 m/min,
    // × 20.1 J/mL = 4.1 W/kg gross; the model's Wang 2012 rate without co-contraction is
    // allowed 3–7 W/kg.
    let gross: f64 = text
        .split_once("gross ")
        .and_then(|(_, rest)| rest.split_once(" W/kg"))
        .and_then(|(value, _)| value.parse().ok())
        .unwrap_or_else(|| panic!("no gross metabolic rate printed:\n{text}"));
    assert!((3.0..=7.0).contains(&gross), "{gross} W/kg");
    let muscles_w: f64 = forces
        .rows
        .iter()
        .map(|row| {
            model
                .muscles()
                .iter()
                .map(|m| {
                    row[forces
                        .column(&format!("{}_metabolic_rate", m.name))
                        .unwrap()]
                })
                .sum::<f64>()
        })
        .sum::<f64>()
        / forces.rows.len() as f64;
    let from_file = 1.51 + muscles_w / model.total_mass_kg();
    assert!(
        (from_file - gross).abs() < 0.006,
        "{from_file} vs {gross} W/kg"
    );
}

/// Bad input is refused with the file named and what was expected.
#[test]
fn cli_analysis_errors_name_the_file_and_the_problem() {
    let dir = scratch("errors");
    let out = dir.join("out.sto");
    let run = |motion: &Path| {
        gait(&[
            "analyze",
            "inverse-dynamics",
            "--motion",
            path_str(motion),
            "--out",
            path_str(&out),
        ])
    };
    let output = gait(&[
        "analyze",
        "inverse-dynamics",
        "--motion",
        path_str(&recording()),
        "--out",
        path_str(&out),
        "--start",
        "3",
        "--end",
        "4",
    ]);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("subject01_walk_IK.mot: --start/--end")
            && stderr(&output).contains("keeps 0 frames of the motion's 0–2.5 s"),
        "{}",
        stderr(&output)
    );
    let missing = dir.join("missing.mot");
    let output = run(&missing);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("missing.mot: no such file"),
        "{}",
        stderr(&output)
    );
    let short = dir.join("short.csv");
    std::fs::write(&short, "time,hip_flexion_r\n0,0\n0.01,0.1\n").unwrap();
    let output = run(&short);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("short.csv: 2 frames; at least 3 are needed"),
        "{}",
        stderr(&output)
    );
    let partial = dir.join("partial.csv");
    std::fs::write(
        &partial,
        "time,hip_flexion_r,knee_angle_r\n0,0,0\n0.01,0.1,0\n0.02,0.2,0\n",
    )
    .unwrap();
    let output = run(&partial);
    let text = stderr(&output);
    println!("{text}");
    assert!(!output.status.success());
    for needle in [
        "partial.csv",
        "pelvis_tilt",
        "ankle_angle_l",
        "have no column",
    ] {
        assert!(text.contains(needle), "no '{needle}' in: {text}");
    }
}
