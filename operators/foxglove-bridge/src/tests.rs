use std::net::TcpStream;
use std::time::{Duration, Instant};

use feelforce_schemas::{ArrowMessage, ForceSample, ForceUnit, Header, Image, ImageEncoding};
use serde_json::Value;
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message as WsMessage, WebSocket};

use super::*;

fn hub() -> (Arc<Hub>, u16) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let hub = Hub::new("test", 2, 8);
    hub.serve(
        listener,
        Policy {
            hosts: vec![format!("127.0.0.1:{port}"), format!("localhost:{port}")],
            origins: vec!["https://app.foxglove.dev".into()],
        },
    );
    (hub, port)
}

fn connect(
    port: u16,
    headers: &[(&str, &str)],
) -> Result<WebSocket<TcpStream>, tungstenite::Error> {
    let mut req = format!("ws://127.0.0.1:{port}/")
        .into_client_request()
        .unwrap();
    for (k, v) in headers {
        req.headers_mut().insert(
            tungstenite::http::HeaderName::from_bytes(k.as_bytes()).unwrap(),
            tungstenite::http::HeaderValue::from_str(v).unwrap(),
        );
    }
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    tungstenite::client(req, stream)
        .map(|(ws, _)| ws)
        .map_err(|e| match e {
            tungstenite::HandshakeError::Failure(e) => e,
            tungstenite::HandshakeError::Interrupted(_) => panic!("interrupted"),
        })
}

const PROTO: (&str, &str) = ("sec-websocket-protocol", hub::SUBPROTOCOL);

fn text(ws: &mut WebSocket<TcpStream>) -> Value {
    loop {
        match ws.read().unwrap() {
            WsMessage::Text(t) => return serde_json::from_str(t.as_str()).unwrap(),
            WsMessage::Binary(_) => continue,
            _ => continue,
        }
    }
}

fn binary(ws: &mut WebSocket<TcpStream>) -> Vec<u8> {
    loop {
        if let WsMessage::Binary(b) = ws.read().unwrap() {
            return b.to_vec();
        }
    }
}

fn publish<M: ArrowMessage>(hub: &Hub, t: &mut Translator, input: &str, m: &M, log_ns: u64) {
    let (a, meta) = m.to_arrow().unwrap();
    let mut out = Vec::new();
    t.translate(input, a.as_ref(), &meta, &mut out).unwrap();
    for e in out {
        hub.publish(e, log_ns);
    }
}

fn wait_clients(hub: &Hub, n: usize) {
    let t0 = Instant::now();
    while hub.clients() != n {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "{} clients",
            hub.clients()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_viewer_gets_server_info_adverts_and_the_messages_it_subscribes_to() {
    let (hub, port) = hub();
    let mut t = Translator::new(None);
    // published before anyone connects: advertised on connect, sent on subscribe
    let img = Image {
        header: Header::new(1_000, "camera_1"),
        encoding: ImageEncoding::Rgb8,
        width: 2,
        height: 1,
        data: vec![1, 2, 3, 4, 5, 6].into(),
    };
    publish(&hub, &mut t, "camera_1", &img, 7);
    let mut ws = connect(port, &[PROTO]).unwrap();
    let info = text(&mut ws);
    assert_eq!(info["op"], "serverInfo");
    let adv = text(&mut ws);
    assert_eq!(adv["op"], "advertise");
    let ch = &adv["channels"][0];
    assert_eq!(ch["topic"], "foxglove/camera_1/image");
    assert_eq!(ch["schemaName"], "foxglove.RawImage");
    assert_eq!(ch["encoding"], "protobuf");
    assert_eq!(ch["schemaEncoding"], "protobuf");
    assert!(!ch["schema"].as_str().unwrap().is_empty());
    let id = ch["id"].as_u64().unwrap();
    ws.send(WsMessage::text(
        serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 42, "channelId": id}]})
            .to_string(),
    ))
    .unwrap();
    // the channel's last message at once
    let b = binary(&mut ws);
    assert_eq!(b[0], 0x01);
    assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 42);
    assert_eq!(u64::from_le_bytes(b[5..13].try_into().unwrap()), 7);
    use prost::Message as _;
    let raw = foxglove::messages::RawImage::decode(&b[13..]).unwrap();
    assert_eq!((raw.width, raw.encoding.as_str()), (2, "rgb8"));
    // a new kind is advertised to the connected viewer; the subscribed one streams
    wait_clients(&hub, 1);
    let f = ForceSample {
        header: Header::new(2_000, "glove"),
        force: 3.5,
        unit: ForceUnit::RawNorm,
    };
    publish(&hub, &mut t, "force", &f, 8);
    let adv = text(&mut ws);
    assert_eq!(adv["channels"][0]["topic"], "foxglove/force/plot");
    assert_eq!(adv["channels"][0]["encoding"], "json");
    assert_eq!(adv["channels"][0]["schemaEncoding"], "jsonschema");
    publish(&hub, &mut t, "camera_1", &img, 9);
    let b = binary(&mut ws);
    assert_eq!(u64::from_le_bytes(b[5..13].try_into().unwrap()), 9);
    // requests it cannot follow are answered, not fatal
    ws.send(WsMessage::text("not json")).unwrap();
    assert_eq!(text(&mut ws)["op"], "status");
    ws.send(WsMessage::text(
        r#"{"op":"subscribe","subscriptions":[{"id":1,"channelId":999}]}"#,
    ))
    .unwrap();
    let s = text(&mut ws);
    assert!(s["message"].as_str().unwrap().contains("999"), "{s}");
    ws.send(WsMessage::text(
        r#"{"op":"unsubscribe","subscriptionIds":[42]}"#,
    ))
    .unwrap();
    ws.close(None).unwrap();
    wait_clients(&hub, 0);
}

#[test]
fn pages_from_other_origins_wrong_hosts_other_protocols_and_crowds_are_refused() {
    let (hub, port) = hub();
    let status = |e: tungstenite::Error| match e {
        tungstenite::Error::Http(r) => {
            let body = String::from_utf8_lossy(r.body().as_deref().unwrap_or(&[])).into_owned();
            (r.status().as_u16(), body)
        }
        e => panic!("not an HTTP refusal: {e}"),
    };
    let (code, body) =
        status(connect(port, &[PROTO, ("origin", "https://evil.example")]).unwrap_err());
    assert_eq!(code, 403);
    assert!(
        body.contains("evil.example") && body.contains("FF_FOXGLOVE_ORIGINS"),
        "{body}"
    );
    let (code, body) =
        status(connect(port, &[PROTO, ("host", "attacker.example:80")]).unwrap_err());
    assert_eq!(code, 403);
    assert!(body.contains("Host"), "{body}");
    let (code, _) = status(connect(port, &[]).unwrap_err());
    assert_eq!(code, 400);
    // Foxglove's web app and the desktop app (no Origin) are let in
    let mut a = connect(port, &[PROTO, ("origin", "https://app.foxglove.dev")]).unwrap();
    assert_eq!(text(&mut a)["op"], "serverInfo");
    let mut b = connect(port, &[PROTO]).unwrap();
    assert_eq!(text(&mut b)["op"], "serverInfo");
    wait_clients(&hub, 2);
    let (code, body) = status(connect(port, &[PROTO]).unwrap_err());
    assert_eq!(code, 503);
    assert!(body.contains("FF_FOXGLOVE_MAX_CLIENTS"), "{body}");
    drop((a, b));
}

#[test]
fn a_viewer_that_does_not_read_loses_its_oldest_frames_not_the_dataflow() {
    let (hub, port) = hub();
    let mut t = Translator::new(None);
    let f = |i: i64| ForceSample {
        header: Header::new(i, "glove"),
        force: i as f64,
        unit: ForceUnit::RawNorm,
    };
    publish(&hub, &mut t, "force", &f(0), 0);
    let mut ws = connect(port, &[PROTO]).unwrap();
    text(&mut ws);
    let adv = text(&mut ws);
    let id = adv["channels"][0]["id"].as_u64().unwrap();
    ws.send(WsMessage::text(
        serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": id}]})
            .to_string(),
    ))
    .unwrap();
    binary(&mut ws);
    // a large burst while the viewer reads nothing: publishing never waits for it
    let t0 = Instant::now();
    for i in 1..=20_000 {
        publish(&hub, &mut t, "force", &f(i), i as u64);
    }
    assert!(t0.elapsed() < Duration::from_secs(20));
    // whatever it gets, the last message arrives and the count of drops says what it lost
    let mut last = 0;
    while last != 20_000 {
        let b = binary(&mut ws);
        last = u64::from_le_bytes(b[5..13].try_into().unwrap());
    }
    assert!(hub.dropped() > 0);
}

#[test]
fn a_bad_configuration_names_the_variable() {
    let bad = |args: &[&str]| {
        let mut a = vec!["ff-foxglove", "--port", "0"];
        a.extend_from_slice(args);
        BridgeNode::build(Config::parse_from(a))
            .err()
            .unwrap()
            .to_string()
    };
    assert!(bad(&["--host", "0.0.0.0"]).contains("FF_FOXGLOVE_ALLOW_REMOTE"));
    assert!(bad(&["--origins", "evil.example"]).contains("FF_FOXGLOVE_ORIGINS"));
    assert!(bad(&["--max-clients", "0"]).contains("FF_FOXGLOVE_MAX_CLIENTS"));
    assert!(bad(&["--calibration", "/nonexistent/cal.yml"]).contains("/nonexistent/cal.yml"));
    // the port in use
    let held = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = held.local_addr().unwrap().port().to_string();
    let e = BridgeNode::build(Config::parse_from(["ff-foxglove", "--port", &port]))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("FF_FOXGLOVE_PORT"), "{e}");
    let ok = BridgeNode::build(Config::parse_from(["ff-foxglove", "--port", "0"])).unwrap();
    assert!(ok.url().starts_with("ws://127.0.0.1:"));
}
