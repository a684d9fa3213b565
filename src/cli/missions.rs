//! Missions as config layers: a built-in (Table II) mission, or the entries of a missions
//! file, each a TOML layer over the profile. Shared by `halo sim` and `halo experiment`.

use std::path::Path;

use anyhow::Context;
use halo_sim::missions::{MISSIONS, mission};

/// The simulation profile, built in so `halo sim` needs no file (config/sim.toml).
pub const SIM_PROFILE: (&str, &str) = (
    "<built-in config/sim.toml>",
    include_str!("../../config/sim.toml"),
);

/// One mission to run: a name and the TOML that sets it up over the config.
#[derive(Debug, Clone)]
pub struct MissionLayer {
    pub name: String,
    pub toml: String,
    /// Keys layered over `toml` (a missions-file entry over its builtin).
    pub overrides: String,
}

pub fn quoted(s: &str) -> String {
    toml::Value::String(s.to_owned()).to_string()
}

/// `[mission]` with its task list (and any extra `key = value` lines).
fn tasks_toml(tasks: &[(String, Vec<String>)]) -> String {
    mission_toml(Some(tasks), "")
}

pub fn mission_toml(tasks: Option<&[(String, Vec<String>)]>, extra: &str) -> String {
    let mut out = format!("[mission]\n{extra}");
    if let Some(tasks) = tasks {
        out += "tasks = [\n";
        for (text, goals) in tasks {
            let goals: Vec<String> = goals.iter().map(|g| quoted(g)).collect();
            out += &format!(
                "  {{ text = {}, goals = [{}] }},\n",
                quoted(text),
                goals.join(", ")
            );
        }
        out += "]\n";
    }
    out
}

pub fn builtin(name: &str) -> anyhow::Result<MissionLayer> {
    let m = mission(name).with_context(|| {
        let names: Vec<&str> = MISSIONS.iter().map(|m| m.name).collect();
        format!("--mission {name:?}: expected one of {names:?}")
    })?;
    let tasks: Vec<(String, Vec<String>)> = m
        .tasks
        .iter()
        .map(|t| {
            (
                t.text.to_owned(),
                t.goals.iter().map(|g| (*g).to_owned()).collect(),
            )
        })
        .collect();
    Ok(MissionLayer {
        overrides: String::new(),
        name: m.name.to_owned(),
        toml: format!(
            "[sim]\nworld = {}\n{}",
            quoted(m.world.name()),
            tasks_toml(&tasks)
        ),
    })
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MissionsFile {
    missions: Vec<MissionEntry>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MissionEntry {
    name: String,
    /// A built-in mission to start from.
    #[serde(default)]
    builtin: Option<String>,
    #[serde(default)]
    world: Option<String>,
    #[serde(default)]
    seed: Option<u64>,
    #[serde(default)]
    tasks: Vec<halo_tasks::config::TaskConfig>,
}

pub fn missions_file(path: &Path) -> anyhow::Result<Vec<MissionLayer>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let file: MissionsFile = toml::from_str(&text)
        .with_context(|| format!("{}: not a missions file", path.display()))?;
    let mut out = Vec::new();
    for (i, entry) in file.missions.iter().enumerate() {
        let mut toml = match &entry.builtin {
            Some(name) => {
                builtin(name)
                    .with_context(|| format!("{}: missions[{i}].builtin", path.display()))?
                    .toml
            }
            None => String::new(),
        };
        let mut sim = String::new();
        if let Some(world) = &entry.world {
            sim += &format!("world = {}\n", quoted(world));
        }
        if let Some(seed) = entry.seed {
            sim += &format!("seed = {seed}\n");
        }
        // The entry's own keys are a second layer over the builtin, so tables never repeat.
        let mut overrides = String::new();
        if !sim.is_empty() {
            overrides = format!("[sim]\n{sim}");
        }
        if !entry.tasks.is_empty() {
            let tasks: Vec<(String, Vec<String>)> = entry
                .tasks
                .iter()
                .map(|t| (t.text.clone(), t.goals.clone()))
                .collect();
            overrides += &tasks_toml(&tasks);
        }
        if toml.is_empty() {
            toml = std::mem::take(&mut overrides);
        }
        out.push(MissionLayer {
            name: entry.name.clone(),
            toml,
            overrides,
        });
    }
    anyhow::ensure!(!out.is_empty(), "{}: no [[missions]]", path.display());
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn shipped() -> Vec<std::path::PathBuf> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/missions");
        let mut paths: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        paths.sort();
        paths
    }

    #[test]
    fn every_shipped_missions_file_reads() {
        let paths = shipped();
        assert!(paths.len() >= 2, "{paths:?}");
        for path in paths {
            let missions = missions_file(&path).unwrap();
            assert!(!missions.is_empty(), "{}", path.display());
        }
    }

    /// A paraphrase measures its builtin's task only if it asks for the same goals, in the
    /// same order, with different words: in the tuning set and in the held-out one.
    #[test]
    fn each_paraphrase_asks_for_its_builtins_goals_in_other_words() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/missions");
        let tuning = check_paraphrases(&dir.join("paraphrases.toml"));
        let held_out = check_paraphrases(&dir.join("paraphrases_heldout.toml"));
        assert!(
            tuning.is_disjoint(&held_out),
            "{:?}",
            tuning.intersection(&held_out)
        );
    }

    /// The file's task texts.
    fn check_paraphrases(path: &Path) -> std::collections::BTreeSet<String> {
        let text = std::fs::read_to_string(path).unwrap();
        let file: MissionsFile = toml::from_str(&text).unwrap();
        let mut styles = std::collections::BTreeSet::new();
        let mut texts = std::collections::BTreeSet::new();
        for entry in &file.missions {
            let spec = mission(entry.builtin.as_deref().unwrap()).unwrap();
            assert_eq!(entry.tasks.len(), spec.tasks.len(), "{}", entry.name);
            for (task, builtin) in entry.tasks.iter().zip(spec.tasks) {
                assert_eq!(task.goals, builtin.goals, "{}", entry.name);
                assert_ne!(task.text, builtin.text, "{}", entry.name);
                texts.insert(task.text.clone());
            }
            styles.insert(entry.name.rsplit('-').next().unwrap().to_owned());
        }
        let covered: std::collections::BTreeSet<&str> = file
            .missions
            .iter()
            .filter_map(|m| m.builtin.as_deref())
            .collect();
        // The six Table II missions.
        assert_eq!(covered.len(), 6, "{covered:?}");
        assert_eq!(styles.len(), 4, "{styles:?}");
        texts
    }
}
