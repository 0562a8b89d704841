//! The live view (`hil board --live`, `hil sim --live`; docs/foxglove.md):
//! a Foxglove WebSocket server (`foxglove.sdk.v1`, the Foxglove WebSocket
//! protocol; the official `foxglove` crate, on the board path's tokio
//! runtime or the crate's own) that streams, as a session
//! decodes them, every frame from the firmware on the same channels a run
//! recording has (`/telemetry/...`, JSON with the schemas from the protocol
//! layouts), the estimate's pose and transform (`/foxglove/estimate/...`),
//! and the checker's counters (`/check/summary`), and for a simulated board
//! the vector's truth and world (`/foxglove/truth/pose`, `/foxglove/tf`,
//! `/foxglove/scene`), so a user watches a bench run or a simulated flight
//! in Foxglove as it happens.
//!
//! Messages are stamped with the firmware's own clock (`t_us` of the tick
//! frame; the arrival time for the others), so a Plot panel's time axis is
//! the board's. Loopback by default: the address is the user's to widen.

use crate::checker::CheckReport;
use crate::session::FrameSink;
use foxglove::messages::{FrameTransform, PoseInFrame, SceneUpdate};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use poda_devices::Nanos;
use poda_proto::Frame;
use poda_vectors::foxglove_data as fx;
use poda_vectors::topics::{self, Channel, CHECK_SUMMARY_TOPIC};
use poda_vectors::world::World;
use poda_vectors::TruthSample;
use std::sync::Arc;

/// The default address: loopback, Foxglove's usual port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveViewError {
    #[error("--live {addr}: not HOST:PORT (e.g. {DEFAULT_ADDR}, or 127.0.0.1:0 for any free port)")]
    BadAddress { addr: String },
    #[error("--live {addr}: the Foxglove WebSocket server could not start: {reason}")]
    Start { addr: String, reason: String },
    #[error("live view channel {topic}: {reason}")]
    Channel { topic: String, reason: String },
}

/// A running live view: the server and its channels.
pub struct LiveView {
    server: Option<foxglove::WebSocketServerHandle>,
    /// The channels' context: the server holds it weakly, so it lives here.
    _ctx: Arc<Context>,
    host: String,
    port: u16,
    telemetry: Vec<(&'static str, Arc<RawChannel>)>,
    check: Arc<RawChannel>,
    pose: foxglove::Channel<PoseInFrame>,
    tf: foxglove::Channel<FrameTransform>,
    /// Ticks since the last `/check/summary` (sent once a second of ticks).
    since_check: u32,
    tick_hz: u32,
    /// The vector's truth, for a simulated board (`hil sim --live`).
    truth: Option<LiveTruth>,
}

/// The truth streamed beside the estimate: the body's pose and transform
/// at each tick's instant, and the world's scene.
struct LiveTruth {
    samples: Vec<TruthSample>,
    /// Where the estimate's origin is in the world (the truth's first x, y),
    /// as in a run recording.
    origin: [f64; 3],
    pose: foxglove::Channel<PoseInFrame>,
    tf: foxglove::Channel<FrameTransform>,
    scene: foxglove::Channel<SceneUpdate>,
    world: SceneUpdate,
}

impl LiveTruth {
    fn new(ctx: &Arc<Context>, samples: Vec<TruthSample>, world: &World) -> Self {
        Self {
            origin: fx::estimate_origin(&samples),
            samples,
            pose: ChannelBuilder::new(fx::TRUTH_POSE_TOPIC).context(ctx).build::<PoseInFrame>(),
            tf: ChannelBuilder::new(fx::TF_TOPIC).context(ctx).build::<FrameTransform>(),
            scene: ChannelBuilder::new(fx::SCENE_TOPIC).context(ctx).build::<SceneUpdate>(),
            world: fx::scene(world),
        }
    }

    /// The truth sample in force at `t_ns` (the last one not after it).
    fn at(&self, t_ns: Nanos) -> Option<&TruthSample> {
        let k = self.samples.partition_point(|s| s.t_ns <= t_ns);
        self.samples.get(k.checked_sub(1)?)
    }
}

fn json_channel(
    ctx: &Arc<Context>,
    topic: &'static str,
    name: &str,
    schema: &str,
) -> Result<Arc<RawChannel>, LiveViewError> {
    ChannelBuilder::new(topic)
        .context(ctx)
        .message_encoding("json")
        .schema(Schema::new(name, "jsonschema", schema.as_bytes().to_vec()))
        .build_raw()
        .map_err(|e| LiveViewError::Channel { topic: topic.into(), reason: e.to_string() })
}

impl LiveView {
    /// Starts the server on `addr` (HOST:PORT; port 0 picks a free one),
    /// on the foxglove crate's own tokio runtime (`hil sim --live`, which
    /// has no runtime of its own). Not from inside a runtime.
    ///
    /// With `truth` (a simulated board's vector, on the board's clock,
    /// which is the simulation's), it streams that too:
    /// `/foxglove/truth/pose`, the body frame's transform on `/foxglove/tf`,
    /// the world on `/foxglove/scene`, and the estimate's pose moved to the
    /// truth's start, as a run recording has them. Its channels exist
    /// before the server does, so a client's first advertisement lists them.
    pub fn start(addr: &str, name: &str, truth: Option<(Vec<TruthSample>, &World)>) -> Result<Self, LiveViewError> {
        let (builder, mut view) = Self::prepare(addr, name)?;
        if let Some((samples, world)) = truth.filter(|(t, _)| !t.is_empty()) {
            view.truth = Some(LiveTruth::new(&view._ctx, samples, world));
        }
        view.started(builder.start_blocking(), addr)
    }

    /// Starts the server on the tokio runtime this is awaited on (the
    /// board path's: the serial I/O and the WebSocket server share it).
    pub async fn start_async(addr: &str, name: &str) -> Result<Self, LiveViewError> {
        let (builder, view) = Self::prepare(addr, name)?;
        view.started(builder.start().await, addr)
    }

    /// The channels, and the server's builder on `addr`.
    fn prepare(addr: &str, name: &str) -> Result<(WebSocketServer, Self), LiveViewError> {
        let bad = || LiveViewError::BadAddress { addr: addr.into() };
        let (host, port) = addr.rsplit_once(':').ok_or_else(bad)?;
        let port: u16 = port.parse().map_err(|_| bad())?;
        if host.is_empty() {
            return Err(bad());
        }
        let ctx = Context::new();
        let mut telemetry = Vec::new();
        for (topic, schema_name, schema) in topics::telemetry_channels() {
            telemetry.push((topic, json_channel(&ctx, topic, &schema_name, &schema)?));
        }
        let c = Channel::of::<CheckReport>(CHECK_SUMMARY_TOPIC);
        let check = json_channel(&ctx, CHECK_SUMMARY_TOPIC, &c.schema_name, &c.schema)?;
        let pose = ChannelBuilder::new(fx::ESTIMATE_POSE_TOPIC).context(&ctx).build::<PoseInFrame>();
        let tf = ChannelBuilder::new(fx::ESTIMATE_TF_TOPIC).context(&ctx).build::<FrameTransform>();
        let builder = WebSocketServer::new().name(format!("poda-hil: {name}")).bind(host, port).context(&ctx);
        let view = Self {
            server: None,
            _ctx: ctx,
            host: host.to_string(),
            port,
            telemetry,
            check,
            pose,
            tf,
            since_check: 0,
            tick_hz: 10,
            truth: None,
        };
        Ok((builder, view))
    }

    fn started(
        mut self,
        server: Result<foxglove::WebSocketServerHandle, foxglove::FoxgloveError>,
        addr: &str,
    ) -> Result<Self, LiveViewError> {
        let server = server.map_err(|e| LiveViewError::Start { addr: addr.into(), reason: e.to_string() })?;
        self.port = server.port();
        self.server = Some(server);
        Ok(self)
    }

    /// The address clients connect to: `ws://HOST:PORT`.
    pub fn url(&self) -> String {
        format!("ws://{}:{}", self.host, self.port)
    }

    fn raw(&self, topic: &str) -> Option<&Arc<RawChannel>> {
        self.telemetry.iter().find(|(t, _)| *t == topic).map(|(_, c)| c)
    }

    fn publish_json<T: serde::Serialize>(ch: &RawChannel, t_ns: Nanos, v: &T) {
        if let Ok(bytes) = serde_json::to_vec(v) {
            ch.log_with_meta(&bytes, PartialMetadata { log_time: Some(t_ns) });
        }
    }
}

impl FrameSink for LiveView {
    fn frame(&mut self, f: &Frame, t_ns: Nanos, check: &CheckReport) {
        let Some(topic) = topics::telemetry_topic(f) else { return };
        let Some(ch) = self.raw(topic).cloned() else { return };
        match f {
            Frame::Hello(h) => {
                self.tick_hz = u32::from(h.tick_hz.max(1));
                Self::publish_json(&ch, t_ns, h);
                if let Some(tr) = &self.truth {
                    tr.scene.log_with_meta(&tr.world, PartialMetadata { log_time: Some(t_ns) });
                }
            }
            Frame::Config(c) => Self::publish_json(&ch, t_ns, c),
            Frame::CalResult(r) => Self::publish_json(&ch, t_ns, r),
            Frame::Tick(t) => {
                let board_ns = u64::from(t.t_us) * 1000;
                Self::publish_json(&ch, board_ns, t);
                let meta = PartialMetadata { log_time: Some(board_ns) };
                let origin = self.truth.as_ref().map_or([0.0; 3], |tr| tr.origin);
                let (pose, tf) = fx::estimate_pose(board_ns, t.pos, t.att, origin);
                self.pose.log_with_meta(&pose, meta);
                self.tf.log_with_meta(&tf, meta);
                if let Some(tr) = &self.truth {
                    if let Some(s) = tr.at(board_ns) {
                        let (tf, pose) = fx::truth_messages(s);
                        tr.tf.log_with_meta(&tf, meta);
                        tr.pose.log_with_meta(&pose, meta);
                    }
                }
                self.since_check += 1;
                if self.since_check >= self.tick_hz {
                    self.since_check = 0;
                    Self::publish_json(&self.check, board_ns, check);
                    // Once a second, for a client that connected late.
                    if let Some(tr) = &self.truth {
                        tr.scene.log_with_meta(&tr.world, meta);
                    }
                }
            }
            _ => {}
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        if let Some(s) = self.server.take() {
            s.stop().detach_all();
        }
    }
}
