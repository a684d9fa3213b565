//! Layering TOML documents over the defaults, with each problem traced to its file.

use std::path::Path;
use std::sync::Arc;

use serde::de::DeserializeOwned;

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
        if let Err(problem) = deserialize::<HaloConfig>(label, "", table.clone()) {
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
        let layers = Layers(self.layers.into());
        let mut config: HaloConfig =
            deserialize("<merged>", "", merged).map_err(|problem| ConfigError {
                problems: vec![problem],
            })?;
        layers.check("", &config)?;
        config.layers = layers;
        Ok(config)
    }
}

/// The documents a config was layered from, kept so that a section parsed later (the
/// simulator's `[sim]`, which halo-tasks carries unparsed) can still blame each problem on
/// the file that set it.
#[derive(Debug, Clone, Default)]
pub struct Layers(Arc<[(String, toml::Table)]>);

/// Where a value came from is not part of the value: two configs that say the same are equal
/// whichever files said it.
impl PartialEq for Layers {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Layers {
    /// `merged` (the section at `key`, all layers merged) as a `T`, checked; each layer's own
    /// part is first read on its own, so an unknown key names the file that wrote it.
    pub fn parse_section<T: DeserializeOwned + Validate>(
        &self,
        key: &str,
        merged: &toml::Table,
    ) -> Result<T, ConfigError> {
        let problems: Vec<ConfigProblem> = self
            .0
            .iter()
            .filter_map(|(label, table)| match table.get(key) {
                Some(toml::Value::Table(own)) => deserialize::<T>(label, key, own.clone()).err(),
                _ => None,
            })
            .collect();
        if !problems.is_empty() {
            return Err(ConfigError { problems });
        }
        let section: T =
            deserialize("<merged>", key, merged.clone()).map_err(|problem| ConfigError {
                problems: vec![problem],
            })?;
        self.check(key, &section)?;
        Ok(section)
    }

    /// Runs the section's checks under `key` and blames each problem on its layer.
    fn check(&self, key: &str, section: &dyn Validate) -> Result<(), ConfigError> {
        let mut check = Checker::default();
        if key.is_empty() {
            section.validate(&mut check);
        } else {
            check.section(key, section);
        }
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
            Ok(())
        } else {
            Err(ConfigError { problems })
        }
    }

    /// The last layer that set `key` (or a table above it), else the defaults.
    fn origin_of(&self, key: &str) -> &str {
        let segments = key_segments(key);
        self.0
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

/// `table` as a `T`; `prefix` is the dotted key the table sits at, for the problem's key.
fn deserialize<T: DeserializeOwned>(
    label: &str,
    prefix: &str,
    table: toml::Table,
) -> Result<T, ConfigProblem> {
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let path = e.path().to_string();
        // toml appends "in `section`" on lines of its own: the problem's key says it already.
        let inner = e.inner().to_string();
        let message = with_suggestion(inner.lines().next().unwrap_or_default().trim_end());
        let key = match (prefix.is_empty(), path == ".") {
            (_, true) => prefix.to_owned(),
            (true, false) => path,
            (false, false) => format!("{prefix}.{path}"),
        };
        ConfigProblem {
            file: label.to_owned(),
            key,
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

#[cfg(test)]
mod tests {
    use super::*;

    fn problems(documents: &[(&str, &str)]) -> Vec<ConfigProblem> {
        match HaloConfig::from_layers(documents) {
            Ok(_) => Vec::new(),
            Err(e) => e.problems,
        }
    }

    #[test]
    fn defaults_are_valid_and_reproduce_halo() {
        let config = HaloConfig::from_layers(&[]).expect("defaults must validate");
        assert_eq!(config.planner.region_size_m, 25.0);
        assert_eq!(config.mapping.ema_alpha, 0.1);
        assert_eq!(config.perception.relevancy.temperature, 100.0);
        assert_eq!(config.camera.fx_px, 415.69);
    }

    #[test]
    fn a_misspelt_key_names_file_key_and_suggestion() {
        let found = problems(&[("config/sim.toml", "[planner]\nregon_size_m = 20\n")]);
        assert_eq!(found.len(), 1, "{found:?}");
        let text = found[0].to_string();
        assert!(text.starts_with("config/sim.toml: planner"), "{text}");
        assert!(text.contains("unknown field `regon_size_m`"), "{text}");
        assert!(text.contains("did you mean `region_size_m`?"), "{text}");
        assert!(!text.contains('\n'), "one line: {text:?}");
    }

    #[test]
    fn an_unknown_section_is_an_error() {
        let found = problems(&[("a.toml", "[planer]\nname = \"halo\"\n")]);
        assert!(
            found[0].message.contains("did you mean `planner`?"),
            "{found:?}"
        );
    }

    #[test]
    fn an_unknown_task_form_names_the_key_and_the_forms() {
        let found = problems(&[(
            "a.toml",
            "[perception.relevancy]\ntask_form = \"shouted\"\n",
        )]);
        assert_eq!(found.len(), 1, "{found:?}");
        let text = found[0].to_string();
        assert!(text.starts_with("a.toml: perception.relevancy"), "{text}");
        assert!(text.contains("unknown variant `shouted`"), "{text}");
        assert!(text.contains("verbatim"), "{text}");
    }

    #[test]
    fn split_compounds_takes_a_bool_and_names_its_key_otherwise() {
        let found = problems(&[(
            "a.toml",
            "[perception.relevancy]\nsplit_compounds = \"yes\"\n",
        )]);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(
            found[0].key, "perception.relevancy.split_compounds",
            "{found:?}"
        );
        assert!(
            problems(&[(
                "a.toml",
                "[perception.relevancy]\nsplit_compounds = false\n"
            )])
            .is_empty()
        );
    }

    #[test]
    fn a_wrong_type_names_the_key() {
        let found = problems(&[("a.toml", "[vehicle]\naltitude_m = \"high\"\n")]);
        assert_eq!(found[0].key, "vehicle.altitude_m", "{found:?}");
        assert!(found[0].message.contains("expected"), "{found:?}");
    }

    #[test]
    fn a_bad_value_is_blamed_on_the_layer_that_set_it() {
        let found = problems(&[
            ("base.toml", "[planner]\nregion_size_m = -3\n"),
            ("top.toml", "[vehicle]\nmax_speed_mps = 3\n"),
        ]);
        assert_eq!(
            found,
            vec![ConfigProblem {
                file: "base.toml".into(),
                key: "planner.region_size_m".into(),
                message: "expected metres > 0, got -3".into(),
            }]
        );
    }

    #[test]
    fn later_layers_win_and_tables_merge() {
        let config = HaloConfig::from_layers(&[
            ("a.toml", "[planner]\nregion_size_m = 30\nname = \"fuel\"\n"),
            ("b.toml", "[planner]\nregion_size_m = 20\n"),
        ])
        .expect("valid");
        assert_eq!(config.planner.region_size_m, 20.0);
        assert_eq!(config.planner.name, "fuel");
        assert_eq!(config.planner.utility_floor, 0.3);
    }

    #[test]
    fn an_unknown_enum_value_gets_a_suggestion() {
        let found = problems(&[("a.toml", "[mapping]\nbackend = \"gpuu\"\n")]);
        assert_eq!(found[0].key, "mapping.backend");
        assert!(
            found[0].message.contains("did you mean `gpu`?"),
            "{found:?}"
        );
    }

    #[test]
    fn the_new_noise_cost_and_anchor_keys_are_checked_by_name() {
        let found = problems(&[("a.toml", "[runtime]\ncost_profile = \"jetson\"\n")]);
        assert_eq!(found[0].key, "runtime.cost_profile", "{found:?}");
        assert!(found[0].message.contains("`dev`"), "{found:?}");
        let found = problems(&[(
            "b.toml",
            "[geometry.pose_graph]\nanchor_rotation_sigma_with_gps_rad = 0.0\n\
             anchor_translation_sigma_with_gps_m = inf\n\
             [link]\nmax_vehicle_distance_m = -1.0\n",
        )]);
        let keys: Vec<&str> = found.iter().map(|p| p.key.as_str()).collect();
        for key in [
            "geometry.pose_graph.anchor_rotation_sigma_with_gps_rad",
            "geometry.pose_graph.anchor_translation_sigma_with_gps_m",
            "link.max_vehicle_distance_m",
        ] {
            assert!(keys.contains(&key), "{key} not named in {found:?}");
        }
        assert!(found.iter().all(|p| p.file == "b.toml"), "{found:?}");
    }

    #[test]
    fn the_peak_contrast_keys_are_checked_by_name() {
        let found = problems(&[(
            "c.toml",
            "[planner]\ngain_peak_floor = 1.5\ngain_peak_margin = -1.0\n",
        )]);
        let keys: Vec<&str> = found.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(
            keys,
            ["planner.gain_peak_floor", "planner.gain_peak_margin"],
            "{found:?}"
        );
        assert!(found[0].message.contains("got 1.5"), "{found:?}");
        assert!(found[1].message.contains("log-odds"), "{found:?}");
        let found = problems(&[("d.toml", "[planner]\ngain_peak_margin = nan\n")]);
        assert_eq!(found[0].key, "planner.gain_peak_margin", "{found:?}");
    }

    #[test]
    fn broken_toml_names_the_file() {
        let found = problems(&[("broken.toml", "[planner\n")]);
        assert_eq!(found[0].file, "broken.toml");
        assert!(found[0].message.starts_with("not valid TOML"), "{found:?}");
    }

    #[test]
    fn a_missing_file_is_reported_not_panicked() {
        let err = HaloConfig::load(&["/nonexistent/halo.toml"]).expect_err("missing");
        assert!(
            err.to_string()
                .contains("/nonexistent/halo.toml: cannot read"),
            "{err}"
        );
    }

    #[test]
    fn every_problem_is_reported_at_once() {
        let found = problems(&[(
            "a.toml",
            "[planner]\nregion_size_m = 0\n[vehicle]\nmax_speed_mps = nan\n[runtime.tasks.fuse]\nperiod_ms = -1\n",
        )]);
        let keys: Vec<&str> = found.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(
            keys,
            vec![
                "runtime.tasks.fuse.period_ms",
                "vehicle.max_speed_mps",
                "planner.region_size_m"
            ]
        );
    }

    #[test]
    fn the_effective_config_round_trips_through_toml() {
        let config = HaloConfig::default();
        let again =
            HaloConfig::from_layers(&[("effective.toml", &config.to_toml())]).expect("valid");
        assert_eq!(config, again);
    }
}
