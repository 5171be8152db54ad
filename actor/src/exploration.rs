//! Exploration of the behaviour policy, per environment, in normalised action space.
//!
//! - PPO (`GaussianPolicy`): a = μ + σ·ε with ε ~ N(0, 1) per component and σ = exp(log_std);
//!   the behaviour log-probability of the (unclipped) a is
//!   Σ_i [−½((a_i − μ_i)/σ_i)² − log σ_i − ½ ln 2π].
//! - DDPG (`OrnsteinUhlenbeck`): a = μ + x with, per env and component, the discretised
//!   Ornstein–Uhlenbeck process x ← x + θ(−x)·dt + σ√dt·N(0, 1) at dt = 1 (one control step;
//!   θ and σ are per step, as in Lillicrap et al. 2016), x = 0 at every episode start; its
//!   stationary standard deviation is σ/√(2θ − θ²). The first `random_steps` steps of each env
//!   (counted from the actor's start, across episodes) are uniform in [−1, 1] instead.
//!
//! Each env draws from its own ChaCha8 stream seeded from (experiment seed, actor id, env), in
//! a domain separate from the episode seeds of `sim_core::task::episode_seed`.

use gait_proto::v1::exploration::Noise;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// XOR-ed into the experiment seed so exploration streams never equal episode-reset streams.
const NOISE_DOMAIN: u64 = 0x6e6f_6973_655f_7631; // "noise_v1"

/// ½ ln 2π.
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;

/// Why an exploration spec is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExplorationError {
    /// θ outside (0, 2) (the discretised process is stationary only there) or σ negative or
    /// non-finite.
    #[error(
        "Ornstein–Uhlenbeck theta = {theta}, sigma = {sigma}: theta must be in (0, 2) and \
         sigma finite and non-negative (per control step)"
    )]
    OrnsteinUhlenbeck {
        /// Mean reversion per step.
        theta: f64,
        /// Noise scale per step.
        sigma: f64,
    },
}

/// Standard normal deviates by the Box–Muller transform, both outputs used.
#[derive(Debug, Clone)]
struct Normal {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl Normal {
    fn sample(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // u1 in (0, 1] keeps the logarithm finite.
        let u1 = 1.0 - self.rng.random::<f64>();
        let u2 = self.rng.random::<f64>();
        let radius = (-2.0 * u1.ln()).sqrt();
        let (sin, cos) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(radius * sin);
        radius * cos
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Gaussian,
    OrnsteinUhlenbeck {
        theta: f64,
        sigma: f64,
        random_steps: u64,
    },
}

/// One env's noise state.
#[derive(Debug, Clone)]
struct EnvNoise {
    normal: Normal,
    /// Ornstein–Uhlenbeck state per action component.
    state: Vec<f64>,
    /// Actions drawn so far.
    steps: u64,
}

/// The exploration noise of every env of an actor.
#[derive(Debug, Clone)]
pub struct Exploration {
    kind: Kind,
    envs: Vec<EnvNoise>,
}

impl Exploration {
    /// Noise for `envs` environments of `action_size` components; env i's stream is seeded
    /// from (`experiment_seed`, `actor_id`, i).
    pub fn new(
        noise: &Noise,
        envs: usize,
        action_size: usize,
        experiment_seed: u64,
        actor_id: u64,
    ) -> Result<Self, ExplorationError> {
        let kind = match *noise {
            Noise::Gaussian(_) => Kind::Gaussian,
            Noise::OrnsteinUhlenbeck(ou) => {
                let valid =
                    ou.theta > 0.0 && ou.theta < 2.0 && ou.sigma.is_finite() && ou.sigma >= 0.0;
                if !valid {
                    return Err(ExplorationError::OrnsteinUhlenbeck {
                        theta: ou.theta,
                        sigma: ou.sigma,
                    });
                }
                Kind::OrnsteinUhlenbeck {
                    theta: ou.theta,
                    sigma: ou.sigma,
                    random_steps: u64::from(ou.random_steps),
                }
            }
        };
        let envs = (0..envs)
            .map(|i| {
                let seed = sim_core::task::episode_seed(
                    experiment_seed ^ NOISE_DOMAIN,
                    actor_id,
                    i as u64,
                    0,
                );
                EnvNoise {
                    normal: Normal {
                        rng: ChaCha8Rng::seed_from_u64(seed),
                        spare: None,
                    },
                    state: vec![0.0; action_size],
                    steps: 0,
                }
            })
            .collect();
        Ok(Self { kind, envs })
    }

    /// Whether actions come with a behaviour log-probability (PPO's Gaussian), which needs the
    /// policy's `log_std`.
    pub fn is_gaussian(&self) -> bool {
        self.kind == Kind::Gaussian
    }

    /// Draws env `env`'s action from the policy output `policy` (Gaussian mean or deterministic
    /// action) into `action` (unclipped); returns the log-probability for the Gaussian (`log_std`
    /// must then hold one value per component; it is ignored otherwise).
    pub fn sample(
        &mut self,
        env: usize,
        policy: &[f32],
        log_std: &[f32],
        action: &mut [f32],
    ) -> Option<f32> {
        let noise = &mut self.envs[env];
        noise.steps += 1;
        match self.kind {
            Kind::Gaussian => {
                for i in 0..action.len() {
                    let sigma = f64::from(log_std[i]).exp();
                    action[i] = (f64::from(policy[i]) + sigma * noise.normal.sample()) as f32;
                }
                Some(gaussian_log_prob(action, policy, log_std) as f32)
            }
            Kind::OrnsteinUhlenbeck {
                theta,
                sigma,
                random_steps,
            } => {
                if noise.steps <= random_steps {
                    for a in action.iter_mut() {
                        *a = noise.normal.rng.random_range(-1.0..=1.0);
                    }
                } else {
                    for i in 0..action.len() {
                        let x = &mut noise.state[i];
                        *x += -theta * *x + sigma * noise.normal.sample();
                        action[i] = (f64::from(policy[i]) + *x) as f32;
                    }
                }
                None
            }
        }
    }

    /// Starts a new episode of env `env`: the Ornstein–Uhlenbeck state returns to 0.
    pub fn reset(&mut self, env: usize) {
        self.envs[env].state.fill(0.0);
    }
}

/// log N(a; μ, σ²) of one component with σ = exp(log σ), in f64 from the f32 values:
/// −½((a − μ)/σ)² − log σ − ½ ln 2π.
fn gaussian_log_density(a: f32, mean: f32, log_std: f32) -> f64 {
    let log_std = f64::from(log_std);
    let z = (f64::from(a) - f64::from(mean)) / log_std.exp();
    -0.5 * z * z - log_std - HALF_LN_2PI
}

/// The log-probability of `action` under the diagonal Gaussian (`mean`, exp(`log_std`)):
/// Σ_i [−½((a_i − μ_i)/σ_i)² − log σ_i − ½ ln 2π], the value [`Exploration::sample`] returns.
pub fn gaussian_log_prob(action: &[f32], mean: &[f32], log_std: &[f32]) -> f64 {
    action
        .iter()
        .zip(mean)
        .zip(log_std)
        .map(|((&a, &m), &s)| gaussian_log_density(a, m, s))
        .sum()
}
