//! `gait-hostile`: a client that holds the learner's token and misbehaves, as a compromised or
//! buggy actor would. It registers, takes the current policy, builds honest chunks with the
//! actor's own rollout, and sends them damaged in every way issue 13 lists: finite but absurd
//! values, inconsistent rewards and statistics, giant strings, replays, sequence gaps, another
//! actor's id, missing or wrong secrets, oversized messages, stalled streams, a flood of
//! registrations and cancel-and-retry evaluations. Each case prints what the learner answered;
//! after each round the learner's published policy is read back and checked finite.
//!
//! Exit status 0 when the learner refused every hostile case and its policy stayed finite; 1
//! when anything hostile was accepted. `scripts/soak.sh` runs it in rounds beside real actors.

use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::Parser;
use gait_actor::{PolicyNetwork, Rollout};
use gait_proto::PROTOCOL_VERSION;
use gait_proto::credential::ACTOR_SECRET_METADATA;
use gait_proto::v1::learner_client::LearnerClient;
use gait_proto::v1::{
    EvaluateRequest, ExperimentSpec, PolicyUpdate, RegisterRequest, StatusRequest, TrajectoryChunk,
    WatchPolicyRequest,
};
use tonic::service::Interceptor;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Channel, ClientTlsConfig};
use tonic::{Code, Request, Status};

#[derive(Parser, Debug)]
#[command(name = "gait-hostile", about = "A hostile client of a gait-rl learner")]
struct Args {
    /// The learner's address (`http://HOST:PORT`, or `https://` with `--ca-cert`).
    #[arg(long)]
    learner: String,
    /// The learner's token (what a compromised actor would hold).
    #[arg(long, env = "GAIT_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// PEM certificate of the CA that signed the learner's certificate.
    #[arg(long)]
    ca_cert: Option<std::path::PathBuf>,
    /// Rounds of every case (0: until killed).
    #[arg(long, default_value_t = 1)]
    rounds: u64,
    /// Pause between rounds, s.
    #[arg(long, default_value_t = 5.0)]
    pause_s: f64,
    /// Registrations of the flood case (0: skip it; a flood fills the learner's registry until
    /// its registrations expire, which a soak beside real actors must not do every round).
    #[arg(long, default_value_t = 0)]
    flood_registrations: u32,
    /// Streams the stalled-upload case opens and never writes to.
    #[arg(long, default_value_t = 8)]
    stalled_streams: usize,
}

/// Adds the token and, for an actor's calls, its secret.
#[derive(Clone)]
struct Credentials {
    token: Option<String>,
    secret: Option<String>,
}

impl Interceptor for Credentials {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        if let Some(token) = &self.token {
            let value = format!("Bearer {token}")
                .parse()
                .map_err(|_| Status::invalid_argument("token"))?;
            request.metadata_mut().insert("authorization", value);
        }
        if let Some(secret) = &self.secret {
            let value = secret
                .parse()
                .map_err(|_| Status::invalid_argument("secret"))?;
            request.metadata_mut().insert(ACTOR_SECRET_METADATA, value);
        }
        Ok(request)
    }
}

type Client = LearnerClient<InterceptedService<Channel, Credentials>>;

struct Connection {
    channel: Channel,
    token: Option<String>,
}

impl Connection {
    async fn open(args: &Args) -> anyhow::Result<Self> {
        let mut endpoint = Channel::from_shared(args.learner.clone())?;
        if let Some(ca) = &args.ca_cert {
            let pem = std::fs::read(ca).with_context(|| format!("reading {}", ca.display()))?;
            endpoint = endpoint
                .tls_config(ClientTlsConfig::new().ca_certificate(Certificate::from_pem(pem)))?;
        }
        let channel = endpoint
            .connect()
            .await
            .with_context(|| format!("connecting to {}", args.learner))?;
        Ok(Self {
            channel,
            token: args.token.clone(),
        })
    }

    fn client(&self, secret: Option<&str>) -> Client {
        let credentials = Credentials {
            token: self.token.clone(),
            secret: secret.map(str::to_string),
        };
        LearnerClient::with_interceptor(self.channel.clone(), credentials)
            .max_encoding_message_size(usize::MAX)
            .max_decoding_message_size(gait_proto::MAX_MESSAGE_BYTES)
    }

    async fn register(&self, name: &str, envs: u32) -> Result<ExperimentSpec, Status> {
        let request = RegisterRequest {
            actor_name: name.into(),
            requested_envs: envs,
            protocol_version: PROTOCOL_VERSION,
        };
        Ok(self.client(None).register(request).await?.into_inner())
    }
}

/// A registered hostile actor with honest chunks to damage.
struct Actor {
    spec: ExperimentSpec,
    client: Client,
    honest: Vec<TrajectoryChunk>,
}

impl Actor {
    async fn join(connection: &Connection, name: &str) -> anyhow::Result<Self> {
        let spec = connection.register(name, 1).await.context("Register")?;
        let mut client = connection.client(Some(&spec.actor_secret));
        let policy = first_policy(&mut client, spec.actor_id).await?;
        let network = PolicyNetwork::from_update(
            spec.policy
                .as_ref()
                .context("the spec has no architecture")?,
            &policy,
        )?;
        let mut rollout = Rollout::new(&spec, spec.envs as usize, network)?;
        let mut honest = Vec::new();
        while honest.len() < 3 {
            rollout.step(&mut honest);
        }
        Ok(Self {
            spec,
            client,
            honest,
        })
    }

    /// The first honest chunk (sequence 0 of its run).
    fn chunk(&self) -> TrajectoryChunk {
        self.honest[0].clone()
    }
}

async fn first_policy(client: &mut Client, actor_id: u64) -> anyhow::Result<PolicyUpdate> {
    let mut stream = client
        .watch_policy(WatchPolicyRequest { actor_id })
        .await
        .context("WatchPolicy")?
        .into_inner();
    stream
        .message()
        .await?
        .context("WatchPolicy ended before the first policy")
}

/// Sends `chunks` on one stream; the learner's answer.
async fn upload(client: &mut Client, chunks: Vec<TrajectoryChunk>) -> Result<u64, Status> {
    let summary = client
        .stream_trajectories(tokio_stream::iter(chunks))
        .await?
        .into_inner();
    Ok(summary.accepted_chunks)
}

/// One case's outcome.
struct Outcome {
    case: &'static str,
    refused: bool,
    answer: String,
}

impl Outcome {
    /// A hostile upload is refused when the stream ends with an error naming `field`.
    fn refusal(case: &'static str, answer: Result<u64, Status>, field: &str) -> Self {
        match answer {
            Ok(accepted) => Self {
                case,
                refused: false,
                answer: format!("OK, {accepted} chunks accepted"),
            },
            Err(status) => Self {
                case,
                // Over the message bound the spec implies is refused before any field is read.
                refused: status.code() == Code::OutOfRange || status.message().contains(field),
                answer: format!("{:?}: {}", status.code(), shorten(status.message())),
            },
        }
    }
}

fn shorten(text: &str) -> String {
    const SHOWN: usize = 150;
    match text.char_indices().nth(SHOWN) {
        Some((i, _)) => format!("{}…", &text[..i]),
        None => text.to_string(),
    }
}

/// A damage to an honest chunk and the field its refusal must name.
type Damage = (&'static str, &'static str, fn(&mut TrajectoryChunk));

/// Finite but absurd contents, and the non-finite ones of issue 5, one per case.
const DAMAGES: [Damage; 11] = [
    ("reward 3e38", "reward", |c| c.rewards[0] = 3e38),
    ("observation 3e38", "observations", |c| {
        c.observations[1] = 3e38
    }),
    ("observation NaN", "observations", |c| {
        c.observations[1] = f32::NAN
    }),
    ("action out of bounds", "actions", |c| c.actions[0] = 1e6),
    ("log-prob 1e30", "log_probs", |c| c.log_probs[0] = 1e30),
    ("log-prob -1e30", "log_probs", |c| c.log_probs[0] = -1e30),
    ("reward not its terms", "reward", |c| c.rewards[0] += 5.0),
    ("episode return 5e299", "episodes", |c| {
        episode(c).total_return = 5e299;
    }),
    ("episode end of 1 MB", "end", |c| {
        episode(c).end = "x".repeat(1 << 20)
    }),
    ("episode end not the step's", "episodes", |c| {
        episode(c).end = "x".repeat(60);
    }),
    ("reward term 1e30", "reward_terms", |c| {
        c.reward_terms[0] = 1e30
    }),
];

/// The chunk's first episode statistics (one is added when the chunk ended none).
fn episode(chunk: &mut TrajectoryChunk) -> &mut gait_proto::v1::EpisodeStats {
    if chunk.episodes.is_empty() {
        chunk.episodes.push(gait_proto::v1::EpisodeStats {
            total_return: 0.0,
            length: chunk.steps,
            term_returns: vec![0.0; chunk.reward_terms.len() / chunk.steps.max(1) as usize],
            end: "truncated".into(),
        });
    }
    &mut chunk.episodes[0]
}

async fn damaged_contents(actor: &mut Actor) -> Vec<Outcome> {
    let mut outcomes = Vec::new();
    for (case, field, damage) in DAMAGES {
        let mut chunk = actor.chunk();
        damage(&mut chunk);
        let answer = upload(&mut actor.client, vec![chunk]).await;
        outcomes.push(Outcome::refusal(case, answer, field));
    }
    outcomes
}

async fn identity(connection: &Connection, actor: &mut Actor) -> anyhow::Result<Vec<Outcome>> {
    let other = connection.register("hostile-other", 1).await?;
    let mut as_other = actor.chunk();
    as_other.actor_id = other.actor_id;
    let impersonation = upload(&mut actor.client, vec![as_other]).await;
    let no_secret = upload(&mut connection.client(None), vec![actor.chunk()]).await;
    let wrong = "0".repeat(gait_proto::credential::SECRET_HEX_DIGITS);
    let wrong_secret = upload(&mut connection.client(Some(&wrong)), vec![actor.chunk()]).await;
    Ok(vec![
        Outcome::refusal("another actor's id", impersonation, "actor"),
        Outcome::refusal("no actor secret", no_secret, "secret"),
        Outcome::refusal("wrong actor secret", wrong_secret, "secret"),
    ])
}

/// A replay of an accepted chunk in a new stream, and a sequence gap. The honest first chunk
/// is accepted here (a real chunk of a real rollout).
async fn replay_and_gap(actor: &mut Actor) -> Vec<Outcome> {
    let first = actor.chunk();
    let accepted = upload(&mut actor.client, vec![first.clone()]).await;
    if !matches!(accepted, Ok(1)) {
        return vec![Outcome {
            case: "honest chunk (setup of the replay)",
            refused: false,
            answer: format!("expected it accepted, got {accepted:?}"),
        }];
    }
    let replay = upload(&mut actor.client, vec![first.clone()]).await;
    let mut gap = first;
    gap.sequence += 2;
    let gapped = upload(&mut actor.client, vec![gap]).await;
    vec![
        Outcome::refusal("chunk replayed in a new stream", replay, "sequence"),
        Outcome::refusal("sequence gap", gapped, "sequence"),
    ]
}

async fn oversized(actor: &mut Actor) -> Outcome {
    let mut chunk = actor.chunk();
    chunk.sequence = 1;
    chunk.observations.resize(4 << 20, 0.0); // 16 MB
    let answer = upload(&mut actor.client, vec![chunk]).await;
    Outcome {
        case: "16 MB chunk",
        refused: answer.is_err(),
        answer: match answer {
            Ok(n) => format!("OK, {n} chunks accepted"),
            Err(status) => format!("{:?}: {}", status.code(), shorten(status.message())),
        },
    }
}

/// Streams that are opened and never written to: the learner must end them itself.
async fn stalled(connection: &Connection, actor: &Actor, streams: usize) -> Outcome {
    let start = Instant::now();
    let mut tasks = Vec::new();
    for _ in 0..streams {
        let mut client = connection.client(Some(&actor.spec.actor_secret));
        tasks.push(tokio::spawn(async move {
            let (_keep_open, rx) = tokio::sync::mpsc::channel::<TrajectoryChunk>(1);
            let stream = tokio_stream::wrappers::ReceiverStream::new(rx);
            let answer = client.stream_trajectories(stream).await;
            drop(_keep_open);
            answer.map(|_| ()).map_err(|s| s.code())
        }));
    }
    let mut codes = Vec::new();
    for task in tasks {
        match tokio::time::timeout(Duration::from_secs(300), task).await {
            Ok(Ok(answer)) => codes.push(answer.err()),
            _ => codes.push(None),
        }
    }
    let ended = codes.iter().filter(|c| c.is_some()).count();
    Outcome {
        case: "stalled upload streams",
        refused: ended == streams,
        answer: format!(
            "{ended} of {streams} ended by the learner after {:.0} s ({:?})",
            start.elapsed().as_secs_f64(),
            codes.iter().flatten().next()
        ),
    }
}

async fn registration_flood(connection: &Connection, count: u32) -> Outcome {
    let mut granted = 0u32;
    let mut most_envs = 0u32;
    let mut refusal = None;
    for k in 0..count {
        match connection.register(&format!("flood-{k}"), 4096).await {
            Ok(spec) => {
                granted += 1;
                most_envs = most_envs.max(spec.envs);
            }
            Err(status) => {
                refusal = Some(format!(
                    "{:?}: {}",
                    status.code(),
                    shorten(status.message())
                ));
                break;
            }
        }
    }
    Outcome {
        case: "registration flood (4,096 envs each)",
        refused: refusal.is_some(),
        answer: format!(
            "{granted} granted (at most {most_envs} envs), then {}",
            refusal.as_deref().unwrap_or("no refusal")
        ),
    }
}

/// Ten long evaluations cancelled after 200 ms, then a short one that must run at once: the
/// cancelled ones stopped rather than piling up.
async fn cancelled_evaluations(connection: &Connection) -> Outcome {
    let long = EvaluateRequest {
        episodes: 1000,
        duration_s: 3600.0,
        seed: 1,
        trajectory: false,
        initial_phase: 0.0,
        by_criterion: false,
    };
    for _ in 0..10 {
        let mut client = connection.client(None);
        let _ = tokio::time::timeout(Duration::from_millis(200), client.evaluate(long)).await;
    }
    let short = EvaluateRequest {
        episodes: 1,
        duration_s: 0.2,
        seed: 2,
        trajectory: false,
        initial_phase: 0.0,
        by_criterion: false,
    };
    let start = Instant::now();
    let mut answer = connection.client(None).evaluate(short).await;
    // The last cancelled one may still be stopping: retry a refusal for a few seconds.
    while matches!(&answer, Err(s) if s.code() == Code::ResourceExhausted)
        && start.elapsed() < Duration::from_secs(10)
    {
        tokio::time::sleep(Duration::from_millis(200)).await;
        answer = connection.client(None).evaluate(short).await;
    }
    Outcome {
        case: "10 cancelled evaluations, then one",
        refused: answer.is_ok(),
        answer: match answer {
            Ok(_) => format!(
                "the next evaluation ran after {:.1} s",
                start.elapsed().as_secs_f64()
            ),
            Err(status) => format!("{:?}: {}", status.code(), shorten(status.message())),
        },
    }
}

/// The learner's published policy after the round, as the hostile actor's own policy stream
/// delivers it: every weight and normaliser value finite.
async fn policy_is_finite(connection: &Connection, actor: &mut Actor) -> anyhow::Result<Outcome> {
    let status = connection
        .client(None)
        .get_status(StatusRequest {})
        .await?
        .into_inner();
    let policy = first_policy(&mut actor.client, actor.spec.actor_id).await?;
    let weights = policy.weights.iter().flat_map(|t| &t.data);
    let normalizer = policy
        .normalizer
        .iter()
        .flat_map(|n| n.mean.iter().chain(&n.std));
    let finite = weights.chain(normalizer).all(|v| v.is_finite());
    Ok(Outcome {
        case: "published policy finite",
        refused: finite && status.mean_return.is_finite(),
        answer: format!(
            "version {}, mean return {:.3}, {} chunks rejected so far",
            policy.version, status.mean_return, status.rejected_chunks
        ),
    })
}

async fn round(connection: &Connection, args: &Args) -> anyhow::Result<Vec<Outcome>> {
    let mut actor = Actor::join(connection, "hostile").await?;
    let mut outcomes = damaged_contents(&mut actor).await;
    outcomes.extend(identity(connection, &mut actor).await?);
    outcomes.extend(replay_and_gap(&mut actor).await);
    outcomes.push(oversized(&mut actor).await);
    outcomes.push(cancelled_evaluations(connection).await);
    outcomes.push(stalled(connection, &actor, args.stalled_streams).await);
    outcomes.push(policy_is_finite(connection, &mut actor).await?);
    // Last: the flood fills the registry until its registrations expire.
    if args.flood_registrations > 0 {
        outcomes.push(registration_flood(connection, args.flood_registrations).await);
    }
    Ok(outcomes)
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if !(args.pause_s.is_finite() && args.pause_s >= 0.0) {
        bail!(
            "--pause-s: expected a finite number of seconds ≥ 0, got {}",
            args.pause_s
        );
    }
    let connection = Connection::open(&args).await?;
    let mut accepted = 0usize;
    let mut k = 0u64;
    while args.rounds == 0 || k < args.rounds {
        k += 1;
        let outcomes = round(&connection, &args).await?;
        for outcome in &outcomes {
            let verdict = if outcome.refused { "held" } else { "BROKEN" };
            println!(
                "round {k} | {:<38} | {verdict:<6} | {}",
                outcome.case, outcome.answer
            );
        }
        accepted += outcomes.iter().filter(|o| !o.refused).count();
        tokio::time::sleep(Duration::from_secs_f64(args.pause_s)).await;
    }
    if accepted > 0 {
        bail!("{accepted} hostile cases got through");
    }
    Ok(())
}
