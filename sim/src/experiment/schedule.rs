//! Running the protocol: a pool of worker threads takes runs in plan order; finished runs on
//! disk are skipped unless forced; a shard takes every n-th run so a cluster's job array can
//! split the work and `merge` can join it.

use std::str::FromStr;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::{RunRecord, RunSpec, RunStore};
use crate::SimError;

/// Shard `index` of `count` (`--shard 2/8`: the third of eight, counted from 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Default for Shard {
    fn default() -> Self {
        Self { index: 0, count: 1 }
    }
}

impl FromStr for Shard {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self, SimError> {
        let bad = || SimError::Config(format!("--shard {s:?}: expected i/n with 0 <= i < n"));
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// The seeds of a protocol: `--seeds 10` is 0..10, `--seeds 10..20` ten held-out seeds
/// (a planner's knobs tuned on some seeds are judged on others).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Seeds {
    pub first: u64,
    pub end: u64,
}

impl FromStr for Seeds {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self, SimError> {
        let bad = || SimError::Config(format!("--seeds {s:?}: expected N or A..B with A < B"));
        let number = |t: &str| t.trim().parse::<u64>().map_err(|_| bad());
        let (first, end) = match s.split_once("..") {
            Some((a, b)) => (number(a)?, number(b)?),
            None => (0, number(s)?),
        };
        if first >= end {
            return Err(bad());
        }
        Ok(Self { first, end })
    }
}

impl Seeds {
    pub fn range(&self) -> std::ops::Range<u64> {
        self.first..self.end
    }
}

impl Shard {
    /// The runs of this shard, in plan order; interleaved, so each shard gets a similar mix
    /// of long and short missions.
    pub fn select(&self, runs: &[RunSpec]) -> Vec<RunSpec> {
        runs.iter()
            .enumerate()
            .filter(|(k, _)| k % self.count == self.index)
            .map(|(_, r)| r.clone())
            .collect()
    }
}

/// What the runner reports as it goes.
#[derive(Debug)]
pub enum Event<'a> {
    /// Found on disk from an earlier invocation.
    Resumed(&'a RunRecord),
    Finished(&'a RunRecord),
    Failed(&'a RunSpec, &'a SimError),
}

/// Runs `runs` on `jobs` threads, storing each as it finishes. Returns the records in plan
/// order and the runs that failed (with why); a failed run is retried by the next invocation.
pub fn execute(
    runs: &[RunSpec],
    store: &RunStore,
    jobs: usize,
    force: bool,
    run_one: &(dyn Fn(&RunSpec) -> Result<RunRecord, SimError> + Sync),
    on_event: &(dyn Fn(Event<'_>) + Sync),
) -> (Vec<RunRecord>, Vec<(RunSpec, String)>) {
    let slots: Vec<Mutex<Option<RunRecord>>> = runs.iter().map(|_| Mutex::new(None)).collect();
    let mut todo = Vec::new();
    for (k, spec) in runs.iter().enumerate() {
        // A record from another protocol (its start moved since) is run again, not resumed.
        let stored = store
            .get(&spec.key)
            .filter(|r| r.start_xy_m == spec.start_xy_m);
        match stored.filter(|_| !force) {
            Some(record) => {
                on_event(Event::Resumed(&record));
                *lock(&slots[k]) = Some(record);
            }
            None => todo.push(k),
        }
    }
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, todo.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let n = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&k) = todo.get(n) else { break };
                    let spec = &runs[k];
                    let outcome = run_one(spec).and_then(|record| {
                        store.put(&record)?;
                        Ok(record)
                    });
                    match outcome {
                        Ok(record) => {
                            on_event(Event::Finished(&record));
                            *lock(&slots[k]) = Some(record);
                        }
                        Err(e) => {
                            on_event(Event::Failed(spec, &e));
                            lock(&failures).push((k, e.to_string()));
                        }
                    }
                }
            });
        }
    });
    let records = slots
        .into_iter()
        .filter_map(|m| m.into_inner().unwrap_or_else(|p| p.into_inner()))
        .collect();
    let mut failed = failures.into_inner().unwrap_or_else(|p| p.into_inner());
    failed.sort_by_key(|(k, _)| *k);
    let failed = failed
        .into_iter()
        .map(|(k, why)| (runs[k].clone(), why))
        .collect();
    (records, failed)
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::config::SimSetup;
    use crate::experiment::ExperimentMission;
    use crate::experiment::plan_runs;

    fn runs() -> Vec<RunSpec> {
        let missions = vec![ExperimentMission {
            name: "m".to_owned(),
            config: SimSetup::default(),
        }];
        let planners: Vec<String> = ["halo", "fuel", "vlfm"].map(String::from).to_vec();
        plan_runs(&missions, "3".parse().unwrap(), 2, &planners).unwrap()
    }

    /// A stand-in for a mission: deterministic in the spec, like the real one.
    fn fake(spec: &RunSpec) -> Result<RunRecord, SimError> {
        if spec.planner == "fuel" && spec.seed == 2 {
            return Err(SimError::Config("planned failure".to_owned()));
        }
        let mut r = super::super::store::tests_support::record(&spec.key);
        r.seed = spec.seed;
        r.start_xy_m = spec.start_xy_m;
        r.mean_cr = spec.seed as f64 / 10.0 + spec.start as f64;
        Ok(r)
    }

    #[test]
    fn shards_partition_the_runs() {
        let all = runs();
        let mut seen: Vec<String> = (0..4)
            .flat_map(|i| Shard { index: i, count: 4 }.select(&all))
            .map(|r| r.key)
            .collect();
        seen.sort();
        let mut keys: Vec<String> = all.iter().map(|r| r.key.clone()).collect();
        keys.sort();
        assert_eq!(seen, keys);
        assert!("3/3".parse::<Shard>().is_err());
        assert!("x".parse::<Shard>().is_err());
        assert_eq!(
            "1/3".parse::<Shard>().unwrap(),
            Shard { index: 1, count: 3 }
        );
    }

    #[test]
    fn results_do_not_depend_on_jobs_and_resuming_skips_finished_runs() {
        let base = std::env::temp_dir().join(format!("halo-schedule-test-{}", std::process::id()));
        let all = runs();
        let calls = AtomicUsize::new(0);
        let counted = |s: &RunSpec| {
            calls.fetch_add(1, Ordering::Relaxed);
            fake(s)
        };
        let quiet = |_: Event<'_>| {};
        let one = RunStore::open(&base.join("one")).unwrap();
        let (serial, failed) = execute(&all, &one, 1, false, &counted, &quiet);
        assert_eq!(failed.len(), 2, "{failed:?}");
        let three = RunStore::open(&base.join("three")).unwrap();
        let (parallel, _) = execute(&all, &three, 3, false, &counted, &quiet);
        assert_eq!(serial, parallel);
        assert_eq!(calls.load(Ordering::Relaxed), 2 * all.len());
        // Resuming reruns only the failed runs.
        let (again, _) = execute(&all, &one, 2, false, &counted, &quiet);
        assert_eq!(again, serial);
        assert_eq!(calls.load(Ordering::Relaxed), 2 * all.len() + 2);
        // A record whose start has moved since (another protocol) is run again.
        let mut moved = all.clone();
        moved[0].start_xy_m[0] += 5.0;
        execute(&moved, &one, 2, false, &counted, &quiet);
        assert_eq!(calls.load(Ordering::Relaxed), 2 * all.len() + 5);
        execute(&all, &one, 2, true, &counted, &quiet);
        assert_eq!(calls.load(Ordering::Relaxed), 3 * all.len() + 5);
        std::fs::remove_dir_all(&base).unwrap();
    }
}
