//! # view: a live local page of a running collection
//!
//! `ff-view` keeps the latest frame of each camera, the hand detector's latest keypoints per
//! camera, the last seconds of force and a session's cues, and serves them on
//! `http://127.0.0.1:<port>/?token=<token>`: both cameras with the hand drawn on them, the force
//! as a plot, the session's lines. Only this machine can reach it (bound to 127.0.0.1); a
//! request must carry the token printed in the URL, name this host and port in `Host` (a web page
//! elsewhere cannot read it through DNS rebinding), and be a GET from no other origin. Frames
//! are encoded as JPEG when the page asks (about 5 a second), never per message.
#![warn(missing_docs)]

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use arrow::array::{Array, StringArray};
use clap::Parser;
use feelforce_localweb::{Access, respond, tiny_http};
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, NodeError, Port, PortKind};
use feelforce_schemas::{ArrowMessage, ForceSample, Image, Keypoints2d};

/// Configuration, from the node's `env:` or the command line.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "ff-view",
    about = "A live local page of the cameras, the hand and the force"
)]
pub struct Config {
    /// Port on 127.0.0.1 (0: any free port; the URL is logged and written to FF_VIEW_URL_FILE).
    #[arg(long, env = "FF_VIEW_PORT", default_value_t = 0)]
    pub port: u16,
    /// The token the URL carries (default: a random one per start).
    #[arg(long, env = "FF_VIEW_TOKEN")]
    pub token: Option<String>,
    /// Write the page's URL into this file once it serves (`feelforce collect` prints it).
    #[arg(long, env = "FF_VIEW_URL_FILE")]
    pub url_file: Option<PathBuf>,
    /// Seconds of force the plot shows.
    #[arg(long, env = "FF_VIEW_FORCE_S", default_value_t = 10.0)]
    pub force_s: f64,
}

/// What the page shows.
#[derive(Default)]
struct State {
    images: BTreeMap<String, Image>,
    hands: BTreeMap<String, Vec<[f64; 3]>>,
    /// (stamp s, value)
    force: VecDeque<(f64, f64)>,
    unit: String,
    status: VecDeque<String>,
}

const PAGE: &str = include_str!("view.html");

fn state_json(s: &State) -> Vec<u8> {
    serde_json::json!({
        "cameras": s.images.keys().collect::<Vec<_>>(),
        "sizes": s.images.iter().map(|(k, i)| (k.clone(), [i.width, i.height])).collect::<BTreeMap<_, _>>(),
        "hands": s.hands,
        "force": s.force.iter().map(|(t, v)| [*t, *v]).collect::<Vec<_>>(),
        "unit": s.unit,
        "status": s.status,
    })
    .to_string()
    .into_bytes()
}

fn jpeg(image: &Image) -> Result<Vec<u8>, String> {
    use feelforce_vision::opencv::core::VectorToVec;
    let mat = feelforce_vision::convert::mat_view(image).map_err(|e| e.to_string())?;
    let mut buf = feelforce_vision::opencv::core::Vector::<u8>::new();
    feelforce_vision::opencv::imgcodecs::imencode_def(".jpg", &*mat, &mut buf)
        .map_err(|e| e.to_string())?;
    Ok(buf.to_vec())
}

fn serve(server: Arc<tiny_http::Server>, state: Arc<Mutex<State>>, access: Access) {
    for req in server.incoming_requests() {
        if let Err(r) = access.check(&req, false) {
            respond(req, r.status, r.reason.as_bytes().to_vec(), "text/plain");
            continue;
        }
        let path = feelforce_localweb::path(&req).to_owned();
        let s = state.lock().unwrap_or_else(|p| p.into_inner());
        if path == "/" {
            drop(s);
            respond(
                req,
                200,
                PAGE.as_bytes().to_vec(),
                "text/html; charset=utf-8",
            );
        } else if path == "/state.json" {
            let body = state_json(&s);
            drop(s);
            respond(req, 200, body, "application/json");
        } else if let Some(cam) = path
            .strip_prefix("/frame/")
            .and_then(|p| p.strip_suffix(".jpg"))
        {
            match s.images.get(cam).map(jpeg) {
                Some(Ok(bytes)) => {
                    drop(s);
                    respond(req, 200, bytes, "image/jpeg");
                }
                Some(Err(e)) => {
                    drop(s);
                    respond(req, 500, e.into_bytes(), "text/plain");
                }
                None => {
                    drop(s);
                    respond(req, 404, b"no such camera".to_vec(), "text/plain");
                }
            }
        } else {
            drop(s);
            respond(req, 404, b"not found".to_vec(), "text/plain");
        }
    }
}

/// `ff-view`.
pub struct ViewNode {
    state: Arc<Mutex<State>>,
    server: Option<Arc<tiny_http::Server>>,
    url: Option<String>,
    force_s: f64,
}

impl ViewNode {
    /// The page's URL (`None` when the port could not be opened: the view is off).
    pub fn url(&self) -> Option<&str> {
        self.url.as_deref()
    }

    fn state(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl Node for ViewNode {
    fn on_input(
        &mut self,
        _: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        match input {
            "hands" => {
                let k: Keypoints2d = msg.decode(input)?;
                let pts = k
                    .points
                    .iter()
                    .map(|p| [p.u_px, p.v_px, if p.visible { 1.0 } else { 0.0 }])
                    .collect();
                self.state().hands.insert(k.header.frame_id, pts);
            }
            "force" => {
                let f: ForceSample = msg.decode(input)?;
                let t = f.header.stamp_ns as f64 * 1e-9;
                let keep = self.force_s;
                let mut s = self.state();
                s.unit = f.unit.as_str().to_owned();
                if f.force.is_finite() {
                    s.force.push_back((t, f.force));
                }
                while s.force.front().is_some_and(|(t0, _)| t - t0 > keep) {
                    s.force.pop_front();
                }
            }
            "status" => {
                let a = msg
                    .data
                    .as_any()
                    .downcast_ref::<StringArray>()
                    .ok_or_else(|| {
                        NodeError::input(
                            input,
                            format!("expected Utf8 lines, got {}", msg.data.data_type()),
                        )
                    })?;
                let mut s = self.state();
                for line in a.iter().flatten() {
                    s.status.push_back(line.to_owned());
                }
                while s.status.len() > 12 {
                    s.status.pop_front();
                }
            }
            _ => {
                let im = Image::from_arrow(msg.data.as_ref(), &msg.meta)
                    .map_err(|e| NodeError::input(input, e))?;
                self.state().images.insert(im.header.frame_id.clone(), im);
            }
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self, _: &mut Ctx) -> feelforce_node::Result<()> {
        if let Some(s) = self.server.take() {
            s.unblock();
        }
        Ok(())
    }
}

impl Config {
    /// Checks every value before the server starts: an error names the variable, the value
    /// given and the allowed range. A token given must be at least 16 characters (a short one
    /// can be guessed by a page that tries) and URL-safe (it is printed in the URL).
    pub fn validate(&self) -> feelforce_node::Result<()> {
        use feelforce_node::check;
        let token = match &self.token {
            Some(t)
                if !(16..=256).contains(&t.len())
                    || !t
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || "-_.~".contains(c)) =>
            {
                Err(format!(
                    "FF_VIEW_TOKEN ({} characters): use 16 to 256 of A-Z a-z 0-9 - _ . ~ (unset: a random one)",
                    t.len()
                ))
            }
            _ => Ok(()),
        };
        check::above_up_to("FF_VIEW_FORCE_S", self.force_s, 0.0, 3600.0)
            .and(token)
            .map_err(|e| NodeError::config(ViewNode::NAME, e))
    }
}

impl NodeDef for ViewNode {
    type Config = Config;
    const NAME: &'static str = "ff-view";
    const ABOUT: &'static str = "a live local page (127.0.0.1, token): the cameras with the detected hand, the force, a session's cues";

    fn inputs() -> Vec<Port> {
        vec![
            Port::of::<Keypoints2d>(
                "hands",
                "a hand detector's keypoints, drawn on their camera",
            ),
            Port::of::<ForceSample>("force", "plotted over the last FF_VIEW_FORCE_S seconds"),
            Port::any("status", "Utf8 lines (ff-session's cues and episode lines)"),
        ]
    }
    fn any_inputs() -> Option<PortKind> {
        Some(PortKind::Message(Image::KIND))
    }
    fn outputs() -> Vec<Port> {
        Vec::new()
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        cfg.validate()?;
        let state = Arc::new(Mutex::new(State::default()));
        let token = cfg
            .token
            .clone()
            .unwrap_or_else(feelforce_localweb::random_token);
        // a busy port turns the view off, never the collection
        let (server, url) = match tiny_http::Server::http(("127.0.0.1", cfg.port)) {
            Ok(s) => {
                let port = s.server_addr().to_ip().map_or(cfg.port, |a| a.port());
                let server = Arc::new(s);
                let access = Access::new(port, token);
                let url = access.url();
                tracing::info!("live view: {url}");
                if let Some(f) = &cfg.url_file
                    && let Err(e) = std::fs::write(f, format!("{url}\n"))
                {
                    tracing::warn!(file = %f.display(), "FF_VIEW_URL_FILE: {e}");
                }
                let (srv, st) = (server.clone(), state.clone());
                std::thread::spawn(move || serve(srv, st, access));
                (Some(server), Some(url))
            }
            Err(e) => {
                tracing::warn!(
                    port = cfg.port,
                    "live view off: 127.0.0.1:{} cannot be opened ({e})",
                    cfg.port
                );
                (None, None)
            }
        };
        Ok(ViewNode {
            state,
            server,
            url,
            force_s: cfg.force_s,
        })
    }
}

#[cfg(test)]
mod tests;
