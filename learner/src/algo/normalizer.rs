//! Running observation statistics and the normaliser the actors apply.
//!
//! The normaliser of policy version v+1 contains every observation ingested before the update
//! that made v+1, and that update is computed with it: observations go into a pending
//! accumulator at ingestion and are merged (Chan et al.'s parallel variance) when an update
//! starts, so weights and normaliser are broadcast as the pair they were trained as. Actors and
//! learner compute the same f32 expression, clip((o − mean)/std, ±clip) with
//! std = √(var + 1e-8) (see [`VARIANCE_EPSILON`]).
//!
//! What one chunk can do to the statistics is bounded: each ingested value is first clipped
//! to mean ± [`OBSERVATION_CLIP`]·max(std, [`INGEST_SCALE_FLOOR`]) of the statistics in use
//! (the distance at which the policy's input is clipped anyway), so one outlier among N
//! samples grows a variance by at most a factor 1 + 100/N, while a genuine shift of the
//! distribution is still followed, its variance growing geometrically commit by commit; and
//! statistics that would not be finite are never committed.

use std::collections::HashMap;

use tch::{Device, Kind, Tensor};

use super::config::{OBSERVATION_CLIP, VARIANCE_EPSILON};
use super::policy::NormalizerSnapshot;

/// Smallest scale an ingested value is clipped by, raw observation units: 1, the scale of
/// the identity normaliser a run starts with, so the first observations (and components that
/// were constant so far) are clipped to ±10 units around the mean, not to ±10⁻³.
pub const INGEST_SCALE_FLOOR: f32 = 1.0;

/// Count, mean and sum of squared deviations (M2) per component, in f64.
#[derive(Debug, Clone, PartialEq)]
pub struct RunningStats {
    /// Samples seen.
    pub count: u64,
    /// Mean per component.
    pub mean: Vec<f64>,
    /// Σ (x − mean)² per component.
    pub m2: Vec<f64>,
}

impl RunningStats {
    /// No samples of `size` components.
    pub fn new(size: usize) -> Self {
        Self {
            count: 0,
            mean: vec![0.0; size],
            m2: vec![0.0; size],
        }
    }

    /// Adds the rows of `rows` (row-major, [`Self::mean`]'s length per row): the batch's own
    /// mean and M2 by two passes, then merged.
    pub fn add_rows(&mut self, rows: &[f32]) {
        let size = self.mean.len();
        let n = rows.len() / size;
        if n == 0 {
            return;
        }
        let mut batch = Self::new(size);
        batch.count = n as u64;
        for row in rows.chunks_exact(size) {
            for (m, &x) in batch.mean.iter_mut().zip(row) {
                *m += f64::from(x);
            }
        }
        for m in &mut batch.mean {
            *m /= n as f64;
        }
        for row in rows.chunks_exact(size) {
            for ((s, &m), &x) in batch.m2.iter_mut().zip(&batch.mean).zip(row) {
                let d = f64::from(x) - m;
                *s += d * d;
            }
        }
        self.merge(&batch);
    }

    /// Merges another accumulator (Chan, Golub & LeVeque's parallel formula).
    pub fn merge(&mut self, other: &Self) {
        if other.count == 0 {
            return;
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        for i in 0..self.mean.len() {
            let delta = other.mean[i] - self.mean[i];
            self.mean[i] += delta * nb / n;
            self.m2[i] += other.m2[i] + delta * delta * na * nb / n;
        }
        self.count += other.count;
    }

    /// Whether the count's mean and M2 are finite.
    pub fn is_finite(&self) -> bool {
        self.mean.iter().chain(&self.m2).all(|v| v.is_finite())
    }

    /// Population variance per component (1 before any sample, so the first normaliser is the
    /// identity).
    pub fn variance(&self) -> Vec<f64> {
        if self.count == 0 {
            return vec![1.0; self.mean.len()];
        }
        self.m2.iter().map(|m2| m2 / self.count as f64).collect()
    }

    fn tensors(&self, prefix: &str) -> Vec<(String, Tensor)> {
        vec![
            (
                format!("{prefix}count"),
                Tensor::from_slice(&[self.count as f64]),
            ),
            (format!("{prefix}mean"), Tensor::from_slice(&self.mean)),
            (format!("{prefix}m2"), Tensor::from_slice(&self.m2)),
        ]
    }

    fn from_tensors(
        prefix: &str,
        size: usize,
        tensors: &HashMap<String, Tensor>,
    ) -> Result<Self, String> {
        let get = |name: &str, len: usize| -> Result<Vec<f64>, String> {
            let key = format!("{prefix}{name}");
            let t = tensors
                .get(&key)
                .ok_or_else(|| format!("tensor {key} is missing"))?;
            if t.size() != [len as i64] {
                return Err(format!(
                    "tensor {key} has shape {:?}, expected [{len}]",
                    t.size()
                ));
            }
            Vec::<f64>::try_from(&t.to_kind(Kind::Double)).map_err(|e| format!("tensor {key}: {e}"))
        };
        let count = get("count", 1)?[0];
        if !(count >= 0.0 && count.fract() == 0.0) {
            return Err(format!("tensor {prefix}count = {count} is not a count"));
        }
        Ok(Self {
            count: count as u64,
            mean: get("mean", size)?,
            m2: get("m2", size)?,
        })
    }
}

/// The observation normaliser of an algorithm: statistics of past versions, the pending
/// accumulator, and the f32 mean and std the current version uses.
#[derive(Debug)]
pub struct ObservationNormalizer {
    enabled: bool,
    stats: RunningStats,
    pending: RunningStats,
    mean: Vec<f32>,
    std: Vec<f32>,
    /// Per component, the range ingested values are clipped to.
    ingest_low: Vec<f32>,
    ingest_high: Vec<f32>,
    mean_tensor: Tensor,
    std_tensor: Tensor,
}

impl ObservationNormalizer {
    /// The identity normaliser of `size` components; `enabled: false` keeps it the identity.
    pub fn new(size: usize, enabled: bool, device: Device) -> Self {
        let mut normalizer = Self {
            enabled,
            stats: RunningStats::new(size),
            pending: RunningStats::new(size),
            mean: Vec::new(),
            std: Vec::new(),
            ingest_low: Vec::new(),
            ingest_high: Vec::new(),
            mean_tensor: Tensor::zeros([size as i64], (Kind::Float, device)),
            std_tensor: Tensor::ones([size as i64], (Kind::Float, device)),
        };
        normalizer.refresh();
        normalizer
    }

    /// Queues raw observation rows for the next [`Self::commit`], each value clipped to
    /// mean ± [`OBSERVATION_CLIP`]·max(std, [`INGEST_SCALE_FLOOR`]) of the current version.
    pub fn observe(&mut self, rows: &[f32]) {
        if !self.enabled {
            return;
        }
        let size = self.ingest_low.len();
        let clipped: Vec<f32> = rows
            .chunks_exact(size)
            .flat_map(|row| {
                row.iter()
                    .zip(&self.ingest_low)
                    .zip(&self.ingest_high)
                    .map(|((&x, &low), &high)| x.clamp(low, high))
            })
            .collect();
        self.pending.add_rows(&clipped);
    }

    /// Merges the queued observations into the statistics the normaliser uses; statistics
    /// that would not be finite are not committed (the queue is dropped, logged as an error).
    pub fn commit(&mut self) {
        if self.pending.count == 0 {
            return;
        }
        let mut merged = self.stats.clone();
        merged.merge(&self.pending);
        let ingested = self.pending.count;
        self.pending = RunningStats::new(self.stats.mean.len());
        if !merged.is_finite() {
            tracing::error!(
                "the observation normaliser dropped {ingested} observations: with them its \
                 statistics would not be finite"
            );
            return;
        }
        self.stats = merged;
        self.refresh();
    }

    fn refresh(&mut self) {
        let size = self.stats.mean.len();
        if self.enabled {
            self.mean = self.stats.mean.iter().map(|&m| m as f32).collect();
            self.std = self
                .stats
                .variance()
                .iter()
                .map(|&v| (v + VARIANCE_EPSILON).sqrt() as f32)
                .collect();
        } else {
            self.mean = vec![0.0; size];
            self.std = vec![1.0; size];
        }
        let reach = |s: f32| OBSERVATION_CLIP * s.max(INGEST_SCALE_FLOOR);
        (self.ingest_low, self.ingest_high) = self
            .mean
            .iter()
            .zip(&self.std)
            .map(|(&m, &s)| (m - reach(s), m + reach(s)))
            .unzip();
        let device = self.mean_tensor.device();
        self.mean_tensor = Tensor::from_slice(&self.mean).to_device(device);
        self.std_tensor = Tensor::from_slice(&self.std).to_device(device);
    }

    /// Normalised observations [batch, size] from raw ones (the identity when disabled).
    pub fn normalize(&self, raw: &Tensor) -> Tensor {
        if !self.enabled {
            return raw.shallow_clone();
        }
        ((raw - &self.mean_tensor) / &self.std_tensor)
            .clamp(-f64::from(OBSERVATION_CLIP), f64::from(OBSERVATION_CLIP))
    }

    /// The normaliser of the current version for the actors (disabled: mean 0, std 1 and
    /// clip `f32::MAX`, the identity).
    pub fn snapshot(&self) -> NormalizerSnapshot {
        NormalizerSnapshot {
            mean: self.mean.clone(),
            std: self.std.clone(),
            clip: if self.enabled {
                OBSERVATION_CLIP
            } else {
                f32::MAX
            },
        }
    }

    /// Statistics and pending accumulator as f64 tensors: `count`, `mean`, `m2` and
    /// `pending.count`, `pending.mean`, `pending.m2`.
    pub fn tensors(&self) -> Vec<(String, Tensor)> {
        let mut named = self.stats.tensors("");
        named.extend(self.pending.tensors("pending."));
        named
    }

    /// Restores what [`Self::tensors`] wrote; the error names the tensor at fault.
    pub fn load(&mut self, tensors: &HashMap<String, Tensor>) -> Result<(), String> {
        let size = self.stats.mean.len();
        self.stats = RunningStats::from_tensors("", size, tensors)?;
        self.pending = RunningStats::from_tensors("pending.", size, tensors)?;
        self.refresh();
        Ok(())
    }
}
