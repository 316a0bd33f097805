//! `feelforce annotate`: a local web page to name scene points on the first frame of each
//! camera of a recording, and `feelforce propagate-points`: move an annotation to other demos.
//!
//! The server binds 127.0.0.1 only and answers only the URL it prints (a random token; `Host`
//! must be 127.0.0.1 or localhost with its port, no foreign `Origin`, a save must be
//! `application/json`: see `feelforce-localweb`), so another web page open in the browser can
//! neither read the frames nor overwrite the annotation. Routes: `/` (the page),
//! `/api/annotation` (the current annotation as JSON), `/frame/<camera>.png` (the frame),
//! `POST /api/save` (validate, write the YAML and the frames beside it).

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use feelforce_localweb::{Access, respond, tiny_http};
use feelforce_mcap::{LogReader, ReadItem};
use feelforce_scene::{Annotation, CameraAnnotation, PropagateConfig, Propagator};
use feelforce_schemas::{ArrowMessage, Image, MetaValue};
use feelforce_vision::opencv::core::{Mat, Vector};
use feelforce_vision::opencv::prelude::*;

const PAGE: &str = include_str!("annotate.html");

/// Arguments of `feelforce annotate`.
#[derive(Debug, clap::Args)]
pub struct AnnotateArgs {
    /// The recording (MCAP) whose frames are annotated.
    pub recording: PathBuf,
    /// Where the annotation goes (the frames are written beside it as `<stem>.<camera>.png`).
    #[arg(long, default_value = "scene.yml")]
    pub out: PathBuf,
    /// Start from this annotation (e.g. a propagated one whose flagged points need fixing).
    #[arg(long)]
    pub load: Option<PathBuf>,
    /// Which frame of each camera (0 = the first).
    #[arg(long, default_value_t = 0)]
    pub frame: u64,
    /// Port on 127.0.0.1 (0: any free port).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
}

/// Arguments of `feelforce propagate-points`.
#[derive(Debug, clap::Args)]
pub struct PropagateArgs {
    /// The annotation made with `feelforce annotate`.
    #[arg(long)]
    pub annotation: PathBuf,
    /// Recordings to propagate to.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// Output folder: `<recording stem>.scene.yml` (+ frames) per recording.
    #[arg(long, default_value = "annotations")]
    pub out_dir: PathBuf,
    /// Feature type of the matches: sift or orb.
    #[arg(long, default_value = "sift", value_parser = ["sift", "orb"])]
    pub features: String,
    /// Optional ONNX feature extractor (DIFT-style) instead of SIFT/ORB.
    #[arg(long)]
    pub model: Option<PathBuf>,
}

/// Frame `index` of every camera in a recording: camera id -> (stamp, BGR frame).
pub fn frames_of(recording: &Path, index: u64) -> anyhow::Result<BTreeMap<String, (i64, Mat)>> {
    let bytes =
        std::fs::read(recording).with_context(|| format!("reading {}", recording.display()))?;
    let reader = LogReader::new(&bytes)
        .with_context(|| format!("{} is not an MCAP recording", recording.display()))?;
    let mut seen: BTreeMap<String, u64> = BTreeMap::new();
    let mut out = BTreeMap::new();
    for item in reader {
        let ReadItem::Message(m) = item else { continue };
        if m.channel.message_encoding != "arrow.ipc" {
            continue;
        }
        let Ok((array, meta)) = feelforce_mcap::codec::decode(&m.channel.topic, &m.data) else {
            continue;
        };
        if !matches!(meta.get("ff.kind"), Some(MetaValue::Str(k)) if k == Image::KIND) {
            continue;
        }
        let image = Image::from_arrow(array.as_ref(), &meta)
            .with_context(|| format!("{}: image on {}", recording.display(), m.channel.topic))?;
        let cam = image.header.frame_id.clone();
        feelforce_scene::annotation::check_camera_name(&cam).map_err(|e| {
            anyhow::anyhow!("{}: {e} (topic {})", recording.display(), m.channel.topic)
        })?;
        let n = seen.entry(cam.clone()).or_default();
        if *n == index && !out.contains_key(&cam) {
            let mat = feelforce_vision::convert::mat_from_image(&image)?;
            out.insert(cam, (image.header.stamp_ns, mat));
        }
        *n += 1;
    }
    if out.is_empty() {
        let have: Vec<String> = seen
            .iter()
            .map(|(c, n)| format!("{c}: {n} frames"))
            .collect();
        bail!(
            "{} has no frame {index} of any camera ({})",
            recording.display(),
            if have.is_empty() {
                "no image messages at all".to_string()
            } else {
                have.join(", ")
            }
        );
    }
    Ok(out)
}

fn png(mat: &Mat) -> anyhow::Result<Vec<u8>> {
    let mut buf = Vector::<u8>::new();
    feelforce_vision::opencv::imgcodecs::imencode_def(".png", mat, &mut buf)?;
    Ok(buf.to_vec())
}

fn frame_file(out: &Path, cam: &str) -> String {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "scene".into());
    format!("{stem}.{cam}.png")
}

/// Each camera's frame stamp and PNG bytes.
pub fn encode_frames(
    frames: &BTreeMap<String, (i64, Mat)>,
) -> anyhow::Result<BTreeMap<String, (i64, Vec<u8>)>> {
    frames
        .iter()
        .map(|(cam, (stamp, mat))| Ok((cam.clone(), (*stamp, png(mat)?))))
        .collect()
}

/// Writes `annotation` to `out` with the frames (encoded by [`encode_frames`]) beside it.
pub fn write_with_frames(
    annotation: &mut Annotation,
    out: &Path,
    frames: &BTreeMap<String, (i64, Vec<u8>)>,
) -> anyhow::Result<()> {
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (cam, ca) in annotation.cameras.iter_mut() {
        let (stamp, png) = frames
            .get(cam)
            .with_context(|| format!("no frame of camera {cam}"))?;
        let file = frame_file(out, cam);
        std::fs::write(dir.join(&file), png).with_context(|| format!("writing {file}"))?;
        ca.image = Some(file);
        ca.stamp_ns = Some(*stamp);
    }
    annotation.save(out)?;
    Ok(())
}

/// The largest annotation the page may post.
const MAX_BODY_BYTES: u64 = 16 << 20;

struct Server {
    access: Access,
    annotation: Annotation,
    /// Stamp and PNG bytes of each camera's frame (served and saved as they are).
    frames: BTreeMap<String, (i64, Vec<u8>)>,
    out: PathBuf,
}

fn json(req: tiny_http::Request, code: u16, v: &serde_json::Value) {
    respond(req, code, v.to_string().into_bytes(), "application/json");
}

impl Server {
    fn handle(&mut self, mut req: tiny_http::Request) -> anyhow::Result<()> {
        if let Err(r) = self.access.check(&req, true) {
            eprintln!(
                "annotator: refused {} {} ({})",
                req.method(),
                feelforce_localweb::path(&req),
                r.reason
            );
            json(
                req,
                r.status,
                &serde_json::json!({"ok": false, "error": r.reason}),
            );
            return Ok(());
        }
        let url = feelforce_localweb::path(&req).to_string();
        let method = req.method().clone();
        match (method, url.as_str()) {
            (tiny_http::Method::Get, "/") => respond(
                req,
                200,
                PAGE.as_bytes().to_vec(),
                "text/html; charset=utf-8",
            ),
            (tiny_http::Method::Get, "/api/annotation") => {
                let v = serde_json::to_value(&self.annotation)?;
                json(req, 200, &v)
            }
            (tiny_http::Method::Get, u) if u.starts_with("/frame/") && u.ends_with(".png") => {
                let cam = percent_decode(&u["/frame/".len()..u.len() - 4]);
                match self.frames.get(&cam) {
                    Some((_, p)) => {
                        let p = p.clone();
                        respond(req, 200, p, "image/png")
                    }
                    None => json(
                        req,
                        404,
                        &serde_json::json!({"ok": false, "error": format!("no camera {cam}")}),
                    ),
                }
            }
            (tiny_http::Method::Post, "/api/save") => {
                let mut body = String::new();
                req.as_reader()
                    .take(MAX_BODY_BYTES + 1)
                    .read_to_string(&mut body)?;
                let result = if body.len() as u64 > MAX_BODY_BYTES {
                    Err(anyhow::anyhow!(
                        "the annotation is larger than {MAX_BODY_BYTES} bytes"
                    ))
                } else {
                    self.save(&body)
                };
                match result {
                    Ok(n) => json(
                        req,
                        200,
                        &serde_json::json!({"ok": true, "path": self.out.display().to_string(), "points": n}),
                    ),
                    Err(e) => json(
                        req,
                        400,
                        &serde_json::json!({"ok": false, "error": format!("{e:#}")}),
                    ),
                }
            }
            _ => json(
                req,
                404,
                &serde_json::json!({"ok": false, "error": "not found"}),
            ),
        }
        Ok(())
    }

    fn save(&mut self, body: &str) -> anyhow::Result<usize> {
        let mut posted: Annotation = serde_json::from_str(body)
            .context("the page sent an annotation that does not parse")?;
        if posted.cameras.keys().ne(self.annotation.cameras.keys()) {
            bail!(
                "the cameras changed: expected {:?}",
                self.annotation.cameras.keys().collect::<Vec<_>>()
            );
        }
        for (cam, c) in &posted.cameras {
            let want = &self.annotation.cameras[cam];
            if (c.width, c.height) != (want.width, want.height) {
                bail!(
                    "camera {cam}: size {}x{} differs from the frame's {}x{}",
                    c.width,
                    c.height,
                    want.width,
                    want.height
                );
            }
        }
        if posted.source.is_none() {
            posted.source = self.annotation.source.clone();
        }
        posted.validate().map_err(anyhow::Error::msg)?;
        write_with_frames(&mut posted, &self.out, &self.frames)?;
        let n = posted.cameras.values().map(|c| c.points.len()).sum();
        self.annotation = posted;
        eprintln!("saved {n} points to {}", self.out.display());
        Ok(n)
    }
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && let Ok(v) =
                u8::from_str_radix(std::str::from_utf8(&b[i + 1..i + 3]).unwrap_or("zz"), 16)
        {
            out.push(v);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Runs the annotator until interrupted.
pub fn annotate(args: AnnotateArgs) -> anyhow::Result<()> {
    let frames = frames_of(&args.recording, args.frame)?;
    let annotation = match &args.load {
        Some(path) => {
            let a = Annotation::load(path)?;
            for cam in a.cameras.keys() {
                if !frames.contains_key(cam) {
                    bail!(
                        "{}: camera {cam} is not in {}",
                        path.display(),
                        args.recording.display()
                    );
                }
            }
            let mut a = a;
            for (cam, (_, mat)) in &frames {
                a.cameras
                    .entry(cam.clone())
                    .or_insert_with(|| CameraAnnotation {
                        width: mat.cols() as u32,
                        height: mat.rows() as u32,
                        image: None,
                        stamp_ns: None,
                        points: Vec::new(),
                    });
            }
            a
        }
        None => Annotation {
            version: feelforce_scene::annotation::VERSION,
            source: Some(args.recording.display().to_string()),
            frame_index: args.frame,
            cameras: frames
                .iter()
                .map(|(cam, (stamp, mat))| {
                    (
                        cam.clone(),
                        CameraAnnotation {
                            width: mat.cols() as u32,
                            height: mat.rows() as u32,
                            image: None,
                            stamp_ns: Some(*stamp),
                            points: Vec::new(),
                        },
                    )
                })
                .collect(),
        },
    };
    let encoded = encode_frames(&frames)?;
    let http = tiny_http::Server::http(("127.0.0.1", args.port)).map_err(|e| {
        anyhow::anyhow!(
            "cannot listen on 127.0.0.1:{}: {e} (try --port 0)",
            args.port
        )
    })?;
    let port = http
        .server_addr()
        .to_ip()
        .map(|a| a.port())
        .unwrap_or(args.port);
    let access = Access::new(port, feelforce_localweb::random_token());
    println!(
        "annotator: {}  ({} cameras; saves to {}; Ctrl-C to stop)",
        access.url(),
        frames.len(),
        args.out.display()
    );
    std::io::stdout().flush()?;
    let mut server = Server {
        access,
        annotation,
        frames: encoded,
        out: args.out,
    };
    for req in http.incoming_requests() {
        if let Err(e) = server.handle(req) {
            eprintln!("annotator: {e:#}");
        }
    }
    Ok(())
}

/// Propagates an annotation to other recordings; returns how many points need review.
pub fn propagate(args: PropagateArgs) -> anyhow::Result<usize> {
    let annotation = Annotation::load(&args.annotation)?;
    let mut prop = Propagator::new(PropagateConfig {
        features: args.features.parse()?,
        model: args.model.clone(),
        ..Default::default()
    })?;
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("creating {}", args.out_dir.display()))?;
    let mut flagged = 0;
    for rec in &args.recordings {
        let frames = frames_of(rec, 0)?;
        let targets: BTreeMap<String, Mat> = frames
            .iter()
            .map(|(c, (_, m))| (c.clone(), m.clone()))
            .collect();
        let mut out = prop.propagate_annotation(&annotation, &args.annotation, &targets)?;
        out.source = Some(rec.display().to_string());
        out.frame_index = 0;
        let stem = rec
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "demo".into());
        let path = args.out_dir.join(format!("{stem}.scene.yml"));
        write_with_frames(&mut out, &path, &encode_frames(&frames)?)?;
        let review = out.needs_review();
        flagged += review.len();
        let total: usize = out.cameras.values().map(|c| c.points.len()).sum();
        println!(
            "{}: {} of {total} points placed, written to {}",
            rec.display(),
            total - review.len(),
            path.display()
        );
        for (cam, name) in &review {
            println!(
                "  needs review: {cam}/{name}; fix with `feelforce annotate {} --load {} --out {}`",
                rec.display(),
                path.display(),
                path.display()
            );
        }
    }
    Ok(flagged)
}
