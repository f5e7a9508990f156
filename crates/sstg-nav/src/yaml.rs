//! YAML from outside (a map_server map's `.yaml`, a rosbag2 `metadata.yaml`), read within bounds.
//!
//! `yaml-rust2` expands an alias by copying the anchored node, so a kilobyte of nested aliases
//! (`b: [*a, *a, …]`, `c: [*b, *b, …]`, …) becomes gigabytes. Neither format uses aliases (map_server and
//! rosbag2 write plain block YAML), so [`load`] reads the text's events first and refuses any alias, and any
//! text of more than [`MAX_NODES`] nodes, before building a document.

use yaml_rust2::Yaml;
use yaml_rust2::parser::{Event, MarkedEventReceiver, Parser};
use yaml_rust2::scanner::Marker;

/// The most nodes (scalars, lists, mappings) a YAML file from outside may hold. A rosbag2 `metadata.yaml` of a
/// thousand topics has about 30,000.
pub const MAX_NODES: usize = 1_000_000;

/// Parses `text` into its documents, refusing aliases and more than [`MAX_NODES`] nodes. The error says what
/// was wrong and on which line, to be prefixed with the file's name.
pub fn load(text: &str) -> Result<Vec<Yaml>, String> {
    #[derive(Default)]
    struct Scan {
        nodes: usize,
        alias: Option<Marker>,
    }
    impl MarkedEventReceiver for Scan {
        fn on_event(&mut self, event: Event, mark: Marker) {
            match event {
                Event::Alias(_) => {
                    self.alias.get_or_insert(mark);
                }
                Event::Scalar(..) | Event::SequenceStart(..) | Event::MappingStart(..) => self.nodes += 1,
                _ => {}
            }
        }
    }
    let mut scan = Scan::default();
    Parser::new_from_str(text).load(&mut scan, true).map_err(|e| format!("not YAML: {e}"))?;
    if let Some(at) = scan.alias {
        return Err(format!(
            "line {} column {}: a YAML alias (*name); this file is read without anchors and aliases (the tools \
             that write it never use them, and each alias is a copy)",
            at.line(),
            at.col() + 1
        ));
    }
    if scan.nodes > MAX_NODES {
        return Err(format!("{} YAML nodes; expected at most {MAX_NODES}", scan.nodes));
    }
    yaml_rust2::YamlLoader::load_from_str(text).map_err(|e| format!("not YAML: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_yaml_is_read_and_an_alias_bomb_is_refused_by_line() {
        let docs = load("image: m.pgm\norigin: [0, 0, 0]\n").unwrap();
        assert_eq!(docs[0]["image"].as_str(), Some("m.pgm"));
        let nested: Vec<String> = (0..12)
            .map(|i| {
                let prev = if i == 0 { "*a".to_owned() } else { format!("*b{}", i - 1) };
                format!("b{i}: &b{i} [{}]", vec![prev; 10].join(", "))
            })
            .collect();
        let bomb = format!("a: &a [x, x, x, x, x, x, x, x, x, x]\n{}\n", nested.join("\n"));
        let e = load(&bomb).unwrap_err();
        assert!(e.starts_with("line 2 column ") && e.contains("alias"), "{e}");
        assert!(load("a: [1, 2").unwrap_err().starts_with("not YAML"));
        let wide = format!("[{}]", vec!["0"; MAX_NODES + 1].join(","));
        assert!(load(&wide).unwrap_err().contains("expected at most 1000000"));
    }
}
