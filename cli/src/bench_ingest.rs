//! `gait bench ingest`: how many env steps per second one learner takes in, and so how many
//! actor cores it can feed. A load generator: it records a pool of real chunks once
//! ([`replay::record`], the only simulation), then `--streams` registrations of its own replay
//! them over gRPC at full speed ([`replay::stream`]), and the learner's own counters
//! (`GetStatus`) are read at the start and the end of a `--seconds` window that follows a
//! `--warmup`.
//!
//! Measured over the window:
//! - ingest: env steps/s the learner's training loop took in (`Status.env_steps`: decoded,
//!   validated, queued and handed to the algorithm, stale chunks included), chunks/s, and MB/s
//!   of encoded chunks (10⁶ bytes; the pool's mean prost `encoded_len` per step);
//! - fresh: those steps less the stale ones (chunks older than the algorithm's
//!   `max_policy_lag` versions when the training loop reached them, dropped);
//! - the learner's updates/s; what the generator sent and the CPU it used (cores: on a
//!   shared machine it competes with the learner);
//! - one actor core: the recording rollout's env steps/s (the experiment's environments and
//!   network, inference included), and fresh ÷ that: how many such actor cores one learner
//!   feeds.
//!
//! A chunk the learner rejects fails the benchmark (the replay would not be honest), and so
//! does a stream that a limit of the learner's `[limits]` refuses, naming the limit.

mod replay;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use gait_proto::v1::{Status, StatusRequest, StreamSummary};
use nix::sys::resource::{UsageWho, getrusage};
use nix::sys::time::TimeVal;
use tokio::task::JoinSet;

use crate::args::BenchIngestArgs;
use crate::remote;
use replay::{Client, Recording, Replay, Sent, refusal};

/// Longest wait for the streams to end once the replay stops.
const DRAIN: Duration = Duration::from_secs(60);

/// The replaying streams' tasks.
type Streams = JoinSet<anyhow::Result<StreamSummary>>;

/// Runs `gait bench ingest`.
pub fn run(args: &BenchIngestArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(bench(args))
}

/// The phases: record, replay from `--streams` registrations through the warm-up and the
/// window, stop, check the learner's counters, report.
async fn bench(args: &BenchIngestArgs) -> anyhow::Result<()> {
    let token = remote::token(&args.credentials)?;
    let channel = remote::connect(&args.learner, &args.credentials).await?;
    let mut client = remote::learner(channel);
    let recording =
        replay::record(&mut client, token.as_deref(), args.envs, args.record_chunks).await?;
    println!("{}", describe_recording(&recording));
    let replay = Arc::new(Replay {
        recording,
        token,
        stop: AtomicBool::new(false),
        sent: Sent::default(),
    });
    let token = replay.token.as_deref();
    let before = sample(&mut client, token, &replay.sent).await?;
    let mut streams = Streams::new();
    for k in 0..args.streams {
        let channel = remote::connect(&args.learner, &args.credentials)
            .await
            .with_context(|| format!("stream {k}"))?;
        streams.spawn(replay::stream(k, channel, Arc::clone(&replay)));
    }
    let measured = measure(&mut client, &replay, &mut streams, args).await;
    let finished = finish(&replay, &mut streams).await;
    let outcome = measured.and_then(|window| finished.map(|streamed| (window, streamed)));
    // The learner's counters after the replay; when they cannot be read, the replay's own
    // error (if any) says more.
    let after = match sample(&mut client, token, &replay.sent).await {
        Ok(after) => after,
        Err(e) => {
            return Err(match outcome {
                Err(replay_error) => replay_error,
                Ok(_) => e.context("the learner's counters after the replay"),
            });
        }
    };
    let counted = |of: fn(&Status) -> u64| of(&after.status).saturating_sub(of(&before.status));
    let rejected = counted(|s| s.rejected_chunks);
    let not_honest = format!(
        "the learner rejected {rejected} chunks while the benchmark ran (the stream's error and \
         the learner's log name the reason): the replay is not honest"
    );
    let ((start, end), streamed) = match outcome {
        Err(e) if rejected > 0 => return Err(e.context(not_honest)),
        Err(e) => return Err(e),
        Ok(_) if rejected > 0 => bail!(not_honest),
        Ok(outcome) => outcome,
    };
    let window = Rates::between(&start, &end, &replay.recording);
    println!(
        "{}",
        report(args, &replay.recording, &window, &end.status, &streamed)
    );
    let broken = counted(|s| s.broken_streams);
    if broken > 0 {
        eprintln!("gait bench ingest: warning: {broken} trajectory streams broke (transport)");
    }
    if window.env_steps_per_s <= 0.0 {
        bail!("the learner took no env steps in the window: it is not training");
    }
    Ok(())
}

/// The learner's counters and the generator's at one moment.
#[derive(Clone)]
struct Sample {
    at: Instant,
    status: Status,
    sent_steps: u64,
    /// CPU time of this process so far, s.
    cpu_s: f64,
}

async fn sample(client: &mut Client, token: Option<&str>, sent: &Sent) -> anyhow::Result<Sample> {
    let request = remote::authorized(StatusRequest {}, token)?;
    let status = client
        .get_status(request)
        .await
        .map_err(|s| refusal("GetStatus", &s))?
        .into_inner();
    Ok(Sample {
        at: Instant::now(),
        status,
        sent_steps: sent.steps.load(Ordering::Relaxed),
        cpu_s: cpu_seconds()?,
    })
}

/// CPU time this process has used, s (user and system, every thread).
fn cpu_seconds() -> anyhow::Result<f64> {
    let usage = getrusage(UsageWho::RUSAGE_SELF).context("getrusage")?;
    let seconds = |t: TimeVal| t.tv_sec() as f64 + t.tv_usec() as f64 * 1e-6;
    Ok(seconds(usage.user_time()) + seconds(usage.system_time()))
}

/// Rates between two samples.
struct Rates {
    /// Env steps the learner took in per second, stale ones included.
    env_steps_per_s: f64,
    /// Of those, the steps not dropped as stale, per second.
    fresh_env_steps_per_s: f64,
    /// Chunks the learner took in per second.
    chunks_per_s: f64,
    /// Encoded chunk bytes the learner took in, 10⁶ bytes per second.
    mb_per_s: f64,
    /// Policy updates per second.
    updates_per_s: f64,
    /// Env steps the generator handed to the transport per second.
    sent_env_steps_per_s: f64,
    /// CPU the generator used, cores.
    generator_cores: f64,
    /// Chunks the learner dropped as stale.
    stale_chunks: u64,
    /// Chunks the learner rejected.
    rejected_chunks: u64,
}

impl Rates {
    fn between(a: &Sample, b: &Sample, recording: &Recording) -> Self {
        let seconds = (b.at - a.at).as_secs_f64().max(1e-9);
        let (sa, sb) = (&a.status, &b.status);
        let steps = sb.env_steps.saturating_sub(sa.env_steps) as f64;
        let stale_chunks = sb.stale_chunks.saturating_sub(sa.stale_chunks);
        let stale_steps = (stale_chunks * recording.chunk_steps) as f64;
        Self {
            env_steps_per_s: steps / seconds,
            fresh_env_steps_per_s: (steps - stale_steps).max(0.0) / seconds,
            chunks_per_s: steps / recording.chunk_steps as f64 / seconds,
            mb_per_s: steps * recording.bytes_per_step / 1e6 / seconds,
            updates_per_s: sb.updates.saturating_sub(sa.updates) as f64 / seconds,
            sent_env_steps_per_s: b.sent_steps.saturating_sub(a.sent_steps) as f64 / seconds,
            generator_cores: (b.cpu_s - a.cpu_s) / seconds,
            stale_chunks,
            rejected_chunks: sb.rejected_chunks.saturating_sub(sa.rejected_chunks),
        }
    }
}

/// Waits `duration` unless a stream ends first: one that ends before the replay stops is an
/// error (its own, or the learner closed it).
async fn hold(streams: &mut Streams, duration: Duration) -> anyhow::Result<()> {
    tokio::select! {
        () = tokio::time::sleep(duration) => Ok(()),
        Some(joined) = streams.join_next() => Err(match joined {
            Ok(Ok(summary)) => anyhow!(
                "a stream ended early: the learner closed it after {} chunks (the run is over)",
                summary.accepted_chunks
            ),
            Ok(Err(e)) => e,
            Err(e) => anyhow!("a stream's task: {e}"),
        }),
    }
}

/// Replays through the warm-up and the window, printing progress every `--progress` s; the
/// samples at the window's start and end.
async fn measure(
    client: &mut Client,
    replay: &Replay,
    streams: &mut Streams,
    args: &BenchIngestArgs,
) -> anyhow::Result<(Sample, Sample)> {
    let token = replay.token.as_deref();
    hold(streams, Duration::from_secs_f64(args.warmup)).await?;
    let start = sample(client, token, &replay.sent).await?;
    let window = Duration::from_secs_f64(args.seconds);
    let every = Duration::from_secs_f64(args.progress);
    let mut last = start.clone();
    loop {
        let left = window.saturating_sub(start.at.elapsed());
        if left.is_zero() {
            return Ok((start, last));
        }
        hold(streams, left.min(every)).await?;
        let now = sample(client, token, &replay.sent).await?;
        let rates = Rates::between(&last, &now, &replay.recording);
        let elapsed = (now.at - start.at).as_secs_f64();
        println!("{}", progress_line(elapsed, &rates, &now.status));
        last = now;
    }
}

/// Stops the replay and waits for every stream (for at most [`DRAIN`]); the sum of the
/// learner's summaries of the streams, or the first error.
async fn finish(replay: &Replay, streams: &mut Streams) -> anyhow::Result<StreamSummary> {
    replay.stop.store(true, Ordering::Relaxed);
    let deadline = tokio::time::Instant::now() + DRAIN;
    let mut total = StreamSummary::default();
    let mut first_error = None;
    loop {
        match tokio::time::timeout_at(deadline, streams.join_next()).await {
            Ok(None) => break,
            Ok(Some(Ok(Ok(summary)))) => {
                total.accepted_chunks += summary.accepted_chunks;
                total.accepted_steps += summary.accepted_steps;
            }
            Ok(Some(Ok(Err(e)))) => {
                first_error.get_or_insert(e);
            }
            Ok(Some(Err(e))) => {
                first_error.get_or_insert(anyhow!("a stream's task: {e}"));
            }
            Err(_) => {
                let open = streams.len();
                streams.abort_all();
                bail!("{open} streams did not end within {DRAIN:?} of the replay's stop");
            }
        }
    }
    first_error.map_or(Ok(total), Err)
}

/// The hidden layers as `2×256` (equal widths) or `400-300`.
fn net_label(hidden: &[u32]) -> String {
    match hidden {
        [first, rest @ ..] if rest.iter().all(|w| w == first) => {
            format!("{}x{first}", hidden.len())
        }
        _ => {
            let widths: Vec<String> = hidden.iter().map(u32::to_string).collect();
            widths.join("-")
        }
    }
}

fn describe_recording(recording: &Recording) -> String {
    let spec = &recording.spec;
    let hidden = spec.policy.as_ref().map_or(&[][..], |p| &p.hidden[..]);
    format!(
        "recorded {} chunks of run {} ({}, {} network; {} envs × {} rounds of {} steps, {:.1} kB \
         per chunk) at {:.0} env steps/s on one core, inference included",
        recording.chunks.len(),
        spec.run_name,
        spec.algorithm()
            .as_str_name()
            .trim_start_matches("ALGORITHM_"),
        net_label(hidden),
        spec.envs,
        recording.chunks.len() / spec.envs.max(1) as usize,
        recording.chunk_steps,
        recording.bytes_per_chunk() / 1e3,
        recording.env_steps_per_s,
    )
}

fn progress_line(elapsed: f64, r: &Rates, status: &Status) -> String {
    format!(
        "{elapsed:6.1} s: learner {:.0} env steps/s ({:.1} chunks/s, {:.2} MB/s), fresh {:.0}; \
         sent {:.0}/s; {:.2} updates/s, policy v{}, {} streams open; stale +{}, rejected +{}",
        r.env_steps_per_s,
        r.chunks_per_s,
        r.mb_per_s,
        r.fresh_env_steps_per_s,
        r.sent_env_steps_per_s,
        r.updates_per_s,
        status.policy_version,
        status.actors,
        r.stale_chunks,
        r.rejected_chunks,
    )
}

/// The result: a few lines for people, then one line of `key=value` for scripts.
fn report(
    args: &BenchIngestArgs,
    recording: &Recording,
    r: &Rates,
    end: &Status,
    streamed: &StreamSummary,
) -> String {
    let hidden = recording
        .spec
        .policy
        .as_ref()
        .map_or(&[][..], |p| &p.hidden[..]);
    let actor = recording.env_steps_per_s;
    let actors = r.fresh_env_steps_per_s / actor;
    format!(
        "ingest over {:.1} s from {} streams: the learner took {:.0} env steps/s ({:.1} chunks/s, \
         {:.2} MB/s of encoded chunks); fresh {:.0} env steps/s (stale {} chunks), rejected {}\n\
         learner: {:.2} updates/s, policy v{} (its busy share and bottleneck are in its progress \
         lines and metrics.jsonl)\n\
         generator: sent {:.0} env steps/s using {:.2} cores; the learner's stream summaries: {} \
         chunks, {} env steps accepted in all\n\
         one actor core (the recording rollout): {actor:.0} env steps/s, so one learner feeds \
         {actors:.2} actor cores\n\
         net={} ingest_env_steps_per_s={:.0} fresh_env_steps_per_s={:.0} chunks_per_s={:.1} \
         mb_per_s={:.2} updates_per_s={:.2} stale_chunks={} rejected_chunks={} \
         generator_cores={:.2} actor_env_steps_per_s={actor:.0} actors_per_learner={actors:.2}",
        args.seconds,
        args.streams,
        r.env_steps_per_s,
        r.chunks_per_s,
        r.mb_per_s,
        r.fresh_env_steps_per_s,
        r.stale_chunks,
        r.rejected_chunks,
        r.updates_per_s,
        end.policy_version,
        r.sent_env_steps_per_s,
        r.generator_cores,
        streamed.accepted_chunks,
        streamed.accepted_steps,
        net_label(hidden),
        r.env_steps_per_s,
        r.fresh_env_steps_per_s,
        r.chunks_per_s,
        r.mb_per_s,
        r.updates_per_s,
        r.stale_chunks,
        r.rejected_chunks,
        r.generator_cores,
    )
}
