//! `feelforce collect`: a whole collection session from one dataflow start.
//!
//! Runs a collection graph (the shipped `dataflows/collect-human.yml`, or `--dataflow`) once
//! with `dora run`; its `ff-session` node splits the session into episodes and reads the keys
//! from this terminal (the node opens it: `FF_SESSION_TERMINAL`), so the cameras and the glove
//! stay open throughout. The flags set the session node's variables in a copy of the file
//! saved beside it (typed edits, then the file as dora runs it; removed afterwards). Ctrl-C
//! stops the dataflow as dora does: the episode being recorded is kept.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use feelforce_graph::{Dataflow, Registry};
use feelforce_nodes::Nodes;
use feelforce_session::{SESSION_FILE, SessionFile};

#[derive(Debug, clap::Args)]
pub struct CollectArgs {
    /// The collection dataflow (it needs one ff-session node); default:
    /// dataflows/collect-human.yml here or under $FF_ROOT.
    #[arg(long)]
    pub dataflow: Option<PathBuf>,
    /// Episodes to keep (not marked failed). Default: the file's FF_SESSION_EPISODES, else 10.
    #[arg(long)]
    pub episodes: Option<u32>,
    /// Length of an episode, seconds (0: until you press space). Default: the file's, else 30.
    #[arg(long)]
    pub episode_s: Option<f64>,
    /// Time to reset the scene between episodes, seconds. Default: the file's, else 10.
    #[arg(long)]
    pub reset_s: Option<f64>,
    /// Countdown before each episode, seconds (the glove's baseline is taken at its start:
    /// keep the hand off the object). Default: the file's, else 3.
    #[arg(long)]
    pub countdown_s: Option<f64>,
    /// The task: names the files (`<task>_<NNNN>.mcap`) and goes into their metadata.
    #[arg(long)]
    pub task: Option<String>,
    /// Folder of the episodes and session.yml (numbering continues after episodes there).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The camera calibration in use: its SHA-256 goes into every episode's metadata.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// A serial foot pedal or button whose bytes are keys (s, r, f, p, q).
    #[arg(long)]
    pub pedal: Option<PathBuf>,
    /// No spoken cues (espeak-ng).
    #[arg(long)]
    pub quiet: bool,
    /// Longest the whole session may take, seconds.
    #[arg(long, default_value_t = 4 * 3600)]
    pub timeout_s: u64,
}

fn default_dataflow() -> anyhow::Result<PathBuf> {
    let here = PathBuf::from("dataflows/collect-human.yml");
    if here.is_file() {
        return Ok(here);
    }
    if let Some(root) = std::env::var_os("FF_ROOT") {
        let p = PathBuf::from(root).join("dataflows/collect-human.yml");
        if p.is_file() {
            return Ok(p);
        }
    }
    bail!(
        "dataflows/collect-human.yml not found here or under $FF_ROOT: run from the repository's root, or give --dataflow"
    )
}

/// The terminal on this process's stdin, if it is one.
fn own_terminal() -> Option<PathBuf> {
    use std::os::fd::AsRawFd;
    let fd = std::io::stdin().as_raw_fd();
    // SAFETY: isatty/ttyname_r only read the descriptor; the buffer is ours and sized.
    unsafe {
        if libc::isatty(fd) != 1 {
            return None;
        }
        let mut buf = [0 as libc::c_char; 256];
        if libc::ttyname_r(fd, buf.as_mut_ptr(), buf.len()) != 0 {
            return None;
        }
        let name = std::ffi::CStr::from_ptr(buf.as_ptr());
        Some(PathBuf::from(name.to_string_lossy().into_owned()))
    }
}

/// The terminal's settings, restored when dropped (the session node changes them).
struct TermGuard(Option<libc::termios>);

impl TermGuard {
    fn save() -> Self {
        use std::os::fd::AsRawFd;
        let fd = std::io::stdin().as_raw_fd();
        // SAFETY: termios is plain data; tcgetattr fills it for an open descriptor.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            TermGuard((libc::tcgetattr(fd, &mut t) == 0).then_some(t))
        }
    }
}

impl Drop for TermGuard {
    fn drop(&mut self) {
        use std::os::fd::AsRawFd;
        if let Some(t) = self.0 {
            // SAFETY: restores settings read from the same descriptor.
            unsafe { libc::tcsetattr(std::io::stdin().as_raw_fd(), libc::TCSANOW, &t) };
        }
    }
}

extern "C" fn ignore_signal(_: libc::c_int) {}

/// Ctrl-C reaches dora (same process group), which stops the dataflow; this process waits for
/// it instead of dying first (a handler, not SIG_IGN, so dora does not inherit the ignore).
fn wait_through_ctrl_c() {
    // SAFETY: installs a handler that does nothing (async-signal-safe).
    unsafe {
        libc::signal(
            libc::SIGINT,
            ignore_signal as *const () as libc::sighandler_t,
        );
    }
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    Ok(if p.is_absolute() {
        p.to_owned()
    } else {
        std::env::current_dir()?.join(p)
    })
}

pub fn run(a: &CollectArgs) -> anyhow::Result<()> {
    let file = match &a.dataflow {
        Some(p) => p.clone(),
        None => default_dataflow()?,
    };
    let mut flow = Dataflow::load(&file)?;
    flow.check(&|n| Nodes.spec(n))?;
    let sessions = flow.nodes_running("ff-session");
    let [session] = sessions.as_slice() else {
        bail!(
            "{}: feelforce collect needs exactly one ff-session node (found {}); see dataflows/collect-human.yml",
            file.display(),
            sessions.len()
        );
    };
    let session = session.clone();
    let set = |flow: &mut Dataflow, key: &str, v: Option<String>| -> anyhow::Result<()> {
        if let Some(v) = v {
            flow.set_env(&session, key, v)?;
        }
        Ok(())
    };
    let secs = |name: &str, v: Option<f64>| -> anyhow::Result<Option<String>> {
        match v {
            Some(s) if !(s.is_finite() && s >= 0.0) => {
                bail!("--{name} {s}: give a number of seconds >= 0")
            }
            other => Ok(other.map(|s| s.to_string())),
        }
    };
    if a.episodes == Some(0) {
        bail!("--episodes 0: a session records at least one episode");
    }
    set(
        &mut flow,
        "FF_SESSION_EPISODES",
        a.episodes.map(|n| n.to_string()),
    )?;
    set(
        &mut flow,
        "FF_SESSION_EPISODE_S",
        secs("episode-s", a.episode_s)?,
    )?;
    set(&mut flow, "FF_SESSION_RESET_S", secs("reset-s", a.reset_s)?)?;
    set(
        &mut flow,
        "FF_SESSION_COUNTDOWN_S",
        secs("countdown-s", a.countdown_s)?,
    )?;
    set(&mut flow, "FF_SESSION_TASK", a.task.clone())?;
    if let Some(out) = &a.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    }
    let out = a.out.as_deref().map(absolute).transpose()?;
    set(
        &mut flow,
        "FF_SESSION_OUT",
        out.as_ref().map(|p| p.display().to_string()),
    )?;
    if let Some(c) = &a.calibration
        && !c.is_file()
    {
        bail!("--calibration {}: no such file", c.display());
    }
    if let Some(c) = &a.calibration {
        // read now: the recordings carry it, and a bad file would fail the recorder mid-start
        feelforce_geometry::Calibration::load(c).with_context(|| {
            format!(
                "--calibration {}: not a camera calibration (`feelforce calibrate` writes one)",
                c.display()
            )
        })?;
    }
    let calibration = a.calibration.as_deref().map(absolute).transpose()?;
    if let Some(c) = &calibration {
        // the recordings carry it too: Foxglove shows each camera's calibration and pose
        for rec in flow.nodes_running("ff-recorder") {
            flow.set_env(&rec, "FF_RECORDER_CALIBRATION", c.display().to_string())?;
        }
    }
    set(
        &mut flow,
        "FF_SESSION_CALIBRATION",
        calibration.map(|p| p.display().to_string()),
    )?;
    set(
        &mut flow,
        "FF_SESSION_PEDAL",
        a.pedal
            .as_deref()
            .map(absolute)
            .transpose()?
            .map(|p| p.display().to_string()),
    )?;
    if a.quiet {
        flow.set_env(&session, "FF_SESSION_SPEAK", "off")?;
    }
    match own_terminal() {
        Some(tty) => flow.set_env(&session, "FF_SESSION_TERMINAL", tty.display().to_string())?,
        None => {
            eprintln!("feelforce collect: stdin is not a terminal: no keys, a timed session");
            flow.remove_env(&session, "FF_SESSION_TERMINAL")?;
        }
    }
    // where the session writes (for the summary at the end): the file's value, resolved
    // against its folder, when --out is not given
    let out = match out {
        Some(o) => o,
        None => {
            let v = flow
                .node(&session)
                .and_then(|n| n.env_strings().get("FF_SESSION_OUT").cloned())
                .unwrap_or_else(|| "out/session".into());
            flow.base_dir().join(v)
        }
    };
    // the copy runs beside the original (the same relative paths) without `build:` (the
    // binaries are built: this is feelforce)
    flow.strip_build();
    let dir = flow.base_dir();
    let stem = file
        .file_stem()
        .map_or("collect".into(), |s| s.to_string_lossy().into_owned());
    let copy = dir.join(format!(".{stem}.session-{}.yml", std::process::id()));
    let log_dir = out.join(".logs");
    std::fs::create_dir_all(&log_dir).with_context(|| format!("creating {}", log_dir.display()))?;
    let log = log_dir.join(format!("dora-{}.log", std::process::id()));
    // the live page's URL comes back through a file
    let url_file = log_dir.join(format!("view-url-{}", std::process::id()));
    let _ = std::fs::remove_file(&url_file);
    for v in flow.nodes_running("ff-view") {
        flow.set_env(&v, "FF_VIEW_URL_FILE", url_file.display().to_string())?;
    }
    flow.save(&copy)?;
    let path = crate::preprocess::node_path_for(&flow)?;
    println!(
        "feelforce collect: {} (dora's log: {})",
        file.display(),
        log.display()
    );
    let guard = TermGuard::save();
    wait_through_ctrl_c();
    let logf = std::fs::File::create(&log)?;
    let child = std::process::Command::new("dora")
        .arg("run")
        .arg(copy.file_name().expect("a file name"))
        .arg("--stop-after")
        .arg(format!("{}s", a.timeout_s))
        .current_dir(&dir)
        .env("PATH", path)
        .stdin(std::process::Stdio::null())
        .stdout(logf.try_clone()?)
        .stderr(logf)
        .spawn()
        .context("running dora (is it on PATH? `. ./.env.sh`)");
    let status = child.and_then(|mut child| {
        let mut shown = false;
        loop {
            if let Some(s) = child.try_wait()? {
                break Ok(s);
            }
            if !shown && let Ok(url) = std::fs::read_to_string(&url_file) {
                // the session's terminal may be in raw mode: \r\n
                print!("live view: {}\r\n", url.trim());
                use std::io::Write;
                let _ = std::io::stdout().flush();
                shown = true;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    });
    let _ = std::fs::remove_file(&url_file);
    drop(guard);
    let _ = std::fs::remove_file(&copy);
    let status = status?;
    let summary = SessionFile::load(&out).ok();
    if let Some(s) = summary.as_ref().and_then(|f| f.sessions.last()) {
        let kept = s.episodes.iter().filter(|e| e.status == "kept").count();
        let failed = s.episodes.iter().filter(|e| e.status == "failed").count();
        println!(
            "session: {kept} kept, {failed} failed ({}); next: feelforce preprocess {} --calibration ... --annotation ... --out ...",
            out.join(SESSION_FILE).display(),
            out.display()
        );
    }
    if !status.success() {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(8).collect();
        bail!(
            "the dataflow failed ({status}); dora's log {}:\n{}",
            log.display(),
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        );
    }
    Ok(())
}
