//! The layering of sim-core's modules (issue 12): no import cycle among sibling modules at any
//! level, and the model a data layer that depends on nothing above it.
//!
//! The check reads `src/**/*.rs` and collects, per file, every module path it names in code
//! (comments are skipped; doc links are not imports): `crate::a::b`, `super::x` (also inside
//! `use crate::{a, b::c}` groups) and paths through the file's own child modules (`mod ball;`
//! then `ball::BallState`). A path resolves to the deepest module that exists. A reference
//! between a module and one of its own descendants stays inside one unit and is not an edge;
//! any other reference is lifted to the two siblings below the modules' common ancestor
//! (`task::config` naming `task::kick::config` is the edge `config → kick` among `task`'s
//! children). Every such sibling graph must be acyclic; a failure names the cycle and, per
//! edge, the file and path that made it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// A module path below the crate root (`[]` is `lib.rs`).
type ModulePath = Vec<String>;

/// What the model may depend on: the force elements and the muscle data it is compiled into.
const MODEL_MAY_USE: [&str; 5] = ["actuation", "contact", "math", "muscle", "passive_forces"];

/// One lifted edge among the children of `parent`, with where it came from.
#[derive(Debug, Clone)]
struct Edge {
    from: String,
    to: String,
    file: String,
    path: String,
}

/// The module graph of a crate: per parent module, the edges among its children.
#[derive(Debug, Default)]
struct Graph {
    levels: BTreeMap<ModulePath, Vec<Edge>>,
}

/// The module path of a source file given relative to `src/`.
fn module_of(file: &str) -> ModulePath {
    let without = file.trim_end_matches(".rs");
    let mut parts: Vec<String> = without.split('/').map(String::from).collect();
    if parts.last().is_some_and(|p| p == "mod" || p == "lib") {
        parts.pop();
    }
    parts
}

/// The source without comments, string literals' contents kept (no module path in this crate's
/// strings looks like `crate::x`).
fn code_only(source: &str) -> String {
    let mut out = String::with_capacity(source.len());
    let mut rest = source;
    while !rest.is_empty() {
        if rest.starts_with("//") {
            let end = rest.find('\n').unwrap_or(rest.len());
            rest = &rest[end..];
        } else if rest.starts_with("/*") {
            let end = rest.find("*/").map_or(rest.len(), |e| e + 2);
            rest = &rest[end..];
        } else {
            let c = rest.chars().next().unwrap();
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The identifier segments of a path starting at `text` (`a::b::C` → `[a, b, C]`); a `{` group
/// expands into one path per member, each with the prefix.
fn paths_at(text: &str) -> Vec<Vec<String>> {
    let mut segments = Vec::new();
    let mut rest = text;
    loop {
        if rest.starts_with('{') {
            return group_members(rest)
                .into_iter()
                .flat_map(paths_at)
                .map(|tail| segments.iter().cloned().chain(tail).collect())
                .chain(std::iter::once(segments.clone()))
                .collect();
        }
        let len = rest.find(|c: char| !is_ident(c)).unwrap_or(rest.len());
        if len == 0 {
            break;
        }
        segments.push(rest[..len].to_string());
        rest = &rest[len..];
        match rest.strip_prefix("::") {
            Some(tail) => rest = tail,
            None => break,
        }
    }
    vec![segments]
}

/// The members of the `{ … }` group that `text` starts with, split at its top-level commas.
fn group_members(text: &str) -> Vec<&str> {
    let mut members = Vec::new();
    let mut depth = 0;
    let mut start = 1;
    for (i, c) in text.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    members.push(&text[start..i]);
                    break;
                }
            }
            ',' if depth == 1 => {
                members.push(&text[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    members
        .into_iter()
        .map(str::trim)
        .filter(|m| !m.is_empty() && *m != "self")
        .collect()
}

/// Every module path named in `code` of the module `module`, absolute, as written.
fn referenced_paths(module: &ModulePath, code: &str) -> Vec<Vec<String>> {
    let children: BTreeSet<String> = code
        .split(';')
        .filter_map(|statement| {
            let words: Vec<&str> = statement.split_whitespace().collect();
            let at = words.iter().position(|w| *w == "mod")?;
            let name = words.get(at + 1)?;
            name.chars().all(is_ident).then(|| name.to_string())
        })
        .collect();
    let mut found = Vec::new();
    for (at, _) in code.char_indices() {
        if at > 0 {
            let before = code[..at].chars().next_back().unwrap();
            if is_ident(before) || before == ':' {
                continue;
            }
        }
        let text = &code[at..];
        let (base, tail): (ModulePath, &str) = if let Some(tail) = text.strip_prefix("crate::") {
            (Vec::new(), tail)
        } else if text.starts_with("super::") {
            let mut base = module.clone();
            let mut tail = text;
            while let Some(rest) = tail.strip_prefix("super::") {
                base.pop();
                tail = rest;
            }
            (base, tail)
        } else if let Some(tail) = text.strip_prefix("self::") {
            (module.clone(), tail)
        } else {
            let len = text.find(|c: char| !is_ident(c)).unwrap_or(text.len());
            if len > 0 && children.contains(&text[..len]) && text[len..].starts_with("::") {
                (module.clone(), text)
            } else {
                continue;
            }
        };
        for path in paths_at(tail) {
            found.push(base.iter().cloned().chain(path).collect());
        }
    }
    found
}

/// The graph of `sources`: (file relative to `src/`, its text).
fn graph(sources: &[(String, String)]) -> Graph {
    let modules: BTreeSet<ModulePath> = sources.iter().map(|(f, _)| module_of(f)).collect();
    // What the crate root re-exports (`pub use model::Model;`), so that `crate::Model` counts as
    // naming `model`.
    let root_exports: BTreeMap<String, Vec<String>> = sources
        .iter()
        .filter(|(f, _)| module_of(f).is_empty())
        .flat_map(|(_, text)| referenced_paths(&Vec::new(), &code_only(text)))
        .filter_map(|path| Some((path.last()?.clone(), path)))
        .collect();
    let mut graph = Graph::default();
    for (file, text) in sources {
        let from = module_of(file);
        for mut path in referenced_paths(&from, &code_only(text)) {
            if let Some(exported) = path.first().and_then(|name| root_exports.get(name)) {
                path.splice(..1, exported.iter().cloned());
            }
            let Some(to) = (0..=path.len())
                .rev()
                .map(|n| path[..n].to_vec())
                .find(|p| modules.contains(p))
            else {
                continue;
            };
            let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
            if common == from.len() || common == to.len() {
                continue;
            }
            graph
                .levels
                .entry(from[..common].to_vec())
                .or_default()
                .push(Edge {
                    from: from[common].clone(),
                    to: to[common].clone(),
                    file: file.clone(),
                    path: path.join("::"),
                });
        }
    }
    graph
}

impl Graph {
    /// The first cycle found, as (the level, its edges in order).
    fn cycle(&self) -> Option<(ModulePath, Vec<Edge>)> {
        for (level, edges) in &self.levels {
            let mut out: BTreeMap<&str, Vec<&Edge>> = BTreeMap::new();
            for edge in edges {
                out.entry(&edge.from).or_default().push(edge);
            }
            // Depth-first search; `stack` holds the edges from the start to the current node.
            let mut done: BTreeSet<&str> = BTreeSet::new();
            for &start in out.keys() {
                let mut stack: Vec<&Edge> = Vec::new();
                if let Some(cycle) = search(start, &out, &mut stack, &mut done) {
                    return Some((level.clone(), cycle));
                }
            }
        }
        None
    }

    /// The modules that `module` (a child of the crate root) names directly.
    fn top_level_dependencies(&self, module: &str) -> BTreeSet<String> {
        self.levels
            .get(&Vec::new())
            .into_iter()
            .flatten()
            .filter(|e| e.from == module)
            .map(|e| e.to.clone())
            .collect()
    }
}

fn search<'a>(
    node: &'a str,
    out: &BTreeMap<&'a str, Vec<&'a Edge>>,
    stack: &mut Vec<&'a Edge>,
    done: &mut BTreeSet<&'a str>,
) -> Option<Vec<Edge>> {
    if done.contains(node) {
        return None;
    }
    for &edge in out.get(node).into_iter().flatten() {
        if let Some(at) = stack.iter().position(|e| e.from == edge.to) {
            let mut cycle: Vec<Edge> = stack[at..].iter().map(|e| (*e).clone()).collect();
            cycle.push(edge.clone());
            return Some(cycle);
        }
        stack.push(edge);
        let found = search(&edge.to, out, stack, done);
        stack.pop();
        if found.is_some() {
            return found;
        }
    }
    done.insert(node);
    None
}

fn describe(level: &ModulePath, cycle: &[Edge]) -> String {
    let level = if level.is_empty() {
        "the crate root".to_string()
    } else {
        level.join("::")
    };
    let steps: Vec<String> = cycle
        .iter()
        .map(|e| format!("  {} → {} (src/{} names {})", e.from, e.to, e.file, e.path))
        .collect();
    format!(
        "import cycle among the modules of {level}:\n{}",
        steps.join("\n")
    )
}

/// Every `.rs` file under `dir`, relative to `root`, with its text.
fn read_sources(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            read_sources(root, &path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let relative = path.strip_prefix(root).unwrap().to_string_lossy();
            let text = std::fs::read_to_string(&path).unwrap();
            out.push((relative.replace('\\', "/"), text));
        }
    }
}

fn sim_core_graph() -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut sources = Vec::new();
    read_sources(&src, &src, &mut sources);
    assert!(sources.len() > 50, "read only {} files", sources.len());
    graph(&sources)
}

#[test]
fn no_import_cycle_among_modules() {
    let graph = sim_core_graph();
    assert!(
        graph.levels.contains_key(&vec!["task".to_string()]),
        "no edge among task's modules was found: the scan is broken"
    );
    if let Some((level, cycle)) = graph.cycle() {
        panic!("{}", describe(&level, &cycle));
    }
}

#[test]
fn the_model_depends_on_nothing_above_it() {
    let graph = sim_core_graph();
    let used = graph.top_level_dependencies("model");
    let above: Vec<&String> = used
        .iter()
        .filter(|m| !MODEL_MAY_USE.contains(&m.as_str()))
        .collect();
    assert!(
        above.is_empty(),
        "model names {above:?}; it may use only {MODEL_MAY_USE:?}"
    );
    for lower in MODEL_MAY_USE {
        let reached = graph.top_level_dependencies(lower);
        assert!(
            !reached.contains("model"),
            "{lower} is below the model but names it"
        );
    }
}

/// The check itself: a planted back-edge is reported with its files.
#[test]
fn a_planted_cycle_is_found() {
    let file = |name: &str, text: &str| (name.to_string(), text.to_string());
    let sources = [
        file(
            "lib.rs",
            "pub mod model;\npub mod dynamics;\npub mod task;\npub use model::Model;",
        ),
        file("model/mod.rs", "mod compile;\npub struct Model;"),
        file(
            "model/compile.rs",
            "// crate::dynamics in a comment is no import\nuse super::Model;",
        ),
        file("dynamics.rs", "use crate::Model;"),
        file("task/mod.rs", "pub mod config;\npub mod kick;"),
        file("task/config.rs", "use super::kick::config::KickConfig;"),
        file("task/kick/mod.rs", "pub mod config;\npub mod environment;"),
        file("task/kick/config.rs", "pub struct KickConfig;"),
        file(
            "task/kick/environment.rs",
            "use crate::{model::Model, dynamics};",
        ),
    ];
    assert!(graph(&sources).cycle().is_none());

    let mut with_back_edge = sources.clone();
    with_back_edge[2]
        .1
        .push_str("\nuse crate::{dynamics::mass_matrix};");
    let (level, cycle) = graph(&with_back_edge).cycle().expect("the cycle is missed");
    assert!(level.is_empty());
    let text = describe(&level, &cycle);
    assert!(
        text.contains("src/model/compile.rs names dynamics::mass_matrix"),
        "{text}"
    );
    assert!(
        text.contains("src/dynamics.rs names model::Model"),
        "{text}"
    );

    let mut task_cycle = sources.clone();
    task_cycle[8]
        .1
        .push_str("\nuse super::super::config::ScenarioConfig;");
    let (level, cycle) = graph(&task_cycle)
        .cycle()
        .expect("the task cycle is missed");
    assert_eq!(level, vec!["task".to_string()]);
    let text = describe(&level, &cycle);
    assert!(text.contains("config → kick"), "{text}");
    assert!(text.contains("kick → config"), "{text}");
}
