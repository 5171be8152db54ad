//! Deep deterministic policy gradient (Lillicrap et al. 2016), following CleanRL's
//! `ddpg_continuous_action.py`: a tanh actor and a Q(o, a) critic (PyTorch's default `Linear`
//! initialisation), Polyak-averaged target networks, uniform replay, and per gradient step a
//! critic step on the TD target r + γ(1 − terminated)·Q'(o', μ'(o')) followed by an actor step
//! on −Q(o, μ(o)) and the target update. Exploration (Ornstein–Uhlenbeck noise) is the actors'.
//!
//! Gait-rl differences: observations are normalised by the learner at sampling time; by
//! default the actor is updated every gradient step (CleanRL's DDPG delays it by
//! `policy_frequency` 2; here that is [`DdpgConfig::policy_delay`]); gradient steps
//! follow the environment steps received (`updates_per_step`), in blocks of at most
//! [`MAX_GRADIENT_STEPS_PER_UPDATE`] so new weights reach the actors regularly.
//!
//! TD3's three remedies for the critic's overestimation (Fujimoto et al. 2018; CleanRL's
//! `td3_continuous_action.py`) are options of the same learner, each off by default:
//! [`DdpgConfig::twin_critics`] (clipped double Q), [`DdpgConfig::target_policy_noise`]
//! (target policy smoothing) and [`DdpgConfig::policy_delay`] (delayed actor and target
//! updates). With all three it is TD3 with the actors' Ornstein–Uhlenbeck exploration.

use std::path::Path;
use std::time::Instant;

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use super::checkpoint::{self, error};
use super::config::{DdpgConfig, NetworkConfig};
use super::networks::{Init, Mlp};
use super::normalizer::ObservationNormalizer;
use super::optimizer::{Adam, is_steppable};
use super::random::{self, RngState};
use super::replay::ReplayBuffer;
use super::{
    AlgoError, Algorithm, CommonState, Ingest, Losses, PolicyShape, PolicySnapshot, UpdatePhases,
    UpdateStats, named_tensors,
};
use crate::trajectory::Trajectory;

/// Most gradient steps of one update: the rest of the budget waits for the next update, so a
/// learner that falls behind its actors still publishes weights every few seconds.
pub const MAX_GRADIENT_STEPS_PER_UPDATE: usize = 1000;

/// Checkpoint files of the second critic ([`DdpgConfig::twin_critics`]) and the prefix of its
/// optimiser's state in `optimizer.safetensors`.
const TWIN_CRITIC_FILE: &str = "critic2.safetensors";
const TWIN_TARGET_FILE: &str = "target_critic2.safetensors";
const TWIN_OPTIMIZER_PREFIX: &str = "critic2";

/// DDPG's learner state.
#[derive(Debug)]
pub struct Ddpg {
    config: DdpgConfig,
    network: NetworkConfig,
    critic_hidden: Vec<usize>,
    observation_size: usize,
    action_size: usize,
    device: Device,
    actor: Mlp,
    critic: Mlp,
    target_actor: Mlp,
    target_critic: Mlp,
    actor_optimizer: Adam,
    critic_optimizer: Adam,
    /// The second critic of [`DdpgConfig::twin_critics`].
    twin: Option<TwinCritic>,
    normalizer: ObservationNormalizer,
    replay: ReplayBuffer,
    rng: ChaCha8Rng,
    /// Gradient steps earned by received environment steps and not yet taken.
    budget: f64,
    /// Critic steps taken, which [`DdpgConfig::policy_delay`] counts.
    critic_steps: u64,
    version: u64,
}

/// The second critic of clipped double Q-learning, its target and its optimiser.
#[derive(Debug)]
struct TwinCritic {
    critic: Mlp,
    target: Mlp,
    optimizer: Adam,
}

/// What one gradient step measured: the first critic's TD loss and mean Q, and the actor's
/// loss when the step included an actor step.
struct StepLosses {
    critic: f64,
    actor: Option<f64>,
    q_mean: f64,
}

/// `state.json` of a DDPG checkpoint.
#[derive(Debug, Serialize, Deserialize)]
struct DdpgState {
    #[serde(flatten)]
    common: CommonState,
    critic_hidden: Vec<usize>,
    /// Gradient steps owed, as Rust's shortest round-trip decimal (exact on reload).
    gradient_step_budget: String,
    replay_included: bool,
    replay_len: usize,
    replay_position: usize,
    /// Whether the checkpoint holds a second critic (absent in checkpoints written before the
    /// option: false).
    #[serde(default)]
    twin_critics: bool,
    /// Critic steps taken (absent before `policy_delay`: 0).
    #[serde(default)]
    critic_steps: u64,
}

impl Ddpg {
    /// A freshly initialised learner (weights drawn from `seed`).
    pub fn new(
        config: DdpgConfig,
        network: NetworkConfig,
        observation_size: usize,
        action_size: usize,
        seed: u64,
        device: Device,
    ) -> Self {
        let mut rng = random::generator(seed, 0);
        let critic_hidden = config
            .critic_hidden
            .clone()
            .unwrap_or_else(|| network.hidden.clone());
        let sizes = |input: usize, hidden: &[usize], output: usize| {
            let mut sizes = vec![input];
            sizes.extend(hidden);
            sizes.push(output);
            sizes
        };
        let actor_sizes = sizes(observation_size, &network.hidden, action_size);
        let critic_sizes = sizes(observation_size + action_size, &critic_hidden, 1);
        let mlp = |sizes: &[usize], tanh: bool, rng: &mut ChaCha8Rng| {
            Mlp::new(
                sizes,
                network.activation,
                tanh,
                Init::PytorchDefault,
                rng,
                device,
            )
        };
        let actor = mlp(&actor_sizes, true, &mut rng);
        let critic = mlp(&critic_sizes, false, &mut rng);
        let mut target_actor = mlp(&actor_sizes, true, &mut rng);
        let mut target_critic = mlp(&critic_sizes, false, &mut rng);
        target_actor.copy_from(&actor);
        target_critic.copy_from(&critic);
        let twin = config.twin_critics.then(|| {
            let critic = mlp(&critic_sizes, false, &mut rng);
            let mut target = mlp(&critic_sizes, false, &mut rng);
            target.copy_from(&critic);
            TwinCritic {
                optimizer: Adam::new(critic.named_parameters(), config.critic_lr),
                critic,
                target,
            }
        });
        Self {
            twin,
            actor_optimizer: Adam::new(actor.named_parameters(), config.actor_lr),
            critic_optimizer: Adam::new(critic.named_parameters(), config.critic_lr),
            normalizer: ObservationNormalizer::new(
                observation_size,
                config.normalize_observations,
                device,
            ),
            replay: ReplayBuffer::new(config.replay_capacity, observation_size, action_size),
            config,
            network,
            critic_hidden,
            observation_size,
            action_size,
            device,
            actor,
            critic,
            target_actor,
            target_critic,
            rng,
            budget: 0.0,
            critic_steps: 0,
            version: 0,
        }
    }

    fn common_state(&self) -> CommonState {
        CommonState {
            format: checkpoint::FORMAT_VERSION,
            algorithm: "ddpg".into(),
            observation_size: self.observation_size,
            action_size: self.action_size,
            hidden: self.network.hidden.clone(),
            version: self.version,
            rng: RngState::of(&self.rng),
        }
    }

    fn learning_started(&self) -> bool {
        !self.replay.is_empty() && self.replay.len() >= self.config.learning_starts
    }

    /// Gaussian noise of [`DdpgConfig::target_policy_noise`] for `rows` target actions,
    /// clipped at ±[`DdpgConfig::target_noise_clip`].
    fn target_policy_noise(&mut self, rows: usize) -> Tensor {
        let (sigma, clip) = (
            self.config.target_policy_noise,
            self.config.target_noise_clip,
        );
        let noise: Vec<f32> = (0..rows * self.action_size)
            .map(|_| (sigma * random::standard_normal(&mut self.rng)).clamp(-clip, clip) as f32)
            .collect();
        Tensor::from_slice(&noise)
            .view([rows as i64, self.action_size as i64])
            .to_device(self.device)
    }

    /// One critic step (both critics with [`DdpgConfig::twin_critics`]), then, every
    /// [`DdpgConfig::policy_delay`]-th critic step, one actor step and the target update;
    /// `None` when a loss or gradient was not finite ([`is_steppable`]): a bad critic step
    /// skips the whole gradient step, a bad actor step keeps the critics' and skips the
    /// actor's and the target update. Adds its phases' time to `phases`.
    fn gradient_step(&mut self, phases: &mut UpdatePhases) -> Option<StepLosses> {
        let mut clock = Instant::now();
        let mut lap = |phase: &mut f64| {
            let now = Instant::now();
            *phase += (now - clock).as_secs_f64();
            clock = now;
        };
        let sample = self
            .replay
            .sample(self.config.batch_size, &mut self.rng, self.device);
        let observations = self.normalizer.normalize(&sample.observations);
        let next_observations = self.normalizer.normalize(&sample.next_observations);
        let noise = (self.config.target_policy_noise > 0.0)
            .then(|| self.target_policy_noise(self.config.batch_size));
        lap(&mut phases.batch_s);
        let target = tch::no_grad(|| {
            let mut next_actions = self.target_actor.forward(&next_observations);
            if let Some(noise) = &noise {
                next_actions = (next_actions + noise).clamp(-1.0, 1.0);
            }
            let next_input = Tensor::cat(&[&next_observations, &next_actions], 1);
            let mut next_q = self.target_critic.forward(&next_input).squeeze_dim(-1);
            if let Some(twin) = &self.twin {
                next_q = next_q.minimum(&twin.target.forward(&next_input).squeeze_dim(-1));
            }
            let continuing = &sample.terminated * -1.0 + 1.0;
            &sample.rewards + continuing * next_q * self.config.gamma
        });
        let input = Tensor::cat(&[&observations, &sample.actions], 1);
        let q = self.critic.forward(&input).squeeze_dim(-1);
        let critic_loss: Tensor = (&q - &target).square().mean(Kind::Float);
        let mut critic_stepped = minimise(&mut self.critic_optimizer, &critic_loss, phases);
        if let Some(twin) = &mut self.twin {
            let q2 = twin.critic.forward(&input).squeeze_dim(-1);
            let loss: Tensor = (&q2 - &target).square().mean(Kind::Float);
            critic_stepped &= minimise(&mut twin.optimizer, &loss, phases);
        }
        lap(&mut phases.forward_backward_s);
        if !critic_stepped {
            return None;
        }
        self.critic_steps += 1;
        let mut losses = StepLosses {
            critic: critic_loss.double_value(&[]),
            actor: None,
            q_mean: q.mean(Kind::Float).double_value(&[]),
        };
        if !self
            .critic_steps
            .is_multiple_of(self.config.policy_delay as u64)
        {
            return Some(losses);
        }

        // The actor's loss needs dQ/da, not the critic's own gradients: those backward
        // GEMMs (a third of the critic's backward) are skipped.
        let actions = self.actor.forward(&observations);
        self.critic.set_trainable(false);
        let actor_loss = -self
            .critic
            .forward(&Tensor::cat(&[&observations, &actions], 1))
            .mean(Kind::Float);
        let actor_stepped = minimise(&mut self.actor_optimizer, &actor_loss, phases);
        self.critic.set_trainable(true);
        lap(&mut phases.forward_backward_s);
        if !actor_stepped {
            return None;
        }

        self.target_actor.soft_update(&self.actor, self.config.tau);
        self.target_critic
            .soft_update(&self.critic, self.config.tau);
        if let Some(twin) = &mut self.twin {
            twin.target.soft_update(&twin.critic, self.config.tau);
        }
        lap(&mut phases.optimizer_s);
        losses.actor = Some(actor_loss.double_value(&[]));
        Some(losses)
    }
}

/// One step of `optimizer` down `loss`, unless the loss or its gradient is not finite
/// ([`is_steppable`]); returns whether the step was taken.
/// The optimiser's own time is taken out of the caller's forward-backward lap into
/// `phases.optimizer_s`.
fn minimise(optimizer: &mut Adam, loss: &Tensor, phases: &mut UpdatePhases) -> bool {
    if !loss.double_value(&[]).is_finite() {
        return false;
    }
    optimizer.zero_grad();
    loss.backward();
    let started = Instant::now();
    let steppable = is_steppable(optimizer.gradient_norm());
    if steppable {
        optimizer.step();
    }
    let seconds = started.elapsed().as_secs_f64();
    phases.optimizer_s += seconds;
    phases.forward_backward_s -= seconds;
    steppable
}

impl Algorithm for Ddpg {
    fn ingest(&mut self, trajectory: Trajectory) -> Ingest {
        let (o, a) = (self.observation_size, self.action_size);
        let steps = trajectory.steps();
        let lag = trajectory.policy_lag(self.version);
        self.normalizer.observe(trajectory.step_observations());
        let parts = trajectory.parts();
        for (t, next) in trajectory.next_observations().enumerate() {
            self.replay.push(
                &parts.observations[t * o..(t + 1) * o],
                &parts.actions[t * a..(t + 1) * a],
                parts.rewards[t],
                parts.terminated[t],
                next,
            );
            if self.learning_started() {
                self.budget += self.config.updates_per_step;
            }
        }
        Ingest::Accepted { steps, lag }
    }

    fn ready(&self) -> bool {
        self.learning_started() && self.budget >= 1.0
    }

    fn update(&mut self) -> UpdateStats {
        let start = Instant::now();
        self.normalizer.commit();
        let steps = if self.learning_started() {
            (self.budget.floor() as usize).min(MAX_GRADIENT_STEPS_PER_UPDATE)
        } else {
            0
        };
        let (mut critic_sum, mut q_sum, mut actor_sum, mut actor_steps) = (0.0, 0.0, 0.0, 0);
        let mut skipped = 0;
        let mut phases = UpdatePhases::default();
        for _ in 0..steps {
            let Some(losses) = self.gradient_step(&mut phases) else {
                skipped += 1;
                continue;
            };
            critic_sum += losses.critic;
            q_sum += losses.q_mean;
            if let Some(actor) = losses.actor {
                actor_sum += actor;
                actor_steps += 1;
            }
        }
        self.budget -= steps as f64;
        self.version += 1;
        let taken = steps - skipped;
        UpdateStats {
            version: self.version,
            samples: taken * self.config.batch_size,
            gradient_steps: taken,
            skipped_gradient_steps: skipped,
            seconds: start.elapsed().as_secs_f64(),
            phases,
            losses: Losses::Ddpg {
                critic_loss: critic_sum / taken.max(1) as f64,
                actor_loss: actor_sum / f64::from(actor_steps.max(1)),
                q_mean: q_sum / taken.max(1) as f64,
            },
        }
    }

    fn version(&self) -> u64 {
        self.version
    }

    fn policy(&self) -> PolicySnapshot {
        PolicySnapshot {
            version: self.version,
            tensors: named_tensors(&self.actor.named_parameters()),
            normalizer: self.normalizer.snapshot(),
        }
    }

    fn centre_actions_on(&mut self, normalized: &[f64]) {
        // Inside tanh's range: atanh(±0.99) ≈ ±2.65 leaves the actor a gradient.
        let bias: Vec<f64> = normalized
            .iter()
            .map(|a| a.clamp(-0.99, 0.99).atanh())
            .collect();
        self.actor.shift_output_bias(&bias);
        self.target_actor.copy_from(&self.actor);
    }

    fn architecture(&self) -> PolicyShape {
        PolicyShape::new(self.observation_size, self.action_size, &self.network, true)
    }

    fn save(&self, dir: &Path, include_replay: bool) -> Result<(), AlgoError> {
        let networks = [
            ("policy.safetensors", &self.actor),
            ("critic.safetensors", &self.critic),
            ("target_policy.safetensors", &self.target_actor),
            ("target_critic.safetensors", &self.target_critic),
        ];
        for (file, network) in networks {
            checkpoint::write_tensors(dir, file, &network.named_parameters())?;
        }
        let mut optimizer = self.actor_optimizer.state("actor");
        optimizer.extend(self.critic_optimizer.state("critic"));
        if let Some(twin) = &self.twin {
            checkpoint::write_tensors(dir, TWIN_CRITIC_FILE, &twin.critic.named_parameters())?;
            checkpoint::write_tensors(dir, TWIN_TARGET_FILE, &twin.target.named_parameters())?;
            optimizer.extend(twin.optimizer.state(TWIN_OPTIMIZER_PREFIX));
        }
        checkpoint::write_tensors(dir, "optimizer.safetensors", &optimizer)?;
        checkpoint::write_tensors(dir, "normalizer.safetensors", &self.normalizer.tensors())?;
        if include_replay {
            checkpoint::write_tensors(dir, "replay.safetensors", &self.replay.tensors())?;
        }
        let state = DdpgState {
            common: self.common_state(),
            critic_hidden: self.critic_hidden.clone(),
            gradient_step_budget: self.budget.to_string(),
            replay_included: include_replay,
            replay_len: self.replay.len(),
            replay_position: self.replay.position(),
            twin_critics: self.twin.is_some(),
            critic_steps: self.critic_steps,
        };
        checkpoint::write_json(dir, "state.json", &state)
    }

    fn load(&mut self, dir: &Path) -> Result<(), AlgoError> {
        let state: DdpgState = checkpoint::read_json(dir, "state.json")?;
        state.common.check(dir, &self.common_state())?;
        checkpoint::expect_equal(
            dir,
            "critic_hidden",
            &state.critic_hidden,
            &self.critic_hidden,
        )?;
        checkpoint::expect_equal(
            dir,
            "twin_critics",
            &state.twin_critics,
            &self.twin.is_some(),
        )?;
        let rng = state
            .common
            .rng
            .restore()
            .map_err(|e| error(dir, "state.json", e))?;
        let networks = [
            ("policy.safetensors", &mut self.actor),
            ("critic.safetensors", &mut self.critic),
            ("target_policy.safetensors", &mut self.target_actor),
            ("target_critic.safetensors", &mut self.target_critic),
        ];
        for (file, network) in networks {
            let tensors = checkpoint::read_tensors(dir, file, self.device)?;
            network.load(&tensors).map_err(|e| error(dir, file, e))?;
        }
        let file = "optimizer.safetensors";
        let tensors = checkpoint::read_tensors(dir, file, self.device)?;
        self.actor_optimizer
            .load_state("actor", &tensors)
            .map_err(|e| error(dir, file, e))?;
        self.critic_optimizer
            .load_state("critic", &tensors)
            .map_err(|e| error(dir, file, e))?;
        if let Some(twin) = &mut self.twin {
            twin.optimizer
                .load_state(TWIN_OPTIMIZER_PREFIX, &tensors)
                .map_err(|e| error(dir, file, e))?;
            for (file, network) in [
                (TWIN_CRITIC_FILE, &mut twin.critic),
                (TWIN_TARGET_FILE, &mut twin.target),
            ] {
                let tensors = checkpoint::read_tensors(dir, file, self.device)?;
                network.load(&tensors).map_err(|e| error(dir, file, e))?;
            }
        }
        let file = "normalizer.safetensors";
        let tensors = checkpoint::read_tensors(dir, file, Device::Cpu)?;
        self.normalizer
            .load(&tensors)
            .map_err(|e| error(dir, file, e))?;
        self.replay = ReplayBuffer::new(
            self.config.replay_capacity,
            self.observation_size,
            self.action_size,
        );
        if state.replay_included {
            let file = "replay.safetensors";
            let tensors = checkpoint::read_tensors(dir, file, Device::Cpu)?;
            self.replay
                .load(&tensors, state.replay_len, state.replay_position)
                .map_err(|e| error(dir, file, e))?;
        }
        self.rng = rng;
        self.budget = state.gradient_step_budget.parse::<f64>().map_err(|_| {
            error(
                dir,
                "state.json",
                format!(
                    "gradient_step_budget {:?} is not a number",
                    state.gradient_step_budget
                ),
            )
        })?;
        self.critic_steps = state.critic_steps;
        self.version = state.common.version;
        Ok(())
    }
}
