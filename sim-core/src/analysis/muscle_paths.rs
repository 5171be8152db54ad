//! Muscle paths along a kinematic trajectory: each frame's path lengths, lengthening speeds
//! and moment arms, from the muscle-only assembly that the activation analyses share.

use super::trajectory::KinematicTrajectory;
use crate::dynamics::{Dynamics, ForceSelection};
use crate::model::Model;
use crate::state::StateView;

/// Evaluates a model's muscle paths frame by frame.
pub(crate) struct MusclePaths {
    dynamics: Dynamics,
    /// Fibre-length states (each muscle's optimal length): with the activations they feed only
    /// the tendon forces of the assembly, which the analyses do not read.
    fiber_length: Vec<f64>,
}

impl MusclePaths {
    /// The evaluator of `model`'s paths.
    pub(crate) fn new(model: &Model) -> Self {
        Self {
            dynamics: Dynamics::new(model),
            fiber_length: model
                .muscles
                .iter()
                .map(|m| m.contraction.parameters().optimal_fiber_length_m)
                .collect(),
        }
    }

    /// The paths at frame `k` of `trajectory` (with muscle activations `activation`, one per
    /// muscle): each muscle's path in `muscles[m].path`, its moment arms by
    /// [`Dynamics::moment_arms`].
    pub(crate) fn at(
        &mut self,
        model: &Model,
        trajectory: &KinematicTrajectory,
        k: usize,
        activation: &[f64],
    ) -> &Dynamics {
        let selection = ForceSelection {
            contact: false,
            passive: false,
            actuators: false,
            muscles: true,
        };
        self.dynamics.assemble(
            model,
            &StateView {
                q: &trajectory.q[k],
                qd: &trajectory.qd[k],
                activation,
                fiber_length: &self.fiber_length,
            },
            &[],
            selection,
        );
        &self.dynamics
    }
}
