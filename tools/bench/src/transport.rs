//! `ff-bench-transport`: both ends of the transport benchmark, as dora nodes.
//!
//! `FF_BENCH_ROLE=source` sends `FF_BENCH_COUNT` messages at `FF_BENCH_HZ` (0: as fast as dora
//! takes them) of `FF_BENCH_PAYLOAD` (`image`: 640x480x3 bgr8; `small`: one force sample);
//! `FF_BENCH_CODEC=raw` sends the bare bytes (a `UInt8Array`) with the send time in a metadata
//! parameter, as a plain dora node would; `ff` sends feelforce messages (`Image`, `ForceSample`)
//! through feelforce-dora's Arrow conversion, the send time in `stamp_ns`; `ff-owned` sends
//! images with `send_owned` (the pixels move into the Arrow buffer, no copy).
//! `FF_BENCH_ROLE=sink` receives them (decoding `ff` messages back into feelforce types, as
//! our operators do) and writes each message's latency (receive - send, host monotonic clock)
//! and the receive times to `FF_BENCH_RESULT` (JSON).

use std::process::ExitCode;
use std::sync::Arc;

use anyhow::{Context, bail};
use feelforce_dora::dora_node_api::arrow_v59::array::{Array, UInt8Array};
use feelforce_dora::dora_node_api::dora_core::config::DataId;
use feelforce_dora::dora_node_api::{DoraNode, Event, MetadataParameters, Parameter};
use feelforce_schemas::{ForceSample, ForceUnit, Header, Image, ImageEncoding};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-bench-transport", run)
}

fn env(name: &str) -> anyhow::Result<String> {
    std::env::var(name).with_context(|| format!("{name} is not set"))
}

fn run() -> anyhow::Result<()> {
    let role = env("FF_BENCH_ROLE")?;
    let codec = env("FF_BENCH_CODEC")?;
    let payload = env("FF_BENCH_PAYLOAD")?;
    if !["raw", "ff", "ff-owned"].contains(&codec.as_str())
        || !["image", "small"].contains(&payload.as_str())
    {
        bail!(
            "FF_BENCH_CODEC raw|ff|ff-owned and FF_BENCH_PAYLOAD image|small, got {codec} {payload}"
        );
    }
    match role.as_str() {
        "source" => source(&codec, &payload),
        "sink" => sink(&codec, &payload),
        other => bail!("FF_BENCH_ROLE {other:?}: use source or sink"),
    }
}

fn source(codec: &str, payload: &str) -> anyhow::Result<()> {
    let count: u64 = env("FF_BENCH_COUNT")?.parse()?;
    let hz: f64 = env("FF_BENCH_HZ")?.parse()?;
    let (mut node, _events) = DoraNode::init_from_env()?;
    let (w, h) = (640u32, 480u32);
    let bytes: Vec<u8> = match payload {
        "image" => (0..(w * h * 3) as usize).map(|i| (i % 251) as u8).collect(),
        _ => vec![7u8; 8],
    };
    let start = std::time::Instant::now();
    for i in 0..count {
        if hz > 0.0 {
            let due = start + std::time::Duration::from_secs_f64(i as f64 / hz);
            if let Some(wait) = due.checked_duration_since(std::time::Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        let now = feelforce_dora::monotonic_ns();
        match (codec, payload) {
            ("raw", _) => {
                let mut params = MetadataParameters::default();
                params.insert("t_ns".into(), Parameter::Integer(now));
                let array: Arc<dyn Array> = Arc::new(UInt8Array::from(bytes.clone()));
                node.send_output(DataId::from("out".to_owned()), params, array)
                    .map_err(|e| anyhow::anyhow!("send: {e}"))?;
            }
            (_, "image") => {
                let img = Image {
                    header: Header::new(now, "camera_1").with_seq(i as i64),
                    encoding: ImageEncoding::Bgr8,
                    width: w,
                    height: h,
                    data: bytes.clone().into(),
                };
                if codec == "ff" {
                    feelforce_dora::send(&mut node, "out", &img)?;
                } else {
                    // ff-owned: the pixels move into the Arrow buffer
                    feelforce_dora::send_owned(&mut node, "out", img)?;
                }
            }
            _ => {
                let f = ForceSample {
                    header: Header::new(now, "glove").with_seq(i as i64),
                    force: i as f64,
                    unit: ForceUnit::RawNorm,
                };
                feelforce_dora::send(&mut node, "out", &f)?;
            }
        }
    }
    Ok(())
}

fn sink(codec: &str, payload: &str) -> anyhow::Result<()> {
    let result = env("FF_BENCH_RESULT")?;
    let (_node, mut events) = DoraNode::init_from_env()?;
    let mut latency_ns: Vec<i64> = Vec::new();
    let mut recv_ns: Vec<i64> = Vec::new();
    while let Some(event) = events.recv() {
        let Event::Input { id, metadata, data } = event else {
            continue;
        };
        let sent = match (codec, payload) {
            ("raw", _) => match metadata.parameters.get("t_ns") {
                Some(Parameter::Integer(t)) => {
                    // touch the bytes as a consumer would
                    let n = data.as_array().len();
                    std::hint::black_box(n);
                    *t
                }
                _ => bail!("raw message without t_ns"),
            },
            (_, "image") => {
                let img: Image = feelforce_dora::decode(&id, &metadata, &data)?;
                std::hint::black_box(img.data.len());
                img.header.stamp_ns
            }
            _ => {
                let f: ForceSample = feelforce_dora::decode(&id, &metadata, &data)?;
                f.header.stamp_ns
            }
        };
        let now = feelforce_dora::monotonic_ns();
        latency_ns.push(now - sent);
        recv_ns.push(now);
    }
    let json = serde_json::json!({"latency_ns": latency_ns, "recv_ns": recv_ns});
    std::fs::write(&result, json.to_string())?;
    Ok(())
}
