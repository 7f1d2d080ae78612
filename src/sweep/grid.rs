//! The grid of a sweep: `--set key=v1,v2` values, the Cartesian product of
//! the swept keys, and the readable ids of its points.
//!
//! A value is the TOML text `crto run --set` takes (`5`, `0.5`, `"text"`,
//! `[1, 2]`); a value that is not TOML is a string, as for `crto run`.
//! On the command line the values of one key are separated by **top-level
//! commas only**: a comma inside `[...]`, `{...}`, `"..."` or `'...'`
//! belongs to the value, so `--set 'k=[1,2],[3,4]'` sweeps two arrays and
//! `--set 'llm.model="a,b"'` is one string. A string holding a comma is
//! therefore written quoted.

/// One key of the grid and the values it takes, in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Axis {
    pub key: String,
    /// TOML text, as passed to `crto run --set key=VALUE`.
    pub values: Vec<String>,
}

/// One `key=value` override of a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Assignment {
    pub key: String,
    pub value: String,
}

impl Assignment {
    /// The `--set` argument: `key=value`.
    pub fn to_set(&self) -> String {
        format!("{}={}", self.key, self.value)
    }

    /// `key=label`, the value without the quotes of a plain string.
    pub fn label(&self) -> String {
        format!("{}={}", self.key, value_label(&self.value))
    }
}

/// Parses one command-line `--set key=v1,v2,...` into its key and values.
pub fn parse_set(raw: &str) -> Result<Axis, String> {
    let (key, values) = raw.split_once('=').ok_or_else(|| {
        format!(
            "--set {raw}: no `=` between key and value; write --set key=value or --set key=v1,v2"
        )
    })?;
    let key = key.trim();
    if key.is_empty() {
        return Err(format!(
            "--set {raw}: the key is empty; write --set key=value"
        ));
    }
    let values = split_top_level(values);
    if let Some(i) = values.iter().position(String::is_empty) {
        return Err(format!(
            "--set {raw}: value {} of `{key}` is empty; separate values with single commas \
             (quote a string that holds a comma: {key}='\"a,b\"')",
            i + 1
        ));
    }
    Ok(Axis {
        key: key.to_string(),
        values,
    })
}

/// Splits `text` on the commas outside brackets, braces and quotes; each
/// piece trimmed.
pub fn split_top_level(text: &str) -> Vec<String> {
    let mut pieces = Vec::new();
    let mut current = String::new();
    let mut depth = 0usize;
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for c in text.chars() {
        match quote {
            Some(q) => {
                if escaped {
                    escaped = false;
                } else if c == '\\' && q == '"' {
                    escaped = true;
                } else if c == q {
                    quote = None;
                }
            }
            None => match c {
                '"' | '\'' => quote = Some(c),
                '[' | '{' => depth += 1,
                ']' | '}' => depth = depth.saturating_sub(1),
                ',' if depth == 0 => {
                    pieces.push(current.trim().to_string());
                    current.clear();
                    continue;
                }
                _ => {}
            },
        }
        current.push(c);
    }
    pieces.push(current.trim().to_string());
    pieces
}

/// Every point of the product of `axes`, in nested-loop order: the first
/// axis varies slowest, the last fastest. No axes: one empty point.
pub fn product(axes: &[Axis]) -> Vec<Vec<Assignment>> {
    let mut points: Vec<Vec<Assignment>> = vec![Vec::new()];
    for axis in axes {
        let mut next = Vec::with_capacity(points.len() * axis.values.len());
        for point in &points {
            for value in &axis.values {
                let mut p = point.clone();
                p.push(Assignment {
                    key: axis.key.clone(),
                    value: value.clone(),
                });
                next.push(p);
            }
        }
        points = next;
    }
    points
}

/// A value for an id: a plain TOML string without its quotes, anything
/// else as written.
pub fn value_label(value: &str) -> String {
    match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(table) => match table.get("v") {
            Some(toml::Value::String(s)) if table.len() == 1 => s.clone(),
            _ => value.to_string(),
        },
        Err(_) => value.to_string(),
    }
}

/// The id of a run, also its folder under the sweep's out:
/// `<workflow>/<k1=v1,k2=v2>` (`<workflow>` alone without swept keys),
/// each of the two parts [`sanitize`]d into one folder name.
pub fn run_id(workflow: &str, point: &[Assignment]) -> String {
    if point.is_empty() {
        return sanitize(workflow);
    }
    let labels: Vec<String> = point.iter().map(Assignment::label).collect();
    format!("{}/{}", sanitize(workflow), sanitize(&labels.join(",")))
}

/// Text as one folder name: letters, digits and `._,=+-` stay, anything
/// else (`/`, spaces, quotes) becomes `_`; the name never starts with `.`
/// (no hidden folders, no `..`).
pub fn sanitize(text: &str) -> String {
    let mut s: String = text
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._,=+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.starts_with('.') {
        s.insert(0, '_');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_level_commas_split() {
        assert_eq!(split_top_level("1,2, 3"), ["1", "2", "3"]);
        assert_eq!(split_top_level("[1,2],[3,4]"), ["[1,2]", "[3,4]"]);
        assert_eq!(split_top_level("\"a,b\",'c,d'"), ["\"a,b\"", "'c,d'"]);
        assert_eq!(split_top_level("{ a = 1, b = 2 }"), ["{ a = 1, b = 2 }"]);
        assert_eq!(split_top_level(r#""a\",b",c"#), [r#""a\",b""#, "c"]);
        assert_eq!(split_top_level("gpt-4o"), ["gpt-4o"]);
    }

    #[test]
    fn labels_drop_string_quotes() {
        assert_eq!(value_label("\"scripted\""), "scripted");
        assert_eq!(value_label("scripted"), "scripted");
        assert_eq!(value_label("0.5"), "0.5");
        assert_eq!(value_label("[1, 2]"), "[1, 2]");
    }

    #[test]
    fn sanitize_keeps_readable_names() {
        assert_eq!(
            sanitize("seed=1,lqr.prior_ratio=0.5"),
            "seed=1,lqr.prior_ratio=0.5"
        );
        assert_eq!(sanitize("url=http://x:1/v1"), "url=http___x_1_v1");
        assert_eq!(sanitize(".."), "_..");
        assert_eq!(sanitize("a b\"c"), "a_b_c");
    }
}
