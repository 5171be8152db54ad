//! Inverse dynamics: the generalized forces a kinematic trajectory requires, with foot–ground
//! forces from the simulator's own contact model.
//!
//! At each frame `τ = M(q)·q̈ − h(q, q̇) − Σᵢ Jᵢᵀ(q)·fᵢ`, where h holds gravity, Coriolis terms,
//! coordinate limit forces and springs (no actuator, no muscle) and fᵢ is the ground force on
//! contact sphere i, applied at its contact point pᵢ (Jᵢ = ∂pᵢ/∂q). τ on hips, knees and ankles
//! are the net joint moments; τ on the root coordinates (pelvis) are residuals, zero when the
//! motion and the contact forces are consistent. Each joint moment depends only on the segments
//! distal to the joint and the contact forces on them (the root is the pelvis), so a poor
//! residual on the pelvis does not by itself spoil the joint moments.
//!
//! Where fᵢ come from ([`ContactEstimate`]):
//! * [`ContactEstimate::ContactLaw`]: the Hunt–Crossley forces of [`crate::contact`] at the
//!   recorded kinematics, as a forward simulation would apply them. This is only as good as the
//!   recorded feet fit the model's: a recording made with another model's segment lengths puts
//!   the swing toe a few millimetres into the ground at swing speed, and a foot rolling over its
//!   toe sphere slides, so friction saturates at ±μ·N and the horizontal forces are hundreds of
//!   newtons off (measured on `subject01_walk_IK.mot`: hip moments above 4 N·m/kg).
//! * [`ContactEstimate::WholeBody`] (the default): the contact law decides *which* spheres
//!   support the body and, within a foot, *how the load is shared* between them (their normal
//!   forces Nᵢ, hence the foot's centre of pressure); Newton's law of the whole body decides
//!   *how much*: the total ground force F is the one that makes the pelvis translation
//!   residuals zero, `F = (M q̈ − h₀)` on `pelvis_tx`, `pelvis_ty`. With one foot down it carries
//!   F. In double support the vertical force passes from the trailing to the leading foot by a
//!   smooth transition over the double support's duration (the "smooth transition assumption"
//!   of Ren, Jones & Howard (2008), "Whole body inverse dynamics over a complete gait cycle
//!   based only on measured kinematics", J. Biomech. 41(12):2750–2759), and each foot's force
//!   points from its centre of pressure at the whole-body centre of mass, so the leading foot
//!   brakes and the trailing one pushes (ground forces in walking point at a "virtual pivot
//!   point" a little above the centre of mass: Maus, Lipfert, Gross, Rummel & Seyfarth (2010),
//!   "Upright human gait did not provide a major mechanical challenge for our ancestors", Nat.
//!   Commun. 1:70); what the horizontal total still lacks is shared like the vertical force. A
//!   sphere whose contact point slides faster than `max_support_slip_m_per_s` is a swing foot
//!   brushing the ground and supports nothing. A foot whose toes are welded carries its
//!   forefoot load under the metatarsophalangeal joint rather than the toe sphere by default
//!   ([`ForefootLoad`]): the recorded foot is a human's. The pelvis-tilt residual (the whole
//!   body's moment balance) is not enforced and is reported: this model's pelvis carries the
//!   trunk rigidly (no lumbar joint, no arms), so it is large.
//!
//! Measured on `subject01_walk_IK.mot` against the published free-speed walking of Schwartz et
//! al. (2008) (`tests/tests/analysis.rs`): ground-force curves within 0.11–0.14 body weights RMS
//! (vertical), foot-off within 2 % of the cycle of the force plates, and every peak joint moment
//! inside the published mean ± 2 SD.
//!
//! Recorded kinematics rarely put the feet at exactly the model's ground height, so
//! [`ground_offset`] first shifts `pelvis_ty` until the contact forces carry body weight on
//! average over the trajectory (Σ F_y = m·g·T), a one-number calibration (bisection) of what
//! force plates would otherwise provide.

use nalgebra::{DMatrix, DVector, Vector2};

use super::AnalysisError;
use super::trajectory::KinematicTrajectory;
use crate::dynamics::{Dynamics, ForceSelection};
use crate::kinematics::perp;
use crate::model::{Model, Motion};
use crate::state::StateView;

/// Where inverse dynamics takes the foot–ground forces from (see the [module](self) docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ContactEstimate {
    /// The contact law's forces at the recorded kinematics.
    ContactLaw,
    /// The whole-body ground force, carried by the feet and spheres the contact law says support
    /// the body.
    WholeBody {
        /// A sphere whose contact point slides along the ground faster than this (m/s) supports
        /// nothing. 2 m/s by default: stance feet slide by centimetres per second (by the belt
        /// speed, ~1 m/s, on a treadmill recording left in treadmill coordinates), a swing foot
        /// moves at 3–4 m/s in walking.
        max_support_slip_m_per_s: f64,
        /// Where the load of a foot's forefoot sphere acts.
        forefoot: ForefootLoad,
    },
}

impl ContactEstimate {
    /// [`ContactEstimate::WholeBody`] with the default support slip (2 m/s) and `forefoot`.
    pub fn whole_body(forefoot: ForefootLoad) -> Self {
        Self::WholeBody {
            max_support_slip_m_per_s: 2.0,
            forefoot,
        }
    }
}

impl Default for ContactEstimate {
    fn default() -> Self {
        Self::whole_body(ForefootLoad::default())
    }
}

/// Where [`ContactEstimate::WholeBody`] applies the load of a foot's forefoot (most anterior)
/// sphere when the toes are welded to the foot (a locked metatarsophalangeal joint, as in
/// Human0914).
///
/// A human forefoot bears load under the metatarsal heads and the toes, and in terminal stance
/// the body rolls over the metatarsal heads while the toes flex (the forefoot rocker; Perry &
/// Burnfield (2010), *Gait Analysis: Normal and Pathological Function*, 2nd ed., ch. 3): the
/// centre of pressure at the plantarflexor peak lies under them. A rigid foot with locked toes
/// rolls over the toe sphere instead, 4 cm further forward on Human0914 (0.17 m ahead of the
/// ankle against 0.13 m for the joint), and the recorded kinematics of a human foot say nothing
/// about where under the forefoot the load is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ForefootLoad {
    /// Below the metatarsophalangeal joint centre (the origin of the toes body): the human
    /// forefoot's load centre, for the inverse dynamics of recorded human motion.
    #[default]
    MetatarsalHeads,
    /// Below the sphere centre, as the contact law applies it in a forward simulation.
    ToeSphere,
}

/// Options of [`inverse_dynamics`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InverseDynamicsOptions {
    /// Foot–ground forces (default: [`ContactEstimate::WholeBody`]).
    pub contact: ContactEstimate,
}

/// The ground force on one contact sphere at one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactForce {
    /// Point of application in ground, m (under the sphere centre, or under the
    /// metatarsophalangeal joint for a forefoot sphere with [`ForefootLoad::MetatarsalHeads`];
    /// meaningless without force).
    pub point_m: Vector2<f64>,
    /// Force on the sphere's body in ground axes, N.
    pub force_n: Vector2<f64>,
}

/// Generalized forces and contact forces per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct InverseDynamicsResult {
    /// Frame times, s.
    pub times_s: Vec<f64>,
    /// Required generalized force per frame and free coordinate (state order), N·m or N.
    pub generalized_forces: Vec<Vec<f64>>,
    /// Total vertical contact force per frame, N.
    pub vertical_contact_force_n: Vec<f64>,
    /// Per frame, the force on each contact pair ([`Model::contact_pairs`] order).
    pub contact_forces: Vec<Vec<ContactForce>>,
}

impl InverseDynamicsResult {
    /// Keeps only the frames from `start_s` to `end_s` (s, inclusive), as
    /// [`KinematicTrajectory::keep_window`] does with the trajectory: analyse the whole motion
    /// (the double supports at a window's edges need the frames around them), then report a
    /// window of it.
    pub fn keep_window(&mut self, start_s: f64, end_s: f64) {
        let keep: Vec<bool> = self
            .times_s
            .iter()
            .map(|t| (start_s..=end_s).contains(t))
            .collect();
        super::trajectory::retain_frames(&mut self.times_s, &keep);
        super::trajectory::retain_frames(&mut self.generalized_forces, &keep);
        super::trajectory::retain_frames(&mut self.vertical_contact_force_n, &keep);
        super::trajectory::retain_frames(&mut self.contact_forces, &keep);
    }
}

/// Inverse dynamics of `trajectory` with the contact forces chosen by `options`.
pub fn inverse_dynamics(
    model: &Model,
    trajectory: &KinematicTrajectory,
    options: &InverseDynamicsOptions,
) -> Result<InverseDynamicsResult, AnalysisError> {
    let frames = trajectory.len();
    let root_translations = root_translations(model);
    if matches!(options.contact, ContactEstimate::WholeBody { .. }) && root_translations.len() != 2
    {
        return Err(AnalysisError::NoRootTranslations);
    }
    let mut dynamics = Dynamics::new(model);
    let FrameTerms {
        mut law,
        supports,
        mut tau,
    } = frame_terms(model, trajectory, options, &mut dynamics);
    // Pass 2: the contact forces and their generalized forces.
    let forefoot_joints = forefoot_joints(model);
    let transitions = if supports.is_empty() {
        vec![None; frames]
    } else {
        support_transitions(model, &supports, &trajectory.times_s)
    };
    let mut vertical = Vec::with_capacity(frames);
    for k in 0..frames {
        dynamics
            .kinematics
            .update(model, &trajectory.q[k], &trajectory.qd[k]);
        let forces = &mut law[k];
        if let ContactEstimate::WholeBody {
            forefoot: ForefootLoad::MetatarsalHeads,
            ..
        } = options.contact
        {
            move_to_metatarsal_heads(model, &dynamics, &forefoot_joints, forces);
        }
        if let Some(supports) = supports.get(k) {
            whole_body_forces(
                model,
                &dynamics,
                &root_translations,
                &tau[k],
                supports,
                transitions[k],
                forces,
            );
        }
        subtract_contact_forces(model, &dynamics, forces, &mut tau[k]);
        vertical.push(forces.iter().map(|f| f.force_n.y).sum());
    }
    Ok(InverseDynamicsResult {
        times_s: trajectory.times_s.clone(),
        generalized_forces: tau,
        vertical_contact_force_n: vertical,
        contact_forces: law,
    })
}

/// What inverse dynamics needs of each frame before the contact forces are settled.
struct FrameTerms {
    /// The contact law's force on each contact pair.
    law: Vec<Vec<ContactForce>>,
    /// The normal force (N) of each pair that supports the body, 0 for the others; empty
    /// unless the estimate is [`ContactEstimate::WholeBody`].
    supports: Vec<Vec<f64>>,
    /// τ₀ = M q̈ − h₀, every generalized force but contact, per free coordinate (N·m or N).
    tau: Vec<Vec<f64>>,
}

/// Pass 1, per frame: the contact law, the supporting spheres and τ₀ = M q̈ − h₀ (every force
/// but contact).
fn frame_terms(
    model: &Model,
    trajectory: &KinematicTrajectory,
    options: &InverseDynamicsOptions,
    dynamics: &mut Dynamics,
) -> FrameTerms {
    let n = model.dof();
    let frames = trajectory.len();
    let mut law = Vec::with_capacity(frames);
    let mut supports = Vec::with_capacity(frames);
    let mut tau = Vec::with_capacity(frames);
    for k in 0..frames {
        let state = StateView {
            q: &trajectory.q[k],
            qd: &trajectory.qd[k],
            activation: &[],
            fiber_length: &[],
        };
        dynamics.assemble(model, &state, &[], ForceSelection::unactuated(true, false));
        law.push(
            dynamics
                .contacts
                .iter()
                .map(|c| ContactForce {
                    point_m: c.point,
                    force_n: c.force,
                })
                .collect::<Vec<_>>(),
        );
        if let ContactEstimate::WholeBody {
            max_support_slip_m_per_s,
            ..
        } = options.contact
        {
            supports.push(support_loads(model, dynamics, max_support_slip_m_per_s));
        }
        dynamics.assemble(model, &state, &[], ForceSelection::unactuated(false, true));
        let (mass, h) = (dynamics.mass(), dynamics.generalized_forces());
        let qdd = &trajectory.qdd[k];
        tau.push(
            (0..n)
                .map(|i| (0..n).map(|j| mass[(i, j)] * qdd[j]).sum::<f64>() - h[i])
                .collect::<Vec<f64>>(),
        );
    }
    FrameTerms { law, supports, tau }
}

/// Each contact pair's normal force (N) where the contact law presses it into the ground and
/// its contact point slides no faster than `max_support_slip_m_per_s`, else 0.
fn support_loads(model: &Model, dynamics: &Dynamics, max_support_slip_m_per_s: f64) -> Vec<f64> {
    model
        .contact_pairs
        .iter()
        .zip(&dynamics.contacts)
        .map(|(pair, c)| {
            let velocity = dynamics.kinematics.segments[pair.segment].point_velocity(c.point);
            let slip = velocity.dot(&perp(pair.plane_normal)).abs();
            if c.normal_force_n > 0.0 && slip <= max_support_slip_m_per_s {
                c.normal_force_n
            } else {
                0.0
            }
        })
        .collect()
}

/// The double-support transitions of the trajectory, from which feet have a supporting
/// sphere at each frame.
fn support_transitions(
    model: &Model,
    supports: &[Vec<f64>],
    times_s: &[f64],
) -> Vec<Option<Transition>> {
    let (names, foot_of) = feet(model);
    let foot_count = names.len();
    let foot_down: Vec<Vec<bool>> = supports
        .iter()
        .map(|frame| {
            let mut down = vec![false; foot_count];
            for (i, &f) in foot_of.iter().enumerate() {
                down[f] |= frame[i] > 0.0;
            }
            down
        })
        .collect();
    transitions(&foot_down, times_s)
}

/// Moves the point of application of each forefoot sphere's force (those with a
/// metatarsophalangeal joint in `forefoot_joints`) under that joint.
fn move_to_metatarsal_heads(
    model: &Model,
    dynamics: &Dynamics,
    forefoot_joints: &[Option<usize>],
    forces: &mut [ContactForce],
) {
    for (f, body) in forces.iter_mut().zip(forefoot_joints) {
        if let Some(body) = *body {
            f.point_m.x = dynamics.kinematics.body_pose(model, body).translation.x;
        }
    }
}

/// τ −= Σᵢ Jᵢᵀ fᵢ: takes the generalized forces of the contact forces out of `tau`.
fn subtract_contact_forces(
    model: &Model,
    dynamics: &Dynamics,
    forces: &[ContactForce],
    tau: &mut [f64],
) {
    for (pair, contact) in model.contact_pairs.iter().zip(forces) {
        for &c in &model.segments[pair.segment].path {
            tau[c] -= dynamics.kinematics.twists[c]
                .point_jacobian(contact.point_m)
                .dot(&contact.force_n);
        }
    }
}

/// Free coordinates of the root segment (the pelvis's `pelvis_tilt`, `pelvis_tx`, `pelvis_ty`),
/// state indices.
pub(super) fn root_coordinates(model: &Model) -> Vec<usize> {
    model
        .segments
        .iter()
        .find(|s| s.parent.is_none())
        .map(|root| root.own_coordinates.clone())
        .unwrap_or_default()
}

/// Free translational coordinates of the root segment (the pelvis's `pelvis_tx`, `pelvis_ty`).
fn root_translations(model: &Model) -> Vec<usize> {
    root_coordinates(model)
        .into_iter()
        .filter(|&c| model.free_coordinate(c).motion == Motion::Translational)
        .collect()
}

/// The model's feet (its Hunt–Crossley forces, e.g. `foot_r`, in order of first appearance)
/// and, per contact pair ([`Model::contact_pairs`] order), the index of its foot.
pub fn feet(model: &Model) -> (Vec<&str>, Vec<usize>) {
    let mut names: Vec<&str> = Vec::new();
    let foot_of = model
        .contact_pairs
        .iter()
        .map(|pair| {
            names
                .iter()
                .position(|f| *f == pair.force_name)
                .unwrap_or_else(|| {
                    names.push(&pair.force_name);
                    names.len() - 1
                })
        })
        .collect();
    (names, foot_of)
}

/// Per contact pair, the body whose origin carries its load under [`ForefootLoad::MetatarsalHeads`]:
/// for the most anterior sphere of a foot with several spheres (largest x in the foot segment's
/// frame), its body when that body is welded onto the foot's segment (the toes behind a locked
/// metatarsophalangeal joint, whose centre is the toes' origin); `None` otherwise.
fn forefoot_joints(model: &Model) -> Vec<Option<usize>> {
    let (names, foot_of) = feet(model);
    let foot_count = names.len();
    let mut joints = vec![None; model.contact_pairs.len()];
    for foot in 0..foot_count {
        let pairs: Vec<usize> = (0..foot_of.len()).filter(|&i| foot_of[i] == foot).collect();
        let Some(&front) = pairs.iter().max_by(|&&a, &&b| {
            let x = |i: usize| model.contact_pairs[i].center_in_segment.x;
            x(a).total_cmp(&x(b))
        }) else {
            continue;
        };
        let pair = &model.contact_pairs[front];
        let welded = model.segments[pair.segment].name != model.bodies[pair.body].name;
        if pairs.len() > 1 && welded {
            joints[front] = Some(pair.body);
        }
    }
    joints
}

/// How the load passes from one foot to the other during a double support (see
/// [`transitions`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Transition {
    /// The foot that was down before the double support began (it pushes off).
    trailing: usize,
    /// The foot that touched down.
    leading: usize,
    /// The trailing foot's share of the vertical force, from 1 at touch-down to 0 at its lift-off.
    trailing_share: f64,
}

/// Per frame, the load transition of a double support, where one is known: a run of frames with
/// exactly two feet down, preceded by frames with only one of them (the trailing foot) and
/// followed by frames with only the other. Within it the trailing foot's share of the vertical
/// force falls smoothly, `½(1 + cos πτ)` with τ the fraction of the double support elapsed
/// (measured from the last single-support frame before it to the first after it): the smooth
/// transition assumption of Ren, Jones & Howard (2008), which replaces the indeterminate split
/// of the whole-body force between two feet by a load that leaves the trailing foot smoothly
/// (they fitted exponential ratio functions; the raised cosine is the simplest shape that starts
/// at 1 with zero slope and ends at exactly 0 with zero slope). Double supports cut by the
/// start or end of the trajectory have no known duration and get `None`.
fn transitions(foot_down: &[Vec<bool>], times: &[f64]) -> Vec<Option<Transition>> {
    let frames = foot_down.len();
    let down = |k: usize| -> Vec<usize> {
        (0..foot_down[k].len())
            .filter(|&f| foot_down[k][f])
            .collect()
    };
    let mut result = vec![None; frames];
    let mut k = 0;
    while k < frames {
        let pair = down(k);
        if pair.len() != 2 {
            k += 1;
            continue;
        }
        let start = k;
        while k < frames && down(k) == pair {
            k += 1;
        }
        let end = k; // first frame after the run
        if start == 0 || end == frames {
            continue;
        }
        let (before, after) = (down(start - 1), down(end));
        let [only_before] = before[..] else { continue };
        let [only_after] = after[..] else { continue };
        if only_before == only_after || !pair.contains(&only_before) || !pair.contains(&only_after)
        {
            continue;
        }
        let (t0, t1) = (times[start - 1], times[end]);
        for (j, slot) in result.iter_mut().enumerate().take(end).skip(start) {
            let tau = (times[j] - t0) / (t1 - t0);
            *slot = Some(Transition {
                trailing: only_before,
                leading: only_after,
                trailing_share: 0.5 * (1.0 + (std::f64::consts::PI * tau).cos()),
            });
        }
    }
    result
}

/// Replaces `forces` by the whole-body ground force F carried by the supporting spheres
/// (weights `supports`, their contact-law normal forces; all zero: no support).
///
/// F solves the root translation rows, `J_r·F = τ₀[r]` (for ground-aligned `pelvis_tx`,
/// `pelvis_ty` simply F = (τ₀[tx], τ₀[ty])); a frame whose required vertical force is not
/// upwards (the body would have to be pulled down) gets none. Each foot's force acts at its
/// centre of pressure c (its spheres' contact points weighted by normal force) and is shared
/// among its spheres by normal force. One foot down carries F. Two feet share the vertical
/// force by the `transition` (or, where none is known, by their contact-law loads); each foot's
/// force then points from its centre of pressure at the whole-body centre of mass, so the
/// leading foot brakes and the trailing one pushes, and what the horizontal total still lacks
/// is shared like the vertical force. More than two feet share F by their loads.
fn whole_body_forces(
    model: &Model,
    dynamics: &Dynamics,
    root_translations: &[usize],
    tau: &[f64],
    supports: &[f64],
    transition: Option<Transition>,
    forces: &mut [ContactForce],
) {
    for f in forces.iter_mut() {
        f.force_n = Vector2::zeros();
    }
    let com = dynamics.kinematics.center_of_mass(model).position.xy();
    let mut matrix = DMatrix::zeros(root_translations.len(), 2);
    for (row, &r) in root_translations.iter().enumerate() {
        let jacobian = dynamics.kinematics.twists[r].point_jacobian(com);
        matrix[(row, 0)] = jacobian.x;
        matrix[(row, 1)] = jacobian.y;
    }
    let rhs = DVector::from_iterator(
        root_translations.len(),
        root_translations.iter().map(|&r| tau[r]),
    );
    let Some(total) = matrix
        .lu()
        .solve(&rhs)
        .map(|x| Vector2::new(x[0], x[1]))
        .filter(|f| f.y > 0.0 && f.x.is_finite())
    else {
        return;
    };
    let (names, foot_of) = feet(model);
    let foot_count = names.len();
    let mut load = vec![0.0; foot_count];
    let mut pressure = vec![Vector2::zeros(); foot_count];
    for (i, &f) in foot_of.iter().enumerate() {
        load[f] += supports[i];
        pressure[f] += forces[i].point_m * supports[i];
    }
    let down: Vec<usize> = (0..foot_count).filter(|&f| load[f] > 0.0).collect();
    let mut foot_force = vec![Vector2::zeros(); foot_count];
    match down.as_slice() {
        [] => return,
        [f] => foot_force[*f] = total,
        &[f, g] => {
            let share_f = match transition {
                Some(t) if t.trailing == f && t.leading == g => t.trailing_share,
                Some(t) if t.trailing == g && t.leading == f => 1.0 - t.trailing_share,
                _ => load[f] / (load[f] + load[g]),
            };
            let shares = [(f, share_f), (g, 1.0 - share_f)];
            // Vertical by share, horizontal towards the centre of mass.
            let mut horizontal = 0.0;
            for &(foot, share) in &shares {
                let arm = com - pressure[foot] / load[foot];
                let vertical = share * total.y;
                // A centre of mass at or below the foot (no gait) gives no direction.
                let lean = if arm.y > 1e-3 { arm.x / arm.y } else { 0.0 };
                foot_force[foot] = Vector2::new(vertical * lean, vertical);
                horizontal += foot_force[foot].x;
            }
            for &(foot, share) in &shares {
                foot_force[foot].x += share * (total.x - horizontal);
            }
        }
        _ => {
            let sum: f64 = load.iter().sum();
            for &f in &down {
                foot_force[f] = total * (load[f] / sum);
            }
        }
    }
    for (i, &f) in foot_of.iter().enumerate() {
        if supports[i] > 0.0 {
            forces[i].force_n = foot_force[f] * (supports[i] / load[f]);
        }
    }
}

/// The `pelvis_ty` offset (m) at which the mean vertical contact force over the trajectory
/// equals body weight, searched in ±0.3 m by bisection.
pub fn ground_offset(
    model: &Model,
    trajectory: &KinematicTrajectory,
) -> Result<f64, AnalysisError> {
    let ty = model
        .state_index("pelvis_ty")
        .ok_or(AnalysisError::NoVerticalCoordinate)?;
    let weight = -model.total_mass_kg() * model.gravity().y;
    let mut dynamics = Dynamics::new(model);
    let selection = ForceSelection::unactuated(true, false);
    let mut q = vec![0.0; model.dof()];
    let mut mean_force = |offset: f64| {
        let mut total = 0.0;
        for k in 0..trajectory.len() {
            q.copy_from_slice(&trajectory.q[k]);
            q[ty] += offset;
            dynamics.assemble(
                model,
                &StateView {
                    q: &q,
                    qd: &trajectory.qd[k],
                    activation: &[],
                    fiber_length: &[],
                },
                &[],
                selection,
            );
            total += dynamics.contacts.iter().map(|c| c.force.y).sum::<f64>();
        }
        total / trajectory.len() as f64 - weight
    };
    let (mut low, mut high) = (-0.3, 0.3);
    if mean_force(low) < 0.0 || mean_force(high) > 0.0 {
        return Err(AnalysisError::NoGroundContact);
    }
    for _ in 0..60 {
        let mid = 0.5 * (low + high);
        if mean_force(mid) > 0.0 {
            low = mid
        } else {
            high = mid
        }
    }
    Ok(0.5 * (low + high))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feet down per frame from a compact pattern: 'r', 'l', 'b' (both) or '-' (none).
    fn pattern(feet: &str) -> Vec<Vec<bool>> {
        feet.chars()
            .map(|c| vec![matches!(c, 'r' | 'b'), matches!(c, 'l' | 'b')])
            .collect()
    }

    #[test]
    fn forefoot_load_goes_to_the_welded_toes_origin_only() {
        let model = Model::load("default").unwrap();
        let joints = forefoot_joints(&model);
        for (pair, joint) in model.contact_pairs.iter().zip(&joints) {
            match pair.sphere_name.as_str() {
                // Human0914: the toe spheres sit on the toes, welded to calcn by `mtp`.
                "r_toe" | "l_toe" => {
                    let body = joint.unwrap_or_else(|| panic!("{}", pair.sphere_name));
                    assert!(model.bodies[body].name.starts_with("toes_"));
                }
                _ => assert_eq!(*joint, None, "{}", pair.sphere_name),
            }
        }
    }

    #[test]
    fn load_passes_smoothly_from_the_trailing_to_the_leading_foot() {
        let down = pattern("rrbbbll");
        let times: Vec<f64> = (0..down.len()).map(|k| 0.01 * k as f64).collect();
        let t = transitions(&down, &times);
        assert!(t[..2].iter().chain(&t[5..]).all(Option::is_none));
        let shares: Vec<f64> = t[2..5]
            .iter()
            .map(|t| {
                let t = t.unwrap();
                assert_eq!((t.trailing, t.leading), (0, 1));
                t.trailing_share
            })
            .collect();
        // τ = 1/4, 2/4, 3/4 of the double support from the last single-support frame (t = 0.01)
        // to the first after it (t = 0.05).
        for (share, tau) in shares.iter().zip([0.25, 0.5, 0.75]) {
            let expected = 0.5 * (1.0 + (std::f64::consts::PI * tau).cos());
            assert!((share - expected).abs() < 1e-12, "{share} vs {expected}");
        }
    }

    #[test]
    fn double_supports_without_a_known_course_have_no_transition() {
        // Cut by the start or the end of the trajectory, a foot that touches and lifts again,
        // and one interrupted by a flight phase.
        for feet in ["bbrr", "rrbb", "rbbr", "rb-l"] {
            let down = pattern(feet);
            let times: Vec<f64> = (0..down.len()).map(|k| 0.01 * k as f64).collect();
            assert!(
                transitions(&down, &times).iter().all(Option::is_none),
                "{feet}"
            );
        }
    }
}
