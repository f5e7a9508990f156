//! Fixed vocabularies: each is an enum, its values are what `schemas/` lists, no column description names a
//! value the enum does not have, and a file with a value outside the list is refused with the allowed ones.
#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use arrow::array::{ArrayRef, StringArray};
use sstg_tables::column::{ColumnType, read_column};
use sstg_tables::vocab::Vocabulary;
use sstg_tables::{candidates, catalog, detections, outcomes, responses, variants, verdicts, visits};

/// The words a description quotes in backticks.
fn quoted(text: &str) -> Vec<&str> {
    text.split('`').skip(1).step_by(2).collect()
}

/// Columns named like a vocabulary that stay free text, each with its reason.
const FREE_TEXT: &[(&str, &str)] = &[
    (
        "nodes.source",
        "its description names `survey` and `target_view` while ingest writes `survey_capture`; the enum comes with \
         the next `nodes` version (the description is in every file's metadata)",
    ),
    (
        "scenes.source",
        "its description names `synthetic`, `robot_bag` and `habitat` while ingest writes `sstg_world`, `map_file` \
         and `robot_capture`; the enum comes with the next `scenes` version (the description is in every file's \
         metadata)",
    ),
];

/// Whether a column's name says it holds one of a few values.
fn named_like_a_vocabulary(column: &str) -> bool {
    matches!(column, "state" | "change" | "source" | "status" | "kind" | "mode" | "backend_kind")
        || column.ends_with("_encoding")
        || column.ends_with("_status")
}

#[test]
fn a_column_named_like_a_vocabulary_is_one_unless_listed_with_a_reason() {
    let mut free = Vec::new();
    for t in catalog() {
        for c in &t.columns {
            let name = format!("{}.{}", t.name, c.name);
            if named_like_a_vocabulary(c.name) && c.values.is_none() {
                assert!(
                    FREE_TEXT.iter().any(|(n, _)| *n == name),
                    "{name} is free text but named like a vocabulary: make it a `vocabulary!` enum, or list it in \
                     FREE_TEXT with the reason"
                );
                free.push(name);
            }
        }
    }
    for (name, reason) in FREE_TEXT {
        assert!(
            !reason.is_empty() && free.contains(&(*name).to_owned()),
            "{name}: listed but not free text (remove it)"
        );
    }
}

#[test]
fn descriptions_name_only_values_the_enum_has() {
    let mut vocabulary_columns = Vec::new();
    for t in catalog() {
        for c in &t.columns {
            let Some(values) = c.values else { continue };
            vocabulary_columns.push(format!("{}.{}", t.name, c.name));
            for word in quoted(&c.description) {
                // A description may quote a pattern (`sim-<profile>`) only outside vocabulary columns.
                assert!(
                    values.contains(&word),
                    "{}.{}: the description names `{word}`, not one of {values:?}",
                    t.name,
                    c.name
                );
            }
        }
    }
    let expected = [
        "responses.status",
        "detections.status",
        "candidates.status",
        "visits.layer",
        "verdicts.status",
        "verdicts.stop_geometry",
        "verdicts.decision_rule",
        "outcomes.protocol",
        "outcomes.failure",
        "variants.study",
        "variants.protocol",
        "variants.representation",
        "variants.policy",
        "variants.recovery",
        "variants.distance",
        "variants.decision_rule",
        "cluster_evidence.state",
        "object_changes.change",
        "frames.rgb_encoding",
        "frames.depth_encoding",
    ];
    let mut got = vocabulary_columns.clone();
    got.sort();
    let mut want: Vec<String> = expected.iter().map(|s| (*s).to_owned()).collect();
    want.sort();
    assert_eq!(got, want);
}

#[test]
fn the_exported_schemas_list_every_value() {
    let files = sstg_tables::export::render();
    let candidates_json: serde_json::Value = serde_json::from_str(&files["tables/candidates.json"]).unwrap();
    let status = candidates_json["columns"].as_array().unwrap().iter().find(|c| c["name"] == "status").unwrap();
    let listed: Vec<&str> = status["values"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(listed, candidates::Status::VALUES);
    assert!(listed.contains(&"no_view"), "the status DESIGN.md's drifted docs left out");
    assert!(files["README.md"].contains("`H^F`, `H^R`, `node`"), "visits.layer lists what plan writes");
}

fn values_round_trip<T: Vocabulary + ColumnType + std::fmt::Debug + PartialEq + serde::Serialize>() {
    let array: ArrayRef = Arc::new(StringArray::from(T::VALUES.to_vec()));
    let read: Vec<T> = read_column(&array).unwrap();
    assert_eq!(read, T::ALL);
    for (v, s) in T::ALL.iter().zip(T::VALUES) {
        assert_eq!(v.as_str(), *s);
        assert_eq!(serde_json::to_value(v).unwrap(), serde_json::json!(s));
    }
}

#[test]
fn every_vocabulary_round_trips_through_its_strings() {
    values_round_trip::<candidates::Status>();
    values_round_trip::<detections::Status>();
    values_round_trip::<responses::Status>();
    values_round_trip::<visits::Layer>();
    values_round_trip::<verdicts::Geometry>();
    values_round_trip::<verdicts::DecisionRule>();
    values_round_trip::<outcomes::Protocol>();
    values_round_trip::<outcomes::Failure>();
    values_round_trip::<variants::Study>();
    values_round_trip::<variants::Representation>();
    values_round_trip::<variants::Policy>();
    values_round_trip::<variants::Recovery>();
    values_round_trip::<variants::Distance>();
}

#[test]
fn a_value_outside_the_vocabulary_is_refused_with_the_allowed_ones() {
    let array: ArrayRef = Arc::new(StringArray::from(vec!["ok", "okay"]));
    let e = read_column::<candidates::Status>(&array).unwrap_err();
    assert!(e.contains("row 1") && e.contains("\"okay\"") && e.contains("`no_depth`"), "{e}");
    let e = "fused".parse::<visits::Layer>().unwrap_err();
    assert!(e.contains("`H^F`"), "{e}");
}
