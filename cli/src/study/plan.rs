//! A study file (`studies/*.toml`): a base experiment config, the keys every trial sets, the
//! variants (a list, a grid, or both: every variant × every grid point), seeds and a budget per
//! trial; and the trials it expands to.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::Deserialize;

use crate::trial_config::Changes;

/// The study file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    /// What the study asks, for the summary's heading.
    title: String,
    /// Base experiment config, relative to the repository.
    config: PathBuf,
    /// Training budget per trial, as `gait train --budget` reads it (`3m`, `500k`).
    budget: String,
    /// Seeds of every variant.
    #[serde(default = "default_seeds")]
    seeds: Vec<u64>,
    /// Actor processes per trial.
    #[serde(default = "default_actors")]
    actors: usize,
    /// Trials run at once on this machine.
    #[serde(default = "default_parallel")]
    parallel: usize,
    /// Criterion score (0–1, the learner's checkpoint judge) whose first reaching is timed;
    /// 1 is the criterion's PASS.
    #[serde(default = "default_threshold")]
    threshold_score: f64,
    /// Dotted keys every trial sets (`experiment.checkpoint_every_updates = 10`).
    #[serde(default)]
    set: toml::Table,
    /// Variants, each with its own dotted keys.
    #[serde(default, rename = "variant")]
    variants: Vec<VariantFile>,
    /// Dotted keys and the values each takes; every combination is a variant.
    #[serde(default)]
    grid: toml::Table,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct VariantFile {
    name: String,
    #[serde(default)]
    title: String,
    #[serde(default)]
    set: toml::Table,
}

fn default_seeds() -> Vec<u64> {
    vec![0, 1]
}
fn default_actors() -> usize {
    2
}
fn default_parallel() -> usize {
    1
}
fn default_threshold() -> f64 {
    1.0
}

/// A study, expanded.
#[derive(Debug, Clone)]
pub(crate) struct Study {
    /// The file's stem: the study's directory name.
    pub(crate) name: String,
    /// What it asks.
    pub(crate) title: String,
    /// Base config, relative to the repository.
    pub(crate) config: PathBuf,
    /// Budget per trial.
    pub(crate) budget: String,
    /// Seeds per variant.
    pub(crate) seeds: Vec<u64>,
    /// Actors per trial.
    pub(crate) actors: usize,
    /// Trials at once.
    pub(crate) parallel: usize,
    /// Score whose first reaching is timed.
    pub(crate) threshold_score: f64,
    /// The variants, in the file's order (list first, grid points within each).
    pub(crate) variants: Vec<Variant>,
}

/// One variant: a name (its directory) and the changes to the base config.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Variant {
    /// Letters, digits, `_`, `-`, `.`.
    pub(crate) name: String,
    /// What it is (the name when the file gives none).
    pub(crate) title: String,
    /// The study's common keys, then the variant's, then its grid point's.
    pub(crate) changes: Changes,
}

/// One trial: a variant trained with one seed.
#[derive(Debug, Clone)]
pub(crate) struct Trial {
    /// Index into [`Study::variants`].
    pub(crate) variant: usize,
    /// `experiment.seed`.
    pub(crate) seed: u64,
}

impl Study {
    /// Reads and expands a study file; `seeds` and `budget` replace the file's when given.
    pub(crate) fn read(path: &Path) -> anyhow::Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let file: StudyFile =
            toml::from_str(&text).with_context(|| format!("{}", path.display()))?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Self::expand(name, file).with_context(|| format!("{}", path.display()))
    }

    fn expand(name: String, file: StudyFile) -> anyhow::Result<Self> {
        if file.seeds.is_empty() {
            bail!("seeds: expected at least one seed");
        }
        if file.actors == 0 || file.parallel == 0 {
            bail!("actors and parallel: expected at least 1");
        }
        if !(file.threshold_score > 0.0 && file.threshold_score <= 1.0) {
            bail!(
                "threshold_score = {}: expected a criterion score in (0, 1]",
                file.threshold_score
            );
        }
        file.budget
            .parse::<crate::train::Budget>()
            .map_err(|e| anyhow::anyhow!("budget: {e}"))?;
        let common = changes_of(&file.set).context("[set]")?;
        let points = grid_points(&file.grid)?;
        let joined = |a: &str, b: &str, separator: &str| match (a.is_empty(), b.is_empty()) {
            (true, _) => b.to_string(),
            (_, true) => a.to_string(),
            _ => format!("{a}{separator}{b}"),
        };
        let mut variants = Vec::new();
        for listed in &listed_variants(&file.variants)? {
            for point in &points {
                variants.push(Variant {
                    name: joined(&listed.name, &point.name, "__"),
                    title: joined(&listed.title, &point.title, ", "),
                    changes: common.then(&listed.changes).then(&point.changes),
                });
            }
        }
        check_names(&variants)?;
        Ok(Self {
            name,
            title: file.title,
            config: file.config,
            budget: file.budget,
            seeds: file.seeds,
            actors: file.actors,
            parallel: file.parallel,
            threshold_score: file.threshold_score,
            variants,
        })
    }

    /// Every trial, seed by seed (all variants of the first seed first), so a study cut short
    /// has compared every variant before it repeats any.
    pub(crate) fn trials(&self) -> Vec<Trial> {
        self.seeds
            .iter()
            .flat_map(|&seed| (0..self.variants.len()).map(move |variant| Trial { variant, seed }))
            .collect()
    }
}

/// The `[[variant]]` list (one unnamed variant without one).
fn listed_variants(listed: &[VariantFile]) -> anyhow::Result<Vec<Variant>> {
    if listed.is_empty() {
        return Ok(vec![Variant {
            name: String::new(),
            title: String::new(),
            changes: Changes::default(),
        }]);
    }
    listed
        .iter()
        .map(|v| {
            Ok(Variant {
                name: v.name.clone(),
                title: if v.title.is_empty() {
                    v.name.clone()
                } else {
                    v.title.clone()
                },
                changes: changes_of(&v.set).with_context(|| format!("variant '{}'", v.name))?,
            })
        })
        .collect()
}

/// Every variant has a name that makes a directory, its own.
fn check_names(variants: &[Variant]) -> anyhow::Result<()> {
    for (k, v) in variants.iter().enumerate() {
        let valid = !v.name.is_empty()
            && v.name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"_-.".contains(&b));
        if !valid {
            bail!(
                "variant '{}': expected a name of letters, digits, '_', '-' and '.' (a \
                 directory name), and a [[variant]] list or a [grid]",
                v.name
            );
        }
        if variants[..k].iter().any(|w| w.name == v.name) {
            bail!("variant '{}' appears twice", v.name);
        }
    }
    Ok(())
}

/// The changes of a table of dotted keys.
fn changes_of(set: &toml::Table) -> anyhow::Result<Changes> {
    let mut changes = Changes::default();
    for (key, value) in set {
        changes.set(key, value.clone())?;
    }
    Ok(changes)
}

/// Every combination of the grid's values, named `<last key part>_<value>` joined by `__`
/// (one unnamed point for an empty grid).
fn grid_points(grid: &toml::Table) -> anyhow::Result<Vec<Variant>> {
    let mut points = vec![Variant {
        name: String::new(),
        title: String::new(),
        changes: Changes::default(),
    }];
    for (key, values) in grid {
        let values = match values {
            toml::Value::Array(values) if !values.is_empty() => values,
            _ => bail!("[grid] {key}: expected a non-empty array of the values it takes"),
        };
        let short = key.rsplit('.').next().unwrap_or(key);
        let mut next = Vec::new();
        for point in &points {
            for value in values {
                let mut changes = point.changes.clone();
                changes
                    .set(key, value.clone())
                    .with_context(|| format!("[grid] {key}"))?;
                let label = value_label(value);
                let sep = |s: &str, text: &str| {
                    if text.is_empty() {
                        String::new()
                    } else {
                        s.to_string()
                    }
                };
                next.push(Variant {
                    name: format!("{}{}{short}_{label}", point.name, sep("__", &point.name)),
                    title: format!("{}{}{key} = {value}", point.title, sep(", ", &point.title)),
                    changes,
                });
            }
        }
        points = next;
    }
    Ok(points)
}

/// A value as part of a directory name: arrays joined by `x` (`[512, 256]` → `512x256`).
fn value_label(value: &toml::Value) -> String {
    let text = match value {
        toml::Value::String(s) => s.clone(),
        toml::Value::Array(items) => items.iter().map(value_label).collect::<Vec<_>>().join("x"),
        other => other.to_string(),
    };
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "_-.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study(text: &str) -> anyhow::Result<Study> {
        Study::expand("s".into(), toml::from_str(text)?)
    }

    const HEAD: &str =
        "title = \"t\"\nconfig = \"configs/walk_torque_ppo.toml\"\nbudget = \"2m\"\n";

    #[test]
    fn a_grid_crosses_the_listed_variants_and_the_common_keys_come_first() {
        let s = study(&format!(
            "{HEAD}seeds = [0, 1, 2]\n[set]\n\"ppo.gamma\" = 0.9\n\"ppo.clip\" = 0.1\n\
             [grid]\n\"ppo.gamma\" = [0.985, 0.995]\n\"network.hidden\" = [[256, 256], [512, 256]]\n\
             [[variant]]\nname = \"a\"\n[variant.set]\n\"scenario.reward.end_effector\" = false\n\
             [[variant]]\nname = \"b\"\ntitle = \"B\"\n"
        ))
        .unwrap();
        let names: Vec<&str> = s.variants.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            names[..4],
            [
                "a__hidden_256x256__gamma_0.985",
                "a__hidden_256x256__gamma_0.995",
                "a__hidden_512x256__gamma_0.985",
                "a__hidden_512x256__gamma_0.995"
            ],
            "toml tables keep their keys sorted"
        );
        assert_eq!(s.variants.len(), 8);
        let first = &s.variants[0].changes;
        assert_eq!(first.config["ppo"]["gamma"].as_float(), Some(0.985));
        assert_eq!(first.config["ppo"]["clip"].as_float(), Some(0.1));
        assert_eq!(
            first.scenario["reward"]["end_effector"].as_bool(),
            Some(false)
        );
        assert!(s.variants[4].changes.scenario.is_empty());
        assert!(s.variants[4].title.starts_with("B, "));
        let trials = s.trials();
        assert_eq!(trials.len(), 24);
        assert_eq!((trials[7].variant, trials[7].seed), (7, 0));
        assert_eq!((trials[8].variant, trials[8].seed), (0, 1));
    }

    #[test]
    fn bad_studies_say_what_is_wrong() {
        for (text, expected) in [
            (format!("{HEAD}seeds = []\n"), "seeds"),
            (format!("{HEAD}threshold_score = 0\n"), "threshold_score"),
            (format!("{HEAD}[grid]\n\"ppo.gamma\" = []\n"), "ppo.gamma"),
            (format!("{HEAD}[grid]\n\"ppo.gamma\" = 0.9\n"), "ppo.gamma"),
            (
                format!("{HEAD}[[variant]]\nname = \"a/b\"\n"),
                "directory name",
            ),
            (HEAD.to_string(), "a [[variant]] list or a [grid]"),
            (
                format!("{HEAD}[[variant]]\nname = \"a\"\n[[variant]]\nname = \"a\"\n"),
                "twice",
            ),
            (HEAD.replace("2m", "2 fortnights"), "budget"),
        ] {
            let error = format!("{:#}", study(&text).unwrap_err());
            assert!(error.contains(expected), "{text}: {error}");
        }
    }
}
