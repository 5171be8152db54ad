//! A small element tree over `quick-xml`, with byte offsets for error messages.
//!
//! OpenSim files use element names such as `HuntCrossleyForce::ContactParametersSet`, which are
//! not valid namespaced XML names, so namespace-aware tree crates (roxmltree, xml-rs) refuse
//! them; quick-xml reads them as plain names. This module only builds the tree.

use std::fmt::Write as _;

use quick_xml::Reader;
use quick_xml::events::Event;

/// An XML element: name, attributes, trimmed text and children.
#[derive(Debug, Clone)]
pub struct Element {
    /// Element name as written (`CustomJoint`, `HuntCrossleyForce::ContactParameters`).
    pub name: String,
    /// Attributes in order.
    pub attributes: Vec<(String, String)>,
    /// Concatenated text content, trimmed.
    pub text: String,
    /// Child elements in order.
    pub children: Vec<Element>,
    /// 1-based line of the opening tag.
    pub line: usize,
}

impl Element {
    /// Value of attribute `name`.
    pub fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    /// The `name` attribute, or `""`.
    pub fn object_name(&self) -> &str {
        self.attribute("name").unwrap_or("")
    }

    /// First child element called `name`.
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    /// Text of the first child called `name`, trimmed.
    pub fn child_text(&self, name: &str) -> Option<&str> {
        self.child(name).map(|c| c.text.as_str())
    }

    /// The children of `<name><objects>…</objects></name>` (OpenSim's `Set` layout).
    pub fn set_objects(&self, name: &str) -> &[Element] {
        self.child(name)
            .and_then(|set| set.child("objects"))
            .map(|objects| objects.children.as_slice())
            .unwrap_or(&[])
    }
}

/// Parses `source` into its root element. Errors carry a line number.
pub fn parse(source: &str) -> Result<Element, (usize, String)> {
    let mut reader = Reader::from_str(source);
    reader.config_mut().trim_text(true);
    let mut lines = LineCounter::new(source);
    let mut line_of = |offset: u64| lines.line_at(offset as usize);
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        // The event starts at the next '<' (whitespace before it is trimmed away).
        let position = reader.buffer_position() as usize;
        let start = source
            .get(position..)
            .and_then(|rest| rest.find('<'))
            .map_or(position, |i| position + i) as u64;
        let event = reader
            .read_event()
            .map_err(|e| (line_of(reader.error_position()), e.to_string()))?;
        match event {
            Event::Start(_) | Event::Empty(_) if root.is_some() => {
                return Err((line_of(start), "content after the root element".into()));
            }
            Event::Start(tag) => {
                stack.push(open(&tag, line_of(start)).map_err(|e| (line_of(start), e))?);
            }
            Event::Empty(tag) => {
                let element = open(&tag, line_of(start)).map_err(|e| (line_of(start), e))?;
                attach(&mut stack, &mut root, element);
            }
            Event::End(_) => {
                let element = stack
                    .pop()
                    .ok_or((line_of(start), "unbalanced closing tag".to_string()))?;
                attach(&mut stack, &mut root, element);
            }
            Event::Text(text) => {
                if let Some(top) = stack.last_mut() {
                    top.text.push_str(text.xml10_content().trim());
                }
            }
            Event::CData(data) => {
                if let Some(top) = stack.last_mut() {
                    top.text.push_str(&data.xml10_content());
                }
            }
            Event::GeneralRef(entity) => {
                if let Some(top) = stack.last_mut() {
                    push_entity(&mut top.text, &entity);
                }
            }
            Event::Eof => break,
            Event::Comment(_) | Event::Decl(_) | Event::PI(_) | Event::DocType(_) => {}
        }
    }
    if let Some(open) = stack.last() {
        return Err((
            open.line,
            format!("element <{}> is never closed", open.name),
        ));
    }
    root.ok_or((1, "no root element".into()))
}

/// 1-based line numbers of byte offsets, counted incrementally: the parser asks for
/// increasing offsets, so the whole file is scanned once.
struct LineCounter<'a> {
    source: &'a [u8],
    offset: usize,
    line: usize,
}

impl<'a> LineCounter<'a> {
    fn new(source: &'a str) -> Self {
        Self {
            source: source.as_bytes(),
            offset: 0,
            line: 1,
        }
    }

    fn line_at(&mut self, offset: usize) -> usize {
        let offset = offset.min(self.source.len());
        if offset < self.offset {
            (self.offset, self.line) = (0, 1);
        }
        self.line += self.source[self.offset..offset]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        self.offset = offset;
        self.line
    }
}

fn open(tag: &quick_xml::events::BytesStart<'_>, line: usize) -> Result<Element, String> {
    let name = tag.name().as_ref().to_string();
    let mut attributes = Vec::new();
    for attribute in tag.attributes() {
        let attribute = attribute.map_err(|e| e.to_string())?;
        let key = attribute.key.as_ref().to_string();
        let value = attribute
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|e| e.to_string())?
            .into_owned();
        attributes.push((key, value));
    }
    Ok(Element {
        name,
        attributes,
        text: String::new(),
        children: Vec::new(),
        line,
    })
}

fn attach(stack: &mut [Element], root: &mut Option<Element>, element: Element) {
    match stack.last_mut() {
        Some(parent) => parent.children.push(element),
        None => *root = Some(element),
    }
}

fn push_entity(text: &mut String, entity: &str) {
    match entity {
        "amp" => text.push('&'),
        "lt" => text.push('<'),
        "gt" => text.push('>'),
        "quot" => text.push('"'),
        "apos" => text.push('\''),
        other => {
            let code = other
                .strip_prefix("#x")
                .and_then(|hex| u32::from_str_radix(hex, 16).ok())
                .or_else(|| other.strip_prefix('#').and_then(|dec| dec.parse().ok()))
                .and_then(char::from_u32);
            match code {
                Some(c) => text.push(c),
                None => {
                    let _ = write!(text, "&{other};");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_opensim_style_names_and_lines() {
        let xml = "<?xml version=\"1.0\"?>\n<A name=\"a\">\n <HuntCrossleyForce::ContactParameters>\n  <x> 1 2 </x>\n </HuntCrossleyForce::ContactParameters>\n <e/>\n</A>";
        let root = parse(xml).unwrap();
        assert_eq!(root.object_name(), "a");
        let params = root.child("HuntCrossleyForce::ContactParameters").unwrap();
        assert_eq!(params.line, 3);
        assert_eq!(params.child_text("x"), Some("1 2"));
        assert!(root.child("e").is_some());
    }

    #[test]
    fn reports_the_line_of_malformed_xml() {
        let err = parse("<A>\n<B>\n</A>").unwrap_err();
        assert!(err.0 >= 2, "{err:?}");
    }
}
