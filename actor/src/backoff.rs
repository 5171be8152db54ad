//! Reconnection delays: exponential backoff with full jitter (the delay before attempt n is
//! uniform in [0, min(cap, base·2ⁿ)]), so many actors losing the same learner do not return in
//! lockstep, and a learner that keeps failing them is not hammered.

use std::time::Duration;

use rand::RngExt;

/// Backoff parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BackoffConfig {
    /// Upper bound of the first delay.
    pub base: Duration,
    /// Largest upper bound.
    pub cap: Duration,
    /// A session that lasted at least this long counts as healthy: the next failure starts
    /// again from `base`.
    pub healthy_after: Duration,
}

impl Default for BackoffConfig {
    /// 0.2 s doubling to a 10 s cap; sessions of 10 s or more reset it.
    fn default() -> Self {
        Self {
            base: Duration::from_millis(200),
            cap: Duration::from_secs(10),
            healthy_after: Duration::from_secs(10),
        }
    }
}

/// The state of a backoff sequence.
#[derive(Debug, Clone)]
pub struct Backoff {
    config: BackoffConfig,
    failures: u32,
}

impl Backoff {
    /// A sequence at its start.
    pub fn new(config: BackoffConfig) -> Self {
        Self {
            config,
            failures: 0,
        }
    }

    /// The delay before the next attempt after a session that lasted `session` (zero when the
    /// attempt failed before a session began).
    pub fn next_delay(&mut self, session: Duration) -> Duration {
        if session >= self.config.healthy_after {
            self.failures = 0;
        }
        let bound = self
            .config
            .base
            .saturating_mul(1u32 << self.failures.min(20))
            .min(self.config.cap);
        self.failures = self.failures.saturating_add(1);
        bound.mul_f64(rand::rng().random::<f64>())
    }
}
