//! The body–ball coupling of the kick ("Coupling and integration" in [`super`]): the shooter's
//! contact spheres as the ball sees them, the stance holds, and the explicit splitting that
//! integrates shooter and ball together over one control interval.

use nalgebra::{Point2, Vector2, Vector3};

use super::ball::{
    BallContact, BallState, MovingSphere, SphereContact, plane_force, sphere_contact,
};
use super::config::KickConfig;
use crate::contact::{ContactPair, PairMaterial};
use crate::dynamics::ExternalLoad;
use crate::kinematics::Kinematics;
use crate::model::Model;
use crate::simulator::{Simulator, StepError};
use crate::state::State;

/// An unusable setting, as (key, value, what is expected).
pub(super) type Problem = (&'static str, String, &'static str);

/// A contact sphere of the shooter: its body, centre in the body frame, radius.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BodySphere {
    body: usize,
    center_in_body: Vector2<f64>,
    radius_m: f64,
}

/// The shooter as the coupling moves it: its model and kinematics, the simulator that steps it,
/// its state and the controls held over the interval.
pub(super) struct Shooter<'a> {
    pub model: &'a Model,
    pub kinematics: &'a mut Kinematics,
    pub simulator: &'a mut Simulator,
    pub state: &'a mut State,
    pub controls: &'a [f64],
}

/// The ball, the spheres that hold the stance foot and those that touch the ball, and the
/// contact materials between them and the ground.
#[derive(Debug, Clone)]
pub(super) struct Coupling {
    stance: Vec<BodySphere>,
    kicking: Vec<BodySphere>,
    /// A point of the ground plane and its normal, m.
    plane_point: Vector2<f64>,
    plane_normal: Vector2<f64>,
    ball_ground: PairMaterial,
    ball_foot: PairMaterial,
    gravity: Vector2<f64>,
    ball_radius_m: f64,
    ball_mass_kg: f64,
    contact_step_s: f64,
    ball: BallState,
    /// Holds of the stance spheres, then one reaction of the ball per kicking sphere (zero
    /// without contact, so that the list never grows and stepping allocates nothing).
    loads: Vec<ExternalLoad>,
    contacts: Vec<Option<SphereContact>>,
    touched: bool,
    free_time_s: f64,
}

impl Coupling {
    /// The coupling of `kick`'s stance and kicking spheres on `model`, the ball at rest at the
    /// origin.
    pub(super) fn new(model: &Model, kick: &KickConfig) -> Result<Self, Problem> {
        let stance_pairs = spheres(model, &kick.stance_spheres, "kick.stance_spheres")?;
        let kicking_pairs = spheres(model, &kick.kicking_spheres, "kick.kicking_spheres")?;
        let Some((ground_pair, _)) = stance_pairs.first() else {
            return Err(("kick.stance_spheres", "[]".into(), "at least one sphere"));
        };
        if kicking_pairs.is_empty() {
            return Err(("kick.kicking_spheres", "[]".into(), "at least one sphere"));
        }
        let ball_ground = match &kick.ball_ground {
            Some(contact) => contact.clone(),
            None => model_ground_contact(model, &ground_pair.force_name, &ground_pair.plane_name)
                .ok_or_else(|| {
                (
                    "kick.ball_ground",
                    ground_pair.plane_name.clone(),
                    "parameters (the model has none for this ground)",
                )
            })?,
        };
        let (plane_point, plane_normal) = (ground_pair.plane_point, ground_pair.plane_normal);
        let stance: Vec<BodySphere> = stance_pairs.iter().map(|(_, s)| *s).collect();
        let kicking: Vec<BodySphere> = kicking_pairs.iter().map(|(_, s)| *s).collect();
        let mut loads = Vec::with_capacity(stance.len() + kicking.len());
        loads.extend(stance.iter().map(|s| {
            ExternalLoad::anchor(
                s.body,
                s.center_in_body,
                Vector2::zeros(),
                kick.hold_stiffness_n_per_m,
                kick.hold_damping_n_s_per_m,
            )
        }));
        loads.extend(
            kicking
                .iter()
                .map(|s| ExternalLoad::force(s.body, s.center_in_body, Vector2::zeros())),
        );
        Ok(Self {
            contacts: vec![None; kicking.len()],
            stance,
            kicking,
            plane_point,
            plane_normal,
            ball_ground: ball_ground.material(),
            ball_foot: kick.ball_foot.material(),
            gravity: model.gravity(),
            ball_radius_m: kick.ball_radius_m,
            ball_mass_kg: kick.ball_mass_kg,
            contact_step_s: kick.contact_step_s,
            ball: BallState {
                position_m: Vector2::zeros(),
                velocity_m_per_s: Vector2::zeros(),
            },
            loads,
            touched: false,
            free_time_s: 0.0,
        })
    }

    /// The ball's state.
    pub(super) fn ball(&self) -> &BallState {
        &self.ball
    }

    /// Per kicking sphere, its contact with the ball at the start of the last integration piece.
    pub(super) fn contacts(&self) -> &[Option<SphereContact>] {
        &self.contacts
    }

    /// A point of the ground plane, m.
    pub(super) fn plane_point(&self) -> Vector2<f64> {
        self.plane_point
    }

    /// Gravity in ground, m/s².
    pub(super) fn gravity(&self) -> Vector2<f64> {
        self.gravity
    }

    /// Whether the foot has touched the ball and the ball has then been free of it for
    /// `release_time_s`.
    pub(super) fn released(&self, release_time_s: f64) -> bool {
        self.touched && self.free_time_s >= release_time_s
    }

    /// Whether the foot has touched the ball since it was placed.
    pub(super) fn touched(&self) -> bool {
        self.touched
    }

    /// The smallest gap between a kicking sphere's surface and the ball's at `kinematics`, m
    /// (negative while they overlap).
    pub(super) fn kicking_gap_m(&self, kinematics: &Kinematics, model: &Model) -> f64 {
        self.kicking
            .iter()
            .map(|sphere| self.gap_m(&moving_sphere(kinematics, model, sphere)))
            .fold(f64::INFINITY, f64::min)
    }

    /// The gap between `sphere`'s surface and the ball's, m.
    fn gap_m(&self, sphere: &MovingSphere) -> f64 {
        (self.ball.position_m - sphere.center_m).norm() - self.ball_radius_m - sphere.radius_m
    }

    /// Places the ball; the touch and release bookkeeping starts over.
    pub(super) fn place_ball(&mut self, ball: BallState) {
        self.ball = ball;
        self.touched = false;
        self.free_time_s = 0.0;
    }

    /// Height of the lowest stance sphere's surface above the ground, m, at `kinematics`.
    pub(super) fn stance_clearance_m(&self, kinematics: &Kinematics, model: &Model) -> f64 {
        self.stance
            .iter()
            .map(|s| {
                let (x, _) = sphere_motion(kinematics, model, s);
                (x - self.plane_point).dot(&self.plane_normal) - s.radius_m
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Holds every stance sphere where it is at `kinematics`; returns the largest x of their
    /// centres, m (the front of the stance foot).
    pub(super) fn hold_stance(&mut self, kinematics: &Kinematics, model: &Model) -> f64 {
        let mut front = f64::NEG_INFINITY;
        for (sphere, load) in self.stance.iter().zip(self.loads.iter_mut()) {
            load.anchor_m = sphere_motion(kinematics, model, sphere).0;
            front = front.max(load.anchor_m.x);
        }
        front
    }

    /// Largest distance of a stance sphere's centre from where it is held, m, at `kinematics`.
    pub(super) fn stance_drift_m(&self, kinematics: &Kinematics, model: &Model) -> f64 {
        let mut drift: f64 = 0.0;
        for (sphere, load) in self.stance.iter().zip(&self.loads) {
            let (x, _) = sphere_motion(kinematics, model, sphere);
            drift = drift.max((x - load.anchor_m).norm());
        }
        drift
    }

    /// Penetration of the ball resting on the ground, where the Hertz force
    /// (4/3)·k·d·√(R·k·d) carries its weight: d = (m·|g| / ((4/3)·k^(3/2)·√R))^(2/3), m.
    pub(super) fn ball_rest_depth_m(&self) -> f64 {
        let k = self.ball_ground.stiffness;
        let weight = self.ball_mass_kg * self.gravity.norm();
        let hertz = (4.0 / 3.0) * k.powf(1.5) * self.ball_radius_m.sqrt();
        (weight / hertz).powf(2.0 / 3.0)
    }

    /// Computes the ball's contacts at `kinematics`, sets the reactions on the kicking spheres'
    /// bodies as external loads on `simulator` (after the stance holds, one per kicking sphere,
    /// zero without contact), and returns the total contact force on the ball (ground and
    /// foot), N.
    pub(super) fn couple(
        &mut self,
        kinematics: &Kinematics,
        model: &Model,
        simulator: &mut Simulator,
    ) -> Vector2<f64> {
        let mut force = plane_force(
            &self.ball_ground,
            &self.ball,
            self.ball_radius_m,
            self.plane_point,
            self.plane_normal,
        );
        let reactions = &mut self.loads[self.stance.len()..];
        for ((sphere, contact), reaction) in self
            .kicking
            .iter()
            .zip(self.contacts.iter_mut())
            .zip(reactions)
        {
            let moving = moving_sphere(kinematics, model, sphere);
            *contact = sphere_contact(&self.ball_foot, &self.ball, self.ball_radius_m, &moving);
            reaction.force_n = Vector2::zeros();
            if let Some(c) = contact {
                force += c.force_on_ball_n;
                let pose = kinematics.body_pose(model, sphere.body);
                let point = pose.inverse_transform_point(&Point2::from(c.point_m));
                reaction.point_in_body_m = point.coords;
                reaction.force_n = -c.force_on_ball_n;
            }
        }
        simulator.set_external_loads(&self.loads);
        force
    }

    /// Advances shooter and ball over `interval_s`: the simulator's integration steps, each
    /// split into `contact_step_s` pieces while the ball is within reach of a kicking sphere.
    pub(super) fn advance(
        &mut self,
        shooter: &mut Shooter<'_>,
        interval_s: f64,
    ) -> Result<(), StepError> {
        let parameters = *shooter.simulator.parameters();
        let steps = parameters.substeps(interval_s);
        let h = interval_s / steps as f64;
        for _ in 0..steps {
            shooter
                .kinematics
                .update(shooter.model, &shooter.state.q, &shooter.state.qd);
            let pieces = if self.within_reach(shooter.kinematics, shooter.model, h) {
                ((h / self.contact_step_s) - 1e-9).ceil().max(1.0) as usize
            } else {
                1
            };
            for piece in 0..pieces {
                if piece > 0 {
                    shooter
                        .kinematics
                        .update(shooter.model, &shooter.state.q, &shooter.state.qd);
                }
                self.piece(shooter, h / pieces as f64)?;
            }
        }
        Ok(())
    }

    /// Whether a kicking sphere may touch the ball within `h_s` seconds (distance against the
    /// relative speed of the centres plus the sphere surface's rotation, 5 mm margin).
    fn within_reach(&self, kinematics: &Kinematics, model: &Model, h_s: f64) -> bool {
        const MARGIN_M: f64 = 0.005;
        self.kicking.iter().any(|sphere| {
            let moving = moving_sphere(kinematics, model, sphere);
            let gap = self.gap_m(&moving);
            let speed = (self.ball.velocity_m_per_s - moving.velocity_m_per_s).norm()
                + moving.angular_velocity_rad_per_s.abs() * moving.radius_m;
            gap < speed * h_s + MARGIN_M
        })
    }

    /// One integration piece of `h_s` seconds from the kinematics of the current state:
    /// couple, step the body, step the ball.
    fn piece(&mut self, shooter: &mut Shooter<'_>, h_s: f64) -> Result<(), StepError> {
        let force = self.couple(shooter.kinematics, shooter.model, shooter.simulator);
        shooter
            .simulator
            .step(shooter.state, shooter.controls, h_s)?;
        let acceleration = force / self.ball_mass_kg + self.gravity;
        self.ball.velocity_m_per_s += acceleration * h_s;
        self.ball.position_m += self.ball.velocity_m_per_s * h_s;
        if !(self.ball.position_m.iter().all(|v| v.is_finite())
            && self.ball.velocity_m_per_s.iter().all(|v| v.is_finite()))
        {
            return Err(StepError::NonFinite {
                time_s: shooter.state.time_s,
                coordinate: "ball".into(),
            });
        }
        if self.contacts.iter().any(Option::is_some) {
            self.touched = true;
            self.free_time_s = 0.0;
        } else if self.touched {
            self.free_time_s += h_s;
        }
        Ok(())
    }
}

/// The model's contact pairs of the spheres `names` (setting `key`), with their spheres.
fn spheres<'m>(
    model: &'m Model,
    names: &[String],
    key: &'static str,
) -> Result<Vec<(&'m ContactPair, BodySphere)>, Problem> {
    names
        .iter()
        .map(|name| {
            let pair = model
                .contact_pairs()
                .iter()
                .find(|p| p.sphere_name == *name)
                .ok_or_else(|| (key, name.clone(), "contact spheres of the model"))?;
            let body = &model.bodies()[pair.body];
            let center = body.pose_in_segment.inverse() * Point2::from(pair.center_in_segment);
            Ok((
                pair,
                BodySphere {
                    body: pair.body,
                    center_in_body: center.coords,
                    radius_m: pair.radius_m,
                },
            ))
        })
        .collect()
}

/// Ground position and velocity of a sphere centre.
fn sphere_motion(
    kinematics: &Kinematics,
    model: &Model,
    sphere: &BodySphere,
) -> (Vector2<f64>, Vector2<f64>) {
    let c = sphere.center_in_body;
    let point = kinematics.body_point(model, sphere.body, Vector3::new(c.x, c.y, 0.0));
    (point.position.xy(), point.velocity.xy())
}

/// A sphere of the shooter as the ball sees it.
fn moving_sphere(kinematics: &Kinematics, model: &Model, sphere: &BodySphere) -> MovingSphere {
    let (center_m, velocity_m_per_s) = sphere_motion(kinematics, model, sphere);
    MovingSphere {
        center_m,
        velocity_m_per_s,
        angular_velocity_rad_per_s: kinematics.body_angular_velocity(model, sphere.body),
        radius_m: sphere.radius_m,
    }
}

/// The model's Hunt–Crossley parameters of `force` for the geometry `plane`, as ball contact
/// parameters.
fn model_ground_contact(model: &Model, force: &str, plane: &str) -> Option<BallContact> {
    let force = model
        .description()
        .hunt_crossley_forces
        .iter()
        .find(|f| f.name == force)?;
    let p = force
        .parameters
        .iter()
        .find(|p| p.geometry.iter().any(|g| g == plane))?;
    Some(BallContact {
        stiffness: p.stiffness,
        dissipation_s_per_m: p.dissipation_s_per_m,
        static_friction: p.static_friction,
        dynamic_friction: p.dynamic_friction,
        viscous_friction_s_per_m: p.viscous_friction_s_per_m,
        transition_velocity_m_per_s: force.transition_velocity_m_per_s,
    })
}
