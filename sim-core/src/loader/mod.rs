//! Loading models: from a file or a built-in name to a checked, runnable [`Model`].
//!
//! The model itself is data ([`crate::model`] depends on nothing above it); this layer sits
//! above the model, the OpenSim import ([`crate::osim`]) and the dynamics, and adds what loading
//! needs from them: dispatch on the file type, and the check that the mass matrix is positive
//! definite at the default pose, which needs the dynamics. Every constructor of [`Model`] below
//! runs that check.

mod file;

use std::path::Path;

use crate::dynamics::mass_matrix;
use crate::model::{Actuation, Model, ModelDescription, ModelError, Variant, compile};

impl Model {
    /// Loads a model from a path (`.osim`, `.toml`) or a built-in name (`default`, see
    /// [`Model::builtin_models`]).
    pub fn load(source: &str) -> Result<Self, ModelError> {
        let (description, origin) = file::load_description(source)?;
        Self::from_description(description, &origin)
    }

    /// Loads a model file from a path.
    pub fn load_path(path: &Path) -> Result<Self, ModelError> {
        let (description, origin) = file::load_description_path(path)?;
        Self::from_description(description, &origin)
    }

    /// The built-in default model: Human0914, 9 DoF, sagittal plane (`models/gait9dof.toml`).
    pub fn load_default() -> Result<Self, ModelError> {
        Self::load("default")
    }

    /// Compiles a description and checks its mass matrix. `origin` names its source in error
    /// messages.
    pub fn from_description(
        description: ModelDescription,
        origin: &str,
    ) -> Result<Self, ModelError> {
        let model = compile(description, origin)?;
        check_mass_matrix(&model)?;
        Ok(model)
    }

    /// This model with another actuation (`torque` adds the PD actuators, `passive` removes every
    /// actuator and muscle force).
    pub fn with_actuation(&self, actuation: Actuation) -> Result<Self, ModelError> {
        self.with_variant(&Variant {
            actuation: Some(actuation),
            ..Variant::default()
        })
    }

    /// This model changed by a variant.
    pub fn with_variant(&self, variant: &Variant) -> Result<Self, ModelError> {
        let description = variant.apply(self.description.clone(), &self.origin)?;
        Self::from_description(description, &self.origin)
    }
}

/// Refuses models whose mass matrix is singular (a coordinate that moves no mass).
fn check_mass_matrix(model: &Model) -> Result<(), ModelError> {
    let matrix = mass_matrix(model, &model.default_q());
    if nalgebra::Cholesky::new(matrix).is_none() {
        return Err(ModelError::Invalid {
            path: model.origin().to_string(),
            context: "mass matrix".into(),
            reason: "not positive definite at the default pose: some coordinate moves no mass or inertia".into(),
        });
    }
    Ok(())
}
