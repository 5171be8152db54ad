//! The seed's penalty kick (appendix A of the study): the shooter stands with one foot fixed to
//! the ground and must strike a ball so that it flies into the goal but outside the
//! goalkeeper's reach. The reward is a linear combination of a task term, inversely related to
//! the shortest distance between the ball's path and a target, and the shooter's effort.
//!
//! # Planar reduction
//! The models are sagittal (x forward, y up), so the goal mouth's width collapses: seen from the
//! side, the goal is the vertical interval [0, H] of the plane x = x_spot + D, and the keeper's
//! reach is a height interval inside it (decision). Defaults (IFAB Laws of the Game):
//! - D = 11 m, the penalty mark's distance from the goal line (Law 1; Law 14 places the ball on
//!   the mark); the mark is where the ball lies at reset. H = 2.44 m to the crossbar (Law 1).
//! - Keeper's reach [0, 2H/3] = [0, 1.627] m: in Bar-Eli & Azar's analysis of 286 professional
//!   penalty kicks (Soccer & Society 10(2), 2009, 183–191) no shot into the upper third of the
//!   goal was saved, so the lower two thirds stand for what a keeper reaches.
//! - Target: the middle of the goal above the reach, (1.627 + 2.44)/2 = 2.033 m.
//!
//! A shot is on target when its free-flight path reaches the goal plane before coming down to
//! the ground, with the whole ball below the crossbar and outside the reach (Law 10: the whole
//! of the ball crosses the line; the seed's "collision bodies of required sizes"):
//! y_c + r ≤ H and y_c − r ≥ reach_high (or y_c + r ≤ reach_low), y_c the centre's height.
//!
//! # Shooter
//! The scenario's model and actuation (default the built-in `torque` model; the muscle model by
//! `[model]`), with the actions of [`super::imitation`]: PD targets a ∈ [−1, 1] mapped onto each
//! coordinate's range, muscle excitations in [0, 1]. The stance foot (default the left) is held
//! to the ground by stiff spring–dampers from the centres of its contact spheres (heel, toe) to
//! where they are at reset ([`crate::dynamics::ExternalLoad::anchor`], k = 2·10⁵ N/m, c = 2·10³ N·s/m; the
//! damper is integrated implicitly by the simulator, which an explicit one at 1 ms would not
//! survive on the light foot). The ground contact still acts on that foot; it stays within 4 mm
//! of its hold in the scripted kick of `tests/kick.rs`. The pelvis keeps its free tilt and
//! translations (the seed's "added degree of rotation about the pelvis" is the tilt in the
//! plane). Balancing on the held foot is the policy's task: with the initial pose held, the
//! shooter tips over in about 1.5 s.
//!
//! # Ball
//! FIFA size 5 (Law 2: circumference 68–70 cm, 410–450 g): radius 0.11 m (69 cm / 2π), mass
//! 0.43 kg; a particle with gravity, no spin and no air drag ([`BallState`],
//! [`sphere_contact`], [`plane_force`]). It touches the ground with the model's ground material
//! and the kicking foot's contact spheres (default the right heel and toe) with its own
//! Hunt–Crossley parameters: the model's foot material (c = 1 s/m) is made for walking speeds
//! and gives a coefficient of restitution of 0.07 at a 10 m/s strike (computed with this law).
//! With Hunt & Crossley's e ≈ 1 − c·v, c = 0.1 s/m gives e = 0.49 at 10 m/s and 0.38 at 15 m/s
//! (contact 13 ms, overlap 3 cm), the order of the e ≈ 0.5 estimated for instep kicks (Bull
//! Andersen, Dörge & Thomsen, Sports Engineering 2, 1999, 121–125). Stiffness 2·10⁶ as the
//! model's surfaces, friction μ 0.5 without viscous part (decisions). In the scripted kick the
//! toe meets the ball at about 10 m/s and the ball leaves at 11.2 m/s. The stance foot does not
//! touch the ball: in the plane it stands beside it (decision).
//!
//! # Coupling and integration
//! Each control interval (10 ms) is split into the simulator's integration steps (1 ms); while
//! the ball is within reach of a kicking sphere in the coming step, that step is split further
//! into `contact_step_s` pieces (0.1 ms). At each piece: the body's kinematics give the foot
//! spheres' positions and velocities; the ball–foot and ball–ground forces follow; the
//! reactions on the foot are set as external loads on the simulator; the body is stepped
//! (linearly implicit Euler) and the ball by semi-implicit Euler, v ← v + h·F/m, p ← p + h·v,
//! both with the forces of the start of the piece. This explicit splitting is first order in h.
//! Measured on the scripted kick, the ball's release velocity with 1 ms, 0.1 ms and 0.01 ms
//! pieces: (11.202, 2.171), (11.212, 2.099), (11.208, 2.092) m/s.
//!
//! # Episode and reward
//! Once the ball has been touched by the foot and then been free of it for `release_time_s`,
//! the path from its state then is predicted ([`BallisticPath`]), d = its shortest distance to
//! the target, and the episode ends (`Termination::TaskEnded`) with the task term
//! 1/(1 + d/d₀) ("indirectly proportional", d₀ = 1 m: half the reward for a miss by 1 m, about
//! the height of the free band above the keeper), and `on_target` 0 or 1. A ball rolling on the
//! ground has a path of one point: the task wants it lifted. Effort is reported every step as in
//! imitation: motor work Σ|τ·Δθ| (J) and the muscles' metabolic energy (J). Episodes also end on
//! simulator failure and on the checks of `[termination]` (pelvis height, limit forces,
//! accelerations; a step that releases the ball ends as `TaskEnded` all the same), or are
//! truncated at the horizon.
//!
//! The study's reward alone (task term at the release minus effort) was not learned: in 10 min
//! of PPO (1.8 M env steps) the policy learned to fall at 0.29 s, since a fall ends the effort
//! cost and a random swing almost never releases the ball. Two terms make standing and reaching
//! the ball worth more (decisions): `approach_m`, how much the gap between the nearest kicking
//! sphere and the ball closed in the step, until the first touch (the shaping F = Φ(s′) − Φ(s)
//! of the potential Φ = −w·gap, Ng, Harada & Russell, ICML 1999: it sums to w·(gap at reset −
//! gap at the touch), so it cannot be gained by moving to and fro), and `fell`, 1 at a step
//! ended by a `[termination]` check before the release. Total = w_task·task +
//! w_on_target·on_target − w_motor·motor_work − w_metabolic·metabolic + w_approach·approach_m
//! − fall_penalty·fell (`[kick]` weights, `[reward]` effort weights).
//!
//! # Observation
//! The configured groups of [`super::observation`] (without the gait phase: there is no
//! reference), then the ball centre relative to the pelvis origin (x, y, m), the ball velocity
//! (m/s) and the target relative to the ball centre (m), named in [`BALL_OBSERVATIONS`].

//!
//! # Modules
//! [`config`] holds the settings, `ball` the ball and its contacts, `coupling` the shooter's
//! spheres, the stance holds and the splitting of each interval, and [`environment`] the
//! episodes, their observation and their judging.

mod ball;
pub mod config;
mod coupling;
pub mod environment;

pub use ball::{
    BallContact, BallState, BallisticPath, MovingSphere, SphereContact, plane_force, sphere_contact,
};
pub use config::KickConfig;
pub use environment::{
    BALL_OBSERVATIONS, HEIGHT_COORDINATE, KICK_REWARD_TERMS, KickEnv, KickOutcome, KickScenario,
    KickTerms, MAX_APPROACH_M,
};
