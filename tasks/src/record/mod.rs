//! The flight recorder: every run's GPS, poses, maps, plans, fences, events and deadline
//! report in one MCAP file with Foxglove's JSON schemas, so Foxglove Studio or the `mcap`
//! tools replay it. Chunks are zstd-compressed; the summary (index, per-channel counts) is
//! written by [`FlightRecorder::finish`], which the runs call on every way out, SIGINT and
//! SIGTERM included (the binary turns those into a stop request).

pub mod foxglove;
mod maps;
mod schemas;

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde_json::Value;

pub use maps::{finish_run, map_grids, topics};
pub use schemas::Schema;

use crate::Error;

/// The log's message encoding and schema encoding.
const MESSAGE_ENCODING: &str = "json";
const SCHEMA_ENCODING: &str = "jsonschema";

/// One open log. Writing after [`finish`](Self::finish) is an error, not a panic.
pub struct FlightRecorder {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    schemas: HashMap<Schema, u16>,
    channels: HashMap<String, (u16, Schema)>,
    sequence: u32,
    counts: BTreeMap<String, u64>,
}

impl std::fmt::Debug for FlightRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FlightRecorder")
            .field("path", &self.path)
            .field("open", &self.writer.is_some())
            .field("counts", &self.counts)
            .finish()
    }
}

impl FlightRecorder {
    /// Creates `path` (and its folder); `profile` names the producer, e.g. "halo sim".
    pub fn create(path: &Path, profile: &str) -> Result<Self, Error> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| Error::Io {
                path: dir.to_owned(),
                source,
            })?;
        }
        let file = File::create(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .profile(profile)
            .library(concat!("halo ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::new(file))
            .map_err(|e| record_error(path, &e))?;
        Ok(Self {
            path: path.to_owned(),
            writer: Some(writer),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: 0,
            counts: BTreeMap::new(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far, by topic.
    pub fn counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// Writes one message on `topic` (created on first use with `schema`) at `log_time_ns`
    /// (nanoseconds since the Unix epoch).
    pub fn write(
        &mut self,
        topic: &str,
        schema: Schema,
        log_time_ns: u64,
        message: &Value,
    ) -> Result<(), Error> {
        let channel_id = self.channel(topic, schema)?;
        let data = serde_json::to_vec(message).map_err(|e| Error::Record {
            path: self.path.clone(),
            reason: format!("{topic}: {e}"),
        })?;
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let path = &self.path;
        self.writer
            .as_mut()
            .ok_or_else(|| closed(path))?
            .write_to_known_channel(&header, &data)
            .map_err(|e| record_error(path, &e))?;
        *self.counts.entry(topic.to_owned()).or_default() += 1;
        Ok(())
    }

    /// Writes the summary and closes the file; later calls do nothing.
    pub fn finish(&mut self) -> Result<(), Error> {
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer.finish().map_err(|e| record_error(&self.path, &e))?;
        let mut file = writer.into_inner();
        std::io::Write::flush(&mut file).map_err(|source| Error::Io {
            path: self.path.clone(),
            source,
        })
    }

    fn channel(&mut self, topic: &str, schema: Schema) -> Result<u16, Error> {
        if let Some(&(id, existing)) = self.channels.get(topic) {
            if existing != schema {
                return Err(Error::Record {
                    path: self.path.clone(),
                    reason: format!(
                        "topic {topic} carries {}, not {}",
                        existing.name(),
                        schema.name()
                    ),
                });
            }
            return Ok(id);
        }
        let path = &self.path;
        let writer = self.writer.as_mut().ok_or_else(|| closed(path))?;
        let schema_id = match self.schemas.get(&schema) {
            Some(&id) => id,
            None => {
                let text = schema.json_schema().to_string();
                let id = writer
                    .add_schema(schema.name(), SCHEMA_ENCODING, text.as_bytes())
                    .map_err(|e| record_error(path, &e))?;
                self.schemas.insert(schema, id);
                id
            }
        };
        let id = writer
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|e| record_error(path, &e))?;
        self.channels.insert(topic.to_owned(), (id, schema));
        Ok(id)
    }
}

impl Drop for FlightRecorder {
    /// A run that ends by an error still leaves a readable log.
    fn drop(&mut self) {
        if let Err(e) = self.finish() {
            tracing::error!("{e}");
        }
    }
}

fn record_error(path: &Path, e: &mcap::McapError) -> Error {
    Error::Record {
        path: path.to_owned(),
        reason: e.to_string(),
    }
}

fn closed(path: &Path) -> Error {
    Error::Record {
        path: path.to_owned(),
        reason: "the log is already finished".to_owned(),
    }
}

#[cfg(test)]
mod tests;
