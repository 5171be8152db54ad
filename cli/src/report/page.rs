//! The report's HTML page: sections of figures (inline SVG, each also written to
//! `figures/<name>.svg`), tables of the numbers beside them and the animated stick figure
//! (its frames and player script inline). Plain HTML, CSS and one script: it opens from disk
//! in any browser, with nothing to fetch.

use std::fmt::Write;
use std::path::Path;

use anyhow::Context;
use gait_actor::criteria::{Bound, Verdict};
use gait_actor::evaluate::animation::{Animation, PLAYER_JS, player_html};
use gait_proto::v1::EpisodeEvaluation;

use super::chart::Chart;

/// One section: a heading, a sentence on what it shows, figures and tables.
pub(crate) struct Section {
    title: String,
    caption: String,
    figures: Vec<(String, String)>,
    tables: Vec<(Vec<String>, Vec<Vec<String>>)>,
    /// Stick-figure players: element id and the frames' JSON.
    players: Vec<(String, String)>,
}

impl Section {
    pub(crate) fn new(title: &str, caption: &str) -> Self {
        Self {
            title: title.to_string(),
            caption: caption.to_string(),
            figures: Vec::new(),
            tables: Vec::new(),
            players: Vec::new(),
        }
    }

    /// Adds a stick-figure player of `animation` with the element id `id`.
    pub(crate) fn player(&mut self, id: &str, animation: &Animation) {
        // Inside <script>, "</" would end the element early.
        self.players
            .push((id.to_string(), animation.to_json().replace("</", "<\\/")));
    }

    /// Adds `chart` as the figure `name` (its file `figures/<name>.svg`).
    pub(crate) fn figure(&mut self, name: &str, chart: Chart) {
        self.figures.push((name.to_string(), chart.to_svg()));
    }

    /// Adds a table.
    pub(crate) fn table(&mut self, header: &[&str], rows: Vec<Vec<String>>) {
        if !rows.is_empty() {
            self.tables
                .push((header.iter().map(|h| h.to_string()).collect(), rows));
        }
    }
}

/// The page being assembled.
pub(crate) struct Page {
    title: String,
    intro: String,
    sections: Vec<Section>,
}

impl Page {
    pub(crate) fn new(title: &str) -> Self {
        Self {
            title: title.to_string(),
            intro: String::new(),
            sections: Vec::new(),
        }
    }

    pub(crate) fn intro(&mut self, text: &str) {
        self.intro = text.to_string();
    }

    pub(crate) fn push(&mut self, section: Section) {
        self.sections.push(section);
    }

    /// Writes `dir/index.html` and `dir/figures/*.svg`; returns the number of figures.
    pub(crate) fn write(&self, dir: &Path) -> anyhow::Result<usize> {
        let mut html = String::new();
        let _ = write!(
            html,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <title>{}</title>\n<style>\nbody {{ font-family: sans-serif; margin: 2em; \
             color: #222; }}\n.figures {{ display: flex; flex-wrap: wrap; gap: 8px; }}\n\
             figure {{ margin: 0; }}\ntable {{ border-collapse: collapse; margin: 1em 0; }}\n\
             td, th {{ border: 1px solid #ccc; padding: 2px 8px; text-align: left; }}\n\
             .pass {{ color: #2a7d2a; font-weight: bold; }}\n.fail {{ color: #b22222; \
             font-weight: bold; }}\n</style>\n</head>\n<body>\n<h1>{}</h1>\n<p>{}</p>\n",
            escape(&self.title),
            escape(&self.title),
            escape(&self.intro)
        );
        let mut figures = 0;
        for section in &self.sections {
            let _ = write!(
                html,
                "<section>\n<h2>{}</h2>\n<p>{}</p>\n",
                escape(&section.title),
                escape(&section.caption)
            );
            for (header, rows) in &section.tables {
                html.push_str(&table_html(header, rows));
            }
            for (id, frames) in &section.players {
                html.push_str(&player_html(id, false));
                let _ = writeln!(
                    html,
                    "<script type=\"application/json\" id=\"{id}-frames\">{frames}</script>"
                );
            }
            html.push_str("<div class=\"figures\">\n");
            for (name, svg) in &section.figures {
                let path = dir.join("figures").join(format!("{name}.svg"));
                std::fs::write(&path, svg)
                    .with_context(|| format!("writing {}", path.display()))?;
                let body = svg.split_once("?>\n").map_or(svg.as_str(), |(_, b)| b);
                let _ = write!(html, "<figure id=\"{}\">\n{body}</figure>\n", escape(name));
                figures += 1;
            }
            html.push_str("</div>\n</section>\n");
        }
        let players: Vec<&String> = self
            .sections
            .iter()
            .flat_map(|s| s.players.iter().map(|(id, _)| id))
            .collect();
        if !players.is_empty() {
            let _ = writeln!(html, "<script>\n{PLAYER_JS}");
            for id in players {
                let _ = writeln!(
                    html,
                    "mountStickPlayer(document.getElementById(\"{id}\")).load(JSON.parse(\
                     document.getElementById(\"{id}-frames\").textContent));"
                );
            }
            html.push_str("</script>\n");
        }
        html.push_str("</body>\n</html>\n");
        let index = dir.join("index.html");
        std::fs::write(&index, html).with_context(|| format!("writing {}", index.display()))?;
        Ok(figures)
    }
}

/// The criterion's checks and the episode's measures.
pub(crate) fn verdict_section(verdict: &Verdict, episode: &EpisodeEvaluation) -> Section {
    let mut section = Section::new(
        "Criterion and gait measures",
        &format!(
            "The scenario's criterion on this episode: {} (score {:.3}). Then the gait \
             measures of `gait eval`.",
            if verdict.pass { "PASS" } else { "FAIL" },
            verdict.score
        ),
    );
    let checks = verdict
        .checks
        .iter()
        .map(|c| {
            let bound = match c.bound {
                Bound::AtLeast => "≥",
                Bound::AtMost => "≤",
            };
            vec![
                c.name.clone(),
                format!("{:.3}", c.measured),
                format!("{bound} {:.3}", c.goal),
                if c.pass { "PASS" } else { "FAIL" }.to_string(),
            ]
        })
        .collect();
    section.table(&["check", "measured", "goal", "verdict"], checks);
    section.table(&["measure", "value"], super::measures(episode));
    section
}

/// The episode's animated stick figure.
pub(crate) fn animation_section(animation: &Animation) -> Section {
    let mut section = Section::new(
        "The episode animated",
        &format!(
            "The policy's stick figure (red; right side dark, left light) over the reference's \
             (green, dashed) at the same instants, muscles coloured blue (inactive) to red (fully \
             active); the view follows the pelvis, ground ticks every 0.5 m. The first {:.0} s \
             ({} frames at {:.0} per second).",
            (animation.frames() - 1) as f64 * animation.dt_s,
            animation.frames(),
            1.0 / animation.dt_s
        ),
    );
    section.player("stick-figure", animation);
    section
}

fn table_html(header: &[String], rows: &[Vec<String>]) -> String {
    let mut html = String::from("<table>\n<tr>");
    for h in header {
        let _ = write!(html, "<th>{}</th>", escape(h));
    }
    html.push_str("</tr>\n");
    for row in rows {
        html.push_str("<tr>");
        for cell in row {
            let class = match cell.as_str() {
                "PASS" => " class=\"pass\"",
                "FAIL" => " class=\"fail\"",
                _ => "",
            };
            let _ = write!(html, "<td{class}>{}</td>", escape(cell));
        }
        html.push_str("</tr>\n");
    }
    html.push_str("</table>\n");
    html
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
