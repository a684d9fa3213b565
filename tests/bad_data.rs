//! Bad data costs the data, not the flight: frames that cannot be read, or that the
//! encoder or the geometry fail on, are dropped and counted, and the mission graph keeps
//! flying on what it has (issue: "nothing that fails on data aborts the flight").

#![allow(clippy::unwrap_used)]

mod common;

use std::sync::Arc;

use halo_onboard::flight::{FlightClock, FlightOptions, ImageSource, SourceFrame, run_flight};
use halo_tasks::config::HaloConfig;
use halo_tasks::link::{Enu, Geodetic, LocalFrame};
use halo_tasks::perception::TextEncoder;
use halo_tasks::perception::fixtures::FlatText;
use halo_tasks::{Error, ReplayError};

const ORIGIN: Geodetic = Geodetic {
    lat_deg: 39.95,
    lon_deg: -75.19,
    alt_m: 10.0,
};

/// 40 frames 2 m apart eastwards at 2 Hz, each with its fix; frame 5 cannot be read, frame 9
/// is short of pixels (a truncated buffer), and frames 20-29 are all black.
#[derive(Debug)]
struct Flawed {
    next: usize,
}

impl ImageSource for Flawed {
    fn next_frame(&mut self, now_ns: u64) -> Result<Option<SourceFrame>, Error> {
        let k = self.next;
        if k >= 40 || now_ns < k as u64 * 500_000_000 {
            return Ok(None);
        }
        self.next += 1;
        let label = format!("frame_{k:05}.png");
        if k == 5 {
            return Err(ReplayError::File {
                path: label.into(),
                reason: "not a PNG".to_owned(),
            }
            .into());
        }
        let bytes = if k == 9 { 100 } else { 64 * 48 * 3 };
        let grey = if (20..30).contains(&k) {
            0
        } else {
            (40 + 5 * k) as u8
        };
        let fix = LocalFrame::new(ORIGIN).to_geodetic(&Enu {
            e: 2.0 * k as f64,
            n: 0.0,
            u: 40.0,
        });
        Ok(Some(SourceFrame {
            t_ns: k as u64 * 500_000_000,
            width: 64,
            height: 48,
            rgb: Arc::new(vec![grey; bytes]),
            fix: Some(fix),
            label,
        }))
    }
    fn exhausted(&self) -> bool {
        self.next >= 40
    }
    fn skipped(&self) -> u64 {
        0
    }
}

#[test]
fn frames_that_fail_are_dropped_and_the_flight_goes_on() {
    let dir = std::env::temp_dir().join(format!("halo-bad-data-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let layer =
        common::tiny_models_layer(&dir) + "[mapping]\nbackend = \"cpu\"\nmin_motion_m = 1.0\n";
    let config = HaloConfig::from_layers(&[("bad-data.toml", &layer)]).unwrap();
    let plan = common::write_area_plan(&dir, ORIGIN, [-100.0, -100.0], [200.0, 100.0]);
    let text: Arc<dyn TextEncoder> = Arc::new(FlatText(8));
    let options = FlightOptions {
        plan,
        clock: FlightClock::Virtual,
        tasks: vec!["find a blue car".to_owned()],
        duration_s: Some(25.0),
        ..FlightOptions::default()
    };
    let report = run_flight(&config, text, Box::new(Flawed { next: 0 }), options).unwrap();
    let f = &report.frames;
    assert_eq!(f.taken, 39, "{f:?}");
    assert_eq!(f.failed, 2, "the unreadable and the truncated frame: {f:?}");
    let why = f.last_failure.clone().unwrap_or_default();
    assert!(
        why.starts_with("perceive") && why.contains("frame_00009.png"),
        "{why}"
    );
    assert!(f.fused > 0, "{f:?}");
    // It flew on to the replay's last frame (19.5 s) and past it.
    assert!(report.flight_time_s >= 19.5, "{}", report.flight_time_s);
    assert!(
        f.fused >= 20,
        "frames after the bad ones were fused too: {f:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
