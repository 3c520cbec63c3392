//! The Foxglove layout shipped in `docs/foxglove/bsmc-layout.json` is valid
//! JSON whose panels all exist in its layout tree, and every message path
//! it plots names a topic bsmc logs and a field of that topic's schema (its
//! protobuf `FileDescriptorSet` and its JSON Schema alike), down to a number
//! or a flag.

use bsmc_log::Kind;
use prost_types::field_descriptor_proto::Type;
use prost_types::FileDescriptorSet;
use serde_json::Value;

fn layout() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/foxglove/bsmc-layout.json"
    );
    let text = std::fs::read_to_string(path).expect("the layout file");
    serde_json::from_str(&text).expect("valid JSON")
}

/// The panel ids of the layout tree (leaves are ids, nodes have first/second).
fn leaves(node: &Value, out: &mut Vec<String>) {
    match node {
        Value::String(id) => out.push(id.clone()),
        Value::Object(o) => {
            assert!(
                ["row", "column"].contains(&o["direction"].as_str().unwrap_or_default()),
                "{node}"
            );
            leaves(&o["first"], out);
            leaves(&o["second"], out);
        }
        other => panic!("layout node {other}"),
    }
}

/// The type of `path` in message `message` of `set`: a scalar's, or panics.
fn field_type(set: &FileDescriptorSet, message: &str, path: &[&str]) -> Type {
    let file = &set.file[0];
    let name = message.rsplit('.').next().unwrap_or(message);
    let m = file
        .message_type
        .iter()
        .find(|m| m.name() == name)
        .unwrap_or_else(|| panic!("no message {message}"));
    let f = m
        .field
        .iter()
        .find(|f| f.name() == path[0])
        .unwrap_or_else(|| panic!("{message} has no field {}", path[0]));
    match f.r#type() {
        Type::Message => field_type(set, f.type_name(), &path[1..]),
        scalar => {
            assert_eq!(path.len(), 1, "{} is a scalar", path[0]);
            scalar
        }
    }
}

fn json_schema_has(schema: &Value, path: &[&str]) -> bool {
    match path.split_first() {
        None => true,
        Some((head, rest)) => schema["properties"]
            .get(*head)
            .is_some_and(|p| json_schema_has(p, rest)),
    }
}

#[test]
fn every_path_of_the_layout_is_a_logged_field() {
    let doc = layout();
    let panels = doc["configById"].as_object().expect("configById");
    let mut ids = Vec::new();
    leaves(&doc["layout"], &mut ids);
    ids.sort();
    let mut configured: Vec<_> = panels.keys().cloned().collect();
    configured.sort();
    assert_eq!(ids, configured, "every panel is placed, and only those");
    let mut paths = 0;
    let mut topics = std::collections::BTreeSet::new();
    for (id, panel) in panels {
        assert!(id.starts_with("Plot!"), "{id}");
        assert!(panel["title"].as_str().is_some_and(|t| !t.is_empty()));
        for p in panel["paths"].as_array().expect("paths") {
            let value = p["value"].as_str().expect("a message path");
            let (topic, field) = value
                .split_once('.')
                .unwrap_or_else(|| panic!("{value}: topic.field"));
            let kind = Kind::from_topic(topic).unwrap_or_else(|| panic!("{value}: topic"));
            let path: Vec<&str> = field.split('.').collect();
            let ty = field_type(&kind.protobuf_schema(), kind.schema_name(), &path);
            assert!(matches!(ty, Type::Double | Type::Bool), "{value}: {ty:?}");
            assert!(
                json_schema_has(&kind.json_schema(), &path),
                "{value} in the JSON Schema"
            );
            assert_eq!(p["timestampMethod"], "receiveTime", "{value}");
            topics.insert(topic);
            paths += 1;
        }
    }
    // the standard views: error, voltage terms, friction, deadzone, estimates
    assert!(paths >= 20, "{paths} paths");
    assert_eq!(topics.len(), Kind::ALL.len(), "every channel has a panel");
}

#[test]
fn a_misspelt_path_is_caught() {
    // the check above is not vacuous
    let kind = Kind::Control;
    let r = std::panic::catch_unwind(|| {
        field_type(
            &kind.protobuf_schema(),
            kind.schema_name(),
            &["terms", "fwn"],
        )
    });
    assert!(r.is_err());
    assert_eq!(
        field_type(
            &kind.protobuf_schema(),
            kind.schema_name(),
            &["terms", "fwnn"]
        ),
        Type::Double
    );
}
