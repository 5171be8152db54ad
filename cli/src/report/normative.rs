//! Published normative walking under the report's walking figures: the free-speed group of
//! Schwartz, Rozumalski & Trost (2008), "The effect of walking speed on the gait of typically
//! developing children", J. Biomech. 41(8):1639–1650 (83 children and adolescents, 4–17
//! years), mean ± 1 SD every 2 % of the gait cycle from foot contact: sagittal joint angles,
//! internal joint moments per kg and ground reaction forces in body weights.
//!
//! The paper's spreadsheet is not in the repository: `scripts/normative_gait.py --fetch`
//! (run by `scripts/setup.sh`) downloads it and writes its groups as
//! `$GAIT_CACHE_DIR/normative/schwartz2008.json`, which [`Normative::load`] reads. The signs
//! are turned into the model's: knee_angle is minus the knee flexion, a hip torque is minus
//! the hip extensor moment, an ankle torque minus the plantarflexor moment.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context;

/// How the band is named in the figures' legends (short: the legend sits inside the chart).
pub(crate) const SOURCE: &str = "Schwartz 2008 (normal)";

/// One curve of the spreadsheet: its key in the JSON and the factor that turns it into the
/// quantity of a report figure (sign, units).
#[derive(Debug, Clone, Copy)]
pub(crate) struct NormativeCurve {
    key: &'static str,
    factor: f64,
}

impl NormativeCurve {
    /// The joint angle of coordinate stem `stem` (hip_flexion, knee_angle, ankle_angle), °.
    pub(crate) fn angle(stem: &str) -> Option<Self> {
        Some(match stem {
            "hip_flexion" => Self::new("hip_flexion_deg", 1.0),
            "knee_angle" => Self::new("knee_flexion_deg", -1.0),
            "ankle_angle" => Self::new("ankle_dorsiflexion_deg", 1.0),
            _ => return None,
        })
    }

    /// The internal joint moment at coordinate stem `stem` in the actuator's sign, N·m, of a
    /// body of `mass_kg`.
    pub(crate) fn moment(stem: &str, mass_kg: f64) -> Option<Self> {
        Some(match stem {
            "hip_flexion" => Self::new("hip_extensor_moment_n_m_per_kg", -mass_kg),
            "knee_angle" => Self::new("knee_extensor_moment_n_m_per_kg", mass_kg),
            "ankle_angle" => Self::new("ankle_plantarflexor_moment_n_m_per_kg", -mass_kg),
            _ => return None,
        })
    }

    /// The ground reaction force on a foot, body weights: `vertical` or fore–aft (anterior
    /// positive, as the model's x).
    pub(crate) fn ground_reaction(vertical: bool) -> Self {
        if vertical {
            Self::new("vertical_force_bw", 1.0)
        } else {
            Self::new("anterior_force_bw", 1.0)
        }
    }

    fn new(key: &'static str, factor: f64) -> Self {
        Self { key, factor }
    }
}

/// A curve's mean and SD over the cycle: x in % of the cycle.
pub(crate) struct NormativeBand {
    pub(crate) percent: Vec<f64>,
    pub(crate) mean: Vec<f64>,
    pub(crate) sd: Vec<f64>,
}

/// The free-speed group of the spreadsheet.
pub(crate) struct Normative {
    percent: Vec<f64>,
    curves: BTreeMap<String, Vec<f64>>,
    /// Foot off, % of the cycle: the stance's share.
    pub(crate) foot_off_percent: f64,
}

impl Normative {
    /// Where `normative_gait.py --fetch` writes the groups.
    pub(crate) fn path() -> PathBuf {
        let cache = std::env::var_os("GAIT_CACHE_DIR").map_or_else(
            || PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/gait-rl"),
            PathBuf::from,
        );
        cache.join("normative/schwartz2008.json")
    }

    /// The free-speed group from [`Normative::path`]; `None` when the file is not there (the
    /// report then says how to get it), an error naming the file when it cannot be read.
    pub(crate) fn load() -> anyhow::Result<Option<Self>> {
        let path = Self::path();
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(None);
        };
        let mut groups: BTreeMap<String, BTreeMap<String, serde_json::Value>> =
            serde_json::from_str(&text).with_context(|| {
                format!(
                    "{}: expected the speed groups of normative_gait.py",
                    path.display()
                )
            })?;
        let free = groups
            .remove("free")
            .with_context(|| format!("{}: no 'free' speed group", path.display()))?;
        let foot_off_percent = free
            .get("foot_off_percent")
            .and_then(serde_json::Value::as_f64)
            .with_context(|| {
                format!(
                    "{}: the free group has no 'foot_off_percent'",
                    path.display()
                )
            })?;
        let mut curves = BTreeMap::new();
        for (key, value) in free {
            if let Ok(values) = serde_json::from_value::<Vec<f64>>(value) {
                curves.insert(key, values);
            }
        }
        let percent = curves
            .remove("percent")
            .with_context(|| format!("{}: the free group has no 'percent'", path.display()))?;
        Ok(Some(Self {
            percent,
            curves,
            foot_off_percent,
        }))
    }

    /// The band of `curve`, if the group has it with as many points as the cycle.
    pub(crate) fn band(&self, curve: NormativeCurve) -> Option<NormativeBand> {
        let mean = self.curves.get(curve.key)?;
        let sd = self.curves.get(&format!("{}_sd", curve.key))?;
        (mean.len() == self.percent.len() && sd.len() == self.percent.len()).then(|| {
            NormativeBand {
                percent: self.percent.clone(),
                mean: mean.iter().map(|v| v * curve.factor).collect(),
                sd: sd.iter().map(|v| v * curve.factor.abs()).collect(),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_take_the_models_signs() {
        let normative = Normative {
            percent: vec![0.0, 50.0, 100.0],
            curves: BTreeMap::from([
                ("knee_flexion_deg".to_string(), vec![5.0, 10.0, 5.0]),
                ("knee_flexion_deg_sd".to_string(), vec![1.0, 2.0, 1.0]),
                ("hip_extensor_moment_n_m_per_kg".to_string(), vec![0.5; 3]),
                (
                    "hip_extensor_moment_n_m_per_kg_sd".to_string(),
                    vec![0.1; 3],
                ),
            ]),
            foot_off_percent: 59.0,
        };
        let knee = normative
            .band(NormativeCurve::angle("knee_angle").unwrap())
            .unwrap();
        assert_eq!(knee.mean, vec![-5.0, -10.0, -5.0]);
        assert_eq!(knee.sd, vec![1.0, 2.0, 1.0]);
        let hip = normative
            .band(NormativeCurve::moment("hip_flexion", 70.0).unwrap())
            .unwrap();
        assert!((hip.mean[0] + 35.0).abs() < 1e-12 && (hip.sd[0] - 7.0).abs() < 1e-12);
        assert!(
            normative
                .band(NormativeCurve::ground_reaction(true))
                .is_none()
        );
        assert!(NormativeCurve::angle("pelvis_tilt").is_none());
    }
}
