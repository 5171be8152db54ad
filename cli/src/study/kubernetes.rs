//! A study for a cluster: one manifest per trial (`<k>-<variant>-seed-<s>.yaml`: a ConfigMap
//! with the trial's config and scenario, and a Job whose pod runs the learner with the
//! study's actors beside it as native sidecars, Kubernetes 1.29 or later, stopped when the
//! learner exits at the budget), and `00-volume.yaml`, the ReadWriteMany claim the trials'
//! runs go to, `/runs/studies/<study>/<variant>/seed-<s>/run` — the layout `gait study
//! --summary-only --out <volume>/studies` summarises. A pod lost to a node or killed restarts
//! (the Job's `backoffLimit`) and its learner resumes the run from its newest checkpoint; a
//! finished run's learner exits at once, so reapplying a manifest reruns nothing.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;

use super::plan::{Study, Trial};
use crate::train::Budget;
use crate::trial_config;

/// The images, as `deploy/images.env` tags them.
const LEARNER_IMAGE: &str = concat!("gait-rl/learner:", env!("CARGO_PKG_VERSION"));
const ACTOR_IMAGE: &str = concat!("gait-rl/actor:", env!("CARGO_PKG_VERSION"));
/// The claim the runs go to.
const VOLUME: &str = "gait-rl-studies";
/// Longest Kubernetes object name (a DNS label).
const MAX_NAME: usize = 63;

/// Writes the manifests into `out`; returns how many trials they hold.
pub(crate) fn write(
    study: &Study,
    out: &Path,
    repository: &Path,
    shared: &Path,
) -> anyhow::Result<usize> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join("00-volume.yaml"), volume())?;
    let budget: Budget = study
        .budget
        .parse()
        .map_err(|e| anyhow::anyhow!("budget: {e}"))?;
    let scratch = out.join(".trial");
    let trials = study.trials();
    for (k, trial) in trials.iter().enumerate() {
        let config_path = trial_config::write(
            &study.config,
            trial.seed,
            &study.variants[trial.variant].changes,
            repository,
            shared,
            &scratch,
        )?;
        let mut config: toml::Table = toml::from_str(&std::fs::read_to_string(&config_path)?)?;
        let scenario_path = scratch.join("scenario.toml");
        let scenario = if scenario_path.is_file() {
            // The pod reads it beside the config (a relative scenario path is the config's).
            config["experiment"]
                .as_table_mut()
                .context("[experiment]")?
                .insert("scenario".into(), "scenario.toml".into());
            Some(std::fs::read_to_string(&scenario_path)?)
        } else {
            None
        };
        let name = object_name(study, trial, k);
        let manifest = job(
            study,
            trial,
            &name,
            budget,
            &toml::to_string(&config)?,
            scenario,
        );
        let file = out.join(format!("{name}.yaml"));
        std::fs::write(&file, manifest).with_context(|| format!("writing {}", file.display()))?;
        std::fs::remove_dir_all(&scratch)?;
    }
    Ok(trials.len())
}

/// `<k>-<study>-<variant>-seed-<s>` as a DNS label (lowercase letters, digits, `-`), cut to
/// [`MAX_NAME`] characters; the leading trial number keeps cut names apart.
fn object_name(study: &Study, trial: &Trial, k: usize) -> String {
    let raw = format!(
        "{k:03}-{}-{}-seed-{}",
        study.name, study.variants[trial.variant].name, trial.seed
    );
    let mut name = String::new();
    for c in raw.chars().map(|c| c.to_ascii_lowercase()) {
        let c = if c.is_ascii_alphanumeric() { c } else { '-' };
        if !(c == '-' && name.ends_with('-')) {
            name.push(c);
        }
    }
    name.truncate(MAX_NAME);
    name.trim_end_matches('-').to_string()
}

fn volume() -> String {
    format!(
        "# The volume of `gait study --kubernetes`: every trial's run directory, under\n\
         # /runs/studies/<study>/<variant>/seed-<s>/run. ReadWriteMany: the trials' pods run on\n\
         # several nodes at once (a storage class that offers it: NFS, CephFS, EFS, Filestore).\n\
         apiVersion: v1\nkind: PersistentVolumeClaim\nmetadata:\n  name: {VOLUME}\n  labels:\n    \
         app.kubernetes.io/name: gait-study\nspec:\n  accessModes:\n    - ReadWriteMany\n  \
         resources:\n    requests:\n      storage: 20Gi\n"
    )
}

/// `text` as a YAML block scalar indented by `indent` spaces.
fn block(text: &str, indent: usize) -> String {
    let pad = " ".repeat(indent);
    text.lines()
        .map(|l| {
            if l.is_empty() {
                String::new()
            } else {
                format!("{pad}{l}")
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn job(
    study: &Study,
    trial: &Trial,
    name: &str,
    budget: Budget,
    config: &str,
    scenario: Option<String>,
) -> String {
    let variant = &study.variants[trial.variant];
    let run_dir = format!(
        "/runs/studies/{}/{}/seed-{}/run",
        study.name, variant.name, trial.seed
    );
    let budget_args = match budget {
        Budget::Steps(steps) => format!("--budget-steps\n            - \"{steps}\""),
        Budget::Seconds(seconds) => format!("--budget-seconds\n            - \"{seconds}\""),
    };
    let trial_label = format!("{} seed-{}", variant.name, trial.seed);
    let mut text = format!(
        "# gait study {study_name}, trial {trial_label}: {title} (seed {seed}, budget {budget_text}).\n\
         # Apply with the volume: kubectl apply -f 00-volume.yaml -f {name}.yaml\n\
         apiVersion: v1\nkind: ConfigMap\nmetadata:\n  name: {name}\n  labels:\n    \
         app.kubernetes.io/name: gait-study\n    gait-rl/study: {study_label}\ndata:\n  \
         config.toml: |\n{config}\n",
        study_name = study.name,
        title = variant.title,
        seed = trial.seed,
        budget_text = study.budget,
        study_label = object_label(&study.name),
        config = block(config, 4),
    );
    if let Some(scenario) = scenario {
        let _ = writeln!(text, "  scenario.toml: |\n{}", block(&scenario, 4));
    }
    let actors: String = (0..study.actors)
        .map(|a| {
            format!(
                "        - name: actor-{a}\n          image: {ACTOR_IMAGE}\n          \
                 imagePullPolicy: IfNotPresent\n          restartPolicy: Always\n          \
                 env:\n            - name: GAIT_LEARNER\n              value: \
                 http://127.0.0.1:50051\n            - name: RUST_LOG\n              value: info\n\
                 \x20         resources:\n            requests:\n              cpu: \"1\"\n              \
                 memory: 512Mi\n"
            )
        })
        .collect();
    let _ = write!(
        text,
        "---\napiVersion: batch/v1\nkind: Job\nmetadata:\n  name: {name}\n  labels:\n    \
         app.kubernetes.io/name: gait-study\n    gait-rl/study: {study_label}\nspec:\n  \
         # A lost or killed pod restarts; its learner resumes the run from the newest checkpoint.\n  \
         backoffLimit: 6\n  template:\n    metadata:\n      labels:\n        \
         app.kubernetes.io/name: gait-study\n        gait-rl/study: {study_label}\n    spec:\n      \
         restartPolicy: OnFailure\n      terminationGracePeriodSeconds: 60\n      \
         # The actors: native sidecars, stopped once the learner has exited.\n      \
         initContainers:\n{actors}      containers:\n        - name: learner\n          \
         image: {LEARNER_IMAGE}\n          imagePullPolicy: IfNotPresent\n          args:\n            \
         - /etc/gait-rl/trial/config.toml\n            - --run-dir\n            - {run_dir}\n            \
         - --listen\n            - 127.0.0.1:50051\n            - --metrics-listen\n            \
         - 127.0.0.1:9090\n            - {budget_args}\n          env:\n            \
         - name: RUST_LOG\n              value: info\n          resources:\n            \
         requests:\n              cpu: \"1\"\n              memory: 2Gi\n          \
         volumeMounts:\n            - name: runs\n              mountPath: /runs\n            \
         - name: trial\n              mountPath: /etc/gait-rl/trial\n              readOnly: true\n      \
         volumes:\n        - name: runs\n          persistentVolumeClaim:\n            \
         claimName: {VOLUME}\n        - name: trial\n          configMap:\n            name: {name}\n",
        study_label = object_label(&study.name),
    );
    text
}

/// `text` as a label value: letters, digits, `-`, `_`, `.`, at most 63.
fn object_label(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '-'
            }
        })
        .take(MAX_NAME)
        .collect()
}
