//! The episode statistics of a chunk against its steps and the scenario: one summary per step
//! that ended an episode, in step order; an `end` that names how that step ended (`truncated`
//! for a truncation, a termination's name otherwise); a length within the horizon (equal to
//! it for a truncation) and equal to the steps since the previous end in the chunk; term
//! returns within length × each term's range; a total return within length × the reward's
//! range and equal to the combination of the term returns.

use gait_proto::v1::{EpisodeStats, TrajectoryChunk};
use sim_core::task::Termination;
use sim_core::task::environment::TRUNCATED;

use super::bounds::{ChunkBounds, f32_tolerance, show};
use super::{Reason, Rejection};

/// Characters of a refused `end` quoted in the message (the rest is counted, not echoed).
const END_QUOTE_CHARS: usize = 32;

/// Where the chunk's episodes ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct EpisodeEnds {
    /// The step that ended each episode, in order.
    pub(super) steps: Vec<usize>,
    /// Steps whose reward is 0 whatever their terms: the simulator failed them
    /// (`sim_core::task::EpisodeStatus::earns_reward`).
    pub(super) unrewarded: Vec<usize>,
}

fn refuse<T>(reason: Reason, message: String) -> Result<T, Rejection> {
    Err(Rejection::new(reason, message))
}

/// Checks the number of summaries, their `end` and `length` against the chunk's flags and the
/// horizon; returns where the episodes ended.
pub(super) fn check_ends(
    bounds: &ChunkBounds,
    chunk: &TrajectoryChunk,
) -> Result<EpisodeEnds, Rejection> {
    let steps: Vec<usize> = (0..chunk.steps as usize)
        .filter(|&t| chunk.terminated[t] || chunk.truncated[t])
        .collect();
    if chunk.episodes.len() != steps.len() {
        return refuse(
            Reason::EpisodeCount,
            format!(
                "episodes: expected one summary per step that ended an episode ({} of them), \
                 got {}",
                steps.len(),
                chunk.episodes.len()
            ),
        );
    }
    let mut unrewarded = Vec::new();
    for (k, (episode, &t)) in chunk.episodes.iter().zip(&steps).enumerate() {
        check_end(k, episode, t, chunk.truncated[t])?;
        if episode.end == Termination::SimulatorFailure.name() {
            unrewarded.push(t);
        }
        let since_previous = k.checked_sub(1).map(|p| t - steps[p]);
        check_length(bounds, k, episode, t, chunk.truncated[t], since_previous)?;
    }
    Ok(EpisodeEnds { steps, unrewarded })
}

/// The `end` of episode `k`, ended at step `t`: `truncated` for a truncation, else a
/// termination's name.
fn check_end(k: usize, episode: &EpisodeStats, t: usize, truncated: bool) -> Result<(), Rejection> {
    let fits = if truncated {
        episode.end == TRUNCATED
    } else {
        Termination::ALL.iter().any(|r| r.name() == episode.end)
    };
    if fits {
        return Ok(());
    }
    let expected = if truncated {
        format!("\"{TRUNCATED}\" (step {t} is truncated)")
    } else {
        let names: Vec<&str> = Termination::ALL.iter().map(|r| r.name()).collect();
        format!("one of {} (step {t} is terminated)", names.join(", "))
    };
    let quoted: String = episode.end.chars().take(END_QUOTE_CHARS).collect();
    let cut = if quoted.len() < episode.end.len() {
        "…"
    } else {
        ""
    };
    refuse(
        Reason::EpisodeEnd,
        format!(
            "episodes[{k}].end: expected {expected}, got \"{quoted}{cut}\" ({} bytes)",
            episode.end.len()
        ),
    )
}

/// The `length` of episode `k`, ended at step `t`: 1..=horizon, the horizon for a truncation,
/// and the steps since the previous end in the chunk when there is one (else at least t + 1).
fn check_length(
    bounds: &ChunkBounds,
    k: usize,
    episode: &EpisodeStats,
    t: usize,
    truncated: bool,
    since_previous: Option<usize>,
) -> Result<(), Rejection> {
    let horizon = bounds.horizon_steps;
    let length = episode.length;
    let expected = if truncated {
        (length != horizon).then(|| format!("the horizon, {horizon} steps (step {t} is truncated)"))
    } else if length > horizon {
        Some(format!("at most the horizon, {horizon} steps"))
    } else {
        None
    };
    let expected = expected.or_else(|| match since_previous {
        Some(steps) if length as usize != steps => Some(format!(
            "{steps} steps (since the previous end, in this chunk)"
        )),
        None if (length as usize) <= t => Some(format!(
            "at least {} steps (its steps 0..={t} in this chunk)",
            t + 1
        )),
        _ => None,
    });
    match expected {
        Some(expected) => refuse(
            Reason::EpisodeLength,
            format!("episodes[{k}].length: expected {expected}, got {length}"),
        ),
        None => Ok(()),
    }
}

/// Checks each episode's term returns and total return against its length and the reward.
pub(super) fn check_returns(
    bounds: &ChunkBounds,
    chunk: &TrajectoryChunk,
    ends: &EpisodeEnds,
) -> Result<(), Rejection> {
    let spec = &bounds.reward;
    let terms = spec.terms.len();
    for (k, (episode, &t)) in chunk.episodes.iter().zip(&ends.steps).enumerate() {
        let length = f64::from(episode.length);
        for (j, &value) in episode.term_returns.iter().enumerate() {
            let (low, high) = bounds.term_range(j);
            let (low, high) = (length * low, length * high);
            if !(low..=high).contains(&value) {
                return refuse(
                    Reason::EpisodeReturn,
                    format!(
                        "episodes[{k}].term_returns[{j}]: expected length {} × the term's \
                         range, [{low}, {high}], got {}",
                        episode.length,
                        show(value)
                    ),
                );
            }
        }
        let (low, high) = spec.total_range();
        let (low, high) = (length * low, length * high);
        if !(low..=high).contains(&episode.total_return) {
            return refuse(
                Reason::EpisodeReturn,
                format!(
                    "episodes[{k}].total_return: expected length {} × the reward's range, \
                     [{low}, {high}], got {}",
                    episode.length,
                    show(episode.total_return)
                ),
            );
        }
        // The step the simulator failed adds its terms to the term returns, not its reward.
        let unearned = if ends.unrewarded.contains(&t) {
            &chunk.reward_terms[t * terms..(t + 1) * terms]
        } else {
            &[][..]
        };
        let expected = spec.total(&episode.term_returns) - spec.total(unearned);
        let weighted = |values: &mut dyn Iterator<Item = f64>| -> f64 {
            spec.terms
                .iter()
                .zip(values)
                .map(|(term, v)| (term.weight * v).abs())
                .sum()
        };
        let scale = weighted(&mut episode.term_returns.iter().copied())
            + weighted(&mut unearned.iter().map(|&v| f64::from(v)))
            + episode.total_return.abs();
        if (episode.total_return - expected).abs() > f32_tolerance(scale) {
            return refuse(
                Reason::EpisodeReturn,
                format!(
                    "episodes[{k}].total_return: expected the scenario's combination of its \
                     term_returns, {expected}, got {}",
                    show(episode.total_return)
                ),
            );
        }
    }
    Ok(())
}
