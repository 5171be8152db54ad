//! A batch of environments stepped together, with deterministic per-episode seeds and finished
//! episodes reset in place: what an actor calls.

use super::environment::{Environment, EpisodeStatus, StepResult};

/// The seed of one episode from (experiment seed, actor, env index, episode number): SplitMix64
/// finalisation of their combination, so every episode of a run is reproducible and no two
/// (actor, env, episode) triples share a stream.
pub fn episode_seed(experiment: u64, actor: u64, env: u64, episode: u64) -> u64 {
    let mut x = experiment;
    for part in [actor, env, episode] {
        x = splitmix64(x ^ splitmix64(part.wrapping_add(0x9E37_79B9_7F4A_7C15)));
    }
    x
}

/// SplitMix64's output function (Steele, Lea & Flood 2014).
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Per-env outcome of one batch step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchStep {
    /// The step's result (status before the automatic reset).
    pub result: StepResult,
    /// Return of the episode that just ended (undiscounted sum of total rewards), if one did.
    pub finished_return: Option<f64>,
    /// Length of that episode, steps.
    pub finished_length: usize,
}

/// M environments of one kind with flat observation, action and reward-term buffers.
///
/// After a step, `observations` holds the next observation of each env; when an episode ended,
/// `final_observations` holds its last observation (for bootstrapping a truncation) and
/// `observations` already the first of the next episode.
pub struct VectorEnv<E: Environment> {
    envs: Vec<E>,
    experiment_seed: u64,
    actor: u64,
    episodes: Vec<u64>,
    returns: Vec<f64>,
    lengths: Vec<usize>,
    /// Observations, env-major (M × observation size).
    pub observations: Vec<f64>,
    /// Last observations of the episodes that ended at the last step (rows of other envs are
    /// stale).
    pub final_observations: Vec<f64>,
    /// Reward terms of the last step, env-major (M × terms).
    pub reward_terms: Vec<f64>,
    /// Per-env result of the last step.
    pub steps: Vec<BatchStep>,
}

impl<E: Environment> VectorEnv<E> {
    /// A batch of `envs` for actor `actor` of the run seeded `experiment_seed`; every env is
    /// reset with its first episode's seed.
    pub fn new(envs: Vec<E>, experiment_seed: u64, actor: u64) -> Self {
        assert!(!envs.is_empty(), "a batch needs at least one environment");
        let obs = envs[0].observation_size();
        let terms = envs[0].reward_terms().len();
        let m = envs.len();
        let mut batch = Self {
            envs,
            experiment_seed,
            actor,
            episodes: vec![0; m],
            returns: vec![0.0; m],
            lengths: vec![0; m],
            observations: vec![0.0; m * obs],
            final_observations: vec![0.0; m * obs],
            reward_terms: vec![0.0; m * terms],
            steps: vec![
                BatchStep {
                    result: StepResult {
                        reward: 0.0,
                        status: EpisodeStatus::Running,
                    },
                    finished_return: None,
                    finished_length: 0,
                };
                m
            ],
        };
        for i in 0..m {
            let seed = batch.seed(i);
            batch.envs[i].reset(seed, &mut batch.observations[i * obs..(i + 1) * obs]);
        }
        batch
    }

    fn seed(&self, i: usize) -> u64 {
        episode_seed(self.experiment_seed, self.actor, i as u64, self.episodes[i])
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether the batch is empty (never: construction requires one env).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The environments.
    pub fn envs(&self) -> &[E] {
        &self.envs
    }

    /// Observation length of one env.
    pub fn observation_size(&self) -> usize {
        self.envs[0].observation_size()
    }

    /// Action length of one env.
    pub fn action_size(&self) -> usize {
        self.envs[0].action_space().len()
    }

    /// Steps every env with its row of `actions` (env-major, M × action size); finished
    /// episodes are reset with their next seed.
    pub fn step(&mut self, actions: &[f64]) {
        let obs = self.observation_size();
        let act = self.action_size();
        let terms = self.envs[0].reward_terms().len();
        for i in 0..self.envs.len() {
            let row = i * obs..(i + 1) * obs;
            let result = self.envs[i].step(
                &actions[i * act..(i + 1) * act],
                &mut self.observations[row.clone()],
                &mut self.reward_terms[i * terms..(i + 1) * terms],
            );
            self.returns[i] += result.reward;
            self.lengths[i] += 1;
            let mut step = BatchStep {
                result,
                finished_return: None,
                finished_length: 0,
            };
            if result.status.is_done() {
                step.finished_return = Some(self.returns[i]);
                step.finished_length = self.lengths[i];
                self.final_observations[row.clone()]
                    .copy_from_slice(&self.observations[row.clone()]);
                self.returns[i] = 0.0;
                self.lengths[i] = 0;
                self.episodes[i] += 1;
                let seed = self.seed(i);
                self.envs[i].reset(seed, &mut self.observations[row]);
            }
            self.steps[i] = step;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_differ_per_actor_env_and_episode_and_repeat() {
        let base = episode_seed(1, 0, 0, 0);
        assert_eq!(base, episode_seed(1, 0, 0, 0));
        let others = [
            episode_seed(2, 0, 0, 0),
            episode_seed(1, 1, 0, 0),
            episode_seed(1, 0, 1, 0),
            episode_seed(1, 0, 0, 1),
            episode_seed(1, 0, 1, 1),
        ];
        for (k, s) in others.iter().enumerate() {
            assert_ne!(*s, base, "case {k}");
        }
        assert_ne!(episode_seed(1, 1, 0, 0), episode_seed(1, 0, 1, 0));
    }
}
