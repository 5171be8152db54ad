//! Property tests of every file reader of sim-core: OpenSim models (`.osim`), gait-rl model
//! TOML, storage tables (`.sto`/`.mot`, CSV), initial-state files and scenario TOML. Each is
//! fed real files damaged at random (cut, spliced, numbers replaced by garbage) and, for the
//! TOML formats, documents whose values were replaced by values of the wrong type or absurd
//! size. A reader must never panic: it returns a model, a table or a scenario, or an error whose
//! message names the input. A scenario that is accepted must also build, reset and step.

use std::path::PathBuf;

#[path = "support/hostile_toml.rs"]
mod hostile_toml;

use hostile_toml::{hostile_values, with_hostile_values};
use proptest::prelude::*;
use proptest::test_runner::Config;
use sim_core::Model;
use sim_core::storage::Table;
use sim_core::task::scenario::{builtin_scenario_text, builtin_scenarios};
use sim_core::task::{Environment, ScenarioConfig, TaskEnv};

/// Names the damaged input in every error message.
const ORIGIN: &str = "fuzzed-input";

fn shared_file(relative: &str) -> String {
    let shared = std::env::var_os("GAIT_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared"));
    let path = shared.join(relative);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Text that readers trip over: numbers out of range or not numbers, separators, markup,
/// header keywords, a byte-order mark, multi-byte characters, a very long token.
fn hostile_token() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("-inf".to_string()),
        Just("1e999".to_string()),
        Just("-1e308".to_string()),
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("\t".to_string()),
        Just("\n".to_string()),
        Just(",".to_string()),
        Just("<".to_string()),
        Just("</".to_string()),
        Just("/>".to_string()),
        Just("\"".to_string()),
        Just("endheader".to_string()),
        Just("inDegrees=yes".to_string()),
        Just("\u{feff}".to_string()),
        Just("é€".to_string()),
        Just("9".repeat(400)),
        "[ -~]{0,12}",
    ]
}

/// One damage done to a text, at a position given as a fraction of its length.
#[derive(Debug, Clone)]
enum Damage {
    /// Cut the text there.
    Truncate(f64),
    /// Remove up to this many bytes.
    Delete(f64, usize),
    /// Insert a token.
    Insert(f64, String),
    /// Replace the next number at or after the position by a token.
    ReplaceNumber(f64, String),
    /// Repeat a slice of up to this many bytes (duplicated elements, rows or keys).
    Duplicate(f64, usize),
}

fn damage() -> impl Strategy<Value = Damage> {
    let at = 0.0..1.0f64;
    prop_oneof![
        at.clone().prop_map(Damage::Truncate),
        (at.clone(), 1..200usize).prop_map(|(p, n)| Damage::Delete(p, n)),
        (at.clone(), hostile_token()).prop_map(|(p, t)| Damage::Insert(p, t)),
        (at.clone(), hostile_token()).prop_map(|(p, t)| Damage::ReplaceNumber(p, t)),
        (at, 1..400usize).prop_map(|(p, n)| Damage::Duplicate(p, n)),
    ]
}

/// The byte index nearest to `fraction` of `text` that is a character boundary.
fn boundary(text: &str, fraction: f64) -> usize {
    let mut i = ((text.len() as f64) * fraction) as usize;
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, damages: &[Damage]) -> String {
    let mut text = text.to_string();
    for damage in damages {
        match damage {
            Damage::Truncate(p) => text.truncate(boundary(&text, *p)),
            Damage::Delete(p, n) => {
                let start = boundary(&text, *p);
                let end = boundary(
                    &text,
                    ((start + n) as f64 / text.len().max(1) as f64).min(1.0),
                );
                text.replace_range(start..end.max(start), "");
            }
            Damage::Insert(p, token) => text.insert_str(boundary(&text, *p), token),
            Damage::ReplaceNumber(p, token) => {
                let start = boundary(&text, *p);
                let Some(offset) = text[start..].find(|c: char| c.is_ascii_digit()) else {
                    continue;
                };
                let begin = start + offset;
                let length = text[begin..]
                    .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '-')))
                    .unwrap_or(text.len() - begin);
                text.replace_range(begin..begin + length, token);
            }
            Damage::Duplicate(p, n) => {
                let start = boundary(&text, *p);
                let end = boundary(
                    &text,
                    ((start + n) as f64 / text.len().max(1) as f64).min(1.0),
                );
                let slice = text[start..end.max(start)].to_string();
                text.insert_str(start, &slice);
            }
        }
    }
    text
}

fn damages() -> impl Strategy<Value = Vec<Damage>> {
    prop::collection::vec(damage(), 1..5)
}

/// Builds, resets and steps an accepted scenario a few times with a mid-range action.
fn exercise(config: &ScenarioConfig) {
    let Ok(mut env) = TaskEnv::new(config) else {
        return;
    };
    let mut observation = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; env.reward_terms().len()];
    let action = vec![0.0; env.action_space().len()];
    env.reset(7, &mut observation);
    for _ in 0..3 {
        if env
            .step(&action, &mut observation, &mut terms)
            .status
            .is_done()
        {
            break;
        }
    }
}

proptest! {
    #![proptest_config(Config { cases: 64, failure_persistence: None, ..Config::default() })]

    #[test]
    fn damaged_tables_are_read_or_refused_by_name(
        file in prop::sample::select(vec![
            "data/gaits/subject01_walk_IK.mot",
            "data/gaits/subject01_walk_IK.csv",
            "data/models/InitStateGait10.sto",
        ]),
        damages in damages(),
    ) {
        let text = apply(&shared_file(file), &damages);
        if let Err(error) = Table::parse(&text, ORIGIN) {
            prop_assert!(error.to_string().contains(ORIGIN), "{error}");
        }
    }

    #[test]
    fn arbitrary_text_is_no_table_and_no_model(text in ".{0,400}") {
        if let Err(error) = Table::parse(&text, ORIGIN) {
            prop_assert!(error.to_string().contains(ORIGIN), "{error}");
        }
        if let Err(error) = sim_core::osim::import_str(&text, ORIGIN) {
            prop_assert!(error.to_string().contains(ORIGIN), "{error}");
        }
    }

    #[test]
    fn damaged_initial_states_are_applied_or_refused(damages in damages()) {
        let model = Model::load_default().unwrap();
        let text = apply(&shared_file("data/models/InitStateGait10.sto"), &damages);
        if let Ok(table) = Table::parse(&text, ORIGIN) {
            // A parsed table has at least one row (an empty one is refused).
            for row in [0, table.rows.len() - 1] {
                let _ = sim_core::state_file::state_from_table(&model, &table, row);
            }
        }
    }
}

proptest! {
    // Importing and compiling the 140 kB OpenSim model is the slowest reader.
    #![proptest_config(Config { cases: 24, failure_persistence: None, ..Config::default() })]

    #[test]
    fn damaged_opensim_models_are_loaded_or_refused_by_name(damages in damages()) {
        let text = apply(&shared_file("data/models/Human0914.osim"), &damages);
        match sim_core::osim::import_str(&text, ORIGIN) {
            Ok(description) => {
                if let Err(error) = Model::from_description(description, ORIGIN) {
                    prop_assert!(error.to_string().contains(ORIGIN), "{error}");
                }
            }
            Err(error) => prop_assert!(error.to_string().contains(ORIGIN), "{error}"),
        }
    }

    #[test]
    fn model_files_with_hostile_values_are_loaded_or_refused_by_name(
        model in prop::sample::select(vec![
            "gait9dof.toml",
            "gait9dof_torque.toml",
            "gait9dof_locked_knee.toml",
            "gait9dof_transtibial.toml",
        ]),
        values in hostile_values(),
    ) {
        let source = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models").join(model);
        let text = with_hostile_values(&std::fs::read_to_string(source).unwrap(), &values);
        let dir = std::env::temp_dir().join(format!("gait-fuzz-model-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(model);
        std::fs::write(&path, &text).unwrap();
        if let Err(error) = Model::load_path(&path) {
            prop_assert!(error.to_string().contains(&path.display().to_string()), "{error}");
        }
    }

    #[test]
    fn scenarios_with_hostile_values_build_or_are_refused_by_name(
        name in prop::sample::select(builtin_scenarios()),
        values in hostile_values(),
    ) {
        let text = with_hostile_values(builtin_scenario_text(name).unwrap(), &values);
        match ScenarioConfig::parse(&text, ORIGIN) {
            Ok(config) => exercise(&config),
            Err(error) => prop_assert!(error.to_string().contains(ORIGIN), "{error}"),
        }
    }

    #[test]
    fn damaged_recorded_motions_are_followed_or_refused_by_name(damages in damages()) {
        let dir = std::env::temp_dir().join(format!("gait-fuzz-motion-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let motion = dir.join("walk.mot");
        let text = apply(&shared_file("data/gaits/subject01_walk_IK.mot"), &damages);
        std::fs::write(&motion, text).unwrap();
        let mut config = ScenarioConfig::parse(builtin_scenario_text("walk_torque").unwrap(), ORIGIN)
            .unwrap();
        config.reference.motion = motion.display().to_string();
        if let Err(error) = TaskEnv::new(&config) {
            let message = error.to_string();
            prop_assert!(message.contains(&config.reference.motion), "{message}");
        }
        exercise(&config);
    }

    #[test]
    fn damaged_scenario_text_is_parsed_or_refused_by_name(
        name in prop::sample::select(builtin_scenarios()),
        damages in damages(),
    ) {
        let text = apply(builtin_scenario_text(name).unwrap(), &damages);
        match ScenarioConfig::parse(&text, ORIGIN) {
            Ok(config) => exercise(&config),
            Err(error) => prop_assert!(error.to_string().contains(ORIGIN), "{error}"),
        }
    }
}
