//! The report and the live dashboard in a real browser (headless Chromium, Debian's
//! `chromium`, which `scripts/setup.sh` installs): a torque walk trained briefly by
//! `gait train` (a checkpoint judged after every update) while the browser loads the
//! learner's dashboard — its curves drawn, no script error, its env steps advancing, and the
//! newest judged policy's stick figure playing — then `gait report` of that run: every figure
//! drawn in the page and its animated stick figure playing. Screenshots go to
//! `<target dir>/browser-screenshots/`.

mod common;

use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// Chromium, or a failure that says how to install it (never a skip).
fn chromium() -> PathBuf {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|p| p.join("chromium"))
            .find(|p| p.is_file())
    });
    found.expect(
        "chromium not found: run scripts/setup.sh, or install it (apt-get install chromium)",
    )
}

/// Where the screenshots go.
fn screenshots() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| common::repo_root().join("target"));
    let dir = target.join("browser-screenshots");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The page at `url` after its scripts ran for `budget_ms` of virtual time: its DOM, and
/// Chromium's log (console messages included). A screenshot too, when `screenshot` is given.
fn load(url: &str, budget_ms: u32, screenshot: Option<&Path>) -> (String, String) {
    let profile = common::scratch(&format!("chromium-{}", budget_ms));
    let common_args = |c: &mut Command| {
        c.args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1300,1000",
            &format!("--virtual-time-budget={budget_ms}"),
        ])
        .arg(format!("--user-data-dir={}", profile.display()));
    };
    let mut dump = Command::new(chromium());
    common_args(&mut dump);
    let output = dump
        .arg("--dump-dom")
        .arg(url)
        .output()
        .expect("chromium runs");
    assert!(
        output.status.success(),
        "chromium: {}",
        common::stderr(&output)
    );
    if let Some(path) = screenshot {
        let mut shot = Command::new(chromium());
        common_args(&mut shot);
        let status = shot
            .arg(format!("--screenshot={}", path.display()))
            .arg(url)
            .output()
            .expect("chromium runs");
        assert!(status.status.success() && path.is_file(), "no screenshot");
        println!("screenshot: {}", path.display());
    }
    (common::stdout(&output), common::stderr(&output))
}

/// No script of the page failed.
fn no_script_errors(log: &str, page: &str) {
    for line in log.lines() {
        assert!(
            !(line.contains("CONSOLE") && (line.contains("Uncaught") || line.contains("Error"))),
            "{page}: {line}"
        );
    }
}

/// The frame the stick-figure player in the element `id` shows, and the bones drawn in it.
fn player_frame(dom: &str, id: &str) -> (usize, usize) {
    let (_, player) = dom
        .split_once(&format!("id=\"{id}\""))
        .unwrap_or_else(|| panic!("no player {id}"));
    let player = player.split("</svg>").next().unwrap();
    let frame = player
        .split_once("data-frame=\"")
        .and_then(|(_, rest)| rest.split('"').next()?.parse().ok())
        .unwrap_or_else(|| panic!("the player {id} drew no frame: {player}"));
    (frame, player.matches("<line ").count())
}

/// The env steps the dashboard shows (the fact labelled so).
fn env_steps_shown(dom: &str) -> u64 {
    let (before, _) = dom
        .split_once("</b><span>env steps</span>")
        .unwrap_or_else(|| panic!("no env steps on the dashboard:\n{dom}"));
    before.rsplit("<b>").next().unwrap().parse().unwrap()
}

#[test]
fn the_dashboard_and_the_report_render_in_chromium() {
    let dir = common::scratch("browser");
    let run = dir.join("run");
    // The default walk, a checkpoint (and its judged episode) after every update.
    let config = dir.join("walk_torque_ppo.toml");
    let text = std::fs::read_to_string(common::repo_root().join("configs/walk_torque_ppo.toml"))
        .unwrap()
        .replace(
            "checkpoint_every_updates = 20",
            "checkpoint_every_updates = 1",
        );
    assert!(text.contains("checkpoint_every_updates = 1"));
    std::fs::write(&config, text).unwrap();
    let mut train = Command::new(common::gait())
        .arg("train")
        .arg(&config)
        .args(["--actors", "1", "--budget", "10m", "--run-dir"])
        .arg(&run)
        .env_remove("GAIT_TOKEN")
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(train.stdout.take().unwrap()).lines();
    let url = loop {
        let line = lines
            .next()
            .expect("gait train announces the learner")
            .unwrap();
        if let Some((_, rest)) = line.split_once("live dashboard ") {
            break rest.split(';').next().unwrap().trim().to_string();
        }
    };
    // Keep reading the progress, so the pipe never fills.
    let reader = std::thread::spawn(move || lines.map_while(Result::ok).count());
    let shots = screenshots();
    dashboard_advances_and_plays(&url, &run, &shots);
    // Enough: SIGTERM makes gait train checkpoint and stop.
    let status = Command::new("kill")
        .args(["-TERM", &train.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    train.wait().unwrap();
    reader.join().unwrap();
    report_draws_and_plays(&run, &dir.join("report"), &shots);
}

/// The dashboard at `url` of the learner training `run`: curves drawn, env steps advancing,
/// then the first judged checkpoint's episode drawn.
fn dashboard_advances_and_plays(url: &str, run: &Path, shots: &Path) {
    std::thread::sleep(Duration::from_secs(10));
    let (dom, log) = load(url, 3000, Some(&shots.join("dashboard-0.png")));
    no_script_errors(&log, url);
    assert!(dom.matches("<polyline points=\"").count() >= 2, "{dom}");
    let first = env_steps_shown(&dom);
    // Chunks of 2,048 env steps arrive every few seconds (debug builds are slow): look again
    // until the dashboard shows more.
    let deadline = std::time::Instant::now() + Duration::from_secs(150);
    loop {
        std::thread::sleep(Duration::from_secs(3));
        let (dom, log) = load(url, 3000, None);
        no_script_errors(&log, url);
        // The one actor's row: its name from `gait train`, its pace over the last 10 s (a
        // chunk within them).
        let actors = actor_rows(&dom);
        assert!(
            matches!(actors.as_slice(), [row] if row[0] == "local-0"),
            "{actors:?}"
        );
        let steps_per_s: f64 = actors[0][4].parse().unwrap_or(0.0);
        if env_steps_shown(&dom) > first && steps_per_s > 0.0 {
            load(url, 3000, Some(&shots.join("dashboard-1.png")));
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the dashboard's env steps stayed at {first} or its actor's pace at 0: {actors:?}"
        );
    }
    // The first judged checkpoint's episode plays on the dashboard.
    let episode = run.join("latest_episode.json");
    while !episode.is_file() {
        assert!(
            std::time::Instant::now() < deadline + Duration::from_secs(150),
            "no checkpoint was judged"
        );
        std::thread::sleep(Duration::from_secs(2));
    }
    let (dom, log) = load(url, 2500, Some(&shots.join("dashboard-episode.png")));
    no_script_errors(&log, url);
    // Drawn (it loops, so the frame after 2.5 s depends on the episode's length).
    let (frame, bones) = player_frame(&dom, "latest-episode");
    assert!(bones >= 8, "frame {frame}, {bones} bones");
    assert!(dom.contains("judged by the scenario's criterion"), "{dom}");
}

/// The cells of each row of the dashboard's actors table.
fn actor_rows(dom: &str) -> Vec<Vec<String>> {
    let table = dom
        .split_once("<table id=\"actors\">")
        .and_then(|(_, rest)| rest.split_once("</table>"))
        .unwrap_or_else(|| panic!("no actors table on the dashboard:\n{dom}"))
        .0;
    let body = table.split_once("<tbody>").map_or("", |(_, b)| b);
    body.split("<tr")
        .skip(1)
        .map(|row| {
            row.split("<td>")
                .skip(1)
                .map(|cell| cell.split("</td>").next().unwrap_or("").to_string())
                .collect()
        })
        .collect()
}

/// `gait report` of `run` into `out`: its animated stick figure plays and every figure draws.
fn report_draws_and_plays(run: &Path, out: &Path, shots: &Path) {
    let output = Command::new(common::gait())
        .arg("report")
        .arg(run)
        .args(["--duration", "2", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", common::stderr(&output));
    let page = format!("file://{}", out.join("index.html").display());
    let (dom, log) = load(&page, 500, Some(&shots.join("report.png")));
    no_script_errors(&log, &page);
    // The animated stick figure plays (once, without its loop): later in (virtual) time, a
    // later frame (25 per second: frame 2 or so after 0.1 s, 15 after 0.6 s).
    let (early_dom, _) = load(&page, 100, None);
    let (early, _) = player_frame(&early_dom, "stick-figure");
    let (late_dom, _) = load(&page, 600, None);
    let (late, bones) = player_frame(&late_dom, "stick-figure");
    assert!(
        bones >= 16,
        "the policy's and the reference's bones: {bones}"
    );
    assert!(late > early, "the player stayed at frame {early}");
    let figures = dom.matches("<figure id=").count();
    assert!(figures >= 10, "{figures} figures");
    for figure in dom.split("<figure id=").skip(1) {
        let body = figure.split("</figure>").next().unwrap();
        assert!(
            body.contains("<polyline points=\"") && !body.contains("points=\"\""),
            "a figure without data: {}",
            &body[..body.len().min(200)]
        );
    }
}
