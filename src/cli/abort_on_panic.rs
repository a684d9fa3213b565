//! A panic ends the process in every build, not only the release build that flies.
//!
//! The release profile aborts on panic so that the autopilot's link-loss failsafe takes over
//! at once (an unwinding worker thread would leave the heartbeat task keeping a dead mission
//! looking alive). Debug builds unwind by default, so a test of the binary would pass where
//! the flight binary dies; this hook makes them behave the same, and the tests that run the
//! binary see what a flight would.

/// Installs the hook: the standard message and backtrace, a line saying why, then abort.
pub fn install() {
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        report(info);
        eprintln!(
            "halo: a panic is a bug (please report it); aborting so the autopilot's \
             link-loss failsafe takes over"
        );
        std::process::abort();
    }));
}
