//! Training in one process, without gRPC: the actor's own [`Rollout`] (the code every
//! `gait-actor` runs) and an [`Algorithm`] in lockstep, every chunk passing the same wire
//! boundary ([`crate::wire`]) as over the network, with zero policy lag. The learning checks
//! and the algorithm tests drive it.

use gait_actor::{PolicyNetwork, Rollout};
use gait_proto::v1::{ExperimentSpec, TrajectoryChunk};

use crate::algo::{Algorithm, AlgorithmConfig, UpdateStats};
use crate::config::ResolvedScenario;
use crate::trajectory::Trajectory;
use crate::wire::{self, ChunkSpec};

/// What [`InProcess::new`] needs.
#[derive(Debug, Clone)]
pub struct InProcessOptions {
    /// A built-in scenario name or a scenario file.
    pub scenario: String,
    /// Environments of the one actor.
    pub envs: u32,
    /// Steps per chunk (T).
    pub chunk_steps: u32,
    /// The experiment seed (episode seeds and exploration streams).
    pub seed: u64,
}

/// One actor's rollout feeding one algorithm.
pub struct InProcess {
    rollout: Rollout,
    chunks: ChunkSpec,
}

/// Where an in-process run stands after an update.
#[derive(Debug, Clone)]
pub struct Progress {
    /// Environment steps collected so far.
    pub env_steps: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Mean return of the episodes finished since the previous report (`None` if none).
    pub mean_return: Option<f64>,
    /// Wall time since the start, s.
    pub elapsed_s: f64,
    /// The update just made.
    pub update: UpdateStats,
}

impl InProcess {
    /// The rollout of `options` acting with `algorithm`'s current policy, under the spec the
    /// learner would hand an actor (actor id 1).
    pub fn new(
        options: &InProcessOptions,
        config: &AlgorithmConfig,
        algorithm: &dyn Algorithm,
    ) -> anyhow::Result<Self> {
        let scenario = ResolvedScenario::load(&options.scenario)?;
        let env = scenario.build()?;
        let spec = ExperimentSpec {
            protocol_version: gait_proto::PROTOCOL_VERSION,
            run_name: "in-process".into(),
            actor_id: 1,
            experiment_seed: options.seed,
            envs: options.envs,
            scenario_toml: scenario.text.clone(),
            files: Vec::new(),
            policy: Some(wire::policy_architecture(&algorithm.architecture())),
            algorithm: wire::algorithm(config) as i32,
            chunk_steps: options.chunk_steps,
            exploration: Some(wire::exploration(config)),
            // No service in between: nothing to present a secret to.
            actor_secret: String::new(),
        };
        let rollout = Rollout::new(&spec, options.envs as usize, policy_network(algorithm)?)?;
        Ok(Self {
            rollout,
            chunks: ChunkSpec::new(&env, config, options.chunk_steps),
        })
    }

    /// One chunk per environment as the actor sends it, acted by the rollout's current policy.
    pub fn collect_chunks(&mut self) -> Vec<TrajectoryChunk> {
        let mut chunks = Vec::with_capacity(self.rollout.envs());
        while chunks.len() < self.rollout.envs() {
            self.rollout.step(&mut chunks);
        }
        chunks
    }

    /// `chunk` through the wire boundary, as the learner's service decodes it.
    pub fn decode(&self, chunk: TrajectoryChunk) -> Result<Trajectory, wire::Rejection> {
        wire::decode_trajectory(chunk, &self.chunks)
    }

    /// One chunk per environment, decoded at the wire boundary.
    pub fn collect(&mut self) -> Vec<Trajectory> {
        self.collect_chunks()
            .into_iter()
            .map(|chunk| {
                self.decode(chunk)
                    .expect("the actor's rollout writes chunks in the wire layout")
            })
            .collect()
    }

    /// Makes `algorithm`'s current policy act from the next chunk on.
    pub fn follow(&mut self, algorithm: &dyn Algorithm) -> anyhow::Result<()> {
        self.rollout.set_policy(policy_network(algorithm)?)?;
        Ok(())
    }

    /// Alternates collection and updates until `env_steps` steps are collected, calling
    /// `on_update` with the progress and the algorithm after each update; returns the steps
    /// collected.
    pub fn train(
        &mut self,
        algorithm: &mut dyn Algorithm,
        env_steps: u64,
        mut on_update: impl FnMut(&Progress, &dyn Algorithm),
    ) -> anyhow::Result<u64> {
        let start = std::time::Instant::now();
        let (mut steps, mut episodes) = (0u64, 0u64);
        let mut returns = Vec::new();
        while steps < env_steps {
            for trajectory in self.collect() {
                steps += trajectory.steps() as u64;
                episodes += trajectory.episodes().len() as u64;
                returns.extend(trajectory.episodes().iter().map(|e| e.total_return));
                algorithm.ingest(trajectory);
            }
            while algorithm.ready() {
                let update = algorithm.update();
                let mean_return = (!returns.is_empty())
                    .then(|| returns.iter().sum::<f64>() / returns.len() as f64);
                returns.clear();
                let progress = Progress {
                    env_steps: steps,
                    episodes,
                    mean_return,
                    elapsed_s: start.elapsed().as_secs_f64(),
                    update,
                };
                on_update(&progress, algorithm);
            }
            self.follow(algorithm)?;
        }
        Ok(steps)
    }
}

/// The actors' plain-Rust network of `algorithm`'s current policy, as received over the wire.
pub fn policy_network(algorithm: &dyn Algorithm) -> anyhow::Result<PolicyNetwork> {
    Ok(PolicyNetwork::from_update(
        &wire::policy_architecture(&algorithm.architecture()),
        &wire::policy_update(&algorithm.policy()),
    )?)
}
