//! Layering TOML documents over the defaults, with each problem traced to its file.

use std::path::Path;



use super::HaloConfig;
use super::check::{Checker, Validate};
use crate::{ConfigError, ConfigProblem};

const DEFAULTS: &str = "<defaults>";

/// Documents applied in order over the defaults.
#[derive(Debug, Default)]
pub(super) struct LayerStack {
    layers: Vec<(String, toml::Table)>,
    problems: Vec<ConfigProblem>,
}

impl LayerStack {
    pub fn push_file(&mut self, path: &Path) {
        let label = path.display().to_string();
        match std::fs::read_to_string(path) {
            Ok(text) => self.push_text(&label, &text),
            Err(e) => self.problems.push(ConfigProblem {
                file: label,
                key: String::new(),
                message: format!("cannot read: {e}"),
            }),
        }
    }

    pub fn push_text(&mut self, label: &str, text: &str) {
        let table = match text.parse::<toml::Table>() {
            Ok(table) => table,
            Err(e) => {
                self.problems.push(ConfigProblem {
                    file: label.to_owned(),
                    key: String::new(),
                    message: format!("not valid TOML: {}", e.to_string().trim_end()),
                });
                return;
            }
        };
        // Each layer must make sense on its own, so unknown keys and wrong types are
        // reported against the file that wrote them.
        if let Err(problem) = deserialize(label, toml::Value::Table(table.clone())) {
            self.problems.push(problem);
            return;
        }
        self.layers.push((label.to_owned(), table));
    }

    pub fn resolve(self) -> Result<HaloConfig, ConfigError> {
        if !self.problems.is_empty() {
            return Err(ConfigError {
                problems: self.problems,
            });
        }
        let mut merged = toml::Table::new();
        for (_, table) in &self.layers {
            merge(&mut merged, table);
        }
        let config = deserialize("<merged>", toml::Value::Table(merged))
            .map_err(|problem| ConfigError {
                problems: vec![problem],
            })?;
        let mut check = Checker::default();
        config.validate(&mut check);
        let problems: Vec<ConfigProblem> = check
            .into_problems()
            .into_iter()
            .map(|(key, message)| ConfigProblem {
                file: self.origin_of(&key).to_owned(),
                key,
                message,
            })
            .collect();
        if problems.is_empty() {
            Ok(config)
        } else {
            Err(ConfigError { problems })
        }
    }

    /// The last layer that set `key` (or a table above it), else the defaults.
    fn origin_of(&self, key: &str) -> &str {
        let segments = key_segments(key);
        self.layers
            .iter()
            .rev()
            .find(|(_, table)| sets(table, &segments))
            .map_or(DEFAULTS, |(label, _)| label.as_str())
    }
}

/// `runtime.demo.tasks[2].work_ms` -> ["runtime", "demo", "tasks", "work_ms"].
fn key_segments(key: &str) -> Vec<&str> {
    key.split('.')
        .map(|s| s.split('[').next().unwrap_or(s))
        .collect()
}

fn sets(table: &toml::Table, segments: &[&str]) -> bool {
    let Some((first, rest)) = segments.split_first() else {
        return false;
    };
    match table.get(*first) {
        None => false,
        Some(toml::Value::Table(inner)) if !rest.is_empty() => sets(inner, rest),
        Some(_) => true,
    }
}

/// Tables merge key by key; any other value (arrays included) replaces what was below.
fn merge(into: &mut toml::Table, from: &toml::Table) {
    for (key, value) in from {
        match (into.get_mut(key), value) {
            (Some(toml::Value::Table(below)), toml::Value::Table(above)) => merge(below, above),
            _ => {
                into.insert(key.clone(), value.clone());
            }
        }
    }
}

fn deserialize(label: &str, value: toml::Value) -> Result<HaloConfig, ConfigProblem> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let message = with_suggestion(&e.inner().to_string());
        ConfigProblem {
            file: label.to_owned(),
            key: if path == "." { String::new() } else { path },
            message,
        }
    })
}

/// serde says "unknown field `regon_size_m`, expected one of `a`, `b`": add the closest.
fn with_suggestion(message: &str) -> String {
    let unknown = ["unknown field `", "unknown variant `"]
        .iter()
        .find_map(|prefix| message.strip_prefix(prefix))
        .and_then(|rest| rest.split('`').next());
    let Some(unknown) = unknown else {
        return message.to_owned();
    };
    let best = message
        .split("expected")
        .nth(1)
        .into_iter()
        .flat_map(|expected| expected.split('`').skip(1).step_by(2))
        .map(|candidate| (strsim::jaro_winkler(unknown, candidate), candidate))
        .filter(|(score, _)| *score >= 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match best {
        Some((_, candidate)) => format!("{message} (did you mean `{candidate}`?)"),
        None => message.to_owned(),
    }
}

