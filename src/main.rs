//! `halo`: the command line. Everything it runs lives in the library crates.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    cli::abort_on_panic::install();
    let quieted = cli::vulkan_env::quiet_device_select();
    let args = cli::Cli::parse();
    // Hundreds of runs: their per-task log lines would bury the progress; -v brings them back.
    let quiet = args.quiet || (args.verbose == 0 && args.command.is_batch());
    cli::logging::init(args.verbose, quiet);
    if quieted {
        tracing::info!(
            "XDG_RUNTIME_DIR is not set: Mesa's Vulkan device-select layer is off \
             (NODEVICE_SELECT=1); halo picks its GPU adapter itself"
        );
    }
    match cli::run(args.command) {
        Ok(code) => code,
        Err(error) => {
            // A bad config is the user's to fix: say so with its own exit code.
            if let Some(config) = error.downcast_ref::<halo_tasks::ConfigError>() {
                eprintln!("error: invalid configuration\n{config}");
                return ExitCode::from(2);
            }
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
