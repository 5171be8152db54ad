//! `gait report`: the study's analyses of a trained policy as one self-contained HTML page
//! (`index.html`, inline SVG and one inline script, no server, nothing fetched), its figures
//! also as SVG files in `figures/`, and the analysed episode's full record (`episode.mot`, `.sto`, `.csv`;
//! [`gait_actor::evaluate::recording`]).
//!
//! The episode is the policy's deterministic one from phase 0 (the best checkpoint of a run,
//! as `gait eval`), as long as the scenario's criterion asks. Sections:
//! - the criterion's checks and the gait measures of the episode;
//! - the episode animated: the policy's stick figure (red) over the reference's (green,
//!   dashed), muscles blue→red by activation, the kick's ball, playable in the page
//!   ([`gait_actor::evaluate::animation`]), its first [`ANIMATION_S`] seconds;
//! - training curves from each run's `metrics.csv`: mean return and each reward term against
//!   env steps, and the return against wall time; with `--compare`, every run's curve and
//!   their mean with the min–max spread;
//! - tracking: each joint over the gait cycle (from one strike of a foot to its next, mean ± SD
//!   over cycles), right and left, against the reference over the same cycles; without whole
//!   cycles (jumps, the kick) against time;
//! - limit cycles: angle against angular velocity of hips, knees and ankles, right over left;
//! - muscle activations over the cycle, right against left (muscle models);
//! - metabolic energy per muscle and in its four parts, beside what static optimisation of the
//!   same motion needs (muscle models; [`energy`]);
//! - joint torques of the PD actuators (torque models) or the muscles' moments (muscle models)
//!   over the cycle, with the roughness of each ([`cycles::roughness`]: the study's "torques
//!   are spiky, muscle moments smooth" as a number);
//! - ground reaction forces per foot over its cycle, in body weights, and each foot's stance
//!   as a share of its cycle.
//!
//! Walking episodes (whole cycles, a flight phase in at most a tenth of the steps) draw the
//! published normative band under the joint angles, moments and ground reaction forces
//! ([`normative`]: Schwartz et al. 2008, free speed, mean ± 1 SD) when
//! `scripts/setup.sh` has fetched it.

pub(crate) mod chart;
mod cycles;
mod energy;
mod normative;
pub(crate) mod page;
pub(crate) mod training;

use std::path::Path;

use anyhow::{Context, bail};
use gait_actor::criteria;
use gait_actor::evaluate::animation::Animation;
use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};
use gait_proto::v1::{EpisodeEvaluation, Trajectory};
use sim_core::Model;
use sim_core::task::TaskEnv;

use crate::args::ReportArgs;
use chart::{Band, Chart, Line};
use normative::{Normative, NormativeCurve};
use page::{Page, Section};

/// Right side, left side and reference colours.
const RIGHT: &str = "#d62728";
const LEFT: &str = "#1f77b4";
const REFERENCE: &str = "#2ca02c";
/// The published normative band.
const NORMATIVE: &str = "#8c8c8c";

/// Vertical ground reaction force above which a foot is in stance, body weights.
const STANCE_FORCE_BW: f64 = 0.02;

/// The animated part of the episode, s: its first 10 s (250 frames, about 0.4 MB of the page).
pub const ANIMATION_S: f64 = 10.0;

/// Writes the report of `args.run` into `args.out`.
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let (loaded, scenario) = crate::eval::locate(&args.run, false)?;
    let checkpoint = loaded.checkpoint.clone();
    let mut policy = loaded.policy;
    let version = policy.version();
    let duration_s = args
        .duration
        .unwrap_or_else(|| criteria::evaluation_duration_s(&scenario));
    let response = evaluate_policy(
        &scenario,
        &mut policy,
        &EvaluateOptions {
            episodes: 1,
            duration_s,
            seed: 0,
            trajectory: true,
            initial_phase: 0.0,
        },
    )?;
    std::fs::create_dir_all(args.out.join("figures"))
        .with_context(|| format!("creating {}", args.out.display()))?;
    crate::eval::write_trajectory(&response, &args.out.join("episode"))?;
    let Some(trajectory) = response.trajectory.as_ref() else {
        bail!("the evaluation returned no record");
    };
    let episode = response.episodes.first().context("no episode ran")?;
    let record = Record::new(trajectory);
    let env = TaskEnv::new(&scenario)?;
    let model = model_of(&env);
    let verdict = criteria::judge(&scenario, &response);
    let mut page = Page::new(&format!("gait report: {}", scenario.name));
    page.intro(&format!(
        "Run {}, checkpoint {} (policy version {version}), scenario '{}' ({}); one \
         deterministic episode of {:.1} s from phase 0, {}.",
        args.run.display(),
        checkpoint.display(),
        scenario.name,
        scenario.description,
        episode.duration_s,
        if episode.fell { "fell" } else { "no fall" },
    ));
    page.push(page::verdict_section(&verdict, episode));
    if let Some(animation) = Animation::of_episode(&env, trajectory, ANIMATION_S) {
        page.push(page::animation_section(&animation));
    }
    let runs: Vec<&Path> = std::iter::once(args.run.as_path())
        .chain(args.compare.iter().map(|p| p.as_path()))
        .collect();
    page.push(training::section(&runs)?);
    if let Some(model) = model {
        push_body_sections(&mut page, &record, &model, episode, &args.out)?;
    }
    let written = page.write(&args.out)?;
    println!(
        "gait report: wrote {} ({written} figures, {:.1} s)",
        args.out.join("index.html").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The sections of a body's episode: tracking, limit cycles, muscle activations and energy,
/// joint loads and ground reactions (the published band under a walk's).
fn push_body_sections(
    page: &mut Page,
    record: &Record<'_>,
    model: &Model,
    episode: &EpisodeEvaluation,
    out: &Path,
) -> anyhow::Result<()> {
    // A walk: whole cycles, a flight phase in at most a tenth of the steps.
    let walking = episode.steps >= 4 && 10 * episode.steps_with_flight <= episode.steps;
    let normative = if walking { Normative::load()? } else { None };
    if walking && normative.is_none() {
        println!(
            "gait report: no normative walking data at {} (scripts/setup.sh fetches it): \
             the walking figures are drawn without the published band",
            Normative::path().display()
        );
    }
    let gait = Gait::new(record, model, normative);
    page.push(gait.tracking());
    page.push(gait.limit_cycles());
    if !model.muscles().is_empty() {
        page.push(gait.activations());
        let times = record.column("time").unwrap_or_default();
        page.push(energy::section(
            &|name| record.column(name),
            &times,
            model,
            &out.join("episode.mot"),
        ));
    }
    page.push(gait.joint_loads());
    page.push(gait.ground_reactions());
    Ok(())
}

/// The model of a scenario with a body.
fn model_of(env: &TaskEnv) -> Option<std::sync::Arc<Model>> {
    match env {
        TaskEnv::Imitation(e) => Some(e.model().clone()),
        TaskEnv::Kick(e) => Some(e.model().clone()),
        TaskEnv::Pendulum(_) => None,
    }
}

/// An episode's record by column name.
struct Record<'a> {
    trajectory: &'a Trajectory,
    rows: usize,
}

impl<'a> Record<'a> {
    fn new(trajectory: &'a Trajectory) -> Self {
        let rows = trajectory.values.len() / trajectory.columns.len().max(1);
        Self { trajectory, rows }
    }

    /// The column `name`, one value per row.
    fn column(&self, name: &str) -> Option<Vec<f64>> {
        let width = self.trajectory.columns.len();
        let j = self.trajectory.columns.iter().position(|c| c == name)?;
        Some(
            (0..self.rows)
                .map(|k| self.trajectory.values[k * width + j])
                .collect(),
        )
    }

    fn has(&self, name: &str) -> bool {
        self.trajectory.columns.iter().any(|c| c == name)
    }
}

/// Joints drawn in the tracking, limit-cycle and load figures: (title, coordinate stem).
const JOINTS: [(&str, &str); 3] = [
    ("hip flexion", "hip_flexion"),
    ("knee angle", "knee_angle"),
    ("ankle angle", "ankle_angle"),
];

/// One side of the body: its suffix, colour and the strikes of its foot.
struct Side {
    name: &'static str,
    suffix: &'static str,
    colour: &'static str,
    strikes: Vec<usize>,
    foot: Option<String>,
}

/// The recorded episode, its time and each foot's cycles.
struct Gait<'a> {
    record: &'a Record<'a>,
    times: Vec<f64>,
    sides: [Side; 2],
    weight_n: f64,
    mass_kg: f64,
    muscles: Vec<String>,
    actuators: Vec<String>,
    /// The published band of a walk.
    normative: Option<Normative>,
}

impl<'a> Gait<'a> {
    fn new(record: &'a Record<'a>, model: &Model, normative: Option<Normative>) -> Self {
        let times = record.column("time").unwrap_or_default();
        let weight_n = model.total_mass_kg() * model.gravity().norm();
        let feet: Vec<String> = model.feet().into_iter().map(|f| f.name).collect();
        let side = |name, suffix: &'static str, colour| {
            let foot = feet.iter().find(|f| f.ends_with(suffix)).cloned();
            let strikes = foot
                .as_ref()
                .and_then(|f| record.column(&format!("{f}_grf_y_n")))
                .map(|grf| cycles::strikes(&times, &grf, weight_n))
                .unwrap_or_default();
            Side {
                name,
                suffix,
                colour,
                strikes,
                foot,
            }
        };
        let sides = [side("right", "_r", RIGHT), side("left", "_l", LEFT)];
        Self {
            record,
            sides,
            times,
            weight_n,
            mass_kg: model.total_mass_kg(),
            normative,
            muscles: model.muscles().iter().map(|m| m.name.clone()).collect(),
            actuators: model.actuators().iter().map(|a| a.name.clone()).collect(),
        }
    }

    /// Whether each side has a whole cycle.
    fn cyclic(&self) -> bool {
        self.sides.iter().all(|s| s.strikes.len() >= 2)
    }

    /// A chart of `column_of(side)` per side over its cycles (mean ± SD), scaled by `scale`;
    /// against time when the episode has no whole cycles. `reference_of` adds the reference
    /// over the right cycles, dashed; `normative` the published band of a walk, grey.
    fn over_cycle(
        &self,
        title: &str,
        unit: &str,
        scale: f64,
        column_of: &dyn Fn(&Side) -> String,
        reference_of: Option<&dyn Fn(&Side) -> String>,
        normative: Option<NormativeCurve>,
    ) -> Chart {
        let cyclic = self.cyclic();
        let x_label = if cyclic { "gait cycle (%)" } else { "time (s)" };
        let mut chart = Chart::new(title, x_label, unit);
        let percent: Vec<f64> = (0..cycles::POINTS).map(|i| i as f64).collect();
        if let (true, Some(band)) = (
            cyclic,
            self.normative
                .as_ref()
                .zip(normative)
                .and_then(|(n, c)| n.band(c)),
        ) {
            chart.bands.push(Band {
                x: band.percent.clone(),
                low: band.mean.iter().zip(&band.sd).map(|(m, s)| m - s).collect(),
                high: band.mean.iter().zip(&band.sd).map(|(m, s)| m + s).collect(),
                colour: NORMATIVE,
            });
            chart.lines.push(Line {
                label: normative::SOURCE.to_string(),
                points: band.percent.into_iter().zip(band.mean).collect(),
                colour: NORMATIVE,
                dashed: false,
            });
        }
        for side in &self.sides {
            let mut curves = vec![(column_of(side), side.colour, false, side.name.to_string())];
            if let (Some(reference), "_r") = (reference_of, side.suffix) {
                curves.push((reference(side), REFERENCE, true, "reference".into()));
            }
            for (name, colour, dashed, label) in curves {
                let Some(values) = self.record.column(&name) else {
                    continue;
                };
                let values: Vec<f64> = values.iter().map(|v| v * scale).collect();
                if !cyclic {
                    chart.lines.push(Line {
                        label,
                        points: self.times.iter().copied().zip(values).collect(),
                        colour,
                        dashed,
                    });
                    continue;
                }
                let Some(p) = cycles::profile(&values, &side.strikes) else {
                    continue;
                };
                if !dashed {
                    chart.bands.push(Band {
                        x: percent.clone(),
                        low: p.mean.iter().zip(&p.sd).map(|(m, s)| m - s).collect(),
                        high: p.mean.iter().zip(&p.sd).map(|(m, s)| m + s).collect(),
                        colour,
                    });
                }
                chart.lines.push(Line {
                    label: format!("{label} ({} cycles)", p.cycles),
                    points: percent.iter().copied().zip(p.mean).collect(),
                    colour,
                    dashed,
                });
            }
        }
        chart
    }

    fn tracking(&self) -> Section {
        let mut section = Section::new(
            "Tracking",
            "Joint angles over the gait cycle (each side from its foot's strike to the next; \
             mean ± SD over cycles), right red, left blue, the reference dashed green; in a \
             walk, the published normal band of hips, knees and ankles in grey (Schwartz et \
             al. 2008, free speed, mean ± 1 SD; pelvis tilt is measured from another \
             reference there and has none).",
        );
        let degrees = 180.0 / std::f64::consts::PI;
        if self.record.has("pelvis_tilt") {
            section.figure(
                "tracking_pelvis_tilt",
                self.over_cycle(
                    "pelvis tilt",
                    "angle (°)",
                    degrees,
                    &|_| "pelvis_tilt".into(),
                    Some(&|_| "pelvis_tilt_reference".into()),
                    None,
                ),
            );
        }
        for (title, stem) in JOINTS {
            section.figure(
                &format!("tracking_{stem}"),
                self.over_cycle(
                    title,
                    "angle (°)",
                    degrees,
                    &|s| format!("{stem}{}", s.suffix),
                    Some(&|s| format!("{stem}{}_reference", s.suffix)),
                    NormativeCurve::angle(stem),
                ),
            );
        }
        section
    }

    fn limit_cycles(&self) -> Section {
        let mut section = Section::new(
            "Limit cycles",
            "Angle against angular velocity over the whole episode, right red, left blue: a \
             stable gait draws one closed loop per joint.",
        );
        let degrees = 180.0 / std::f64::consts::PI;
        for (title, stem) in JOINTS {
            let mut chart = Chart::new(title, "angle (°)", "angular velocity (°/s)");
            for side in &self.sides {
                let q = self.record.column(&format!("{stem}{}", side.suffix));
                let qd = self.record.column(&format!("{stem}{}_speed", side.suffix));
                if let (Some(q), Some(qd)) = (q, qd) {
                    chart.lines.push(Line {
                        label: side.name.into(),
                        points: q
                            .iter()
                            .zip(&qd)
                            .map(|(a, w)| (a * degrees, w * degrees))
                            .collect(),
                        colour: side.colour,
                        dashed: false,
                    });
                }
            }
            section.figure(&format!("limit_cycle_{stem}"), chart);
        }
        section
    }

    fn activations(&self) -> Section {
        let mut section = Section::new(
            "Muscle activations",
            "Each muscle's activation over the gait cycle, right against left (mean ± SD).",
        );
        for muscle in self.muscles.iter().filter_map(|m| m.strip_suffix("_r")) {
            section.figure(
                &format!("activation_{muscle}"),
                self.over_cycle(
                    muscle,
                    "activation",
                    1.0,
                    &|s| format!("{muscle}{}_activation", s.suffix),
                    None,
                    None,
                ),
            );
        }
        section
    }

    fn joint_loads(&self) -> Section {
        let muscle_model = !self.muscles.is_empty();
        let (title, column): (&str, &dyn Fn(&str) -> String) = if muscle_model {
            ("Muscle moments", &|c: &str| {
                format!("{c}_muscle_moment_n_m")
            })
        } else {
            ("Joint torques", &|c: &str| format!("{c}_torque_n_m"))
        };
        let mut section = Section::new(
            title,
            "Over the gait cycle (mean ± SD), right red, left blue; in a walk, the published \
             internal joint moment in grey (Schwartz et al. 2008, free speed, mean ± 1 SD, \
             per kg times this body's mass); the table gives each one's roughness over the \
             episode: RMS of the second difference over RMS of the first (0: smooth, \
             √3 ≈ 1.73: white noise, 2: alternating spikes).",
        );
        let mut rows = Vec::new();
        for (name, stem) in JOINTS {
            section.figure(
                &format!("load_{stem}"),
                self.over_cycle(
                    name,
                    "moment (N·m)",
                    1.0,
                    &|s| column(&format!("{stem}{}", s.suffix)),
                    None,
                    NormativeCurve::moment(stem, self.mass_kg),
                ),
            );
            for side in &self.sides {
                let coordinate = format!("{stem}{}", side.suffix);
                let present = muscle_model || self.actuators.contains(&coordinate);
                if let Some(r) = present
                    .then(|| self.record.column(&column(&coordinate)))
                    .flatten()
                    .and_then(|v| cycles::roughness(&v))
                {
                    rows.push(vec![coordinate, format!("{r:.3}")]);
                }
            }
        }
        section.table(&["coordinate", "roughness"], rows);
        section
    }

    fn ground_reactions(&self) -> Section {
        let mut section = Section::new(
            "Ground reaction forces",
            "Each foot's ground reaction force over its gait cycle, in body weights (mean ± \
             SD): vertical and fore–aft; in a walk, the published band in grey (Schwartz et \
             al. 2008, free speed, mean ± 1 SD). The table: each foot's stance, the share of \
             its cycle with a vertical force above 2 % of body weight.",
        );
        for (axis, title) in [("y", "vertical"), ("x", "fore–aft")] {
            section.figure(
                &format!("grf_{axis}"),
                self.over_cycle(
                    &format!("{title} ground reaction force"),
                    "force (body weights)",
                    1.0 / self.weight_n,
                    &|s| format!("{}_grf_{axis}_n", s.foot.as_deref().unwrap_or("none")),
                    None,
                    Some(NormativeCurve::ground_reaction(axis == "y")),
                ),
            );
        }
        section.table(&["foot", "stance (% of its cycle)"], self.stance_rows());
        section
    }

    /// Each foot's stance as a share of its cycles (vertical force above [`STANCE_FORCE_BW`])
    /// and the published share of a walk.
    fn stance_rows(&self) -> Vec<Vec<String>> {
        let mut rows: Vec<Vec<String>> = self
            .sides
            .iter()
            .filter_map(|side| {
                let grf = self
                    .record
                    .column(&format!("{}_grf_y_n", side.foot.as_deref()?))?;
                let on_ground: Vec<f64> = grf
                    .iter()
                    .map(|f| f64::from(u8::from(*f > STANCE_FORCE_BW * self.weight_n)))
                    .collect();
                let profile = cycles::profile(&on_ground, &side.strikes)?;
                let share = profile.mean.iter().sum::<f64>() / profile.mean.len() as f64;
                Some(vec![side.name.to_string(), format!("{:.1}", 100.0 * share)])
            })
            .collect();
        if let Some(normative) = &self.normative
            && !rows.is_empty()
        {
            rows.push(vec![
                "Schwartz 2008, free speed (foot off)".to_string(),
                format!("{:.1}", normative.foot_off_percent),
            ]);
        }
        rows
    }
}

/// The measures of `episode` as table rows (name, value).
fn measures(episode: &EpisodeEvaluation) -> Vec<Vec<String>> {
    let mut rows = vec![
        ("duration (s)", format!("{:.2}", episode.duration_s)),
        ("fell", if episode.fell { "yes" } else { "no" }.to_string()),
        (
            "speed (m/s) / reference's",
            format!(
                "{:.2} / {:.2}",
                episode.speed_m_per_s, episode.reference_speed_m_per_s
            ),
        ),
        (
            "cadence (steps/min)",
            format!("{:.1}", episode.cadence_steps_per_min),
        ),
        ("step length (m)", format!("{:.3}", episode.step_length_m)),
        ("step symmetry", format!("{:.2}", episode.step_symmetry)),
        (
            "steps with flight / steps",
            format!("{} / {}", episode.steps_with_flight, episode.steps),
        ),
        (
            "COM RMSE (m)",
            format!("{:.3}", episode.center_of_mass_rmse_m),
        ),
    ];
    if episode.gross_metabolic_rate_w_per_kg > 0.0 {
        rows.push((
            "gross metabolic rate (W/kg)",
            format!("{:.2}", episode.gross_metabolic_rate_w_per_kg),
        ));
        rows.push((
            "cost of transport (J/(kg·m))",
            format!("{:.2}", episode.cost_of_transport_j_per_kg_m),
        ));
    }
    let mut rows: Vec<Vec<String>> = rows
        .into_iter()
        .map(|(k, v)| vec![k.to_string(), v])
        .collect();
    rows.extend(episode.joint_rmse.iter().map(|c| {
        vec![
            format!("RMSE {} (°)", c.coordinate),
            format!("{:.2}", c.rmse_deg),
        ]
    }));
    rows
}
