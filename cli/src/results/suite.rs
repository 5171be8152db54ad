//! The suite file of `gait results` (`configs/results.toml`): one `[[row]]` per scenario and
//! algorithm, with its experiment config, budget, seeds and changes to the config and its
//! scenario.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::Deserialize;

use crate::trial_config::Changes;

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
    /// Keys merged into the experiment config (a TOML table like a config file's, e.g.
    /// `[row.overrides.network] start_at_rest = true`).
    #[serde(default)]
    pub(crate) overrides: Option<toml::Table>,
}

impl Row {
    /// The row's changes to its config and to the config's scenario.
    pub(crate) fn changes(&self) -> Changes {
        Changes {
            config: self.overrides.clone().unwrap_or_default(),
            scenario: self.scenario.clone().unwrap_or_default(),
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_suite_reads_and_a_rows_overrides_change_its_config() {
        let repository = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let suite = Suite::read(&repository.join("configs/results.toml")).unwrap();
        let row = suite
            .rows
            .iter()
            .find(|r| r.name == "walk_muscle_at_rest")
            .unwrap();
        let changes = row.changes();
        assert_eq!(
            changes.config["network"]["start_at_rest"].as_bool(),
            Some(true)
        );
        assert!(changes.scenario.is_empty());
        let plain = suite
            .rows
            .iter()
            .find(|r| r.name == "walk_muscle_ppo")
            .unwrap();
        assert_eq!(plain.changes(), Changes::default());
    }
}
