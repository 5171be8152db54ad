//! `gait report` on real runs: a torque walk and a muscle walk trained briefly by `gait train`
//! (the real learner, actors and gRPC), then reported: the page self-contained, every figure
//! drawn with data and in the page, the muscle figures only for the muscle model, and the
//! episode's record beside it.

mod common;

use std::path::Path;
use std::process::Command;

/// Trains `config` for `budget` env steps with one actor into `run`, writing progress every
/// 0.2 s (not the default 2 s): a release build trains the budget in about 2 s, and each
/// training curve needs at least two progress rows to draw a line.
fn train(config: &str, budget: &str, run: &Path) {
    let text = std::fs::read_to_string(common::repo_root().join(config)).unwrap();
    assert!(text.contains("[experiment]\n"), "{config}: no [experiment]");
    let frequent = text.replacen(
        "[experiment]\n",
        "[experiment]\nprogress_interval_s = 0.2\n",
        1,
    );
    let copy = run.with_extension("toml");
    std::fs::write(&copy, frequent).unwrap();
    let output = Command::new(common::gait())
        .arg("train")
        .arg(&copy)
        .args(["--actors", "1", "--budget", budget, "--run-dir"])
        .arg(run)
        .env_remove("GAIT_TOKEN")
        .output()
        .expect("gait train runs");
    assert!(
        output.status.success(),
        "gait train {config}: {}",
        common::stderr(&output)
    );
}

/// Reports `run` (compared with `compare`) into `out`; returns the page.
fn report(run: &Path, compare: &Path, out: &Path) -> String {
    let output = Command::new(common::gait())
        .arg("report")
        .arg(run)
        .arg("--compare")
        .arg(compare)
        .args(["--duration", "2", "--out"])
        .arg(out)
        .output()
        .expect("gait report runs");
    assert!(
        output.status.success(),
        "gait report: {}\n{}",
        common::stdout(&output),
        common::stderr(&output)
    );
    println!("{}", common::stdout(&output));
    std::fs::read_to_string(out.join("index.html")).expect("index.html written")
}

/// Every figure in `out/figures` is in the page and draws at least one line with points.
fn figures_are_drawn(page: &str, out: &Path) -> Vec<String> {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(out.join("figures")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(
            svg.contains("<polyline points=\"") && !svg.contains("points=\"\""),
            "{name}: no line drawn"
        );
        assert!(
            page.contains(&format!("<figure id=\"{name}\">")),
            "{name} is not in the page"
        );
        names.push(name);
    }
    // The figures and the stick-figure player's.
    assert_eq!(page.matches("<svg xmlns=").count(), names.len() + 1);
    let without_namespace = page.replace("http://www.w3.org/2000/svg", "");
    assert!(
        !without_namespace.contains("http")
            && !page.contains("<script src")
            && !page.contains("<link"),
        "the page is self-contained: nothing to fetch"
    );
    names
}

/// The animated stick figure's frames in the page.
fn animation_frames(page: &str) -> Vec<serde_json::Value> {
    let (_, rest) = page
        .split_once("<script type=\"application/json\" id=\"stick-figure-frames\">")
        .expect("the page holds the animation's frames");
    let json = rest.split("</script>").next().unwrap();
    let animation: serde_json::Value = serde_json::from_str(json).unwrap();
    assert!(page.contains("mountStickPlayer(document.getElementById(\"stick-figure\"))"));
    animation["frames"].as_array().unwrap().clone()
}

#[test]
fn reports_of_a_torque_and_a_muscle_walk() {
    let dir = common::scratch("report");
    for (config, budget, muscles) in [
        ("configs/walk_torque_ppo.toml", "8k", false),
        ("configs/walk_muscle_ppo.toml", "4k", true),
    ] {
        let (run, out) = (dir.join("run"), dir.join("out"));
        let _ = std::fs::remove_dir_all(&run);
        train(config, budget, &run);
        // Compared with itself: the mean and spread of the training curves are drawn all the
        // same (one training per model keeps the test short).
        let page = report(&run, &run, &out);
        let names = figures_are_drawn(&page, &out);
        for expected in [
            "training_return",
            "training_imitation",
            "tracking_knee_angle",
            "limit_cycle_ankle_angle",
            "load_hip_flexion",
            "grf_y",
        ] {
            assert!(
                names.iter().any(|n| n == expected),
                "{config}: no {expected}"
            );
        }
        assert_eq!(
            names.iter().any(|n| n.starts_with("activation_")),
            muscles,
            "{config}: activation figures only for muscles"
        );
        assert!(page.contains(if muscles {
            "Muscle moments"
        } else {
            "Joint torques"
        }));
        assert!(page.contains("roughness"));
        // Where a muscle model's energy goes, beside static optimisation of the same motion.
        assert_eq!(
            page.contains("<h2>Metabolic energy</h2>"),
            muscles,
            "{config}: the energy section only for muscles"
        );
        if muscles {
            assert!(
                page.contains("all muscles (gross W/kg)") && page.contains("maintenance heat"),
                "{config}: the energy tables"
            );
        }
        let frames = animation_frames(&page);
        assert!(!frames.is_empty(), "{config}: no frame");
        for frame in &frames {
            let (policy, reference) = (&frame[0], &frame[1]);
            assert!(
                policy["b"].as_array().unwrap().len() >= 8,
                "{config}: {policy}"
            );
            assert!(
                reference["b"].as_array().is_some(),
                "{config}: the reference"
            );
            assert_eq!(
                policy["m"].as_array().unwrap().len(),
                if muscles { 14 } else { 0 },
                "{config}: muscles drawn for the muscle model only"
            );
        }
        for file in ["episode.mot", "episode.sto", "episode.csv"] {
            assert!(out.join(file).is_file(), "{file}");
        }
        let _ = std::fs::remove_dir_all(&out);
    }
    std::fs::remove_dir_all(dir).unwrap();
}
