//! TOML documents with hostile values, for the property tests of every TOML reader (sim-core's
//! scenarios and models, the learner's experiment configs: `learner/tests/fuzz_config.rs`
//! includes this file by path). A leaf of a valid document is replaced by a value of its own
//! type out of range (zero, negative, huge, tiny, non-finite) or, less often, of another type.

use proptest::prelude::*;

/// Which hostile value replaces a TOML leaf: most keep the leaf's type with a value out of
/// range (zero, negative, huge, tiny, non-finite), some change its type.
#[derive(Debug, Clone, Copy)]
pub struct Hostility {
    kind: u8,
    scale: f64,
}

fn hostility() -> impl Strategy<Value = Hostility> {
    (0..10u8, -1e6..1e6f64).prop_map(|(kind, scale)| Hostility { kind, scale })
}

/// The hostile replacement of `original`.
fn hostile_value(original: &toml::Value, hostility: Hostility) -> toml::Value {
    use toml::Value;
    let Hostility { kind, scale } = hostility;
    match original {
        Value::Float(x) => Value::Float(match kind {
            0 => 0.0,
            1 => -x,
            2 => 1e30,
            3 => -1e30,
            4 => 1e-30,
            5 => f64::NAN,
            6 => f64::INFINITY,
            7 => x * 1e6,
            8 => scale,
            _ => return Value::String("x".into()),
        }),
        Value::Integer(n) => Value::Integer(match kind {
            0 => 0,
            1 => n.saturating_neg(),
            2 => i64::MAX,
            3 => i64::MIN,
            4 => 1_000_000_000,
            5 => n.saturating_mul(1000),
            6 => scale as i64,
            _ => return Value::Float(scale),
        }),
        Value::Boolean(b) => match kind {
            0..=7 => Value::Boolean(!b),
            _ => Value::Integer(1),
        },
        Value::String(_) => Value::String(match kind {
            0 => String::new(),
            1 => "../../../../etc/passwd".into(),
            2 => "x".repeat(100_000),
            3 => "\u{0}".into(),
            4 => "default".into(),
            _ => format!("{scale}"),
        }),
        Value::Array(items) => match kind {
            0..=4 => Value::Array(Vec::new()),
            5..=7 => Value::Array(items.iter().chain(items).cloned().collect()),
            _ => Value::Array(vec![Value::Float(scale); 3]),
        },
        other => other.clone(),
    }
}

/// Every leaf of a TOML document, as the path of keys and indices to it.
fn leaves(value: &toml::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match value {
        toml::Value::Table(table) => {
            for (key, child) in table {
                path.push(key.clone());
                leaves(child, path, out);
                path.pop();
            }
        }
        toml::Value::Array(items) if !items.is_empty() => {
            for (i, child) in items.iter().enumerate() {
                path.push(i.to_string());
                leaves(child, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn leaf_mut<'a>(value: &'a mut toml::Value, path: &[String]) -> &'a mut toml::Value {
    path.iter().fold(value, |node, key| match node {
        toml::Value::Table(table) => table.get_mut(key).expect("a leaf's path"),
        toml::Value::Array(items) => &mut items[key.parse::<usize>().expect("an index")],
        _ => unreachable!("a path goes through tables and arrays"),
    })
}

/// `text` (a TOML document) with the leaves picked by `picks` (fractions of the leaf count)
/// replaced by hostile values.
pub fn with_hostile_values(text: &str, picks: &[(f64, Hostility)]) -> String {
    let mut document: toml::Value = toml::from_str(text).expect("a valid TOML document");
    let mut paths = Vec::new();
    leaves(&document, &mut Vec::new(), &mut paths);
    for &(pick, hostility) in picks {
        let path = &paths[((paths.len() as f64) * pick) as usize];
        let leaf = leaf_mut(&mut document, path);
        *leaf = hostile_value(leaf, hostility);
    }
    toml::to_string(&document).expect("TOML serializes")
}

pub fn hostile_values() -> impl Strategy<Value = Vec<(f64, Hostility)>> {
    prop::collection::vec((0.0..1.0f64, hostility()), 1..4)
}
