//! The suite file of `gait results` (`configs/results.toml`): one `[[row]]` per scenario and
//! algorithm, with its experiment config, budget, seeds and changes to its scenario; and the
//! config and scenario files each row × seed is trained from.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::Deserialize;

/// The suite.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Suite {
    /// The rows, in table order.
    #[serde(rename = "row")]
    pub(crate) rows: Vec<Row>,
}

/// One row of the results table: a scenario trained with one algorithm.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Row {
    /// Short name (a directory name: letters, digits, `_`, `-`).
    pub(crate) name: String,
    /// What it is, for the table.
    pub(crate) title: String,
    /// Experiment config, relative to the repository (the suite file's parent directory's
    /// parent, i.e. where `configs/` lies).
    pub(crate) config: PathBuf,
    /// Training budget as `gait train --budget` reads it (`15m`, `2M`).
    pub(crate) budget: String,
    /// Seeds (`experiment.seed` of each run).
    #[serde(default = "default_seeds")]
    pub(crate) seeds: Vec<u64>,
    /// Actor processes.
    #[serde(default = "default_actors")]
    pub(crate) actors: usize,
    /// The wall-time goal of the table, for the report (e.g. `≤ 15 min`).
    #[serde(default)]
    pub(crate) goal: String,
    /// Keys merged into the config's scenario (a TOML table like a scenario file's); in its
    /// strings `{shared}` stands for the shared data directory (`GAIT_SHARED_DIR`).
    #[serde(default)]
    pub(crate) scenario: Option<toml::Table>,
}

fn default_seeds() -> Vec<u64> {
    vec![0, 1]
}

fn default_actors() -> usize {
    2
}

impl Suite {
    /// Reads and checks the suite file.
    pub(crate) fn read(path: &Path) -> anyhow::Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let suite: Self = toml::from_str(&text).with_context(|| format!("{}", path.display()))?;
        for row in &suite.rows {
            let valid = !row.name.is_empty()
                && row
                    .name
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
            if !valid {
                bail!(
                    "{}: row name '{}': expected letters, digits, '_' and '-'",
                    path.display(),
                    row.name
                );
            }
            if row.seeds.is_empty() {
                bail!("{}: row '{}': seeds is empty", path.display(), row.name);
            }
        }
        Ok(suite)
    }
}

/// Writes `dir/config.toml` (the row's config with `experiment.seed` and, when the row changes
/// its scenario, `experiment.scenario` naming `dir/scenario.toml` by its absolute path) and
/// returns its path.
pub(crate) fn prepare_run(
    row: &Row,
    seed: u64,
    repository: &Path,
    shared: &Path,
    dir: &Path,
) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    // Absolute: the learner resolves a relative scenario path against the config's directory.
    let dir = &dir.canonicalize()?;
    let config_path = repository.join(&row.config);
    let text = std::fs::read_to_string(&config_path)
        .with_context(|| format!("reading {}", config_path.display()))?;
    let mut config: toml::Table =
        toml::from_str(&text).with_context(|| format!("{}", config_path.display()))?;
    let experiment = config
        .get_mut("experiment")
        .and_then(toml::Value::as_table_mut)
        .with_context(|| format!("{}: no [experiment]", config_path.display()))?;
    experiment.insert("seed".into(), toml::Value::Integer(seed as i64));
    if let Some(changes) = &row.scenario {
        let source = experiment
            .get("scenario")
            .and_then(toml::Value::as_str)
            .unwrap_or(sim_core::task::DEFAULT_SCENARIO)
            .to_string();
        let mut scenario = scenario_table(&source, repository)?;
        let mut changes = toml::Value::Table(changes.clone());
        substitute_shared(&mut changes, shared);
        merge(&mut scenario, changes);
        let scenario_path = dir.join("scenario.toml");
        std::fs::write(&scenario_path, toml::to_string(&scenario)?)
            .with_context(|| format!("writing {}", scenario_path.display()))?;
        experiment.insert(
            "scenario".into(),
            toml::Value::String(scenario_path.display().to_string()),
        );
    }
    let path = dir.join("config.toml");
    std::fs::write(&path, toml::to_string(&config)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// A scenario as a TOML value: a built-in one's text or a file's (relative to the repository).
fn scenario_table(source: &str, repository: &Path) -> anyhow::Result<toml::Value> {
    let text = match sim_core::task::scenario::builtin_scenario_text(source) {
        Some(text) => text.to_string(),
        None => {
            let path = repository.join(source);
            std::fs::read_to_string(&path)
                .with_context(|| format!("scenario '{source}': reading {}", path.display()))?
        }
    };
    Ok(toml::Value::Table(
        toml::from_str(&text).with_context(|| format!("scenario '{source}'"))?,
    ))
}

/// Replaces `{shared}` in every string of `value` with the shared data directory.
fn substitute_shared(value: &mut toml::Value, shared: &Path) {
    match value {
        toml::Value::String(text) => {
            *text = text.replace("{shared}", &shared.display().to_string())
        }
        toml::Value::Table(table) => table
            .iter_mut()
            .for_each(|(_, v)| substitute_shared(v, shared)),
        toml::Value::Array(items) => items.iter_mut().for_each(|v| substitute_shared(v, shared)),
        _ => {}
    }
}

/// Merges `changes` into `base`: tables key by key, anything else replaced.
fn merge(base: &mut toml::Value, changes: toml::Value) {
    match (base, changes) {
        (toml::Value::Table(base), toml::Value::Table(changes)) => {
            for (key, value) in changes {
                match base.get_mut(&key) {
                    Some(existing) => merge(existing, value),
                    None => {
                        base.insert(key, value);
                    }
                }
            }
        }
        (base, changes) => *base = changes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_changes_the_scenario_and_seeds_the_config() {
        let dir = std::env::temp_dir().join(format!("gait-results-suite-{}", std::process::id()));
        let repository = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let row: Row = toml::from_str(
            "name = \"walk_recorded\"\ntitle = \"t\"\nconfig = \"configs/walk_torque_ppo.toml\"\n\
             budget = \"1m\"\n[scenario.reference]\nmotion = \"{shared}/data/gaits/x.mot\"\n\
             [scenario.criterion]\nmax_mean_joint_rmse_deg = 6.0\n",
        )
        .unwrap();
        let config = prepare_run(&row, 3, repository, Path::new("/data"), &dir).unwrap();
        let written: toml::Table =
            toml::from_str(&std::fs::read_to_string(&config).unwrap()).unwrap();
        assert_eq!(written["experiment"]["seed"].as_integer(), Some(3));
        let named = written["experiment"]["scenario"].as_str().unwrap();
        assert_eq!(
            Path::new(named),
            dir.canonicalize().unwrap().join("scenario.toml")
        );
        let scenario = sim_core::task::ScenarioConfig::read(&dir.join("scenario.toml")).unwrap();
        assert_eq!(scenario.name, "walk_torque");
        assert_eq!(scenario.reference.motion, "/data/data/gaits/x.mot");
        assert!(
            scenario.reference.ground_every_sample,
            "kept from the built-in file"
        );
        assert_eq!(scenario.criterion.max_mean_joint_rmse_deg, Some(6.0));
        assert_eq!(scenario.criterion.duration_s, Some(30.0));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
