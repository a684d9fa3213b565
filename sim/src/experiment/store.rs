//! Finished runs on disk: `runs/<key>.json`, one file each, written whole (temp file, then
//! rename) so an interrupted experiment never leaves a half record that resuming would trust.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::RunRecord;
use crate::SimError;

/// The `runs/` folder of an experiment's output directory.
#[derive(Debug, Clone)]
pub struct RunStore {
    dir: PathBuf,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_owned(),
        source,
    }
}

impl RunStore {
    pub fn open(out_dir: &Path) -> Result<Self, SimError> {
        let dir = out_dir.join("runs");
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        Ok(Self { dir })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn path_of(&self, key: &str) -> PathBuf {
        self.dir.join(format!("{key}.json"))
    }

    /// The finished run `key`, if its file is there and reads back whole.
    pub fn get(&self, key: &str) -> Option<RunRecord> {
        let text = std::fs::read_to_string(self.path_of(key)).ok()?;
        serde_json::from_str::<RunRecord>(&text)
            .ok()
            .filter(|r| r.key == key)
    }

    pub fn put(&self, record: &RunRecord) -> Result<(), SimError> {
        let path = self.path_of(&record.key);
        let tmp = path.with_extension("json.tmp");
        let text = serde_json::to_string(record).map_err(|source| SimError::Json {
            path: path.clone(),
            source,
        })?;
        std::fs::write(&tmp, text).map_err(io(&tmp))?;
        std::fs::rename(&tmp, &path).map_err(io(&path))
    }

    /// Every readable record, by key. A file that does not parse is an error naming it: a
    /// merge must not silently lose runs.
    pub fn all(&self) -> Result<BTreeMap<String, RunRecord>, SimError> {
        let mut out = BTreeMap::new();
        let entries = std::fs::read_dir(&self.dir).map_err(io(&self.dir))?;
        for entry in entries {
            let path = entry.map_err(io(&self.dir))?.path();
            if path.extension().is_none_or(|e| e != "json") {
                continue;
            }
            let text = std::fs::read_to_string(&path).map_err(io(&path))?;
            let record: RunRecord =
                serde_json::from_str(&text).map_err(|source| SimError::Json {
                    path: path.clone(),
                    source,
                })?;
            out.insert(record.key.clone(), record);
        }
        Ok(out)
    }
}

/// `runs.jsonl`: one summary line per run, in the given order.
pub fn write_runs_jsonl(path: &Path, records: &[&RunRecord]) -> Result<(), SimError> {
    let mut text = String::new();
    for r in records {
        let line = serde_json::to_string(&r.summary()).map_err(|source| SimError::Json {
            path: path.to_owned(),
            source,
        })?;
        text += &line;
        text.push('\n');
    }
    std::fs::write(path, text).map_err(io(path))
}

#[cfg(test)]
pub(crate) mod tests_support {
    use super::RunRecord;

    pub(crate) fn record(key: &str) -> RunRecord {
        RunRecord {
            key: key.to_owned(),
            mission: "m".to_owned(),
            world: "polycity".to_owned(),
            seed: 0,
            start: 0,
            start_xy_m: [1.0, 2.0],
            planner: "halo".to_owned(),
            world_size_m: None,
            landmark_sets: None,
            success: true,
            mean_cr: 0.5,
            time_s: 100.0,
            travelled_m: 200.0,
            explored_m2: 1000.0,
            tasks: Vec::new(),
            deadline_misses: 0,
            wall_time_s: 1.0,
            trajectory_m: vec![[0.0, 0.0], [1.0, 1.0]],
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::tests_support::record;
    use super::*;

    #[test]
    fn records_round_trip_and_broken_files_are_named() {
        let dir = std::env::temp_dir().join(format!("halo-store-test-{}", std::process::id()));
        let store = RunStore::open(&dir).unwrap();
        store.put(&record("a")).unwrap();
        assert_eq!(store.get("a"), Some(record("a")));
        assert_eq!(store.get("b"), None);
        std::fs::write(store.dir().join("b.json"), "{ half a rec").unwrap();
        assert_eq!(store.get("b"), None, "a broken file is not a finished run");
        let e = store.all().unwrap_err().to_string();
        assert!(e.contains("b.json"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn floats_read_back_bit_for_bit() {
        // Read with serde_json's default float parser, these come back one bit off
        // (0.09179385537283295 as ...297), so a merged table differed from its runs.
        let dir = std::env::temp_dir().join(format!("halo-store-bits-{}", std::process::id()));
        let store = RunStore::open(&dir).unwrap();
        for (i, cr) in [
            0.09179385537283295,
            0.11401785716635243,
            0.12207918345438737,
        ]
        .into_iter()
        .enumerate()
        {
            let key = format!("r{i}");
            let mut r = record(&key);
            r.mean_cr = cr;
            store.put(&r).unwrap();
            let back = store.get(&key).unwrap();
            assert_eq!(back.mean_cr.to_bits(), cr.to_bits(), "{cr}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
