use std::io::{Read, Write};
use std::net::TcpStream;

use feelforce_schemas::{ForceUnit, Header, ImageEncoding, Keypoint2d};

use super::*;

fn get(port: u16, raw: &str) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.write_all(raw.as_bytes()).unwrap();
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).unwrap();
    let text = String::from_utf8_lossy(&buf);
    let status: u16 = text.split(' ').nth(1).unwrap().parse().unwrap();
    let body = buf
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .map(|i| buf[i + 4..].to_vec())
        .unwrap_or_default();
    (status, body)
}

fn req(method: &str, path: &str, host: &str, extra: &str) -> String {
    format!("{method} {path} HTTP/1.1\r\nHost: {host}\r\n{extra}Connection: close\r\n\r\n")
}

fn send<M: ArrowMessage>(n: &mut ViewNode, input: &str, m: &M) {
    let msg = Message::encode(input, m, 0).unwrap();
    n.on_input(&mut Ctx::new(0), input, &msg).unwrap();
}

/// The page, its state and a camera's frame for the token holder on this host; refused for a
/// missing token, another Host (DNS rebinding), another Origin, and anything but GET.
#[test]
fn the_page_serves_its_holder_only() {
    let dir = std::env::temp_dir().join(format!("ff-view-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let url_file = dir.join("url");
    let mut n = ViewNode::build(Config::parse_from([
        "x",
        "--token",
        "s3cret-0123456789",
        "--url-file",
        url_file.to_str().unwrap(),
    ]))
    .unwrap();
    let url = n.url().unwrap().to_owned();
    assert_eq!(std::fs::read_to_string(&url_file).unwrap().trim(), url);
    let port: u16 = url
        .trim_start_matches("http://127.0.0.1:")
        .split('/')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let host = format!("127.0.0.1:{port}");
    let image = Image {
        header: Header::new(5, "camera_1"),
        encoding: ImageEncoding::Bgr8,
        width: 8,
        height: 6,
        data: vec![200; 8 * 6 * 3].into(),
    };
    send(&mut n, "camera_1", &image);
    let hand = Keypoints2d {
        header: Header::new(5, "camera_1"),
        point_set: "ftf9".into(),
        width: 8,
        height: 6,
        points: vec![Keypoint2d {
            u_px: 3.0,
            v_px: 2.0,
            confidence: 0.9,
            visible: true,
            interpolated: false,
        }],
    };
    send(&mut n, "hands", &hand);
    send(
        &mut n,
        "force",
        &ForceSample {
            header: Header::new(1_000_000_000, "glove"),
            force: 42.5,
            unit: ForceUnit::RawNorm,
        },
    );
    let status: arrow::array::ArrayRef =
        Arc::new(StringArray::from(vec![">> Go: episode 1 <script>"]));
    n.on_input(
        &mut Ctx::new(0),
        "status",
        &Message {
            data: status,
            meta: Default::default(),
            sent_ns: 0,
        },
    )
    .unwrap();

    let (code, page) = get(port, &req("GET", "/?token=s3cret-0123456789", &host, ""));
    assert_eq!(code, 200);
    assert!(String::from_utf8_lossy(&page).contains("textContent"));
    let (code, body) = get(
        port,
        &req("GET", "/state.json?token=s3cret-0123456789", &host, ""),
    );
    assert_eq!(code, 200);
    let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(v["cameras"][0], "camera_1");
    assert_eq!(v["force"][0][1], 42.5);
    assert_eq!(
        v["hands"]["camera_1"][0],
        serde_json::json!([3.0, 2.0, 1.0])
    );
    assert_eq!(v["status"][0], ">> Go: episode 1 <script>");
    let (code, jpg) = get(
        port,
        &req(
            "GET",
            "/frame/camera_1.jpg?token=s3cret-0123456789",
            &host,
            "",
        ),
    );
    assert_eq!(code, 200);
    assert_eq!(&jpg[..2], [0xff, 0xd8], "a JPEG");
    let (code, _) = get(
        port,
        &req(
            "GET",
            "/frame/camera_9.jpg?token=s3cret-0123456789",
            &host,
            "",
        ),
    );
    assert_eq!(code, 404);

    for (what, r) in [
        ("no token", req("GET", "/state.json", &host, "")),
        (
            "a wrong token",
            req("GET", "/state.json?token=s3creX", &host, ""),
        ),
        (
            "another host",
            req(
                "GET",
                "/state.json?token=s3cret-0123456789",
                "evil.example:80",
                "",
            ),
        ),
        (
            "another origin",
            req(
                "GET",
                "/state.json?token=s3cret-0123456789",
                &host,
                "Origin: http://evil.example\r\n",
            ),
        ),
    ] {
        let (code, body) = get(port, &r);
        assert_eq!(code, 403, "{what}: {}", String::from_utf8_lossy(&body));
    }
    let (code, _) = get(
        port,
        &req(
            "POST",
            "/state.json?token=s3cret-0123456789",
            &host,
            "Content-Length: 0\r\n",
        ),
    );
    assert_eq!(code, 405);
    n.finish(&mut Ctx::new(0)).unwrap();
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_busy_port_turns_the_view_off_not_the_node() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let n = ViewNode::build(Config::parse_from(["x", "--port", &port.to_string()])).unwrap();
    assert!(n.url().is_none());
    let e = ViewNode::build(Config::parse_from(["x", "--force-s", "nan"]))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("FF_VIEW_FORCE_S"), "{e}");
}

/// [`Config::validate`] refuses every value out of range, naming its variable, before the
/// server starts.
#[test]
fn every_setting_out_of_range_is_an_error_naming_its_variable() {
    for (args, var) in [
        (&["--force-s", "nan"][..], "FF_VIEW_FORCE_S=NaN"),
        (&["--force-s", "0"][..], "FF_VIEW_FORCE_S=0"),
        (&["--force-s", "1e9"][..], "FF_VIEW_FORCE_S"),
        (&["--token", "short"][..], "FF_VIEW_TOKEN"),
        (
            &["--token", "0123456789abcdef<script>"][..],
            "FF_VIEW_TOKEN",
        ),
    ] {
        let c = Config::parse_from(std::iter::once("x").chain(args.iter().copied()));
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains(var), "{args:?}: {e}");
        assert!(ViewNode::build(c).is_err());
    }
    assert!(Config::parse_from(["x"]).validate().is_ok());
}
