//! The simulation state, and the borrowed view of it that the equations of motion read.

/// Simulation state: time, the free coordinates with their speeds (state order of
/// [`crate::Model::free_coordinate`]; rad, m, rad/s, m/s) and the muscle states (order of
/// [`crate::Model::muscles`]).
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Time, s.
    pub time_s: f64,
    /// Coordinate values q.
    pub q: Vec<f64>,
    /// Coordinate speeds q̇.
    pub qd: Vec<f64>,
    /// Muscle activations a (dimensionless, in [a_min, 1]).
    pub activation: Vec<f64>,
    /// Muscle fibre lengths l_M, m (unused for a rigid tendon).
    pub fiber_length: Vec<f64>,
}

impl State {
    /// The state as the equations of motion read it.
    pub fn view(&self) -> StateView<'_> {
        StateView {
            q: &self.q,
            qd: &self.qd,
            activation: &self.activation,
            fiber_length: &self.fiber_length,
        }
    }
}

/// The state the equations of motion are evaluated at: coordinates and speeds (state order),
/// muscle activations and fibre lengths (muscle order; empty without muscles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateView<'a> {
    /// Coordinates, rad or m.
    pub q: &'a [f64],
    /// Speeds, rad/s or m/s.
    pub qd: &'a [f64],
    /// Muscle activations.
    pub activation: &'a [f64],
    /// Muscle fibre lengths, m.
    pub fiber_length: &'a [f64],
}
