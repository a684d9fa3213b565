//! `halo config check`.

use std::path::PathBuf;
use std::process::ExitCode;

use halo_sim::config::SimSetup;
use halo_tasks::ConfigError;

pub fn check(files: &[PathBuf], layered: bool, print: bool) -> anyhow::Result<ExitCode> {
    let groups: Vec<Vec<PathBuf>> = if layered {
        vec![files.to_vec()]
    } else {
        files.iter().map(|f| vec![f.clone()]).collect()
    };
    let mut problems = Vec::new();
    for group in &groups {
        let names: Vec<String> = group.iter().map(|f| f.display().to_string()).collect();
        // The whole schema, the simulator's `[sim]` included, so a typo there is found too.
        match SimSetup::load(group) {
            Ok(config) => {
                eprintln!("ok: {}", names.join(" + "));
                if print {
                    println!(
                        "# effective config: defaults + {}\n{}",
                        names.join(" + "),
                        config.to_toml()
                    );
                }
            }
            Err(e) => problems.extend(e.problems),
        }
    }
    if problems.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        Err(ConfigError { problems }.into())
    }
}
