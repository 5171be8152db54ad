//! `Evaluate`'s episodes: one evaluation at a time (a second concurrent call is refused with
//! RESOURCE_EXHAUSTED rather than queued, so cancel-and-retry cannot pile them up), on a
//! blocking thread that stops at the next environment step once its call is dropped (the
//! client went away, or `limits.evaluation_timeout_s` passed). The slot is held until the
//! thread has really stopped.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use gait_actor::evaluate::{EvaluateError, EvaluateOptions, evaluate_policy_until};
use gait_actor::policy::PolicyNetwork;
use gait_proto::v1::{EvaluateResponse, PolicyArchitecture, PolicyUpdate};
use sim_core::task::ScenarioConfig;
use tokio::sync::Semaphore;

use crate::metrics::Metrics;
use crate::wire::ServiceError;

/// The label of a refused concurrent evaluation in `gait_limit_refusals_total`.
const ONE_AT_A_TIME: &str = "evaluations";

/// What one evaluation runs.
pub struct EvaluationJob {
    /// The scenario.
    pub scenario: ScenarioConfig,
    /// The policy network's shape.
    pub architecture: PolicyArchitecture,
    /// The policy's weights.
    pub update: Arc<PolicyUpdate>,
    /// Episodes, duration, seed, trajectory.
    pub options: EvaluateOptions,
}

/// The one evaluation slot.
pub struct Evaluator {
    slot: Arc<Semaphore>,
    metrics: Arc<Metrics>,
}

/// The slot of a running evaluation, counted in `gait_evaluations_running` until dropped.
struct Running {
    _permit: tokio::sync::OwnedSemaphorePermit,
    metrics: Arc<Metrics>,
}

impl Drop for Running {
    fn drop(&mut self) {
        self.metrics
            .evaluations_running
            .fetch_sub(1, Ordering::Relaxed);
    }
}

/// Sets the flag when dropped: the call's future is gone, finished or not.
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

impl Evaluator {
    /// A free slot; cancelled evaluations are counted in `metrics`.
    pub fn new(metrics: Arc<Metrics>) -> Self {
        Self {
            slot: Arc::new(Semaphore::new(1)),
            metrics,
        }
    }

    /// Runs `job` when no other evaluation runs (else RESOURCE_EXHAUSTED); dropping the
    /// returned future stops it.
    pub async fn run(&self, job: EvaluationJob) -> Result<EvaluateResponse, ServiceError> {
        let Ok(permit) = Arc::clone(&self.slot).try_acquire_owned() else {
            self.metrics.refuse_by_limit(ONE_AT_A_TIME);
            return Err(ServiceError::EvaluationBusy);
        };
        self.metrics
            .evaluations_running
            .fetch_add(1, Ordering::Relaxed);
        let running = Running {
            _permit: permit,
            metrics: Arc::clone(&self.metrics),
        };
        let cancel = Arc::new(AtomicBool::new(false));
        let _stop_when_dropped = CancelOnDrop(Arc::clone(&cancel));
        let metrics = Arc::clone(&self.metrics);
        tokio::task::spawn_blocking(move || {
            let _slot = running;
            let mut policy = PolicyNetwork::from_update(&job.architecture, &job.update)
                .map_err(|e| ServiceError::Evaluation(format!("the current policy: {e}")))?;
            match evaluate_policy_until(&job.scenario, &mut policy, &job.options, &cancel) {
                Ok(response) => Ok(response),
                Err(EvaluateError::Cancelled { steps }) => {
                    metrics
                        .evaluations_cancelled
                        .fetch_add(1, Ordering::Relaxed);
                    tracing::info!("an evaluation stopped after {steps} steps: its call ended");
                    Err(ServiceError::Evaluation(format!(
                        "evaluation cancelled after {steps} steps"
                    )))
                }
                Err(e) => Err(ServiceError::Evaluation(format!("evaluation: {e}"))),
            }
        })
        .await
        .map_err(|e| ServiceError::Evaluation(format!("evaluation failed: {e}")))?
    }
}
