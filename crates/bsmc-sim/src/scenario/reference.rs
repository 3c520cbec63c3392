//! The scenario key reference (`docs/SCENARIOS.md`, `bsmc scenarios keys`),
//! generated from the scenario schema itself (its serde attributes, defaults
//! and doc comments, through `schemars`), so that it cannot drift from what
//! the loader accepts.

use std::fmt::Write as _;

use serde_json::{Map, Value};

use super::Scenario;

/// Markdown with one table per scenario section: every key, its type or
/// allowed values, its default and its description.
pub fn key_reference_markdown() -> String {
    let schema = serde_json::to_value(schemars::schema_for!(Scenario)).unwrap_or(Value::Null);
    let defs = schema
        .get("$defs")
        .and_then(Value::as_object)
        .cloned()
        .unwrap_or_default();
    let empty = Map::new();
    let props = schema
        .get("properties")
        .and_then(Value::as_object)
        .unwrap_or(&empty);
    let mut out = String::from(
        "# Scenario keys\n\n\
         Every key a scenario file (TOML) may set, with its default: the \
         paper-simulation value. Every section and key is optional; unknown \
         keys are errors. The same dotted paths work with `--set` \
         (`bsmc run --set gains.c1=30`) and in Python `overrides`. \
         `bsmc scenarios show NAME` prints a scenario with every key resolved.\n\n\
         Generated from the scenario schema by `bsmc scenarios keys` \
         (a test checks that this file is current).\n",
    );
    let mut sections = Vec::new();
    let mut top = Vec::new();
    for (key, p) in props {
        match object_def(p, &defs) {
            Some(def) => sections.push((format!("[{key}]"), key.clone(), p, def)),
            None => match array_item_def(p, &defs) {
                Some(def) => sections.push((format!("[[{key}]]"), key.clone(), p, def)),
                None => top.push((key.clone(), p)),
            },
        }
    }
    out += "\n## Top level\n\n";
    table_head(&mut out);
    for (key, p) in &top {
        row(&mut out, key, p, p.get("default"), &defs);
    }
    for (title, key, p, def) in sections {
        let (what, field_doc) = (text(def.get("description")), text(p.get("description")));
        let _ = write!(out, "\n## `{title}`\n\n{what}\n\n");
        if field_doc != what && !field_doc.is_empty() {
            let _ = writeln!(out, "{field_doc}\n");
        }
        table_head(&mut out);
        let defaults = p.get("default");
        let is_array = title.starts_with("[[");
        let required = required_of(def);
        let mut nested = Vec::new();
        let fields = def.get("properties").and_then(Value::as_object);
        for (field, fp) in fields.into_iter().flatten() {
            let default = fp
                .get("default")
                .cloned()
                .or_else(|| defaults.and_then(|d| d.get(field)).cloned())
                .or_else(|| {
                    let optional = fp
                        .get("type")
                        .and_then(Value::as_array)
                        .is_some_and(|t| t.iter().any(|x| x.as_str() == Some("null")));
                    (optional || (is_array && !required.contains(&field.as_str())))
                        .then(|| Value::String("(none)".into()))
                });
            row(
                &mut out,
                &format!("{key}.{field}"),
                fp,
                default.as_ref(),
                &defs,
            );
            if let Some(item) = array_item_def(fp, &defs) {
                nested.push((format!("{key}.{field}"), item));
            }
        }
        // arrays of tables inside a section (reference.schedule, ...)
        for (path, item) in nested {
            let _ = write!(
                out,
                "\nEach `[[{path}]]` entry: {}\n\n",
                text(item.get("description"))
            );
            table_head(&mut out);
            let required = required_of(item);
            for (sub, sp) in item
                .get("properties")
                .and_then(Value::as_object)
                .into_iter()
                .flatten()
            {
                let d = sp.get("default").cloned().or_else(|| {
                    (!required.contains(&sub.as_str())).then(|| Value::String("(none)".into()))
                });
                row(&mut out, &format!("{path}[].{sub}"), sp, d.as_ref(), &defs);
            }
        }
    }
    out
}

fn required_of(def: &Value) -> Vec<&str> {
    def.get("required")
        .and_then(Value::as_array)
        .map(|r| r.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default()
}

fn table_head(out: &mut String) {
    out.push_str("| key | type | default | meaning |\n|---|---|---|---|\n");
}

fn row(out: &mut String, key: &str, p: &Value, default: Option<&Value>, defs: &Map<String, Value>) {
    let default = match default {
        Some(Value::String(s)) if s == "(none)" => "unset".to_string(),
        Some(v) => format!("`{}`", toml_literal(v)),
        None => "required".to_string(),
    };
    let mut meaning = text(p.get("description"));
    // an enum of words: say what each word does
    let choices: Vec<String> = resolve(p, defs)
        .get("oneOf")
        .and_then(Value::as_array)
        .map(|alts| {
            alts.iter()
                .filter_map(|a| Some((a.get("const")?.as_str()?, a.get("description"))))
                .map(|(c, d)| format!("`\"{c}\"`: {}", text(d).trim_end_matches('.')))
                .collect()
        })
        .unwrap_or_default();
    if choices.len() > 1 {
        meaning = format!("{meaning} {}.", choices.join("; "));
    }
    let _ = writeln!(
        out,
        "| `{key}` | {} | {default} | {meaning} |",
        type_of(p, defs)
    );
}

/// The definition a `$ref` points to.
fn resolve<'a>(p: &'a Value, defs: &'a Map<String, Value>) -> &'a Value {
    p.get("$ref")
        .and_then(Value::as_str)
        .and_then(|r| r.strip_prefix("#/$defs/"))
        .and_then(|name| defs.get(name))
        .unwrap_or(p)
}

fn object_def<'a>(p: &'a Value, defs: &'a Map<String, Value>) -> Option<&'a Value> {
    let d = resolve(p, defs);
    (d.get("type") == Some(&Value::String("object".into()))).then_some(d)
}

fn array_item_def<'a>(p: &'a Value, defs: &'a Map<String, Value>) -> Option<&'a Value> {
    (p.get("type") == Some(&Value::String("array".into())))
        .then(|| p.get("items"))
        .flatten()
        .and_then(|i| object_def(i, defs))
}

/// `number`, `integer (>= 0)`, `true | false`, `"a" | "b"`, `number | "rule"`.
fn type_of(p: &Value, defs: &Map<String, Value>) -> String {
    let d = resolve(p, defs);
    if let Some(c) = d.get("const").and_then(Value::as_str) {
        return format!("`\"{c}\"`");
    }
    for alt in ["oneOf", "anyOf"] {
        if let Some(v) = d.get(alt).and_then(Value::as_array) {
            return v
                .iter()
                .map(|x| type_of(x, defs))
                .collect::<Vec<_>>()
                .join(" \\| ");
        }
    }
    if let Some(types) = d.get("type").and_then(Value::as_array) {
        // an optional value: its type without the null
        let one: Vec<String> = types
            .iter()
            .filter(|t| t.as_str() != Some("null"))
            .map(|t| {
                let mut x = d.clone();
                x["type"] = t.clone();
                type_of(&x, defs)
            })
            .collect();
        return one.join(" \\| ");
    }
    match d.get("type").and_then(Value::as_str) {
        Some("number") => "number".into(),
        Some("integer") => "integer (>= 0)".into(),
        Some("boolean") => "`true` \\| `false`".into(),
        Some("string") => "string".into(),
        Some("array") => match d.pointer("/items/type").and_then(Value::as_str) {
            Some("number") => "array of numbers".into(),
            Some("integer") => "array of integers (>= 0)".into(),
            _ => "array of tables".into(),
        },
        Some(other) => other.to_string(),
        None => "value".into(),
    }
}

/// A default as it is written in TOML.
fn toml_literal(v: &Value) -> String {
    match v {
        Value::String(s) => format!("\"{s}\""),
        Value::Array(a) if a.is_empty() => "[]".into(),
        Value::Number(n) => match n.as_f64() {
            Some(x) if n.is_f64() && x.fract() == 0.0 && x.abs() < 1e15 => format!("{x:.1}"),
            _ => n.to_string(),
        },
        other => other.to_string(),
    }
}

/// A doc comment as one line of Markdown (rustdoc links reduced to their text).
fn text(v: Option<&Value>) -> String {
    let s = v.and_then(Value::as_str).unwrap_or("");
    let mut one = s.split_whitespace().collect::<Vec<_>>().join(" ");
    while let Some(i) = one.find("](crate::") {
        match one[i..].find(')') {
            Some(j) => one.replace_range(i + 1..i + j + 1, ""),
            None => break,
        }
    }
    one.replace("[`", "`")
        .replace("`]", "`")
        .replace('|', "\\|")
}
