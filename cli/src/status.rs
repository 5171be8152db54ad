//! `gait status`: a running learner's health (grpc.health.v1, as probes see it) and progress
//! (`GetStatus`): policy version, env steps, actors and each one's pace, returns, rejected,
//! stale and broken trajectory uploads; once, every few seconds (`--watch`), or as JSON for
//! scripts.

use std::time::Duration;

use anyhow::bail;
use gait_proto::v1::{ActorActivity, Status, StatusRequest};
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

use crate::args::StatusArgs;

/// The service name the learner reports health under.
const LEARNER_SERVICE: &str = "gait.v1.Learner";

/// Runs `gait status`.
pub fn run(args: &StatusArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let channel = crate::remote::connect(&args.learner, &args.credentials).await?;
        let health = health(channel.clone()).await?;
        if args.health {
            if health != ServingStatus::Serving {
                bail!(
                    "{LEARNER_SERVICE} at {} is {}",
                    args.learner,
                    health.as_str_name()
                );
            }
            println!("{LEARNER_SERVICE} at {}: SERVING", args.learner);
            return Ok(());
        }
        let mut client = crate::remote::learner(channel);
        let token = crate::remote::token(&args.credentials)?;
        loop {
            let request = crate::remote::authorized(StatusRequest {}, token.as_deref())?;
            let status = client
                .get_status(request)
                .await
                .map_err(|s| anyhow::anyhow!("GetStatus: {}: {}", s.code(), s.message()))?
                .into_inner();
            let dashboard = dashboard_url(&args.learner, status.dashboard_port);
            if args.json {
                println!("{}", json(&status, health, dashboard.as_deref()));
            } else {
                print!("{}", describe(&status, health, dashboard.as_deref()));
            }
            // The flag's range (0.1 to 86400 s) makes the duration valid.
            match args.watch {
                Some(seconds) => tokio::time::sleep(Duration::from_secs_f64(seconds)).await,
                None => return Ok(()),
            }
        }
    })
}

/// The health of the `Learner` service (NOT_SERVING once the run is over).
async fn health(channel: tonic::transport::Channel) -> anyhow::Result<ServingStatus> {
    let response = HealthClient::new(channel)
        .check(HealthCheckRequest {
            service: LEARNER_SERVICE.into(),
        })
        .await
        .map_err(|s| {
            anyhow::anyhow!("grpc.health.v1.Health/Check: {}: {}", s.code(), s.message())
        })?;
    Ok(ServingStatus::try_from(response.into_inner().status).unwrap_or(ServingStatus::Unknown))
}

/// The learner's live dashboard, `http://<the learner's host>:<its metrics port>/` (plain
/// HTTP, as its metrics endpoint), when it serves one.
fn dashboard_url(learner: &str, port: u32) -> Option<String> {
    if port == 0 {
        return None;
    }
    let rest = learner.split_once("://").map_or(learner, |(_, r)| r);
    let host = if rest.starts_with('[') {
        rest.split_inclusive(']').next().unwrap_or(rest)
    } else {
        rest.split([':', '/']).next().unwrap_or(rest)
    };
    Some(format!("http://{host}:{port}/"))
}

/// The status as a few lines for a person.
fn describe(s: &Status, health: ServingStatus, dashboard: Option<&str>) -> String {
    let budget = if s.budget_env_steps > 0 {
        format!(
            " of {} ({:.1} %)",
            s.budget_env_steps,
            100.0 * s.env_steps as f64 / s.budget_env_steps as f64
        )
    } else {
        String::new()
    };
    let terms: Vec<String> = s
        .reward_terms
        .iter()
        .zip(&s.mean_term_returns)
        .map(|(name, value)| format!("{name} {value:.2}"))
        .collect();
    let disk = if s.checkpoint_write_failures + s.refused_checkpoints + s.metrics_write_failures > 0
    {
        format!(
            "  disk faults: checkpoints not written {}, refused as not finite {}, metrics lines \
             not written {}\n",
            s.checkpoint_write_failures, s.refused_checkpoints, s.metrics_write_failures
        )
    } else {
        String::new()
    };
    format!(
        "{} [{}] policy version {}, {} env steps{budget}, {:.0} steps/s\n  \
         updates {}, episodes {}, actors streaming {} (registrations {})\n  \
         mean return {:.2} ({})\n  \
         chunks rejected {}, stale {}, broken streams {}, mean policy lag {:.2}\n{}{disk}{}",
        s.run_name,
        health.as_str_name(),
        s.policy_version,
        s.env_steps,
        s.env_steps_per_s,
        s.updates,
        s.episodes,
        s.actors,
        s.registrations,
        s.mean_return,
        terms.join(", "),
        s.rejected_chunks,
        s.stale_chunks,
        s.broken_streams,
        s.mean_policy_lag,
        s.actor_activity
            .iter()
            .map(describe_actor)
            .collect::<String>(),
        dashboard.map_or(String::new(), |url| format!("  dashboard: {url}\n")),
    )
}

/// One actor's pace as a line.
fn describe_actor(a: &ActorActivity) -> String {
    let last = if a.since_last_chunk_s < 0.0 {
        "no chunk yet".to_string()
    } else {
        format!("last chunk {:.1} s ago", a.since_last_chunk_s)
    };
    format!(
        "  actor {} '{}': {} envs, {} env steps, {:.0} steps/s (10 s), {last}, {} streams\n",
        a.actor_id, a.name, a.envs, a.env_steps, a.env_steps_per_s, a.uploads
    )
}

/// The status as one JSON object (one line) for scripts and tests.
fn json(s: &Status, health: ServingStatus, dashboard: Option<&str>) -> serde_json::Value {
    let terms: serde_json::Map<String, serde_json::Value> = s
        .reward_terms
        .iter()
        .zip(&s.mean_term_returns)
        .map(|(name, value)| (name.clone(), (*value).into()))
        .collect();
    serde_json::json!({
        "health": health.as_str_name(),
        "run_name": s.run_name,
        "policy_version": s.policy_version,
        "env_steps": s.env_steps,
        "budget_env_steps": s.budget_env_steps,
        "env_steps_per_s": s.env_steps_per_s,
        "updates": s.updates,
        "episodes": s.episodes,
        "actors": s.actors,
        "registrations": s.registrations,
        "mean_return": s.mean_return,
        "mean_term_returns": terms,
        "rejected_chunks": s.rejected_chunks,
        "stale_chunks": s.stale_chunks,
        "broken_streams": s.broken_streams,
        "mean_policy_lag": s.mean_policy_lag,
        "checkpoint_write_failures": s.checkpoint_write_failures,
        "refused_checkpoints": s.refused_checkpoints,
        "metrics_write_failures": s.metrics_write_failures,
        "dashboard_url": dashboard,
        "actor_activity": s.actor_activity.iter().map(|a| serde_json::json!({
            "actor_id": a.actor_id.to_string(),
            "name": a.name,
            "envs": a.envs,
            "env_steps": a.env_steps,
            "env_steps_per_s": a.env_steps_per_s,
            "since_last_chunk_s": (a.since_last_chunk_s >= 0.0).then_some(a.since_last_chunk_s),
            "registered_s": a.registered_s,
            "uploads": a.uploads,
        })).collect::<Vec<_>>(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dashboard_is_on_the_learners_host() {
        assert_eq!(
            dashboard_url("http://127.0.0.1:50051", 9090).as_deref(),
            Some("http://127.0.0.1:9090/")
        );
        assert_eq!(
            dashboard_url("https://learner.example:443/", 9090).as_deref(),
            Some("http://learner.example:9090/")
        );
        assert_eq!(
            dashboard_url("http://[::1]:50051", 81).as_deref(),
            Some("http://[::1]:81/")
        );
        assert_eq!(dashboard_url("http://x:1", 0), None);
    }

    #[test]
    fn each_actors_pace_is_a_line_and_a_json_object() {
        let actor = |id, since_last_chunk_s| ActorActivity {
            actor_id: id,
            name: format!("node-{id}"),
            envs: 8,
            env_steps: 4096,
            env_steps_per_s: 812.4,
            since_last_chunk_s,
            registered_s: 30.0,
            uploads: 1,
        };
        let status = Status {
            actor_activity: vec![actor(1 << 40, 0.25), actor(7, -1.0)],
            ..Status::default()
        };
        let text = describe(&status, ServingStatus::Serving, None);
        assert!(
            text.contains("actor 1099511627776 'node-1099511627776': 8 envs, 4096 env steps, 812 steps/s (10 s), last chunk 0.2 s ago, 1 streams"),
            "{text}"
        );
        assert!(
            text.contains("'node-7'") && text.contains("no chunk yet"),
            "{text}"
        );
        let json = json(&status, ServingStatus::Serving, None);
        let actors = json["actor_activity"].as_array().unwrap();
        assert_eq!(actors[0]["actor_id"], "1099511627776");
        assert!(actors[1]["since_last_chunk_s"].is_null());
    }
}
