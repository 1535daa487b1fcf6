//! Writing a bag. Each frame's messages go to a small MCAP file of their own,
//! `bag-frames/<frame:06>.mcap` (message `sequence` = frame), written atomically beside the
//! frame's other files; the frame is complete only when it exists. When every frame is, the
//! parts are joined in frame order into `bag/bag_0.mcap` with its `metadata.yaml`, built in a
//! temporary folder and renamed into place, so `bag/` is never half-written. A resumed run keeps
//! the parts of the frames it skips: the bag it writes holds every frame exactly once.

use std::collections::BTreeMap;
use std::io::{Cursor, Write as _};
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use super::Message;
use crate::error::{Error, Result};

/// The folder of the frames' parts, in the run's folder.
pub const PARTS: &str = "bag-frames";
/// The bag's folder, in the run's folder.
pub const BAG: &str = "bag";
/// The bag's one storage file.
pub const BAG_FILE: &str = "bag_0.mcap";
/// `metadata.yaml`'s format version (rosbag2 of ROS 2 Humble; later releases read it).
pub const METADATA_VERSION: u32 = 5;

/// Chunk compression of the parts and the bag.
const COMPRESSION: mcap::Compression = mcap::Compression::Zstd;

/// The path of frame `frame`'s part.
pub fn part_path(dir: &Path, frame: u32) -> PathBuf {
    dir.join(PARTS).join(format!("{frame:06}.mcap"))
}

/// The QoS a topic is offered with, as rosbag2 stores it (a YAML list, Humble's fields and
/// enum values): `/tf_static` and maps (`…/map`, as `map_server` offers them) keep-last 1,
/// reliable, transient-local (late subscribers get the static frames and the latest map);
/// every other topic reliable and volatile.
pub fn qos(topic: &str) -> String {
    let latched = topic == "/tf_static" || topic.ends_with("/map");
    let (history, depth, durability) = if latched { (1, 1, 1) } else { (3, 0, 2) };
    let forever = "\n    sec: 2147483647\n    nsec: 4294967295";
    format!(
        "- history: {history}\n  depth: {depth}\n  reliability: 1\n  durability: {durability}\n  \
         deadline:{forever}\n  lifespan:{forever}\n  liveliness: 1\n  liveliness_lease_duration:{forever}\n  \
         avoid_ros_namespace_conventions: false"
    )
}

fn mcap_err(path: &Path, e: mcap::McapError) -> Error {
    Error::format(path, format!("MCAP: {e}"))
}

fn writer<W: std::io::Write + std::io::Seek>(out: W, path: &Path) -> Result<mcap::Writer<W>> {
    mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("rangesim ", env!("CARGO_PKG_VERSION")))
        .compression(Some(COMPRESSION))
        .create(out)
        .map_err(|e| mcap_err(path, e))
}

/// Topic → channel id, adding the schema and channel on first sight (the only time the
/// definition is asked for).
struct Channels(BTreeMap<String, (u16, String)>);

impl Channels {
    fn id<W: std::io::Write + std::io::Seek>(
        &mut self,
        w: &mut mcap::Writer<W>,
        path: &Path,
        topic: &str,
        kind: &str,
        definition: impl FnOnce() -> Vec<u8>,
    ) -> Result<u16> {
        if let Some((id, k)) = self.0.get(topic) {
            if k != kind {
                return Err(Error::format(path, format!("topic {topic} carries both {k} and {kind}")));
            }
            return Ok(*id);
        }
        let schema = w.add_schema(kind, "ros2msg", &definition()).map_err(|e| mcap_err(path, e))?;
        let meta = BTreeMap::from([("offered_qos_profiles".to_string(), qos(topic))]);
        let id = w.add_channel(schema, topic, "cdr", &meta).map_err(|e| mcap_err(path, e))?;
        self.0.insert(topic.to_string(), (id, kind.to_string()));
        Ok(id)
    }
}

/// Frame `frame`'s messages as an MCAP file, in stamp order (`path` names it in errors).
pub fn encode_part(path: &Path, frame: u32, messages: &[Message]) -> Result<Vec<u8>> {
    let mut order: Vec<&Message> = messages.iter().collect();
    order.sort_by_key(|m| m.stamp_ns);
    let mut buf = Cursor::new(Vec::new());
    let mut w = writer(&mut buf, path)?;
    let mut channels = Channels(BTreeMap::new());
    for m in order {
        let channel_id = channels.id(&mut w, path, &m.topic, m.kind.name, || m.kind.full_text().into_bytes())?;
        let header = MessageHeader { channel_id, sequence: frame, log_time: m.stamp_ns, publish_time: m.stamp_ns };
        w.write_to_known_channel(&header, &m.data).map_err(|e| mcap_err(path, e))?;
    }
    w.finish().map_err(|e| mcap_err(path, e))?;
    drop(w);
    Ok(buf.into_inner())
}

/// A topic of a written bag.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct TopicCount {
    /// Topic.
    pub topic: String,
    /// Message type.
    pub kind: String,
    /// Messages.
    pub count: u64,
}

/// What [`assemble`] wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BagSummary {
    /// The bag's folder.
    pub dir: PathBuf,
    /// Messages in all.
    pub messages: u64,
    /// Topics in the order they first appear.
    pub topics: Vec<TopicCount>,
}

/// Joins the parts of frames `0..frames` of the run in `dir` into `dir/bag/`.
pub fn assemble(dir: &Path, frames: u32) -> Result<BagSummary> {
    let _span = crate::profile::span("bag");
    let tmp = dir.join(format!(".{BAG}.tmp-{}", std::process::id()));
    let result = assemble_into(dir, &tmp, frames);
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    let (messages, topics) = result?;
    let bag = dir.join(BAG);
    // A folder cannot be renamed over a full one: move the old bag aside first.
    let old = dir.join(format!(".{BAG}.old-{}", std::process::id()));
    if bag.exists() {
        std::fs::rename(&bag, &old).map_err(|e| Error::io(&bag, e))?;
    }
    std::fs::rename(&tmp, &bag).map_err(|e| Error::io(&bag, e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
    }
    Ok(BagSummary { dir: bag, messages, topics })
}

fn assemble_into(dir: &Path, tmp: &Path, frames: u32) -> Result<(u64, Vec<TopicCount>)> {
    std::fs::create_dir_all(tmp).map_err(|e| Error::io(tmp, e))?;
    let file = tmp.join(BAG_FILE);
    // Streamed to the file: a bag may be far larger than memory.
    let out = std::fs::File::create(&file).map_err(|e| Error::io(&file, e))?;
    let mut w = writer(std::io::BufWriter::with_capacity(1 << 20, out), &file)?;
    let mut channels = Channels(BTreeMap::new());
    let mut topics: Vec<TopicCount> = Vec::new();
    let (mut first, mut last) = (u64::MAX, 0u64);
    for frame in 0..frames {
        let part = part_path(dir, frame);
        let bytes = std::fs::read(&part).map_err(|e| Error::io(&part, e))?;
        for m in mcap::MessageStream::new(&bytes).map_err(|e| mcap_err(&part, e))? {
            let m = m.map_err(|e| mcap_err(&part, e))?;
            let schema = m.channel.schema.as_ref().ok_or_else(|| Error::format(&part, "a channel without a schema"))?;
            let id = channels.id(&mut w, &file, &m.channel.topic, &schema.name, || schema.data.to_vec())?;
            let header =
                MessageHeader { channel_id: id, sequence: frame, log_time: m.log_time, publish_time: m.log_time };
            w.write_to_known_channel(&header, &m.data).map_err(|e| mcap_err(&file, e))?;
            match topics.iter_mut().find(|t| t.topic == m.channel.topic) {
                Some(t) => t.count += 1,
                None => topics.push(TopicCount { topic: m.channel.topic.clone(), kind: schema.name.clone(), count: 1 }),
            }
            first = first.min(m.log_time);
            last = last.max(m.log_time);
        }
    }
    w.finish().map_err(|e| mcap_err(&file, e))?;
    let out = w.into_inner().into_inner().map_err(|e| Error::io(&file, e.into_error()))?;
    out.sync_all().map_err(|e| Error::io(&file, e))?;
    let messages = topics.iter().map(|t| t.count).sum();
    let (first, duration) = if messages == 0 { (0, 0) } else { (first, last - first) };
    write_synced(&tmp.join("metadata.yaml"), metadata(&topics, messages, first, duration).as_bytes())?;
    Ok((messages, topics))
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(|e| Error::io(path, e))
}

/// rosbag2's `metadata.yaml` for one MCAP file.
fn metadata(topics: &[TopicCount], messages: u64, start_ns: u64, duration_ns: u64) -> String {
    let quote = |s: &str| serde_json::to_string(s).unwrap_or_default();
    let mut y = format!(
        "rosbag2_bagfile_information:\n  version: {METADATA_VERSION}\n  storage_identifier: mcap\n  \
         duration:\n    nanoseconds: {duration_ns}\n  starting_time:\n    nanoseconds_since_epoch: {start_ns}\n  \
         message_count: {messages}\n  topics_with_message_count:\n"
    );
    for t in topics {
        y.push_str(&format!(
            "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        \
             offered_qos_profiles: {}\n      message_count: {}\n",
            t.topic,
            t.kind,
            quote(&qos(&t.topic)),
            t.count
        ));
    }
    y.push_str(&format!(
        "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {BAG_FILE}\n  files:\n    \
         - path: {BAG_FILE}\n      starting_time:\n        nanoseconds_since_epoch: {start_ns}\n      duration:\n        \
         nanoseconds: {duration_ns}\n      message_count: {messages}\n"
    ));
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::{header, msgs, stamp};

    fn range_msg(t: f64, r: f32) -> Message {
        let m = msgs::Range {
            header: header(t, "s_0"),
            radiation_type: msgs::ULTRASOUND,
            field_of_view: 0.4,
            min_range: 0.15,
            max_range: 10.0,
            range: r,
        };
        Message::new("/s/range", stamp(t), &m)
    }

    #[test]
    fn parts_join_in_frame_order_with_counts_and_metadata() {
        let dir = tempfile::tempdir().unwrap();
        for f in 0..3u32 {
            let t = f as f64 * 0.1;
            let msgs = vec![range_msg(t + 0.01, 2.0 + f as f32), range_msg(t, 1.0 + f as f32)];
            let p = part_path(dir.path(), f);
            crate::output::atomic::write(&p, &encode_part(&p, f, &msgs).unwrap()).unwrap();
        }
        let s = assemble(dir.path(), 3).unwrap();
        assert_eq!(s.messages, 6);
        assert_eq!(s.topics, [TopicCount { topic: "/s/range".into(), kind: "sensor_msgs/msg/Range".into(), count: 6 }]);
        let bytes = std::fs::read(dir.path().join("bag/bag_0.mcap")).unwrap();
        let read: Vec<_> = mcap::MessageStream::new(&bytes).unwrap().map(|m| m.unwrap()).collect();
        assert_eq!(read.len(), 6);
        let seq: Vec<u32> = read.iter().map(|m| m.sequence).collect();
        assert_eq!(seq, [0, 0, 1, 1, 2, 2]);
        // Stamp order within a frame: the 1.0 + f reading first.
        let range = |m: &mcap::Message| f32::from_le_bytes(m.data[m.data.len() - 4..].try_into().unwrap());
        assert_eq!(read.iter().map(range).collect::<Vec<_>>(), [1.0, 2.0, 2.0, 3.0, 3.0, 4.0]);
        let ch = &read[0].channel;
        assert_eq!(ch.message_encoding, "cdr");
        assert_eq!(ch.schema.as_ref().unwrap().encoding, "ros2msg");
        assert!(ch.metadata["offered_qos_profiles"].contains("durability: 2"));
        let yaml = std::fs::read_to_string(dir.path().join("bag/metadata.yaml")).unwrap();
        assert!(yaml.contains("storage_identifier: mcap\n"), "{yaml}");
        assert!(yaml.contains("name: /s/range\n        type: sensor_msgs/msg/Range\n"), "{yaml}");
        let start = stamp(0.0).nanos();
        assert!(yaml.contains(&format!("nanoseconds_since_epoch: {start}\n")), "{yaml}");
        assert!(yaml.contains(&format!("nanoseconds: {}\n", stamp(0.21).nanos() - start)), "{yaml}");
        // Nothing but the bag is left behind.
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }

    #[test]
    fn a_missing_part_fails_and_leaves_the_old_bag() {
        let dir = tempfile::tempdir().unwrap();
        let p = part_path(dir.path(), 0);
        crate::output::atomic::write(&p, &encode_part(&p, 0, &[range_msg(0.0, 1.0)]).unwrap()).unwrap();
        assemble(dir.path(), 1).unwrap();
        let before = std::fs::read(dir.path().join("bag/bag_0.mcap")).unwrap();
        let e = assemble(dir.path(), 2).unwrap_err().to_string();
        assert!(e.contains("000001.mcap"), "{e}");
        assert_eq!(std::fs::read(dir.path().join("bag/bag_0.mcap")).unwrap(), before);
        assert!(!dir.path().join(format!(".bag.tmp-{}", std::process::id())).exists());
    }
}
