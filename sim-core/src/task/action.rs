//! Actions to controls, as the study maps them: PD target angles from a ∈ [−1, 1] over the
//! driven coordinate's range (TASK.md, Models), muscle excitations u ∈ [0, 1] as they are.

use super::environment::ActionSpace;
use crate::model::Model;

/// How one action component becomes a control.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ControlMap {
    /// PD target of the coordinate with this state index: a → low + (a + 1)/2 · (high − low).
    Target {
        coordinate: usize,
        low: f64,
        high: f64,
    },
    /// Muscle excitation.
    Excitation,
}

/// The map from a model's actions to its controls (order of [`Model::control_names`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ActionMap {
    maps: Vec<ControlMap>,
}

impl ActionMap {
    /// The map of `model` and its action space (PD targets in [−1, 1] resting at 0,
    /// excitations in [0, 1] resting at `rest_excitation`, the episode's initial activation).
    pub fn new(model: &Model, rest_excitation: f64) -> (Self, ActionSpace) {
        let mut maps = Vec::new();
        let mut space = ActionSpace {
            low: Vec::new(),
            high: Vec::new(),
            names: Vec::new(),
            rest: Vec::new(),
        };
        for actuator in model.actuators() {
            let range = model.free_coordinate(actuator.coordinate).range;
            maps.push(ControlMap::Target {
                coordinate: actuator.coordinate,
                low: range[0],
                high: range[1],
            });
            space.low.push(-1.0);
            space.high.push(1.0);
            space.rest.push(0.0);
            space.names.push(actuator.name.clone());
        }
        for muscle in model.muscles() {
            maps.push(ControlMap::Excitation);
            space.low.push(0.0);
            space.high.push(1.0);
            space.rest.push(rest_excitation);
            space.names.push(muscle.name.clone());
        }
        (Self { maps }, space)
    }

    /// Writes the controls of `action`; components outside their bounds are clipped and
    /// non-finite ones count as 0.
    pub fn apply(&self, action: &[f64], controls: &mut [f64]) {
        for ((c, map), &a) in controls.iter_mut().zip(&self.maps).zip(action) {
            let a = if a.is_finite() { a } else { 0.0 };
            *c = match *map {
                ControlMap::Target { low, high, .. } => {
                    low + (a.clamp(-1.0, 1.0) + 1.0) * 0.5 * (high - low)
                }
                ControlMap::Excitation => a.clamp(0.0, 1.0),
            };
        }
    }

    /// The action whose PD targets are the coordinates `q` (state order), clipped to the
    /// action bounds, with muscle excitations `excitation`.
    pub fn pose_action(&self, q: &[f64], excitation: f64, action: &mut [f64]) {
        for (a, map) in action.iter_mut().zip(&self.maps) {
            *a = match *map {
                ControlMap::Target {
                    coordinate,
                    low,
                    high,
                } => (2.0 * (q[coordinate] - low) / (high - low) - 1.0).clamp(-1.0, 1.0),
                ControlMap::Excitation => excitation,
            };
        }
    }

    /// The controls that hold the pose `q` (PD targets = q) with muscle excitations
    /// `excitation`: the controls of a reset.
    pub fn holding_controls(&self, q: &[f64], excitation: f64, controls: &mut [f64]) {
        for (c, map) in controls.iter_mut().zip(&self.maps) {
            *c = match *map {
                ControlMap::Target { coordinate, .. } => q[coordinate],
                ControlMap::Excitation => excitation,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_span_the_coordinate_range_and_invert() {
        let model = Model::load("torque").unwrap();
        let (map, space) = ActionMap::new(&model, 0.05);
        assert_eq!(space.len(), model.actuators().len());
        assert!(
            space.rest.iter().all(|&r| r == 0.0),
            "PD targets rest mid-range"
        );
        let mut controls = vec![0.0; space.len()];
        map.apply(&vec![-1.0; space.len()], &mut controls);
        for (c, actuator) in controls.iter().zip(model.actuators()) {
            assert_eq!(*c, model.free_coordinate(actuator.coordinate).range[0]);
        }
        let mut q = model.default_state().q;
        q[model.state_index("knee_angle_r").unwrap()] = -0.4;
        let mut action = vec![0.0; space.len()];
        map.pose_action(&q, 0.0, &mut action);
        map.apply(&action, &mut controls);
        for (c, actuator) in controls.iter().zip(model.actuators()) {
            assert!((c - q[actuator.coordinate]).abs() < 1e-12);
        }
        map.apply(&vec![f64::NAN; space.len()], &mut controls);
        assert!(controls.iter().all(|c| c.is_finite()));
    }

    #[test]
    fn excitations_rest_at_the_initial_activation() {
        let model = Model::load("default").unwrap();
        let (map, space) = ActionMap::new(&model, 0.05);
        assert_eq!(space.len(), model.muscles().len());
        assert!(space.rest.iter().all(|&r| r == 0.05));
        let normalized = space.to_normalized(&space.rest);
        assert!(
            normalized.iter().all(|&n| (n + 0.9).abs() < 1e-12),
            "{normalized:?}"
        );
        let as_f32: Vec<f32> = normalized.iter().map(|&n| n as f32).collect();
        let mut action = vec![0.0; space.len()];
        space.from_normalized(&as_f32, &mut action);
        let mut controls = vec![0.0; space.len()];
        map.apply(&action, &mut controls);
        assert!(
            controls.iter().all(|&u| (u - 0.05).abs() < 1e-7),
            "{controls:?}"
        );
    }
}
