//! The files one training trial starts from: an experiment config (`configs/*.toml`) with its
//! seed set and any keys changed, and, when its scenario changes, the changed scenario beside
//! it. `gait results` (a row × seed) and `gait study` (a variant × seed) write their trials'
//! files here.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

/// Changes to a base experiment: keys of the config and keys of its scenario, each a TOML
/// table merged into the base one (tables key by key, anything else replaced).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Changes {
    /// Merged into the experiment config.
    pub(crate) config: toml::Table,
    /// Merged into the scenario the config names (a built-in one or a file).
    pub(crate) scenario: toml::Table,
}

impl Changes {
    /// Sets the dotted `key` (`ppo.gamma`, `network.hidden`; `scenario.reward.end_effector`
    /// for a key of the scenario) to `value`.
    pub(crate) fn set(&mut self, key: &str, value: toml::Value) -> anyhow::Result<()> {
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            bail!("key '{key}': expected dotted names, e.g. ppo.gamma or scenario.reward.pose");
        }
        let (table, path) = match parts.split_first() {
            Some((&"scenario", rest)) if !rest.is_empty() => (&mut self.scenario, rest),
            _ => (&mut self.config, &parts[..]),
        };
        let mut changes = value;
        for part in path.iter().rev() {
            let mut wrapper = toml::Table::new();
            wrapper.insert((*part).to_string(), changes);
            changes = toml::Value::Table(wrapper);
        }
        let mut merged = toml::Value::Table(std::mem::take(table));
        merge(&mut merged, changes);
        if let toml::Value::Table(merged) = merged {
            *table = merged;
        }
        Ok(())
    }

    /// These changes, then `other`'s over them.
    pub(crate) fn then(&self, other: &Changes) -> Changes {
        let combine = |a: &toml::Table, b: &toml::Table| {
            let mut merged = toml::Value::Table(a.clone());
            merge(&mut merged, toml::Value::Table(b.clone()));
            match merged {
                toml::Value::Table(t) => t,
                _ => unreachable!("a table merged with a table stays a table"),
            }
        };
        Changes {
            config: combine(&self.config, &other.config),
            scenario: combine(&self.scenario, &other.scenario),
        }
    }
}

/// The repository a suite or study file belongs to: the parent of the directory it lies in
/// (`<repository>/configs/results.toml`, `<repository>/studies/gamma.toml`).
pub(crate) fn repository_of(file: &Path) -> anyhow::Result<PathBuf> {
    Ok(file
        .canonicalize()
        .with_context(|| format!("{}", file.display()))?
        .parent()
        .and_then(Path::parent)
        .with_context(|| {
            format!(
                "{}: expected it in <repository>/<directory>/",
                file.display()
            )
        })?
        .to_path_buf())
}

/// The shared data directory: `GAIT_SHARED_DIR`, else `../shared` beside the repository.
pub(crate) fn shared_dir(repository: &Path) -> anyhow::Result<PathBuf> {
    let dir = std::env::var_os("GAIT_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repository.join("../shared"));
    dir.canonicalize().with_context(|| {
        format!(
            "the shared data directory {} (GAIT_SHARED_DIR)",
            dir.display()
        )
    })
}

/// Writes `dir/config.toml`: the config at `base` (relative to `repository`) with `changes`
/// and `experiment.seed`, and, when the scenario changes, `dir/scenario.toml` (named in
/// `experiment.scenario` by its absolute path). In the scenario's strings `{shared}` stands for
/// the shared data directory. Returns the config's path.
pub(crate) fn write(
    base: &Path,
    seed: u64,
    changes: &Changes,
    repository: &Path,
    shared: &Path,
    dir: &Path,
) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    // Absolute: the learner resolves a relative scenario path against the config's directory.
    let dir = &dir.canonicalize()?;
    let config_path = repository.join(base);
    let text = std::fs::read_to_string(&config_path)
        .with_context(|| format!("reading {}", config_path.display()))?;
    let config: toml::Table =
        toml::from_str(&text).with_context(|| format!("{}", config_path.display()))?;
    let mut config = toml::Value::Table(config);
    merge(&mut config, toml::Value::Table(changes.config.clone()));
    let toml::Value::Table(mut config) = config else {
        unreachable!("a table merged with a table stays a table")
    };
    let experiment = config
        .get_mut("experiment")
        .and_then(toml::Value::as_table_mut)
        .with_context(|| format!("{}: no [experiment]", config_path.display()))?;
    experiment.insert("seed".into(), toml::Value::Integer(seed as i64));
    if !changes.scenario.is_empty() {
        let source = experiment
            .get("scenario")
            .and_then(toml::Value::as_str)
            .unwrap_or(sim_core::task::DEFAULT_SCENARIO)
            .to_string();
        let mut scenario = scenario_table(&source, repository)?;
        let mut scenario_changes = toml::Value::Table(changes.scenario.clone());
        substitute_shared(&mut scenario_changes, shared);
        merge(&mut scenario, scenario_changes);
        let scenario_path = dir.join("scenario.toml");
        std::fs::write(&scenario_path, toml::to_string(&scenario)?)
            .with_context(|| format!("writing {}", scenario_path.display()))?;
        sim_core::task::ScenarioConfig::read(&scenario_path)
            .with_context(|| format!("the changed scenario {}", scenario_path.display()))?;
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

    fn repository() -> &'static Path {
        Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
    }

    #[test]
    fn changes_set_the_config_and_the_scenario_and_seed_the_config() {
        let dir = std::env::temp_dir().join(format!("gait-trial-config-{}", std::process::id()));
        let mut changes = Changes::default();
        changes
            .set(
                "scenario.reference.motion",
                "{shared}/data/gaits/x.mot".into(),
            )
            .unwrap();
        changes
            .set("scenario.criterion.max_mean_joint_rmse_deg", 6.0.into())
            .unwrap();
        changes.set("ppo.gamma", 0.985.into()).unwrap();
        changes
            .set(
                "network.hidden",
                toml::Value::Array(vec![64.into(), 32.into()]),
            )
            .unwrap();
        let base = Path::new("configs/walk_torque_ppo.toml");
        let config = write(base, 3, &changes, repository(), Path::new("/data"), &dir).unwrap();
        let written: toml::Table =
            toml::from_str(&std::fs::read_to_string(&config).unwrap()).unwrap();
        assert_eq!(written["experiment"]["seed"].as_integer(), Some(3));
        assert_eq!(written["ppo"]["gamma"].as_float(), Some(0.985));
        assert_eq!(written["ppo"]["clip"].as_float(), Some(0.2), "kept");
        assert_eq!(written["network"]["hidden"].as_array().unwrap().len(), 2);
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

    #[test]
    fn a_changed_scenario_that_does_not_parse_names_the_file() {
        let dir = std::env::temp_dir().join(format!("gait-trial-bad-{}", std::process::id()));
        let mut changes = Changes::default();
        changes
            .set("scenario.reward.pose_sigmaa", 1.0.into())
            .unwrap();
        let base = Path::new("configs/walk_torque_ppo.toml");
        let error = write(base, 0, &changes, repository(), Path::new("/data"), &dir)
            .unwrap_err()
            .to_string();
        assert!(error.contains("scenario.toml"), "{error}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn later_changes_win_and_empty_names_are_refused() {
        let mut first = Changes::default();
        first.set("ppo.gamma", 0.99.into()).unwrap();
        first.set("ppo.clip", 0.1.into()).unwrap();
        let mut second = Changes::default();
        second.set("ppo.gamma", 0.995.into()).unwrap();
        let both = first.then(&second);
        assert_eq!(both.config["ppo"]["gamma"].as_float(), Some(0.995));
        assert_eq!(both.config["ppo"]["clip"].as_float(), Some(0.1));
        assert!(first.set("ppo..gamma", 1.0.into()).is_err());
    }
}
