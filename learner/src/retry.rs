//! Bounded retries with exponential backoff for the learner's disk writes (checkpoints, the
//! metrics files): a passing failure (a network volume's hiccup, a remount) is ridden out, a
//! lasting one (disk full, a read-only volume) is given up after a few tries so that the
//! training loop can report it and go on.

use std::fmt::Display;
use std::time::Duration;

/// How often and how patiently to try.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Retry {
    /// Tries in all (at least one is made).
    pub attempts: u32,
    /// Wait after the first failed try; each later wait doubles.
    pub first_delay: Duration,
}

impl Retry {
    /// Runs `attempt` until it succeeds, fails with an error that `transient` says is not
    /// worth retrying, or has failed [`Self::attempts`] times; each failed try but the last is
    /// logged as a warning naming `what`. The last error when it never succeeded.
    pub fn run<T, E: Display>(
        &self,
        what: &str,
        transient: impl Fn(&E) -> bool,
        mut attempt: impl FnMut() -> Result<T, E>,
    ) -> Result<T, E> {
        let mut delay = self.first_delay;
        let mut tries = 1;
        loop {
            match attempt() {
                Ok(value) => return Ok(value),
                Err(e) if tries < self.attempts && transient(&e) => {
                    tracing::warn!(
                        "{what} failed (try {tries} of {}): {e}; trying again in {:.2} s",
                        self.attempts,
                        delay.as_secs_f64()
                    );
                    std::thread::sleep(delay);
                    delay = delay.saturating_mul(2);
                    tries += 1;
                }
                Err(e) => return Err(e),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const QUICK: Retry = Retry {
        attempts: 3,
        first_delay: Duration::from_millis(1),
    };

    #[test]
    fn a_passing_failure_is_ridden_out() {
        let mut failures = 2;
        let result = QUICK.run(
            "writing",
            |_: &String| true,
            || {
                if failures > 0 {
                    failures -= 1;
                    Err("disk busy".to_string())
                } else {
                    Ok(7)
                }
            },
        );
        assert_eq!(result, Ok(7));
    }

    #[test]
    fn a_lasting_failure_is_given_up_after_the_bounded_tries() {
        let mut tries = 0;
        let result: Result<(), String> = QUICK.run(
            "writing",
            |_| true,
            || {
                tries += 1;
                Err(format!("disk full ({tries})"))
            },
        );
        assert_eq!(result, Err("disk full (3)".to_string()));
        assert_eq!(tries, 3);
    }

    #[test]
    fn an_error_not_worth_retrying_is_returned_at_once() {
        let mut tries = 0;
        let result: Result<(), String> = QUICK.run(
            "writing",
            |e: &String| !e.contains("refused"),
            || {
                tries += 1;
                Err("refused: not finite".to_string())
            },
        );
        assert!(result.is_err());
        assert_eq!(tries, 1);
    }
}
