//! The wire boundary: the one module that turns `gait.v1` messages into the learner's domain
//! types and back. Inbound, a `TrajectoryChunk` becomes a checked [`Trajectory`] (or a
//! [`Rejection`] naming the field); outbound, a [`PolicySnapshot`] becomes a `PolicyUpdate`,
//! a [`PolicyShape`] a `PolicyArchitecture`, an [`AlgorithmConfig`] the spec's algorithm and
//! exploration; and every error the service answers with is a [`ServiceError`], mapped to its
//! `tonic::Status` in one exhaustive `match`. Algorithms, the training queue and checkpoints
//! see only the domain types. [`validate`] checks each chunk against the spec and the
//! learner's state.

use gait_proto::chunk::ChunkOrigin;
use gait_proto::v1 as pb;

pub mod validate;

use crate::algo::{Activation, AlgorithmConfig, PolicyShape, PolicySnapshot};
use crate::trajectory::{EpisodeSummary, Trajectory, TrajectoryParts};
pub use validate::{ChunkBounds, ChunkShape, ChunkSpec, Reason, Rejection, RunLedger};

/// The checked trajectory of `chunk`: its contents are checked against `spec` (lengths,
/// finite values, flags, value bounds, episode summaries, rewards as the combination of their
/// terms) and its vectors moved, not copied.
pub fn decode_trajectory(
    chunk: pb::TrajectoryChunk,
    spec: &ChunkSpec,
) -> Result<Trajectory, Rejection> {
    validate::check_contents(spec, &chunk)?;
    let origin = ChunkOrigin::of(&chunk);
    let episodes = chunk
        .episodes
        .into_iter()
        .map(|e| EpisodeSummary {
            total_return: e.total_return,
            length: e.length,
            term_returns: e.term_returns,
            end: e.end,
        })
        .collect();
    let parts = TrajectoryParts {
        observations: chunk.observations,
        actions: chunk.actions,
        log_probs: chunk.log_probs,
        rewards: chunk.rewards,
        reward_terms: chunk.reward_terms,
        terminated: chunk.terminated,
        truncated: chunk.truncated,
        truncated_observations: chunk.truncated_observations,
    };
    Ok(Trajectory::from_checked(
        spec.shape.layout,
        origin,
        parts,
        episodes,
    ))
}

/// The `gait.v1.PolicyUpdate` of a published policy.
pub fn policy_update(policy: &PolicySnapshot) -> pb::PolicyUpdate {
    pb::PolicyUpdate {
        version: policy.version,
        weights: policy
            .tensors
            .iter()
            .map(|t| pb::Tensor {
                name: t.name.clone(),
                shape: t.shape.iter().map(|&d| d as u32).collect(),
                data: t.data.clone(),
            })
            .collect(),
        normalizer: Some(pb::ObservationNormalizer {
            mean: policy.normalizer.mean.clone(),
            std: policy.normalizer.std.clone(),
            clip: policy.normalizer.clip,
        }),
    }
}

/// The `gait.v1.PolicyArchitecture` of a policy shape.
pub fn policy_architecture(shape: &PolicyShape) -> pb::PolicyArchitecture {
    let activation = match shape.activation {
        Activation::Tanh => pb::Activation::Tanh,
        Activation::Relu => pb::Activation::Relu,
    };
    pb::PolicyArchitecture {
        observation_size: shape.observation_size as u32,
        action_size: shape.action_size as u32,
        hidden: shape.hidden.iter().map(|&h| h as u32).collect(),
        activation: activation as i32,
        tanh_output: shape.tanh_output,
    }
}

/// The spec's `algorithm` of a configuration.
pub fn algorithm(config: &AlgorithmConfig) -> pb::Algorithm {
    match config {
        AlgorithmConfig::Ppo(_) => pb::Algorithm::Ppo,
        AlgorithmConfig::Ddpg(_) => pb::Algorithm::Ddpg,
    }
}

/// The behaviour-policy noise the actors apply (`gait.v1.ExperimentSpec.exploration`).
pub fn exploration(config: &AlgorithmConfig) -> pb::Exploration {
    use pb::exploration::Noise;
    let noise = match config {
        AlgorithmConfig::Ppo(_) => Noise::Gaussian(pb::GaussianPolicy {}),
        AlgorithmConfig::Ddpg(c) => Noise::OrnsteinUhlenbeck(pb::OrnsteinUhlenbeck {
            theta: c.ou_theta,
            sigma: c.ou_sigma,
            random_steps: c.random_steps,
        }),
    };
    pb::Exploration { noise: Some(noise) }
}

/// Every error the learner's service answers a call with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServiceError {
    /// A chunk failed validation.
    #[error("{}", .0.message)]
    Rejected(Rejection),
    /// The caller speaks another protocol version.
    #[error(
        "protocol_version: this learner speaks gait.v1 protocol version {ours}, the caller \
         {theirs}"
    )]
    ProtocolVersion {
        /// This build's.
        ours: u32,
        /// The caller's.
        theirs: u32,
    },
    /// A request field is out of range.
    #[error("{field}: {message}")]
    InvalidRequest {
        /// The field.
        field: &'static str,
        /// Expected and received.
        message: String,
    },
    /// The call lacks the token or carries a wrong one.
    #[error("{0}")]
    Unauthenticated(&'static str),
    /// The run is over or the learner is shutting down.
    #[error("{0}")]
    Unavailable(&'static str),
    /// An evaluation failed inside the learner.
    #[error("{0}")]
    Evaluation(String),
    /// A bounded resource is at its limit (connections, streams, registrations).
    #[error("{what}: the limit of {limit} is reached ({key})")]
    Limit {
        /// What is counted.
        what: &'static str,
        /// The limit.
        limit: u64,
        /// The config key that sets it.
        key: &'static str,
    },
    /// A trajectory stream sent nothing for the idle-stream timeout.
    #[error(
        "no chunk for {seconds} s (limits.idle_stream_timeout_s): the stream is closed; open a new \
         one to go on"
    )]
    IdleStream {
        /// The timeout, s.
        seconds: f64,
    },
    /// A unary call ran past its deadline.
    #[error("the call ran past its deadline of {seconds} s ({key})")]
    Deadline {
        /// The deadline, s.
        seconds: f64,
        /// The config key that sets it.
        key: &'static str,
    },
    /// An evaluation is running already.
    #[error(
        "another evaluation is running: the learner runs one at a time; retry when it has ended"
    )]
    EvaluationBusy,
}

impl From<Rejection> for ServiceError {
    fn from(rejection: Rejection) -> Self {
        Self::Rejected(rejection)
    }
}

impl From<ServiceError> for tonic::Status {
    fn from(error: ServiceError) -> Self {
        use tonic::Code;
        let code = match &error {
            ServiceError::Rejected(rejection) => rejection_code(rejection.reason),
            ServiceError::ProtocolVersion { .. } => Code::FailedPrecondition,
            ServiceError::InvalidRequest { .. } => Code::InvalidArgument,
            ServiceError::Unauthenticated(_) => Code::Unauthenticated,
            ServiceError::Unavailable(_) => Code::Unavailable,
            ServiceError::Evaluation(_) => Code::Internal,
            ServiceError::Limit { .. } | ServiceError::EvaluationBusy => Code::ResourceExhausted,
            ServiceError::IdleStream { .. } | ServiceError::Deadline { .. } => {
                Code::DeadlineExceeded
            }
        };
        let status = tonic::Status::new(code, error.to_string());
        match error {
            ServiceError::Rejected(Rejection {
                reason: Reason::UnknownActor,
                ..
            }) => gait_proto::credential::register_again(status),
            _ => status,
        }
    }
}

/// The gRPC code a chunk rejected for `reason` ends its stream with: INVALID_ARGUMENT for a
/// malformed chunk, FAILED_PRECONDITION when the chunk is well formed but does not fit the
/// learner's state (unknown actor or run, a replayed or skipped sequence, a version from the
/// future; an unknown actor's refusal is marked to register again), UNAUTHENTICATED without
/// the actor's secret, PERMISSION_DENIED for another actor's chunk.
pub fn rejection_code(reason: Reason) -> tonic::Code {
    use tonic::Code;
    match reason {
        Reason::UnknownActor
        | Reason::UnknownRun
        | Reason::Replayed
        | Reason::SequenceGap
        | Reason::FutureVersion => Code::FailedPrecondition,
        Reason::ActorSecret => Code::Unauthenticated,
        Reason::ActorMismatch => Code::PermissionDenied,
        Reason::EnvIndex
        | Reason::Steps
        | Reason::Shape
        | Reason::NonFinite
        | Reason::Flags
        | Reason::ObservationBound
        | Reason::ActionBound
        | Reason::LogProbBound
        | Reason::RewardTermBound
        | Reason::RewardMismatch
        | Reason::EpisodeCount
        | Reason::EpisodeEnd
        | Reason::EpisodeLength
        | Reason::EpisodeReturn
        | Reason::Decode => Code::InvalidArgument,
    }
}
