//! Training curves of one or more runs from their `metrics.csv` (written by the learner's
//! progress: `time_s`, `env_steps`, `mean_return`, `term_<name>` per reward term, …): each
//! run's curve and, with several runs, their mean and min–max spread on a common grid of env
//! steps.

use std::path::Path;

use anyhow::{Context, bail};

use super::chart::{Band, Chart, Line};
use super::page::Section;

/// Colours of the runs' own curves.
pub(crate) const RUN_COLOURS: [&str; 6] = [
    "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#bcbd22", "#7f7f7f",
];
/// Points of the common grid the mean is taken on.
const GRID: usize = 60;

/// A run's `metrics.csv`: header and numeric columns (empty or non-numeric cells are NaN).
pub(crate) struct Metrics {
    name: String,
    header: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl Metrics {
    /// Reads `<run>/metrics.csv` (plain CSV, no quoting: the learner writes numbers and words).
    pub(crate) fn read(run: &Path) -> anyhow::Result<Self> {
        let path = run.join("metrics.csv");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .with_context(|| format!("{}: empty", path.display()))?
            .split(',')
            .map(str::to_string)
            .collect();
        let mut columns = vec![Vec::new(); header.len()];
        for (k, line) in lines.enumerate() {
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != header.len() {
                bail!(
                    "{} line {}: {} cells, expected {} (the header's)",
                    path.display(),
                    k + 2,
                    cells.len(),
                    header.len()
                );
            }
            for (column, cell) in columns.iter_mut().zip(cells) {
                column.push(cell.parse().unwrap_or(f64::NAN));
            }
        }
        Ok(Self {
            name: run_name(run),
            header,
            columns,
        })
    }

    /// The column `name`, if the file has it.
    pub(crate) fn column(&self, name: &str) -> Option<&[f64]> {
        let j = self.header.iter().position(|h| h == name)?;
        Some(&self.columns[j])
    }
}

/// A run's label: its directory's name, or its parent's where that is `run` (as in
/// `runs/results/<row>/seed-<n>/run`).
fn run_name(run: &Path) -> String {
    let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
    match name(run) {
        Some(n) if n == "run" => run.parent().and_then(name).unwrap_or(n),
        Some(n) => n,
        None => run.display().to_string(),
    }
}

/// The training section for `runs` (the first is the report's run).
pub(crate) fn section(runs: &[&Path]) -> anyhow::Result<Section> {
    let metrics: Vec<Metrics> = runs
        .iter()
        .map(|r| Metrics::read(r))
        .collect::<anyhow::Result<_>>()?;
    let mut section = Section::new(
        "Training",
        &format!(
            "Mean episode return and each reward term's mean return per episode against env \
             steps, and the return against wall time ({} run{}{}).",
            metrics.len(),
            if metrics.len() == 1 { "" } else { "s" },
            if metrics.len() > 1 {
                "; black: their mean, grey band: min–max"
            } else {
                ""
            }
        ),
    );
    let terms: Vec<String> = metrics[0]
        .header
        .iter()
        .filter_map(|h| h.strip_prefix("term_"))
        .map(str::to_string)
        .collect();
    let mut charts = vec![(
        "training_return".to_string(),
        curves(
            &metrics,
            "env_steps",
            "mean_return",
            "mean return",
            1e-6,
            "env steps (M)",
        ),
    )];
    charts.push((
        "training_return_time".into(),
        curves(
            &metrics,
            "time_s",
            "mean_return",
            "mean return",
            1.0 / 60.0,
            "wall time (min)",
        ),
    ));
    for term in &terms {
        charts.push((
            format!("training_{term}"),
            curves(
                &metrics,
                "env_steps",
                &format!("term_{term}"),
                term,
                1e-6,
                "env steps (M)",
            ),
        ));
    }
    for (name, chart) in charts {
        section.figure(&name, chart);
    }
    section.table(
        &[
            "run",
            "env steps (M)",
            "wall time (min)",
            "last mean return",
        ],
        summary(&metrics),
    );
    Ok(section)
}

/// Per run: its name, env steps, wall time and last mean return.
fn summary(metrics: &[Metrics]) -> Vec<Vec<String>> {
    metrics
        .iter()
        .map(|m| {
            let last = |c: &str| {
                m.column(c)
                    .and_then(|v| v.last().copied())
                    .unwrap_or(f64::NAN)
            };
            vec![
                m.name.clone(),
                format!("{:.2}", last("env_steps") * 1e-6),
                format!("{:.1}", last("time_s") / 60.0),
                format!("{:.3}", last("mean_return")),
            ]
        })
        .collect()
}

/// `y` against `x` (scaled by `x_scale`) of every run, and their mean and spread.
fn curves(
    metrics: &[Metrics],
    x: &str,
    y: &str,
    title: &str,
    x_scale: f64,
    x_label: &str,
) -> Chart {
    let mut chart = Chart::new(title, x_label, "per episode");
    let mut series = Vec::new();
    for (k, m) in metrics.iter().enumerate() {
        let (Some(xs), Some(ys)) = (m.column(x), m.column(y)) else {
            continue;
        };
        let points: Vec<(f64, f64)> = xs
            .iter()
            .map(|v| v * x_scale)
            .zip(ys.iter().copied())
            .collect();
        chart.lines.push(Line {
            label: m.name.clone(),
            points: points.clone(),
            colour: RUN_COLOURS[k % RUN_COLOURS.len()],
            dashed: false,
        });
        series.push(points);
    }
    if series.len() > 1 {
        let (grid, at) = common_grid(&series);
        let stat = |f: fn(f64, f64) -> f64, start: f64| -> Vec<f64> {
            (0..grid.len())
                .map(|i| at.iter().map(|s| s[i]).fold(start, f))
                .collect()
        };
        chart.bands.push(Band {
            x: grid.clone(),
            low: stat(f64::min, f64::INFINITY),
            high: stat(f64::max, f64::NEG_INFINITY),
            colour: "#555555",
        });
        chart.lines.push(Line {
            label: "mean".into(),
            points: mean_curve(&series),
            colour: "#000000",
            dashed: false,
        });
    }
    chart
}

/// A grid of [`GRID`] points from 0 to the end of the shortest series, and every series
/// interpolated on it.
fn common_grid(series: &[Vec<(f64, f64)>]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let end = series
        .iter()
        .filter_map(|s| s.last().map(|p| p.0))
        .fold(f64::INFINITY, f64::min);
    let grid: Vec<f64> = (0..GRID)
        .map(|i| end * i as f64 / (GRID - 1) as f64)
        .collect();
    let at = series.iter().map(|s| interpolate(s, &grid)).collect();
    (grid, at)
}

/// The mean of several curves (x increasing) on their common grid.
pub(crate) fn mean_curve(series: &[Vec<(f64, f64)>]) -> Vec<(f64, f64)> {
    if series.is_empty() {
        return Vec::new();
    }
    let (grid, at) = common_grid(series);
    grid.iter()
        .enumerate()
        .map(|(i, &x)| (x, at.iter().map(|s| s[i]).sum::<f64>() / at.len() as f64))
        .collect()
}

/// `points` (x increasing) linearly interpolated at `grid`; NaN outside or where a neighbour
/// is missing.
fn interpolate(points: &[(f64, f64)], grid: &[f64]) -> Vec<f64> {
    grid.iter()
        .map(|&x| {
            let k = points.partition_point(|p| p.0 < x);
            match (k.checked_sub(1).map(|j| points[j]), points.get(k)) {
                (_, Some(&(x1, y1))) if x1 == x => y1,
                (Some((x0, y0)), Some(&(x1, y1))) if x1 > x0 => {
                    y0 + (y1 - y0) * (x - x0) / (x1 - x0)
                }
                _ => f64::NAN,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_linear_inside_and_missing_outside() {
        let points = [(0.0, 0.0), (1.0, 10.0), (2.0, 0.0)];
        let at = interpolate(&points, &[0.0, 0.5, 1.5, 2.0, 3.0]);
        assert_eq!(&at[..4], &[0.0, 5.0, 5.0, 0.0]);
        assert!(at[4].is_nan());
    }

    #[test]
    fn metrics_files_name_the_line_that_does_not_fit() {
        let dir = std::env::temp_dir().join(format!("gait-report-metrics-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("metrics.csv"),
            "time_s,env_steps,mean_return,bottleneck\n1,100,-5,actor-bound\n2,200\n",
        )
        .unwrap();
        let error = Metrics::read(&dir).err().unwrap().to_string();
        assert!(
            error.contains("line 3") && error.contains("expected 4"),
            "{error}"
        );
        std::fs::write(
            dir.join("metrics.csv"),
            "time_s,env_steps,mean_return,bottleneck\n1,100,-5,actor-bound\n2,200,-3,balanced\n",
        )
        .unwrap();
        let m = Metrics::read(&dir).unwrap();
        assert_eq!(m.column("mean_return").unwrap(), &[-5.0, -3.0]);
        assert!(m.column("bottleneck").unwrap()[0].is_nan());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
