//! `feelforce annotate` end to end in a real headless Chromium, driven through ChromeDriver's
//! W3C WebDriver protocol: place points by clicking the frames, name them, undo a click, drag a
//! point, save; the YAML on disk must hold exactly those points at the clicked pixels, and a
//! reload must show them again. Needs Debian's `chromium` and `chromium-driver` (set-up
//! installs them).

use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use feelforce_scene::Annotation;
use feelforce_tests::node_bin;
use feelforce_vision::opencv::prelude::*;
use serde_json::{Value, json};

const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

struct Driver {
    base: String,
    session: String,
}

impl Driver {
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let url = format!("{}/session/{}{}", self.base, self.session, path);
        let req = ureq::request(method, &url).timeout(Duration::from_secs(30));
        let resp = match body {
            Some(b) => req.send_json(b),
            None => req.call(),
        };
        match resp {
            Ok(r) => r.into_json::<Value>().expect("json")["value"].clone(),
            Err(ureq::Error::Status(code, r)) => panic!(
                "{method} {path}: {code} {}",
                r.into_string().unwrap_or_default()
            ),
            Err(e) => panic!("{method} {path}: {e}"),
        }
    }

    fn find(&self, css: &str) -> String {
        let t = Instant::now();
        loop {
            let url = format!("{}/session/{}/element", self.base, self.session);
            if let Ok(r) =
                ureq::post(&url).send_json(json!({"using": "css selector", "value": css}))
            {
                let v: Value = r.into_json().expect("json");
                return v["value"][ELEMENT]
                    .as_str()
                    .expect("element id")
                    .to_string();
            }
            assert!(t.elapsed() < Duration::from_secs(20), "no element {css}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn script(&self, js: &str) -> Value {
        self.call(
            "POST",
            "/execute/sync",
            Some(json!({"script": js, "args": []})),
        )
    }

    fn wait_for(&self, js: &str, what: &str) -> Value {
        let t = Instant::now();
        loop {
            let v = self.script(js);
            if !(v.is_null() || v == json!(false) || v == json!("")) {
                return v;
            }
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "timed out waiting for {what}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn click(&self, css: &str) {
        let el = self.find(css);
        self.call("POST", &format!("/element/{el}/click"), Some(json!({})));
    }

    fn type_into(&self, css: &str, text: &str) {
        let el = self.find(css);
        self.call("POST", &format!("/element/{el}/clear"), Some(json!({})));
        self.call(
            "POST",
            &format!("/element/{el}/value"),
            Some(json!({"text": text})),
        );
    }

    /// Pointer actions on a canvas at image pixel positions (CSS px = image px on this page).
    fn pointer(&self, canvas: &str, steps: &[(&str, i64, i64)]) {
        let el = self.find(canvas);
        let rect = self.call("GET", &format!("/element/{el}/rect"), None);
        let (w, h) = (
            rect["width"].as_f64().expect("w"),
            rect["height"].as_f64().expect("h"),
        );
        let mut actions = Vec::new();
        for (kind, x, y) in steps {
            // W3C offsets are relative to the element's centre.
            let (ox, oy) = (
                (*x as f64 - w / 2.0).round() as i64,
                (*y as f64 - h / 2.0).round() as i64,
            );
            actions.push(json!({"type": "pointerMove", "duration": 0, "origin": {ELEMENT: el}, "x": ox, "y": oy}));
            match *kind {
                "click" => {
                    actions.push(json!({"type": "pointerDown", "button": 0}));
                    actions.push(json!({"type": "pointerUp", "button": 0}));
                }
                "down" => actions.push(json!({"type": "pointerDown", "button": 0})),
                "up" => actions.push(json!({"type": "pointerUp", "button": 0})),
                _ => {}
            }
        }
        self.call(
            "POST",
            "/actions",
            Some(json!({"actions": [{"type": "pointer", "id": "mouse", "parameters": {"pointerType": "mouse"}, "actions": actions}]})),
        );
        self.call("DELETE", "/actions", None);
    }
}

fn point<'a>(a: &'a Annotation, cam: &str, name: &str) -> &'a feelforce_scene::AnnotatedPoint {
    a.cameras[cam]
        .points
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("{cam} has no point {name}: {:?}", a.cameras[cam].points))
}

fn near(p: &feelforce_scene::AnnotatedPoint, u: f64, v: f64) -> bool {
    // A click at CSS pixel x lands on image coordinate x - 0.5 (pixel centres at integers).
    (p.u_px - (u - 0.5)).abs() <= 1.0 && (p.v_px - (v - 0.5)).abs() <= 1.0
}

#[test]
fn annotator_places_names_undoes_drags_and_saves_in_headless_chromium() {
    assert!(
        Path::new("/usr/bin/chromium").is_file() && Path::new("/usr/bin/chromedriver").is_file(),
        "Chromium and ChromeDriver are missing: run `bash scripts/setup.sh` (Debian chromium, chromium-driver)"
    );
    let dir = tempfile::tempdir().expect("tmp");
    let rec = dir.path().join("demo.mcap");
    let ok = Command::new(node_bin("feelforce"))
        .args(["example-data", "--seconds", "1", "--out"])
        .arg(&rec)
        .current_dir(dir.path())
        .output()
        .expect("example-data");
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let out = dir.path().join("ann").join("scene.yml");

    let mut server = Command::new(node_bin("feelforce"))
        .args(["annotate", "--port", "0", "--out"])
        .arg(&out)
        .arg(&rec)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("annotate");
    let mut line = String::new();
    BufReader::new(server.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("banner");
    let _server = Killed(server);
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .expect("url in banner")
        .to_string();

    let port = free_port();
    let driver = Command::new("/usr/bin/chromedriver")
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromedriver");
    let _driver = Killed(driver);
    let base = format!("http://127.0.0.1:{port}");
    let t = Instant::now();
    while ureq::get(&format!("{base}/status")).call().is_err() {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "chromedriver did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let profile = dir.path().join("chromium-profile");
    let caps = json!({"capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": {
        "binary": "/usr/bin/chromium",
        "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage", "--window-size=1500,1300",
                 format!("--user-data-dir={}", profile.display())]}}}});
    let resp: Value = ureq::post(&format!("{base}/session"))
        .timeout(Duration::from_secs(60))
        .send_json(caps)
        .expect("new session")
        .into_json()
        .expect("json");
    let d = Driver {
        base: base.clone(),
        session: resp["value"]["sessionId"]
            .as_str()
            .expect("session id")
            .to_string(),
    };

    d.call("POST", "/url", Some(json!({"url": url})));
    d.wait_for(
        "return document.body.dataset.ready === '1'",
        "the page to load the annotation",
    );
    d.find("#canvas-camera_1");
    d.find("#canvas-camera_2");
    // cup in both cameras, plate in camera_1, a stray click undone, plate dragged.
    d.type_into("#point-name", "cup");
    d.pointer("#canvas-camera_1", &[("click", 100, 80)]);
    d.pointer("#canvas-camera_2", &[("click", 50, 60)]);
    d.type_into("#point-name", "plate");
    d.pointer("#canvas-camera_1", &[("click", 300, 200)]);
    d.type_into("#point-name", "oops");
    d.pointer("#canvas-camera_1", &[("click", 500, 400)]);
    d.click("#undo");
    d.pointer(
        "#canvas-camera_1",
        &[
            ("down", 300, 200),
            ("move", 305, 207),
            ("move", 310, 215),
            ("up", 310, 215),
        ],
    );
    d.click("#save");
    let status = d.wait_for(
        "const s = document.getElementById('status').textContent; return s.startsWith('saved') || s.startsWith('not saved') ? s : ''",
        "the save",
    );
    assert!(
        status.as_str().unwrap_or("").starts_with("saved 3 points"),
        "status: {status}"
    );

    let a = Annotation::load(&out).expect("saved annotation");
    assert_eq!(a.cameras.len(), 2);
    assert_eq!(
        a.cameras["camera_1"].points.len(),
        2,
        "{:?}",
        a.cameras["camera_1"].points
    );
    assert_eq!(a.cameras["camera_2"].points.len(), 1);
    assert!(
        near(point(&a, "camera_1", "cup"), 100.0, 80.0),
        "{:?}",
        point(&a, "camera_1", "cup")
    );
    assert!(
        near(point(&a, "camera_1", "plate"), 310.0, 215.0),
        "{:?}",
        point(&a, "camera_1", "plate")
    );
    assert!(
        near(point(&a, "camera_2", "cup"), 50.0, 60.0),
        "{:?}",
        point(&a, "camera_2", "cup")
    );
    assert_eq!(a.point_names(), ["cup", "plate"]);
    for cam in ["camera_1", "camera_2"] {
        let img = a.load_image(&out, cam).expect("frame").expect("frame file");
        assert_eq!((img.cols(), img.rows()), (640, 480));
    }
    assert_eq!(a.source.as_deref(), Some(rec.to_string_lossy().as_ref()));

    // Reload: the page shows the saved points again.
    d.call("POST", "/refresh", Some(json!({})));
    d.wait_for(
        "return document.body.dataset.ready === '1'",
        "the reloaded page",
    );
    let shown = d.script(
        "return Object.fromEntries(Object.entries(window.annotatorState().cameras).map(([c, v]) => [c, v.points.map(p => p.name)]))",
    );
    assert_eq!(
        shown,
        json!({"camera_1": ["cup", "plate"], "camera_2": ["cup"]})
    );
    let rows = d.script("return document.querySelectorAll('#points-camera_1 tr').length");
    assert_eq!(rows, json!(3), "header + 2 point rows");

    hostile_pages_cannot_save_or_read(&d, &url, &out);
    names_are_text_not_html(&d, &rec, &out, dir.path());
    d.call("DELETE", "", None);
}

/// Serves `page` on a fresh port of 127.0.0.1 (another origin than the annotator's) until
/// the returned server is dropped.
fn serve_page(page: String) -> (String, std::sync::Arc<tiny_http::Server>) {
    let server = std::sync::Arc::new(tiny_http::Server::http("127.0.0.1:0").expect("bind"));
    let port = server.server_addr().to_ip().expect("ip").port();
    let s = server.clone();
    std::thread::spawn(move || {
        for req in s.incoming_requests() {
            let resp = tiny_http::Response::from_string(page.clone()).with_header(
                tiny_http::Header::from_bytes("Content-Type", "text/html").expect("header"),
            );
            let _ = req.respond(resp);
        }
    });
    (format!("http://127.0.0.1:{port}/"), server)
}

/// A page on another origin posts a replacement annotation as a "simple" request (no-cors,
/// text/plain: no preflight), with and without the token, and tries to read the annotation
/// and a frame: the file on disk stays as it was and nothing is read. Requests straight to
/// the server with another Host (DNS rebinding), no token, or a text/plain body are refused.
fn hostile_pages_cannot_save_or_read(d: &Driver, url: &str, out: &Path) {
    let before = std::fs::read(out).expect("saved annotation");
    let base = url.split('?').next().expect("url").trim_end_matches('/');
    let token = url.split("token=").nth(1).expect("token in url");
    let evil = json!({"version": 1, "frame_index": 0, "cameras": {
        "camera_1": {"width": 640, "height": 480, "points": [{"name": "evil", "u_px": 1.0, "v_px": 1.0}]},
        "camera_2": {"width": 640, "height": 480, "points": [{"name": "evil", "u_px": 1.0, "v_px": 1.0}]}}})
    .to_string();
    let page = format!(
        r#"<html><body><script>
window.results = [];
const body = {evil:?};
const attempts = [
  fetch("{base}/api/save", {{method: "POST", mode: "no-cors", body}}),
  fetch("{base}/api/save?token={token}", {{method: "POST", mode: "no-cors", body}}),
  fetch("{base}/api/save?token={token}", {{method: "POST", mode: "no-cors", headers: {{"Content-Type": "text/plain"}}, body}}),
  fetch("{base}/api/annotation?token={token}").then(r => r.text()).then(t => "read " + t),
  fetch("{base}/frame/camera_1.png?token={token}").then(r => r.blob()).then(b => "read " + b.size),
];
Promise.allSettled(attempts).then(rs => {{
  window.results = rs.map(r => r.status === "fulfilled" ? (typeof r.value === "string" ? r.value : "opaque") : "blocked");
  document.body.dataset.done = "1";
}});
</script></body></html>"#
    );
    let (evil_url, _evil_server) = serve_page(page);
    d.call("POST", "/url", Some(json!({"url": evil_url})));
    d.wait_for(
        "return document.body.dataset.done === '1'",
        "the hostile page",
    );
    let results = d.script("return window.results");
    let results = results.as_array().expect("results");
    assert_eq!(results.len(), 5, "{results:?}");
    for r in results {
        assert!(
            !r.as_str().unwrap_or("").starts_with("read"),
            "another origin read the annotator: {results:?}"
        );
    }
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        std::fs::read(out).expect("annotation"),
        before,
        "a page on another origin changed the annotation"
    );

    let status = |r: Result<ureq::Response, ureq::Error>| match r {
        Ok(r) => r.status(),
        Err(ureq::Error::Status(c, _)) => c,
        Err(e) => panic!("{e}"),
    };
    let with_token = format!("{base}/api/annotation?token={token}");
    assert_eq!(status(ureq::get(&with_token).call()), 200);
    assert_eq!(
        status(ureq::get(&format!("{base}/api/annotation")).call()),
        403,
        "no token"
    );
    let port = base.rsplit(':').next().expect("port");
    assert_eq!(
        status(
            ureq::get(&with_token)
                .set("Host", &format!("rebound.example:{port}"))
                .call()
        ),
        403,
        "DNS rebinding: a foreign Host"
    );
    assert_eq!(
        status(
            ureq::post(&format!("{base}/api/save?token={token}"))
                .set("Content-Type", "text/plain")
                .send_string(&evil)
        ),
        415,
        "a text/plain save"
    );
    assert_eq!(
        status(
            ureq::post(&format!("{base}/api/save?token={token}"))
                .set("Origin", "http://evil.example")
                .send_json(serde_json::from_str::<Value>(&evil).expect("json"))
        ),
        403,
        "a foreign Origin"
    );
    assert_eq!(std::fs::read(out).expect("annotation"), before);
}

/// A point whose name is HTML (from a hand-edited or propagated file) shows as text.
fn names_are_text_not_html(d: &Driver, rec: &Path, out: &Path, dir: &Path) {
    let mut a = Annotation::load(out).expect("annotation");
    let name = r#"<img src=x onerror="window.pwned=1">"#;
    a.cameras
        .get_mut("camera_1")
        .expect("camera_1")
        .points
        .push(feelforce_scene::AnnotatedPoint {
            name: name.into(),
            u_px: 20.0,
            v_px: 30.0,
            confidence: None,
            needs_review: true,
        });
    let loaded = dir.join("hostile.yml");
    a.save(&loaded).expect("save");
    let mut server = Command::new(node_bin("feelforce"))
        .args(["annotate", "--port", "0", "--out"])
        .arg(dir.join("hostile-out.yml"))
        .arg("--load")
        .arg(&loaded)
        .arg(rec)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("annotate");
    let mut line = String::new();
    BufReader::new(server.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("banner");
    let _server = Killed(server);
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .expect("url in banner");
    d.call("POST", "/url", Some(json!({"url": url})));
    d.wait_for("return document.body.dataset.ready === '1'", "the page");
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(d.script("return window.pwned === 1"), json!(false));
    assert_eq!(
        d.script("return document.querySelectorAll('#cameras img').length"),
        json!(0)
    );
    let shown = d.script(
        "return Array.from(document.querySelectorAll('#points-camera_1 input.rename')).map(i => i.value)",
    );
    assert!(
        shown.as_array().expect("names").contains(&json!(name)),
        "{shown}"
    );
}
