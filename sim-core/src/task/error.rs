//! Why a scenario's environment could not be built.

use super::observation::ObservationError;
use crate::model::ModelError;

/// Why an environment could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The model failed to load or to take the variant.
    #[error("scenario '{scenario}': model: {source}")]
    Model {
        /// Scenario name.
        scenario: String,
        /// Cause.
        source: ModelError,
    },
    /// The reference motion failed to load.
    #[error("scenario '{scenario}': reference: {message}")]
    Reference {
        /// Scenario name.
        scenario: String,
        /// Cause.
        message: String,
    },
    /// The observation layout does not fit the model.
    #[error("scenario '{scenario}': observation: {source}")]
    Observation {
        /// Scenario name.
        scenario: String,
        /// Cause.
        source: ObservationError,
    },
    /// A key has an unusable value.
    #[error("scenario '{scenario}': {key} = {value}: {expected}")]
    Invalid {
        /// Scenario name.
        scenario: String,
        /// Config key.
        key: &'static str,
        /// Its value.
        value: String,
        /// What is expected.
        expected: &'static str,
    },
    /// The muscles could not be brought to equilibrium at the initial state.
    #[error("scenario '{scenario}': initial muscle equilibrium: {message}")]
    Muscles {
        /// Scenario name.
        scenario: String,
        /// Cause.
        message: String,
    },
}
