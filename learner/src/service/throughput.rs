//! Each actor's pace: the env steps of its accepted chunks, in total and over a sliding
//! window, so the dashboard and `gait status` can show which actor is slow (a busy node, a
//! throttled container) beside the run's total rate.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// The window the rate is taken over: long enough to hold several chunks of a slow actor
/// (a chunk is one environment's T steps, 64–256 at a few hundred env steps/s), short enough
/// that a stalled actor reads as stalled within seconds.
pub const RATE_WINDOW: Duration = Duration::from_secs(10);

/// Env steps of one actor's accepted chunks: the total and the recent arrivals.
#[derive(Debug)]
pub struct ActorSteps {
    since: Instant,
    total: u64,
    /// (arrival, env steps) of the chunks of the last [`RATE_WINDOW`], oldest first.
    recent: VecDeque<(Instant, u64)>,
    last_chunk: Option<Instant>,
}

impl ActorSteps {
    /// No steps yet; the rate counts from `since` (the registration) until a window has passed.
    pub fn new(since: Instant) -> Self {
        Self {
            since,
            total: 0,
            recent: VecDeque::new(),
            last_chunk: None,
        }
    }

    /// Counts a chunk of `steps` env steps accepted at `now`.
    pub fn record(&mut self, now: Instant, steps: u64) {
        self.total += steps;
        self.recent.push_back((now, steps));
        self.last_chunk = Some(now);
        self.forget_before(now);
    }

    /// Env steps accepted in all.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Env steps per second over the last [`RATE_WINDOW`] (or since the registration, when
    /// that is shorter); 0 before the first chunk.
    pub fn per_second(&mut self, now: Instant) -> f64 {
        self.forget_before(now);
        let span = now.duration_since(self.since).min(RATE_WINDOW);
        if span.is_zero() {
            return 0.0;
        }
        let steps: u64 = self.recent.iter().map(|&(_, s)| s).sum();
        steps as f64 / span.as_secs_f64()
    }

    /// Time since the last accepted chunk, `None` before the first.
    pub fn since_last_chunk(&self, now: Instant) -> Option<Duration> {
        self.last_chunk.map(|t| now.duration_since(t))
    }

    fn forget_before(&mut self, now: Instant) {
        while let Some(&(at, _)) = self.recent.front() {
            if now.duration_since(at) < RATE_WINDOW {
                break;
            }
            self.recent.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_is_the_window_steps_over_the_window_and_decays_when_the_actor_stalls() {
        let start = Instant::now();
        let mut steps = ActorSteps::new(start);
        assert_eq!(steps.per_second(start), 0.0);
        assert_eq!(steps.since_last_chunk(start), None);
        // 512 steps every half second for 20 s: 1024 steps/s.
        for k in 1..=40 {
            steps.record(start + Duration::from_millis(500 * k), 512);
        }
        let end = start + Duration::from_secs(20);
        assert_eq!(steps.total(), 40 * 512);
        assert!(
            (steps.per_second(end) - 1024.0).abs() < 60.0,
            "{}",
            steps.per_second(end)
        );
        // Early on the span is the time since the registration, not the whole window.
        let mut young = ActorSteps::new(start);
        young.record(start + Duration::from_secs(1), 500);
        assert!((young.per_second(start + Duration::from_secs(2)) - 250.0).abs() < 1e-9);
        // Stalled: half the window later half the rate, a window later none.
        assert!((steps.per_second(end + RATE_WINDOW / 2) - 512.0).abs() < 60.0);
        assert_eq!(steps.per_second(end + RATE_WINDOW), 0.0);
        assert_eq!(steps.since_last_chunk(end + RATE_WINDOW), Some(RATE_WINDOW));
        assert_eq!(steps.total(), 40 * 512);
    }
}
