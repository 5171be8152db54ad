//! The bounds of the learner's service, the `[limits]` section of the experiment config: what
//! any number of clients holding the token can take of it (connections, calls, registrations,
//! environments, streams, time). Every key has a default; each refusal or cut is counted in
//! `gait_limit_refusals_total{limit="limits.<key>"}`.
//!
//! ```toml
//! [limits]
//! max_actors = 64
//! actor_expiry_s = 120.0
//! ```

use std::time::Duration;

use serde::Deserialize;

use crate::config::{ConfigError, MAX_ENVS_PER_ACTOR};

/// Longest time any of the section's durations may be, s (a day).
const MAX_SECONDS: f64 = 86_400.0;

/// `[limits]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// TCP connections served at once; one more is closed as soon as it is accepted. Default
    /// 64.
    pub max_connections: usize,
    /// Calls one connection runs at once; more wait for one of them to end. Default 16.
    pub max_calls_per_connection: usize,
    /// Live registrations (actors not expired); one more `Register` ends RESOURCE_EXHAUSTED.
    /// Default 256.
    pub max_actors: usize,
    /// Environments granted to one actor; a request for more is granted this many (at most
    /// 4096, and at least `experiment.envs_per_actor`). Default 256.
    pub max_envs_per_actor: u32,
    /// Trajectory streams open at once, all actors together; one more ends
    /// RESOURCE_EXHAUSTED. Default 64.
    pub max_upload_streams: usize,
    /// Trajectory streams one actor holds open at once, and policy streams likewise; one more
    /// ends RESOURCE_EXHAUSTED. Default 2.
    pub max_streams_per_actor: usize,
    /// An actor with no open stream and no upload for this long, s, is forgotten: its secret
    /// stops working and it registers again. Default 300.
    pub actor_expiry_s: f64,
    /// A trajectory stream that sends no chunk for this long, s, is ended with
    /// DEADLINE_EXCEEDED. Default 60.
    pub idle_stream_timeout_s: f64,
    /// Deadline of `Register` and `GetStatus`, s (from the call's start, its request read
    /// included). Default 30.
    pub request_timeout_s: f64,
    /// Deadline of `Evaluate`, s: the evaluation stops there. Default 600.
    pub evaluation_timeout_s: f64,
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            max_connections: 64,
            max_calls_per_connection: 16,
            max_actors: 256,
            max_envs_per_actor: 256,
            max_upload_streams: 64,
            max_streams_per_actor: 2,
            actor_expiry_s: 300.0,
            idle_stream_timeout_s: 60.0,
            request_timeout_s: 30.0,
            evaluation_timeout_s: 600.0,
        }
    }
}

impl LimitsConfig {
    /// Checks every key's range; the error names the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let counts: [(&'static str, usize, usize); 5] = [
            ("limits.max_connections", self.max_connections, 65_536),
            (
                "limits.max_calls_per_connection",
                self.max_calls_per_connection,
                1024,
            ),
            ("limits.max_actors", self.max_actors, 1_000_000),
            ("limits.max_upload_streams", self.max_upload_streams, 65_536),
            (
                "limits.max_streams_per_actor",
                self.max_streams_per_actor,
                1024,
            ),
        ];
        for (key, value, max) in counts {
            if !(1..=max).contains(&value) {
                return Err(invalid(key, format!("must lie in 1..={max}, got {value}")));
            }
        }
        if !(1..=MAX_ENVS_PER_ACTOR).contains(&self.max_envs_per_actor) {
            return Err(invalid(
                "limits.max_envs_per_actor",
                format!(
                    "must lie in 1..={MAX_ENVS_PER_ACTOR}, got {}",
                    self.max_envs_per_actor
                ),
            ));
        }
        let durations = [
            ("limits.actor_expiry_s", self.actor_expiry_s),
            ("limits.idle_stream_timeout_s", self.idle_stream_timeout_s),
            ("limits.request_timeout_s", self.request_timeout_s),
            ("limits.evaluation_timeout_s", self.evaluation_timeout_s),
        ];
        for (key, value) in durations {
            if !(value.is_finite() && value > 0.0 && value <= MAX_SECONDS) {
                return Err(invalid(
                    key,
                    format!("must be > 0 and at most {MAX_SECONDS} s, got {value}"),
                ));
            }
        }
        Ok(())
    }

    /// `actor_expiry_s` as a duration.
    pub fn actor_expiry(&self) -> Duration {
        Duration::from_secs_f64(self.actor_expiry_s)
    }

    /// `idle_stream_timeout_s` as a duration.
    pub fn idle_stream_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.idle_stream_timeout_s)
    }

    /// `request_timeout_s` as a duration.
    pub fn request_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.request_timeout_s)
    }

    /// `evaluation_timeout_s` as a duration.
    pub fn evaluation_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.evaluation_timeout_s)
    }
}

fn invalid(key: &'static str, message: String) -> ConfigError {
    ConfigError::Invalid { key, message }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_each_bad_value_names_its_key() {
        LimitsConfig::default().validate().unwrap();
        type Spoil = fn(&mut LimitsConfig);
        let cases: [(Spoil, &str); 9] = [
            (|l| l.max_connections = 0, "limits.max_connections"),
            (
                |l| l.max_calls_per_connection = 5000,
                "limits.max_calls_per_connection",
            ),
            (|l| l.max_actors = 0, "limits.max_actors"),
            (|l| l.max_envs_per_actor = 4097, "limits.max_envs_per_actor"),
            (|l| l.max_upload_streams = 0, "limits.max_upload_streams"),
            (
                |l| l.max_streams_per_actor = 0,
                "limits.max_streams_per_actor",
            ),
            (|l| l.actor_expiry_s = 0.0, "limits.actor_expiry_s"),
            (
                |l| l.idle_stream_timeout_s = f64::INFINITY,
                "limits.idle_stream_timeout_s",
            ),
            (
                |l| l.evaluation_timeout_s = 1e30,
                "limits.evaluation_timeout_s",
            ),
        ];
        for (spoil, key) in cases {
            let mut limits = LimitsConfig::default();
            spoil(&mut limits);
            let error = limits.validate().unwrap_err().to_string();
            assert!(error.starts_with(key), "{key}: {error}");
        }
    }
}
