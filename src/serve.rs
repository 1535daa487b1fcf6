//! Live: the rig's frames streamed as they render over the Foxglove WebSocket protocol, by the
//! `foxglove` crate's server. A frame's messages are the ones its part of the bag holds (the
//! same topics, `ros2msg` schemas, CDR bytes and header stamps: [`crate::bag`]), so a layout
//! made for the bag works live unchanged.
//!
//! - A client that subscribes late gets the latest message of the topic first (`/tf_static`
//!   included, which only frame 0 publishes), then the live ones.
//! - A slow client never slows the simulator: logging a message never waits; a client whose
//!   queue (`BACKLOG` messages) is full loses its oldest messages, which the crate logs.
//! - The server listens on `127.0.0.1` unless told otherwise; a port in use is an error before
//!   anything is sent.
//! - `rangesim serve` renders the scene's trajectory in a loop at its rate ([`serve`]); Python's
//!   `Scene.serve` publishes the frames its `render` and `render_at` calls capture ([`Live`]).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use foxglove::{ChannelId, Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};

use crate::bag::Message;
use crate::cast::Backend;
use crate::config::RunConfig;
use crate::engine::Engine;
use crate::error::{Error, Result};
use crate::rig::Rig;

/// Messages a client's queue holds before its oldest are dropped: a few frames of a rig's
/// topics.
pub const BACKLOG: usize = 256;

/// Foxglove's default port.
pub const DEFAULT_PORT: u16 = 8765;

/// The latest message of each channel, for the clients that subscribe after it went out.
type Latest = Mutex<HashMap<ChannelId, (Arc<RawChannel>, Vec<u8>, u64)>>;

/// Sends a new subscriber the latest message of its channel.
struct Latch(Arc<Latest>);

impl ServerListener for Latch {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let latest = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((ch, bytes, t)) = latest.get(&channel.id()) {
            ch.log_with_meta_to_sink(bytes, PartialMetadata::with_log_time(*t), client.sink_id());
        }
    }

    fn on_client_connect(&self) {
        log::info!("serve: a client connected");
    }

    fn on_client_disconnect(&self) {
        log::info!("serve: a client disconnected");
    }
}

/// A running server: publishes each frame's bag messages to the clients connected.
pub struct Live {
    ctx: Arc<Context>,
    handle: Option<WebSocketServerHandle>,
    /// One channel per topic, made on its first message.
    channels: Mutex<HashMap<String, Arc<RawChannel>>>,
    latest: Arc<Latest>,
}

impl Live {
    /// Starts a server named `name` on `host`:`port` (0: a free one). A port in use, or a host
    /// that is not this machine's, is an error.
    pub fn start(host: &str, port: u16, name: &str) -> Result<Live> {
        let ctx = Context::new();
        let latest: Arc<Latest> = Arc::default();
        let handle = WebSocketServer::new()
            .name(name)
            .bind(host, port)
            .context(&ctx)
            .capabilities([Capability::Time])
            .message_backlog_size(BACKLOG)
            .listener(Arc::new(Latch(latest.clone())))
            .start_blocking()
            .map_err(|e| {
                let (kind, why) = match &e {
                    foxglove::FoxgloveError::Bind(io) if io.kind() == std::io::ErrorKind::AddrInUse => {
                        (io.kind(), format!("{host}:{port} is in use ({io}): give another port"))
                    }
                    foxglove::FoxgloveError::Bind(io) => (io.kind(), format!("cannot listen on {host}:{port}: {io}")),
                    _ => (std::io::ErrorKind::Other, format!("cannot listen on {host}:{port}: {e}")),
                };
                Error::io("serve", std::io::Error::new(kind, why))
            })?;
        Ok(Live { ctx, handle: Some(handle), channels: Mutex::default(), latest })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.handle.as_ref().map_or(0, |h| h.port())
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.handle.as_ref().map_or(0, |h| h.client_count())
    }

    /// Sends `messages` (a frame's, in the bag's order) to every client subscribed to their
    /// topics, each at its header stamp, keeps each topic's as its latest, and broadcasts the
    /// last stamp as the server's time.
    pub fn publish(&self, messages: Vec<Message>) -> Result<()> {
        let last = messages.iter().map(|m| m.stamp_ns).max();
        let mut channels = self.channels.lock().unwrap_or_else(|e| e.into_inner());
        let mut latest = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        for m in messages {
            let ch = match channels.get(&m.topic) {
                Some(ch) => ch.clone(),
                None => {
                    let schema = Schema::new(m.kind.name, "ros2msg", m.kind.full_text().into_bytes());
                    let ch = self
                        .ctx
                        .channel_builder(m.topic.as_str())
                        .message_encoding("cdr")
                        .schema(schema)
                        .build_raw()
                        .map_err(|e| Error::Limit(format!("serve: topic {}: {e}", m.topic)))?;
                    channels.insert(m.topic.clone(), ch.clone());
                    ch
                }
            };
            ch.log_with_meta(&m.data, PartialMetadata::with_log_time(m.stamp_ns));
            latest.insert(ch.id(), (ch, m.data, m.stamp_ns));
        }
        if let (Some(h), Some(last)) = (&self.handle, last) {
            h.broadcast_time(last);
        }
        Ok(())
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
    }
}

/// What `rangesim serve` is asked.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// The address to listen on.
    pub host: String,
    /// The port (0: a free one).
    pub port: u16,
    /// Frames per second of wall time (default: the scene's rate, real time).
    pub rate_hz: Option<f64>,
    /// Passes over the trajectory before it stops (default: until interrupted).
    pub loops: Option<u32>,
    /// The seed (default: the scene's).
    pub seed: Option<u64>,
    /// Where the frame runs.
    pub backend: Backend,
}

/// Renders `cfg`'s frames along its trajectory, again and again (`opts.loops` times, or
/// until interrupted), at `opts.rate_hz` frames per second of wall time (as fast as it can
/// when that is too fast), and streams each frame live. `started` is told the port once the
/// server listens. The scene loads and the rig is built before the server starts, so that a
/// scene that fails leaves no server behind.
pub fn serve(cfg: &RunConfig, opts: &ServeOptions, started: impl FnOnce(u16)) -> Result<()> {
    cfg.check_sensors(true)?;
    let rate = opts.rate_hz.unwrap_or(cfg.rate_hz);
    if !(rate.is_finite() && rate > 0.0) {
        return Err(Error::config(
            "<command line>",
            "--rate",
            format!("{rate} is not allowed: give frames per second > 0"),
        ));
    }
    let seed = opts.seed.unwrap_or(cfg.seed);
    let gpu = crate::render::open_device(opts.backend)?;
    let engine = Engine::new(gpu.as_ref());
    let scene = crate::render::load_scene(cfg)?;
    let mut rig = Rig::new(engine, cfg, scene, opts.backend)?;
    let live = Live::start(&opts.host, opts.port, &format!("rangesim {}", cfg.name))?;
    started(live.port());
    let period = Duration::from_secs_f64(1.0 / rate);
    let (mut next, mut behind) = (Instant::now(), false);
    let mut lap = 0;
    while opts.loops.is_none_or(|n| lap < n) {
        for i in 0..cfg.frames {
            rig.warm_up(cfg, i, seed)?;
            let frame = rig.capture(cfg, i, seed, true)?;
            live.publish(frame.messages)?;
            next += period;
            match next.checked_duration_since(Instant::now()) {
                Some(wait) => std::thread::sleep(wait),
                None => {
                    if !behind {
                        log::warn!("serve: a frame takes longer than 1/{rate} s: streaming as fast as it renders");
                        behind = true;
                    }
                    next = Instant::now();
                }
            }
        }
        lap += 1;
    }
    Ok(())
}
