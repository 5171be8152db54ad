//! How dynamically consistent a motion is: the residual forces on the root (pelvis) that
//! [`inverse_dynamics`](super::inverse_dynamics()) needs beyond what the ground can give.
//!
//! With the default [`ContactEstimate::WholeBody`](super::ContactEstimate::WholeBody) the
//! ground force is chosen to make the pelvis translation residuals zero wherever a foot is on
//! the ground and the force it needs pushes; what is left on `pelvis_tx` and `pelvis_ty` is
//! force the motion asks for in flight or a pull of the ground: no body, however actuated, moves
//! that way. The pelvis-tilt residual is the whole body's moment balance, which the contact
//! estimate does not enforce; this model carries its trunk rigidly on the pelvis (no lumbar
//! joint, no arms), so it is tens of N·m even for a recorded walk (`subject01_walk_IK.mot`:
//! 63 N·m RMS, `tests/tests/analysis.rs`). This is the check OpenSim's residual reduction
//! algorithm (RRA) starts from: large residuals mean the kinematics, not the model, must change.

use super::InverseDynamicsResult;
use super::inverse_dynamics::root_coordinates;
use crate::Model;

/// The residual on one root coordinate along a motion.
#[derive(Debug, Clone, PartialEq)]
pub struct RootResidual {
    /// Coordinate name (`pelvis_tx`, `pelvis_ty`, `pelvis_tilt`).
    pub coordinate: String,
    /// Whether the coordinate is a translation (residual in N) or a rotation (N·m).
    pub translational: bool,
    /// Root mean square over the frames, N or N·m.
    pub rms: f64,
    /// Largest magnitude, N or N·m.
    pub peak: f64,
    /// Time of the largest magnitude, s.
    pub peak_time_s: f64,
}

/// The residual of each free coordinate of `model`'s root segment in `moments` (none when the
/// result has no frames).
pub fn root_residuals(model: &Model, moments: &InverseDynamicsResult) -> Vec<RootResidual> {
    if moments.times_s.is_empty() {
        return Vec::new();
    }
    root_coordinates(model)
        .into_iter()
        .map(|i| {
            let values = moments.generalized_forces.iter().map(|f| f[i]);
            let squares: f64 = values.clone().map(|v| v * v).sum();
            let (peak_frame, peak) =
                values
                    .map(f64::abs)
                    .enumerate()
                    .fold(
                        (0, 0.0),
                        |best, (k, v)| if v > best.1 { (k, v) } else { best },
                    );
            let coordinate = model.free_coordinate(i);
            RootResidual {
                coordinate: coordinate.name.clone(),
                translational: coordinate.motion == crate::model::Motion::Translational,
                rms: (squares / moments.times_s.len() as f64).sqrt(),
                peak,
                peak_time_s: moments.times_s[peak_frame],
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residuals_are_the_root_forces_rms_and_peak() {
        let model = Model::load("default").unwrap();
        let ty = model.state_index("pelvis_ty").unwrap();
        let hip = model.state_index("hip_flexion_r").unwrap();
        let frame = |pelvis_ty: f64| {
            let mut f = vec![0.0; model.dof()];
            f[ty] = pelvis_ty;
            f[hip] = 1e4;
            f
        };
        let moments = InverseDynamicsResult {
            times_s: vec![0.0, 0.01, 0.02, 0.03],
            generalized_forces: vec![frame(0.0), frame(-300.0), frame(400.0), frame(0.0)],
            vertical_contact_force_n: vec![0.0; 4],
            contact_forces: vec![Vec::new(); 4],
        };
        let residuals = root_residuals(&model, &moments);
        let names: Vec<&str> = residuals.iter().map(|r| r.coordinate.as_str()).collect();
        assert_eq!(names.len(), 3, "{names:?}");
        assert!(!names.contains(&"hip_flexion_r"), "{names:?}");
        let vertical = residuals
            .iter()
            .find(|r| r.coordinate == "pelvis_ty")
            .unwrap();
        assert!(vertical.translational);
        assert!((vertical.rms - 250.0).abs() < 1e-9, "{vertical:?}");
        assert_eq!((vertical.peak, vertical.peak_time_s), (400.0, 0.02));
        let tilt = residuals
            .iter()
            .find(|r| r.coordinate == "pelvis_tilt")
            .unwrap();
        assert!(!tilt.translational && tilt.rms == 0.0);
    }
}
