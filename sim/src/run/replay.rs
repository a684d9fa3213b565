//! `halo sim --save-replay DIR`: the simulated camera's frames and GPS fixes in the format
//! `halo fly --replay` plays back, with the world's fence as `area.plan` to fly it with.

use std::path::Path;

use halo_onboard::flight::ReplayWriter;
use halo_tasks::link::{Enu, LocalFrame, export};

use super::geo::world_fence;
use crate::camera::Frame;
use crate::config::SimSetup;
use crate::world::World;
use crate::{GpsFix, SimError};

#[derive(Debug)]
pub struct SequenceWriter {
    writer: ReplayWriter,
    frame: LocalFrame,
}

pub fn start(dir: &Path, setup: &SimSetup, world: &World) -> Result<SequenceWriter, SimError> {
    let writer = ReplayWriter::create(dir)?;
    let fence = world_fence(setup, world);
    let plan = export::plan_json(&fence, &[], setup.halo.vehicle.altitude_m);
    crate::export::write_json(&dir.join("area.plan"), &plan)?;
    Ok(SequenceWriter {
        writer,
        frame: fence.frame,
    })
}

impl SequenceWriter {
    pub fn write(&mut self, frame: &Frame, fix: Option<&GpsFix>) -> Result<(), SimError> {
        self.writer.frame(
            frame.t_ns,
            frame.width,
            frame.height,
            frame.rgb.as_flattened(),
        )?;
        if let Some(fix) = fix {
            let p = fix.position_in_world;
            let at = self.frame.to_geodetic(&Enu {
                e: p.x,
                n: p.y,
                u: p.z,
            });
            self.writer.fix(fix.t_ns, &at)?;
        }
        Ok(())
    }

    pub fn finish(&mut self) -> Result<(), SimError> {
        Ok(self.writer.finish()?)
    }
}
