//! MCAP recordings of closed-loop runs, as Foxglove reads them.
//!
//! Every channel carries JSON messages (`message_encoding = "json"`) described by a JSON Schema
//! (`schema encoding = "jsonschema"`); log and publish times are the controller's time in
//! nanoseconds. The channels:
//!
//! | topic | message |
//! |---|---|
//! | `/plant/state` | [`StateMsg`]: the true state |
//! | `/plant/measurement` | [`StateMsg`]: the measured (noisy) state |
//! | `/control` | [`ControlMsg`]: the applied input and whether it saturated |
//! | `/reference` | [`TrajectoryMsg`]: the state reference over the horizon |
//! | `/mpc/prediction` | [`PredictionMsg`]: the MPC's predicted states and inputs |
//! | `/mpc/status` | [`StatusMsg`]: solver status, QP iterations, timings |
//! | `/adaptation` | [`AdaptationMsg`]: each adaptation event (losses, samples, outcome) |
//!
//! The file is finished (summary, footer) by [`Recorder::finish`] or, if the run stops early,
//! when the recorder is dropped, so it stays complete and readable; data are flushed to disk
//! every [`FLUSH_EVERY`] messages, so a crash loses at most that many.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Messages between flushes to disk.
pub const FLUSH_EVERY: u32 = 2000;

/// Errors of recording and reading.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file system refused.
    #[error("i/o error on {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The MCAP library refused.
    #[error("mcap error: {0}")]
    Mcap(#[from] mcap::McapError),
    /// The file is not a regular file or is too large to read.
    #[error(transparent)]
    File(#[from] metampc_core::FileError),
    /// The MCAP library panicked on a malformed file (caught: see [`read_recording`]).
    #[error("malformed recording: the mcap reader failed ({0})")]
    Malformed(String),
    /// A message could not be encoded or decoded.
    #[error("json error: {0}")]
    Json(#[from] serde_json::Error),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, RecordError>;

impl RecordError {
    /// What kind of failure this is: [`metampc_core::ErrorKind::Io`] for the file system and a
    /// recording that does not read back (a truncated or foreign MCAP file is a file failure,
    /// not a bad argument).
    pub fn kind(&self) -> metampc_core::ErrorKind {
        match self {
            RecordError::File(e) => e.kind(),
            RecordError::Io { .. } | RecordError::Mcap(_) | RecordError::Malformed(_) | RecordError::Json(_) => {
                metampc_core::ErrorKind::Io
            }
        }
    }
}

/// A state vector at a time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateMsg {
    /// Time in seconds.
    pub t: f64,
    /// The state.
    pub x: Vec<f64>,
}

/// The applied input.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControlMsg {
    /// Time in seconds.
    pub t: f64,
    /// The input (after saturation).
    pub u: Vec<f64>,
    /// Whether the plant saturated it.
    pub saturated: bool,
}

/// A trajectory over the horizon (rows are stages).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryMsg {
    /// Time in seconds.
    pub t: f64,
    /// One row per stage.
    pub states: Vec<Vec<f64>>,
}

/// The MPC's plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictionMsg {
    /// Time in seconds.
    pub t: f64,
    /// Predicted states, `N + 1` rows.
    pub states: Vec<Vec<f64>>,
    /// Planned inputs, `N` rows.
    pub inputs: Vec<Vec<f64>>,
}

/// Solver status and timings of one step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StatusMsg {
    /// Time in seconds.
    pub t: f64,
    /// `"solved"`, `"solved_inaccurate"` or `"fallback:<reason>"`.
    pub status: String,
    /// Interior-point iterations.
    pub qp_iterations: u32,
    /// Linearization time (us).
    pub linearization_us: f64,
    /// QP build time (us).
    pub qp_build_us: f64,
    /// QP solve time (us).
    pub qp_us: f64,
    /// Whole step (us).
    pub total_us: f64,
    /// Cost of the plan.
    pub cost: f64,
}

/// One adaptation event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptationMsg {
    /// Time in seconds.
    pub t: f64,
    /// New weights reached the MPC this step.
    pub weights_arrived: bool,
    /// A background update started this step.
    pub update_started: bool,
    /// Loss on the batch before the update that finished this step (NaN encoded as null).
    pub loss_before: Option<f64>,
    /// Loss after it.
    pub loss_after: Option<f64>,
    /// Samples in its batch.
    pub samples: Option<usize>,
    /// `"accepted"`, `"rejected_non_finite"`, `"rejected_worse"`, or none.
    pub outcome: Option<String>,
}

/// The topics, in the order of [`TOPICS`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Topic {
    State,
    Measurement,
    Control,
    Reference,
    Prediction,
    Status,
    Adaptation,
}

/// Every topic a recording has, with its schema name.
pub const TOPICS: [(&str, &str); 7] = [
    ("/plant/state", "metampc.State"),
    ("/plant/measurement", "metampc.State"),
    ("/control", "metampc.Control"),
    ("/reference", "metampc.Trajectory"),
    ("/mpc/prediction", "metampc.Prediction"),
    ("/mpc/status", "metampc.Status"),
    ("/adaptation", "metampc.Adaptation"),
];

fn schema(name: &str) -> serde_json::Value {
    let num = serde_json::json!({"type": "number"});
    let vector = serde_json::json!({"type": "array", "items": {"type": "number"}});
    let matrix = serde_json::json!({"type": "array", "items": vector});
    let nullable = |t: &str| serde_json::json!({"type": [t, "null"]});
    let props = match name {
        "metampc.State" => serde_json::json!({"t": num, "x": vector}),
        "metampc.Control" => serde_json::json!({"t": num, "u": vector, "saturated": {"type": "boolean"}}),
        "metampc.Trajectory" => serde_json::json!({"t": num, "states": matrix}),
        "metampc.Prediction" => serde_json::json!({"t": num, "states": matrix, "inputs": matrix}),
        "metampc.Status" => serde_json::json!({
            "t": num, "status": {"type": "string"}, "qp_iterations": {"type": "integer"},
            "linearization_us": num, "qp_build_us": num, "qp_us": num, "total_us": num, "cost": num
        }),
        _ => serde_json::json!({
            "t": num, "weights_arrived": {"type": "boolean"}, "update_started": {"type": "boolean"},
            "loss_before": nullable("number"), "loss_after": nullable("number"),
            "samples": nullable("integer"), "outcome": nullable("string")
        }),
    };
    serde_json::json!({"title": name, "type": "object", "properties": props})
}

/// An MCAP recording in progress (see the crate docs).
pub struct Recorder {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: [u16; 7],
    sequence: u32,
    path: PathBuf,
}

impl Recorder {
    /// Creates (or truncates) the recording at `path` and declares every channel. `metadata`
    /// goes into the file's metadata record (e.g. experiment, variant, seed).
    pub fn create(path: impl AsRef<Path>, metadata: &BTreeMap<String, String>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let io = |source| RecordError::Io { path: path.display().to_string(), source };
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        metampc_core::files::check_replaceable(&path)?;
        let file = File::create(&path).map_err(io)?;
        let options = mcap::WriteOptions::new().compression(None).profile("").library("metampc");
        let mut writer = options.create(BufWriter::new(file))?;
        let mut channels = [0u16; 7];
        let mut schema_ids: BTreeMap<&str, u16> = BTreeMap::new();
        for (i, (topic, schema_name)) in TOPICS.iter().enumerate() {
            let schema_id = match schema_ids.get(schema_name) {
                Some(&id) => id,
                None => {
                    let data = serde_json::to_vec(&schema(schema_name))?;
                    let id = writer.add_schema(schema_name, "jsonschema", &data)?;
                    schema_ids.insert(schema_name, id);
                    id
                }
            };
            channels[i] = writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        }
        writer.write_metadata(&mcap::records::Metadata { name: "metampc".into(), metadata: metadata.clone() })?;
        Ok(Self { writer: Some(writer), channels, sequence: 0, path })
    }

    /// Where the recording goes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write<T: Serialize>(&mut self, topic: Topic, t: f64, message: &T) -> Result<()> {
        let Some(writer) = self.writer.as_mut() else { return Ok(()) };
        let data = serde_json::to_vec(message)?;
        let time = if t.is_finite() && t > 0.0 { (t * 1e9).round() as u64 } else { 0 };
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[topic as usize],
            sequence: self.sequence,
            log_time: time,
            publish_time: time,
        };
        writer.write_to_known_channel(&header, &data)?;
        self.sequence += 1;
        if self.sequence % FLUSH_EVERY == 0 {
            writer.flush()?;
        }
        Ok(())
    }

    /// The true state.
    pub fn state(&mut self, t: f64, x: &[f64]) -> Result<()> {
        self.write(Topic::State, t, &StateMsg { t, x: x.to_vec() })
    }
    /// The measured state.
    pub fn measurement(&mut self, t: f64, y: &[f64]) -> Result<()> {
        self.write(Topic::Measurement, t, &StateMsg { t, x: y.to_vec() })
    }
    /// The applied input.
    pub fn control(&mut self, t: f64, u: &[f64], saturated: bool) -> Result<()> {
        self.write(Topic::Control, t, &ControlMsg { t, u: u.to_vec(), saturated })
    }
    /// The state reference over the horizon, `rows` of width `n`.
    pub fn reference(&mut self, t: f64, reference: &[f64], n: usize) -> Result<()> {
        self.write(Topic::Reference, t, &TrajectoryMsg { t, states: rows(reference, n) })
    }
    /// The MPC's plan: states (width `n`) and inputs (width `m`).
    pub fn prediction(&mut self, t: f64, states: &[f64], n: usize, inputs: &[f64], m: usize) -> Result<()> {
        self.write(Topic::Prediction, t, &PredictionMsg { t, states: rows(states, n), inputs: rows(inputs, m) })
    }
    /// Solver status and timings.
    pub fn status(&mut self, message: &StatusMsg) -> Result<()> {
        self.write(Topic::Status, message.t, message)
    }
    /// An adaptation event.
    pub fn adaptation(&mut self, message: &AdaptationMsg) -> Result<()> {
        self.write(Topic::Adaptation, message.t, message)
    }

    /// Writes the summary and footer and closes the file.
    pub fn finish(mut self) -> Result<()> {
        self.close()
    }

    fn close(&mut self) -> Result<()> {
        if let Some(mut writer) = self.writer.take() {
            writer.finish()?;
            let mut inner = writer.into_inner();
            std::io::Write::flush(&mut inner)
                .map_err(|source| RecordError::Io { path: self.path.display().to_string(), source })?;
        }
        Ok(())
    }
}

impl Drop for Recorder {
    /// Finishes the file if the run stopped before [`Recorder::finish`].
    fn drop(&mut self) {
        let _ = self.close();
    }
}

fn rows(flat: &[f64], width: usize) -> Vec<Vec<f64>> {
    if width == 0 {
        return Vec::new();
    }
    flat.chunks(width).map(<[f64]>::to_vec).collect()
}

/// A message read back: its topic, schema name, log time (ns) and decoded JSON.
#[derive(Clone, Debug)]
pub struct ReadMessage {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema: String,
    /// Log time in nanoseconds.
    pub log_time: u64,
    /// The decoded message.
    pub value: serde_json::Value,
}

/// Runs `read` on the bytes of `path` with a guard around the mcap crate: a panic inside it
/// (a record whose length field overflows, say) becomes [`RecordError::Malformed`].
fn guarded<T>(path: &Path, read: impl FnOnce(&[u8]) -> Result<T>) -> Result<T> {
    let bytes = metampc_core::files::read_file(path)?;
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&bytes))).unwrap_or_else(|panic| {
        let message = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "panic".into());
        Err(RecordError::Malformed(message))
    })
}

/// Reads every message of a recording (for tests and tools); fails on a malformed file. The
/// mcap reader checks the magic bytes and the chunk CRCs; a panic inside it is caught and
/// reported as [`RecordError::Malformed`].
pub fn read_recording(path: impl AsRef<Path>) -> Result<Vec<ReadMessage>> {
    guarded(path.as_ref(), |bytes| {
        let mut out = Vec::new();
        for message in mcap::MessageStream::new(bytes)? {
            let message = message?;
            let value: serde_json::Value = serde_json::from_slice(&message.data)?;
            out.push(ReadMessage {
                topic: message.channel.topic.clone(),
                schema: message.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                log_time: message.log_time,
                value,
            });
        }
        Ok(out)
    })
}

/// The summary (channels, schemas, statistics) of a finished recording: `Ok(None)` if the file
/// has no summary section, i.e. was not finished.
pub fn read_summary(path: impl AsRef<Path>) -> Result<Option<mcap::Summary>> {
    guarded(path.as_ref(), |bytes| Ok(mcap::Summary::read(bytes)?))
}
