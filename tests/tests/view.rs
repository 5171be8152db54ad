//! `gait view`: the filmstrip and joint-angle curves of a motion, as SVG and PNG, on real
//! recordings; muscle colours from the activations in the file; clear errors.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{run_gait as gait, scratch, shared_dir, stderr};
use quick_xml::Reader;
use quick_xml::events::Event;

/// An element of the drawing with its attributes and the `class` of every enclosing element.
#[derive(Debug)]
struct Element {
    name: String,
    attributes: BTreeMap<String, String>,
    ancestors: Vec<String>,
    text: String,
}

impl Element {
    fn attr(&self, key: &str) -> &str {
        self.attributes.get(key).map_or("", String::as_str)
    }

    fn class(&self) -> &str {
        self.attr("class")
    }

    fn within(&self, class: &str) -> bool {
        self.ancestors.iter().any(|c| c == class)
    }
}

fn element(tag: &quick_xml::events::BytesStart<'_>, ancestors: &[String]) -> Element {
    let mut attributes = BTreeMap::new();
    for attribute in tag.attributes() {
        let attribute = attribute.expect("well-formed attribute");
        let value = attribute
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .expect("attribute value")
            .into_owned();
        attributes.insert(attribute.key.as_ref().to_string(), value);
    }
    Element {
        name: tag.name().as_ref().to_string(),
        attributes,
        ancestors: ancestors.to_vec(),
        text: String::new(),
    }
}

/// Every element of an SVG file, in document order; panics unless it is well-formed XML with
/// an `<svg>` root.
fn parse_svg(path: &Path) -> Vec<Element> {
    let source = std::fs::read_to_string(path).expect("the SVG is written");
    let mut reader = Reader::from_str(&source);
    reader.config_mut().trim_text(true);
    let mut elements: Vec<Element> = Vec::new();
    let mut open: Vec<(String, usize)> = Vec::new();
    let mut roots = 0;
    loop {
        let event = reader
            .read_event()
            .unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
        let classes: Vec<String> = open
            .iter()
            .map(|(_, i)| elements[*i].class().to_string())
            .collect();
        match event {
            Event::Start(tag) => {
                if open.is_empty() {
                    roots += 1;
                }
                let e = element(&tag, &classes);
                open.push((e.name.clone(), elements.len()));
                elements.push(e);
            }
            Event::Empty(tag) => elements.push(element(&tag, &classes)),
            Event::End(tag) => {
                let (name, _) = open.pop().expect("balanced tags");
                assert_eq!(name, tag.name().as_ref().to_string(), "mismatched tags");
            }
            Event::Text(text) => {
                if let Some((_, i)) = open.last() {
                    elements[*i].text.push_str(&text.xml10_content());
                }
            }
            Event::GeneralRef(entity) => {
                if let Some((_, i)) = open.last() {
                    let decoded = match entity.xml10_content().as_ref() {
                        "amp" => "&",
                        "lt" => "<",
                        "gt" => ">",
                        "quot" => "\"",
                        "apos" => "'",
                        other => panic!("unexpected entity {other}"),
                    };
                    elements[*i].text.push_str(decoded);
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    assert!(open.is_empty(), "unclosed elements {open:?}");
    assert_eq!(roots, 1);
    assert_eq!(elements[0].name, "svg");
    elements
}

fn gaits() -> PathBuf {
    shared_dir().join("data/gaits")
}

fn view(args: &[&str]) -> std::process::Output {
    let mut all = vec!["view"];
    all.extend_from_slice(args);
    gait(&all)
}

/// The colour `gait view` gives activation `a`: blue at 0 to red at 1.
fn activation_colour(a: f64) -> (i32, i32, i32) {
    let red = (255.0 * a.clamp(0.0, 1.0)).round() as i32;
    (red, 0, 255 - red)
}

fn rgb(hex: &str) -> (i32, i32, i32) {
    assert!(hex.starts_with('#') && hex.len() == 7, "colour {hex}");
    let channel = |i: usize| i32::from_str_radix(&hex[i..i + 2], 16).unwrap();
    (channel(1), channel(3), channel(5))
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "one rendered figure checked element by element"
)]
fn walk_filmstrip_overlays_the_reference_in_green() {
    let dir = scratch("walk");
    let out = dir.join("walk.svg");
    let motion = gaits().join("subject01_walk_IK.mot");
    let reference = gaits().join("referenceCoordinates.sto");
    let output = view(&[
        motion.to_str().unwrap(),
        "--reference",
        reference.to_str().unwrap(),
        "--frames",
        "8",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let elements = parse_svg(&out);
    let count = |class: &str| elements.iter().filter(|e| e.class() == class).count();
    assert_eq!(count("frame"), 8);
    assert_eq!(count("figure motion"), 8);
    // The reference is a half cycle (0.47 s): only the frames in its time range show it.
    let frame_times: Vec<f64> = elements
        .iter()
        .filter(|e| e.class() == "frame")
        .map(|e| e.attr("data-time").parse().unwrap())
        .collect();
    let in_reference = frame_times.iter().filter(|t| **t <= 0.4702).count();
    assert_eq!(frame_times[0], 0.0);
    assert!((frame_times[7] - 2.5).abs() < 1e-6, "{frame_times:?}");
    assert_eq!(count("figure reference"), in_reference);
    assert!(in_reference >= 1);
    // Bones: red for the motion (right side dark), green for the reference.
    let bone_strokes = |figure: &str| -> Vec<String> {
        elements
            .iter()
            .filter(|e| e.class() == "bone" && e.within(figure))
            .map(|e| e.attr("stroke").to_string())
            .collect()
    };
    let motion_strokes = bone_strokes("figure motion");
    let reference_strokes = bone_strokes("figure reference");
    assert!(
        motion_strokes.iter().any(|s| s == "#b71c1c"),
        "{motion_strokes:?}"
    );
    assert!(motion_strokes.iter().all(|s| {
        let (r, g, b) = rgb(s);
        r > g && r > b
    }));
    assert!(reference_strokes.iter().any(|s| s == "#1b5e20"));
    assert!(reference_strokes.iter().all(|s| {
        let (r, g, b) = rgb(s);
        g > r && g > b
    }));
    // Each figure: two feet, a head; no muscles without activations.
    assert_eq!(
        elements
            .iter()
            .filter(|e| e.class() == "foot" && e.within("figure motion"))
            .count(),
        16
    );
    assert_eq!(count("head"), 8 + in_reference);
    assert_eq!(count("muscle"), 0);
    // Joint-angle curves: pelvis tilt, hip, knee, ankle, each with the frame marks.
    let groups: Vec<&str> = elements
        .iter()
        .filter(|e| e.class() == "plot")
        .map(|e| e.attr("data-group"))
        .collect();
    assert_eq!(
        groups,
        ["pelvis_tilt", "hip_flexion", "knee_angle", "ankle_angle"]
    );
    assert_eq!(count("frame-mark"), 4 * 8);
    for coordinate in ["knee_angle_r", "knee_angle_l", "pelvis_tilt"] {
        for class in ["curve motion", "curve reference"] {
            let curve = elements
                .iter()
                .find(|e| e.class() == class && e.attr("data-coordinate") == coordinate)
                .unwrap_or_else(|| panic!("no {class} of {coordinate}"));
            assert!(curve.attr("points").split(' ').count() > 20);
            assert_eq!(
                curve.attributes.contains_key("stroke-dasharray"),
                class == "curve reference"
            );
        }
    }
    let title = elements
        .iter()
        .find(|e| e.class() == "title")
        .expect("a title");
    assert!(
        title.text.contains("subject01_walk_IK.mot")
            && title.text.contains("2.50 s")
            && title.text.contains("8 frames"),
        "{}",
        title.text
    );
}

#[test]
fn jump_muscles_are_coloured_by_their_activation() {
    let dir = scratch("jump");
    let out = dir.join("jump.svg");
    let motion = gaits().join("f0914m.FC2.HighJump.D2.sto");
    let output = view(&[
        motion.to_str().unwrap(),
        "--frames",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let table = sim_core::Table::read(&motion).unwrap();
    let times: Vec<f64> = table.times().collect();
    let elements = parse_svg(&out);
    let frames: Vec<(usize, f64)> = elements
        .iter()
        .enumerate()
        .filter(|(_, e)| e.class() == "frame")
        .map(|(i, e)| (i, e.attr("data-time").parse().unwrap()))
        .collect();
    assert_eq!(frames.len(), 5);
    let mut strongest: f64 = 0.0;
    for (f, &(start, t)) in frames.iter().enumerate() {
        let end = frames.get(f + 1).map_or(elements.len(), |(i, _)| *i);
        let muscles: Vec<&Element> = elements[start..end]
            .iter()
            .filter(|e| e.class() == "muscle")
            .collect();
        // All 14 muscles of Human0914 have an activation column.
        assert_eq!(muscles.len(), 14, "frame at {t} s");
        // The rows around t.
        let k = times
            .partition_point(|&x| x < t - 1e-6)
            .min(times.len() - 1);
        let rows = [k.saturating_sub(1), k];
        for muscle in muscles {
            let name = muscle.attr("data-muscle");
            let column = table
                .column(&format!("{name}.activation"))
                .unwrap_or_else(|| panic!("no column for {name}"));
            let a: f64 = muscle.attr("data-activation").parse().unwrap();
            let (low, high) = rows
                .iter()
                .map(|&r| table.rows[r][column])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(v), h.max(v))
                });
            assert!(
                a >= low - 1e-4 && a <= high + 1e-4,
                "{name} at {t} s: drawn {a}, file {low}..{high}"
            );
            let (r, g, b) = rgb(muscle.attr("stroke"));
            let (er, eg, eb) = activation_colour(a);
            assert!(
                (r - er).abs() <= 1 && g == eg && (b - eb).abs() <= 1,
                "{name} at {t} s: activation {a} drawn {}",
                muscle.attr("stroke")
            );
            strongest = strongest.max(a);
        }
    }
    // The push-off recruits muscles strongly: some line is drawn near red.
    assert!(strongest > 0.5, "{strongest}");
    // At t = 0 every muscle starts at the file's first row exactly.
    let first_row_hamstrings = table.rows[0][table.column("hamstrings_r.activation").unwrap()];
    let drawn = elements
        .iter()
        .find(|e| e.class() == "muscle" && e.attr("data-muscle") == "hamstrings_r")
        .unwrap();
    let a: f64 = drawn.attr("data-activation").parse().unwrap();
    assert!((a - first_row_hamstrings).abs() < 1e-4);
    let (er, eg, eb) = activation_colour(first_row_hamstrings);
    assert_eq!(drawn.attr("stroke"), format!("#{er:02x}{eg:02x}{eb:02x}"));
}

#[test]
fn png_output_is_a_png_image() {
    let dir = scratch("png");
    let out = dir.join("walk.png");
    let motion = gaits().join("subject01_walk_IK.mot");
    let output = view(&[
        motion.to_str().unwrap(),
        "--frames",
        "4",
        "--treadmill-speed",
        "1.1",
        "--on-ground",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width and height, big-endian, at bytes 16..24.
    assert_eq!(&bytes[12..16], b"IHDR");
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert!(width >= 900 && height >= 500, "{width}×{height}");
}

#[test]
fn unknown_extension_is_refused_with_its_name() {
    let dir = scratch("extension");
    let out = dir.join("walk.pdf");
    let motion = gaits().join("subject01_walk_IK.mot");
    let output = view(&[motion.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("'.pdf'") && message.contains(".svg or .png"),
        "{message}"
    );
    assert!(!out.exists());
}

#[test]
fn missing_files_and_foreign_columns_are_named() {
    let dir = scratch("errors");
    let out = dir.join("x.svg");
    let output = view(&["/nonexistent/walk.mot", "--out", out.to_str().unwrap()]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("/nonexistent/walk.mot") && message.contains("no such file"),
        "{message}"
    );

    let motion = gaits().join("subject01_walk_IK.mot");
    let output = view(&[
        motion.to_str().unwrap(),
        "--reference",
        "/nonexistent/reference.sto",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("--reference /nonexistent/reference.sto"),
        "{message}"
    );

    let foreign = dir.join("foreign.csv");
    std::fs::write(
        &foreign,
        "time,elbow_flex,wrist_dev\n0,1,2\n0.1,1,2\n0.2,1,2\n",
    )
    .unwrap();
    let output = view(&[foreign.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("foreign.csv")
            && message.contains("no column holds a coordinate")
            && message.contains("elbow_flex"),
        "{message}"
    );
    assert!(!out.exists());
}
