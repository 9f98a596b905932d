//! Maps between field paths and places in a TOML file, using the span-preserving parse of
//! the `toml` crate, so that errors found after deserialising still point into the file.

use std::ops::Range;
use toml::de::{DeTable, DeValue};

/// One step of a field path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Step {
    /// A key of a table.
    Key(String),
    /// An index into an array.
    Index(usize),
}

/// Renders a path as `objects[2].radius`.
#[must_use]
pub fn path_string(path: &[Step]) -> String {
    let mut s = String::new();
    for step in path {
        match step {
            Step::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Step::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Span of the value at `path` (or of the deepest existing prefix).
#[must_use]
pub fn span_of(text: &str, path: &[Step]) -> Option<Range<usize>> {
    let root = DeTable::parse(text).ok()?;
    let mut best = None;
    let mut value: Option<&DeValue<'_>> = None;
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    for step in path {
        let next = match (step, table, value) {
            (Step::Key(k), Some(t), _) => t.get(k.as_str()),
            (Step::Index(i), _, Some(DeValue::Array(a))) => a.get(*i),
            _ => None,
        };
        let Some(next) = next else { break };
        best = Some(next.span());
        value = Some(next.get_ref());
        table = match next.get_ref() {
            DeValue::Table(t) => Some(t),
            _ => None,
        };
    }
    best
}

/// The path of the innermost key or array element whose value contains `offset`.
#[must_use]
pub fn path_at(text: &str, offset: usize) -> Vec<Step> {
    let Ok(root) = DeTable::parse(text) else {
        return Vec::new();
    };
    let mut path = Vec::new();
    walk_table(root.get_ref(), offset, &mut path);
    path
}

fn walk_table(t: &DeTable<'_>, offset: usize, path: &mut Vec<Step>) {
    for (k, v) in t.iter() {
        let ks = k.span();
        let vs = v.span();
        let covers = (ks.start <= offset && offset < ks.end) || (vs.start <= offset && offset < vs.end);
        if covers {
            path.push(Step::Key(k.get_ref().to_string()));
            walk_value(v.get_ref(), offset, path);
            return;
        }
    }
    // Array-of-tables, `[table]` headers and dotted headers: values may not cover the header
    // line itself; fall back to the table whose children lie around the offset.
    for (k, v) in t.iter() {
        if let DeValue::Table(inner) = v.get_ref()
            && table_extent(inner).is_some_and(|r| r.start <= offset && offset < r.end)
        {
            path.push(Step::Key(k.get_ref().to_string()));
            walk_table(inner, offset, path);
            return;
        }
        if let DeValue::Array(a) = v.get_ref() {
            for (i, e) in a.iter().enumerate() {
                if let DeValue::Table(inner) = e.get_ref()
                    && table_extent(inner).is_some_and(|r| r.start <= offset && offset < r.end)
                {
                    path.push(Step::Key(k.get_ref().to_string()));
                    path.push(Step::Index(i));
                    walk_table(inner, offset, path);
                    return;
                }
            }
        }
    }
}

fn walk_value(v: &DeValue<'_>, offset: usize, path: &mut Vec<Step>) {
    match v {
        DeValue::Table(t) => walk_table(t, offset, path),
        DeValue::Array(a) => {
            for (i, e) in a.iter().enumerate() {
                let s = e.span();
                if (s.start <= offset && offset < s.end)
                    || matches!(e.get_ref(), DeValue::Table(t) if table_extent(t).is_some_and(|r| r.start <= offset && offset < r.end))
                {
                    path.push(Step::Index(i));
                    walk_value(e.get_ref(), offset, path);
                    return;
                }
            }
        }
        _ => {}
    }
}

fn table_extent(t: &DeTable<'_>) -> Option<Range<usize>> {
    let mut r: Option<Range<usize>> = None;
    for (k, v) in t.iter() {
        let s = k.span().start.min(v.span().start)..k.span().end.max(v.span().end);
        r = Some(match r {
            None => s,
            Some(r) => r.start.min(s.start)..r.end.max(s.end),
        });
    }
    r
}
