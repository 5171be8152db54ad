//! The live registrations: each actor's secret, granted environments, runs (across all its
//! streams) and open streams, and when it was last heard from. An actor with no open stream
//! and no upload for `limits.actor_expiry_s` is forgotten: its secret stops working, and it
//! registers again. Each registration also keeps its pace ([`ActorSteps`]): what
//! [`ActorRegistry::activity`] reports per actor to `GetStatus` and the dashboard.
//!
//! The secret is 256 bits from the operating system's generator, kept here and compared in
//! constant time. (A signed actor id would spare the table of secrets, but the table is
//! needed anyway for runs, streams and expiry; a random secret needs no key to keep out of
//! the run directory, and forgetting the actor revokes it.)

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use gait_proto::chunk::ChunkOrigin;
use rand::TryRng;
use rand::rngs::SysRng;
use subtle::ConstantTimeEq;

use crate::metrics::Metrics;
use crate::service::throughput::ActorSteps;
use crate::wire::ServiceError;
use crate::wire::validate::{self, Rejection, RunLedger};

/// The streams an actor holds, each bounded per actor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamKind {
    /// `StreamTrajectories`.
    Upload,
    /// `WatchPolicy`.
    Watch,
}

impl StreamKind {
    fn what(self) -> &'static str {
        match self {
            Self::Upload => "trajectory streams of one actor",
            Self::Watch => "policy streams of one actor",
        }
    }
}

/// Characters of an actor's name kept (the rest of a longer name is cut off).
pub const MAX_NAME_CHARS: usize = 64;

/// One live registration.
#[derive(Debug)]
struct Actor {
    /// The name it registered with (at most [`MAX_NAME_CHARS`]).
    name: String,
    envs: u32,
    /// 64 lowercase hex digits.
    secret: String,
    runs: RunLedger,
    uploads: usize,
    watches: usize,
    last_seen: Instant,
    registered: Instant,
    steps: ActorSteps,
}

impl Actor {
    fn expired(&self, now: Instant, expiry: Duration) -> bool {
        self.uploads == 0 && self.watches == 0 && now.duration_since(self.last_seen) >= expiry
    }

    fn streams(&mut self, kind: StreamKind) -> &mut usize {
        match kind {
            StreamKind::Upload => &mut self.uploads,
            StreamKind::Watch => &mut self.watches,
        }
    }
}

/// The bounds of the registry (from `[limits]`).
#[derive(Debug, Clone, Copy)]
pub struct RegistryLimits {
    /// Live registrations.
    pub max_actors: usize,
    /// Open streams of each kind per actor.
    pub max_streams_per_actor: usize,
    /// Time without a stream or upload after which an actor is forgotten.
    pub expiry: Duration,
}

/// The live registrations (shared by the service's calls).
pub struct ActorRegistry {
    actors: Mutex<HashMap<u64, Actor>>,
    limits: RegistryLimits,
    /// High 32 bits of the ids of this learner start.
    epoch: u64,
    next_serial: AtomicU64,
    metrics: Arc<Metrics>,
}

/// A stream an actor holds open: it keeps the actor from expiring, and counts against its
/// streams until dropped.
pub struct StreamLease {
    registry: Arc<ActorRegistry>,
    actor_id: u64,
    envs: u32,
    kind: StreamKind,
}

impl StreamLease {
    /// The actor whose secret the stream carries.
    pub fn actor_id(&self) -> u64 {
        self.actor_id
    }

    /// Environments granted to the actor.
    pub fn envs(&self) -> u32 {
        self.envs
    }
}

impl Drop for StreamLease {
    fn drop(&mut self) {
        let mut actors = lock(&self.registry.actors);
        if let Some(actor) = actors.get_mut(&self.actor_id) {
            let open = actor.streams(self.kind);
            *open = open.saturating_sub(1);
            actor.last_seen = Instant::now();
        }
    }
}

/// One live registration's pace, as `GetStatus` and the dashboard's `/actors.json` report it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ActorActivity {
    /// The actor id (a decimal string in JSON: ids pass 2^53, beyond JavaScript's integers).
    #[serde(serialize_with = "decimal_string")]
    pub actor_id: u64,
    /// The name it registered with (`gait-actor --name`, by default host and process).
    pub name: String,
    /// Environments granted.
    pub envs: u32,
    /// Env steps of its accepted chunks (stale ones included), this registration in total.
    pub env_steps: u64,
    /// Env steps per second of its accepted chunks over the last
    /// [`RATE_WINDOW`](crate::service::throughput::RATE_WINDOW).
    pub env_steps_per_s: f64,
    /// Seconds since its last accepted chunk (`None` before the first).
    pub since_last_chunk_s: Option<f64>,
    /// Seconds since it registered.
    pub registered_s: f64,
    /// Open trajectory streams.
    pub uploads: usize,
}

/// A new registration's id and secret.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Registration {
    /// The actor id.
    pub actor_id: u64,
    /// Its secret, 64 hex digits.
    pub secret: String,
}

impl ActorRegistry {
    /// An empty registry handing out ids with `epoch` in their high 32 bits.
    pub fn new(limits: RegistryLimits, epoch: u64, metrics: Arc<Metrics>) -> Self {
        Self {
            actors: Mutex::new(HashMap::new()),
            limits,
            epoch,
            next_serial: AtomicU64::new(1),
            metrics,
        }
    }

    /// Registers an actor called `name` granted `envs` environments (after forgetting the
    /// expired ones); RESOURCE_EXHAUSTED at `limits.max_actors` live registrations.
    pub fn register(&self, name: &str, envs: u32) -> Result<Registration, ServiceError> {
        let mut actors = lock(&self.actors);
        self.forget_expired(&mut actors, Instant::now());
        if actors.len() >= self.limits.max_actors {
            return Err(ServiceError::Limit {
                what: "live registered actors",
                limit: self.limits.max_actors as u64,
                key: "limits.max_actors",
            });
        }
        let secret = new_secret().map_err(|_| {
            ServiceError::Unavailable("the operating system's random number generator failed")
        })?;
        let serial = self.next_serial.fetch_add(1, Ordering::Relaxed);
        let actor_id = (self.epoch << 32) | (serial & 0xFFFF_FFFF);
        let now = Instant::now();
        actors.insert(
            actor_id,
            Actor {
                name: name.chars().take(MAX_NAME_CHARS).collect(),
                envs,
                secret: secret.clone(),
                runs: RunLedger::new(envs),
                uploads: 0,
                watches: 0,
                last_seen: now,
                registered: now,
                steps: ActorSteps::new(now),
            },
        );
        self.set_live(&actors);
        Ok(Registration { actor_id, secret })
    }

    /// Opens a stream of `kind` for `actor_id` with the secret the call `presented`: refused
    /// when the actor is not live (expired ones are forgotten here), the secret is missing or
    /// wrong, or the actor holds `limits.max_streams_per_actor` such streams already.
    pub fn open(
        self: &Arc<Self>,
        actor_id: u64,
        presented: Option<&str>,
        kind: StreamKind,
    ) -> Result<StreamLease, ServiceError> {
        let mut actors = lock(&self.actors);
        let now = Instant::now();
        if actors
            .get(&actor_id)
            .is_some_and(|a| a.expired(now, self.limits.expiry))
        {
            self.forget_expired(&mut actors, now);
        }
        let Some(actor) = actors.get_mut(&actor_id) else {
            return Err(validate::unknown_actor(actor_id).into());
        };
        let matches =
            presented.is_some_and(|p| bool::from(p.as_bytes().ct_eq(actor.secret.as_bytes())));
        if !matches {
            return Err(validate::wrong_secret(actor_id, presented.is_some()).into());
        }
        let open = actor.streams(kind);
        if *open >= self.limits.max_streams_per_actor {
            return Err(ServiceError::Limit {
                what: kind.what(),
                limit: self.limits.max_streams_per_actor as u64,
                key: "limits.max_streams_per_actor",
            });
        }
        *open += 1;
        Ok(StreamLease {
            registry: Arc::clone(self),
            actor_id,
            envs: actor.envs,
            kind,
        })
    }

    /// Checks the run and sequence of a chunk of `env_steps` env steps of the lease's actor
    /// and records it when it fits: a replayed or skipped sequence is refused whichever stream
    /// it comes on.
    pub fn record_chunk(
        &self,
        lease: &StreamLease,
        chunk: &ChunkOrigin,
        env_steps: u64,
    ) -> Result<(), Rejection> {
        let mut actors = lock(&self.actors);
        let Some(actor) = actors.get_mut(&lease.actor_id) else {
            return Err(validate::unknown_actor(lease.actor_id));
        };
        actor.runs.check(chunk)?;
        actor.runs.record(chunk);
        let now = Instant::now();
        actor.last_seen = now;
        actor.steps.record(now, env_steps);
        Ok(())
    }

    /// Every live registration's pace, by actor id.
    pub fn activity(&self) -> Vec<ActorActivity> {
        let mut actors = lock(&self.actors);
        let now = Instant::now();
        let mut activity: Vec<ActorActivity> = actors
            .iter_mut()
            .map(|(&actor_id, actor)| ActorActivity {
                actor_id,
                name: actor.name.clone(),
                envs: actor.envs,
                env_steps: actor.steps.total(),
                env_steps_per_s: actor.steps.per_second(now),
                since_last_chunk_s: actor.steps.since_last_chunk(now).map(|d| d.as_secs_f64()),
                registered_s: now.duration_since(actor.registered).as_secs_f64(),
                uploads: actor.uploads,
            })
            .collect();
        activity.sort_by_key(|a| a.actor_id);
        activity
    }

    /// Whether `actor_id` is a live registration.
    pub fn is_live(&self, actor_id: u64) -> bool {
        lock(&self.actors).contains_key(&actor_id)
    }

    /// Forgets the actors expired by now; how many.
    pub fn sweep(&self) -> usize {
        self.forget_expired(&mut lock(&self.actors), Instant::now())
    }

    fn forget_expired(&self, actors: &mut HashMap<u64, Actor>, now: Instant) -> usize {
        let before = actors.len();
        actors.retain(|id, actor| {
            let expired = actor.expired(now, self.limits.expiry);
            if expired {
                tracing::info!(
                    "actor {id} expired: no stream and no upload for {:?}",
                    self.limits.expiry
                );
            }
            !expired
        });
        let forgotten = before - actors.len();
        self.metrics
            .expired_actors
            .fetch_add(forgotten as u64, Ordering::Relaxed);
        self.set_live(actors);
        forgotten
    }

    fn set_live(&self, actors: &HashMap<u64, Actor>) {
        self.metrics
            .live_actors
            .store(actors.len() as u64, Ordering::Relaxed);
    }
}

fn decimal_string<S: serde::Serializer>(id: &u64, serializer: S) -> Result<S::Ok, S::Error> {
    serializer.collect_str(id)
}

/// 256 bits from the operating system's generator, as 64 lowercase hex digits.
fn new_secret() -> Result<String, rand::rngs::SysError> {
    let mut bytes = [0u8; 32];
    SysRng.try_fill_bytes(&mut bytes)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn registry(max_actors: usize, expiry: Duration) -> Arc<ActorRegistry> {
        let limits = RegistryLimits {
            max_actors,
            max_streams_per_actor: 1,
            expiry,
        };
        Arc::new(ActorRegistry::new(
            limits,
            3,
            Arc::new(Metrics::new(Vec::new(), 0)),
        ))
    }

    #[test]
    fn secrets_are_random_hex_and_open_only_their_actor() {
        let registry = registry(4, Duration::from_secs(60));
        let a = registry.register("a", 2).unwrap();
        let b = registry.register("a", 2).unwrap();
        assert_eq!(a.actor_id >> 32, 3);
        assert_ne!(a.secret, b.secret);
        assert!(a.secret.len() == 64 && a.secret.bytes().all(|c| c.is_ascii_hexdigit()));
        let lease = registry
            .open(a.actor_id, Some(&a.secret), StreamKind::Upload)
            .unwrap();
        assert_eq!((lease.actor_id(), lease.envs()), (a.actor_id, 2));
        for presented in [None, Some(b.secret.as_str()), Some("")] {
            let error = registry
                .open(a.actor_id, presented, StreamKind::Watch)
                .err()
                .unwrap();
            assert!(
                matches!(&error, ServiceError::Rejected(r) if r.reason == validate::Reason::ActorSecret),
                "{error}"
            );
        }
        // One upload stream per actor here; a watch is another kind.
        let error = registry
            .open(a.actor_id, Some(&a.secret), StreamKind::Upload)
            .err()
            .unwrap();
        assert!(
            error.to_string().contains("limits.max_streams_per_actor"),
            "{error}"
        );
        registry
            .open(a.actor_id, Some(&a.secret), StreamKind::Watch)
            .unwrap();
        drop(lease);
        registry
            .open(a.actor_id, Some(&a.secret), StreamKind::Upload)
            .unwrap();
    }

    #[test]
    fn activity_counts_each_actors_accepted_steps_and_only_those() {
        let registry = registry(4, Duration::from_secs(60));
        let long_name = "n".repeat(3 * MAX_NAME_CHARS);
        let a = registry.register(&long_name, 2).unwrap();
        let b = registry.register("idle", 1).unwrap();
        let lease = registry
            .open(a.actor_id, Some(&a.secret), StreamKind::Upload)
            .unwrap();
        let origin = |sequence| ChunkOrigin {
            actor_id: a.actor_id,
            run_id: 7,
            env_index: 0,
            sequence,
            policy_version: 0,
        };
        registry.record_chunk(&lease, &origin(0), 64).unwrap();
        registry.record_chunk(&lease, &origin(1), 64).unwrap();
        // A replay is refused and not counted.
        assert!(registry.record_chunk(&lease, &origin(1), 64).is_err());
        let activity = registry.activity();
        assert_eq!(activity.len(), 2);
        let (first, idle) = (&activity[0], &activity[1]);
        assert_eq!((first.actor_id, idle.actor_id), (a.actor_id, b.actor_id));
        assert_eq!(first.name.chars().count(), MAX_NAME_CHARS);
        assert_eq!((first.envs, first.env_steps, first.uploads), (2, 128, 1));
        assert!(first.env_steps_per_s > 0.0 && first.since_last_chunk_s.unwrap() < 1.0);
        assert_eq!(
            (idle.name.as_str(), idle.env_steps, idle.uploads),
            ("idle", 0, 0)
        );
        assert_eq!((idle.env_steps_per_s, idle.since_last_chunk_s), (0.0, None));
        // Ids pass JavaScript's integers: a string in JSON.
        let json = serde_json::to_value(first).unwrap();
        assert_eq!(json["actor_id"], a.actor_id.to_string());
    }

    #[test]
    fn actors_without_streams_expire_and_free_their_place() {
        let expiry = Duration::from_millis(200);
        let registry = registry(1, expiry);
        let a = registry.register("a", 1).unwrap();
        let lease = registry
            .open(a.actor_id, Some(&a.secret), StreamKind::Upload)
            .unwrap();
        // An open stream keeps it live, and its place taken.
        assert_eq!(registry.sweep(), 0);
        assert!(
            registry
                .register("a", 1)
                .unwrap_err()
                .to_string()
                .contains("limits.max_actors")
        );
        drop(lease);
        std::thread::sleep(expiry + Duration::from_millis(50));
        assert_eq!(registry.sweep(), 1);
        assert!(!registry.is_live(a.actor_id));
        let error = registry
            .open(a.actor_id, Some(&a.secret), StreamKind::Upload)
            .err()
            .unwrap();
        assert!(error.to_string().contains("register again"), "{error}");
        registry.register("a", 1).unwrap();
    }
}
