//! The shipped dataflows under `dora up` / `dora start` / `dora down` from a clean environment
//! (issue #22, point 4): no `.env.sh` variables (no ORT_DYLIB_PATH, FF_HAND_MODELS,
//! FF_PANDA_ASSETS, LD_LIBRARY_PATH, CARGO_*), a PATH of the system folders and one folder of
//! links to `dora` and this build's node binaries (what `scripts/setup.sh` puts in
//! ~/.cargo/bin). The nodes find the ONNX Runtime, the hand models and the Panda model on their
//! own (the build's values) and libmujoco by rpath.
//!
//! The files run are the shipped ones, copied byte for byte into a temp tree shaped like the
//! repository (`dataflows/`, and `examples/` a link to the repository's): `dora start` runs nodes in the file's folder, so
//! `out/` lands there, and it does not run the `build:` lines (`dora build` does). The
//! coordinator gets a port of its own (`DORA_COORDINATOR_PORT`) and HOME is a temp folder, so
//! its state store (`~/.dora`) is this test's. The daemon's local listen port is dora's fixed
//! default (53291): another `dora up` on the machine at the same time would collide.
//!
//! Also: `dora validate --node-manifest` accepts each operator's `dora-node.yml`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use feelforce_tests::{bin_dir, node_bin, read_recording, text};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// The end of a command's output (dora's node logs are long), for assertion messages.
fn tail(out: &Output) -> String {
    let t = text(out);
    let cut = t.len().saturating_sub(6000);
    let cut = (cut..t.len()).find(|&i| t.is_char_boundary(i)).unwrap_or(0);
    t[cut..].to_owned()
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `dora` the tests use (the venv's, on the test's PATH).
fn dora_exe() -> PathBuf {
    std::env::var_os("PATH")
        .iter()
        .flat_map(std::env::split_paths)
        .map(|d| d.join("dora"))
        .find(|p| p.is_file())
        .expect("dora on PATH (. ./.env.sh)")
}

/// A clean environment: HOME, PATH (links + system), the coordinator's port; nothing else.
struct Shell {
    home: tempfile::TempDir,
    bin: PathBuf,
    port: u16,
}

impl Shell {
    fn new() -> Self {
        let home = tempfile::tempdir().unwrap();
        let bin = home.path().join("bin");
        std::fs::create_dir_all(&bin).unwrap();
        std::os::unix::fs::symlink(dora_exe(), bin.join("dora")).unwrap();
        for e in std::fs::read_dir(bin_dir()).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let p = e.path();
            if (name.starts_with("ff-") || name == "feelforce")
                && !name.contains('.')
                && p.is_file()
            {
                std::os::unix::fs::symlink(&p, bin.join(&name)).unwrap();
            }
        }
        // a port nobody listens on now
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        Self { home, bin, port }
    }

    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env_clear()
            .env("HOME", self.home.path())
            .env(
                "PATH",
                format!("{}:/usr/local/bin:/usr/bin:/bin", self.bin.display()),
            )
            .env("DORA_COORDINATOR_PORT", self.port.to_string())
            .stdin(Stdio::null());
        c
    }

    fn dora(&self, args: &[&str], dir: &Path) -> Output {
        self.cmd("dora")
            .args(args)
            .current_dir(dir)
            .output()
            .expect("running dora")
    }

    /// `dora start <yaml> --name <name> --attach`; after `timeout` the dataflow is stopped
    /// (`dora stop`) and the attached `dora start` given 30 s to return.
    fn start_attached(&self, yaml: &Path, name: &str, timeout: Duration) -> Output {
        let dir = yaml.parent().unwrap();
        let mut child = self
            .cmd("dora")
            .args(["start", yaml.to_str().unwrap(), "--name", name, "--attach"])
            .current_dir(dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("dora start");
        let t0 = Instant::now();
        while child.try_wait().unwrap().is_none() {
            if t0.elapsed() > timeout {
                // `dora stop`: every node gets Stop, writes what it has and ends
                let stop = self.dora(&["stop", "--name", name], dir);
                eprintln!("{name}: stopped after {timeout:?}: {}", text(&stop));
                let t1 = Instant::now();
                while child.try_wait().unwrap().is_none() && t1.elapsed().as_secs() < 30 {
                    std::thread::sleep(Duration::from_millis(200));
                }
                let _ = child.kill();
                break;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        child.wait_with_output().unwrap()
    }

    /// `dora start <yaml> --name <name> --detach`, then `dora list` until the dataflow is
    /// finished or failed; after `timeout` it is stopped (`dora stop`). Returns whether it
    /// finished, and the last `dora list`. (`--attach` does not return after deploy-sim.yml
    /// has finished under dora 1.1, though `dora list` says `Finished`: see the test.)
    fn start_and_wait(&self, yaml: &Path, name: &str, timeout: Duration) -> (bool, String) {
        let dir = yaml.parent().unwrap();
        let start = self.dora(
            &["start", yaml.to_str().unwrap(), "--name", name, "--detach"],
            dir,
        );
        assert!(start.status.success(), "dora start: {}", text(&start));
        let t0 = Instant::now();
        loop {
            let list = text(&self.dora(&["list"], dir));
            let status = list
                .lines()
                .find(|l| l.split_whitespace().nth(1) == Some(name))
                .and_then(|l| l.split_whitespace().nth(2))
                .unwrap_or("")
                .to_owned();
            match status.as_str() {
                "Finished" => return (true, list),
                "Failed" => return (false, list),
                _ => {}
            }
            if t0.elapsed() > timeout {
                let stop = self.dora(&["stop", "--name", name], dir);
                return (
                    false,
                    format!("stopped after {timeout:?}: {list}\n{}", text(&stop)),
                );
            }
            std::thread::sleep(Duration::from_millis(500));
        }
    }
}

impl Drop for Shell {
    fn drop(&mut self) {
        // `dora down` stops what still runs (a failed assertion's dataflow) and ends the
        // coordinator and the daemon
        let out = self.dora(&["down", "--force"], self.home.path());
        if !out.status.success() {
            eprintln!("dora down: {}", text(&out));
        }
    }
}

/// Copies `from` (a shipped file) to `to`, byte for byte.
fn copy(from: &Path, to: &Path) {
    std::fs::create_dir_all(to.parent().unwrap()).unwrap();
    std::fs::copy(from, to).unwrap_or_else(|e| panic!("{}: {e}", from.display()));
}

/// The temp tree (the shipped files, a policy, `examples/` linked) and a clean shell that ran
/// `dora up`.
/// (The guard comes first: dropped last, after `dora down`.)
fn prepare() -> (std::sync::MutexGuard<'static, ()>, tempfile::TempDir, Shell) {
    // one `dora up` at a time: the daemon's local listen port is fixed
    static ONE_DAEMON: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let guard = ONE_DAEMON.lock().unwrap_or_else(|e| e.into_inner());
    let root = repo();
    let data = root.join("examples/data");
    if !data.join("cam_1.avi").exists() || !data.join("cam_2.avi").exists() {
        let out = Command::new(node_bin("feelforce"))
            .args(["example-data", "--out"])
            .arg(data.join("demo.mcap"))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
    }
    let tree = tempfile::tempdir().unwrap();
    let t = tree.path().to_path_buf();
    let t = t.as_path();
    for f in [
        "collect-human-files.yml",
        "deploy-sim.yml",
        "sim-calibration.yml",
        "sim-finger-force.yml",
        // deploy-sim.yml's tracker: the bread annotation and its frames
        "sim-scene.yml",
        "sim-scene.camera_1.png",
        "sim-scene.camera_2.png",
    ] {
        copy(
            &root.join("dataflows").join(f),
            &t.join("dataflows").join(f),
        );
    }
    // what the files name beside dataflows/ (../examples/data/cam_1.avi, calibrations)
    std::os::unix::fs::symlink(root.join("examples"), t.join("examples")).unwrap();
    // deploy-sim.yml's policy (dataflows/policy/policy.onnx): toward a point below home
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let target = Isometry3::from_parts(Translation3::new(0.45, 0.0, 0.3), down);
    let onnx = t.join("dataflows/policy/policy.onnx");
    std::fs::create_dir_all(onnx.parent().unwrap()).unwrap();
    feelforce_tests::constant_policy(&onnx, &target, 2, -0.95, 0.0);

    let shell = Shell::new();
    let up = shell.dora(&["up"], t);
    assert!(up.status.success(), "dora up: {}", text(&up));
    (guard, tree, shell)
}

/// `dora up && dora start dataflows/collect-human-files.yml --attach` in a clean environment:
/// one 4 s episode recorded from the two videos and the emulated glove (the hand detector
/// loads ONNX Runtime and the hand models without their variables).
#[test]
fn collection_runs_under_dora_up_and_start_from_a_clean_environment() {
    let (_one, tree, shell) = prepare();
    let t = tree.path();
    let tag = std::process::id();
    let run = shell.start_attached(
        &t.join("dataflows/collect-human-files.yml"),
        &format!("collect-{tag}"),
        Duration::from_secs(120),
    );
    assert!(
        run.status.success(),
        "collect-human-files.yml: {}",
        tail(&run)
    );
    let episode = t.join("dataflows/out/human-files/demo_0000.mcap");
    let (channels, problems) = read_recording(&episode);
    assert!(problems.is_empty(), "{}: {problems:?}", episode.display());
    for ch in ["camera_1", "camera_2", "glove", "force"] {
        assert!(
            channels.get(ch).is_some_and(|m| !m.is_empty()),
            "{}: no {ch} messages (channels {:?})",
            episode.display(),
            channels.keys().collect::<Vec<_>>()
        );
    }
    assert!(t.join("dataflows/out/human-files/session.yml").is_file());

    let list = shell.dora(&["list"], t);
    assert!(list.status.success(), "dora list: {}", text(&list));
}

/// deploy-sim.yml the same way, started detached (`dora start --detach`; under dora 1.1
/// `--attach` did not return after this dataflow had finished, though `dora list` said
/// `Finished` and every node had ended), its end seen in `dora list`: the 15 s trial in
/// lockstep with a constant policy, the outcome and the recording written.
#[test]
fn deploy_sim_runs_under_dora_up_and_start_from_a_clean_environment() {
    let (_one, tree, shell) = prepare();
    let t = tree.path();
    let tag = std::process::id();
    // the deployment in the simulator (ONNX Runtime in ff-policy, MuJoCo and the Panda model
    // in ff-sim, both cameras rendered into the point tracker): 15 s of simulated time in
    // lockstep with the policy (slower than real time with the cameras); past 180 s it is
    // stopped and the test fails
    let (finished, list) = shell.start_and_wait(
        &t.join("dataflows/deploy-sim.yml"),
        &format!("deploy-{tag}"),
        Duration::from_secs(180),
    );
    assert!(finished, "deploy-sim.yml: {list}");
    let outcome = t.join("dataflows/out/outcome.json");
    let outcome: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&outcome).unwrap_or_else(|e| panic!("{}: {e}", outcome.display())),
    )
    .unwrap();
    assert_eq!(outcome["task"], "bread", "{outcome}");
    assert!(outcome["success"].is_boolean(), "{outcome}");
    let recording = t.join("dataflows/out/deploy-sim.mcap");
    let (channels, problems) = read_recording(&recording);
    assert!(problems.is_empty(), "{}: {problems:?}", recording.display());
    for ch in ["robot_state", "ee_pose", "force"] {
        assert!(
            channels.get(ch).is_some_and(|m| !m.is_empty()),
            "{}: no {ch} messages",
            recording.display()
        );
    }
}

/// dora's own check of the node manifests (`dora validate --node-manifest`): each operator's
/// `dora-node.yml` is a valid dora-hub manifest.
#[test]
fn dora_accepts_every_node_manifest() {
    let mut n = 0;
    for e in std::fs::read_dir(repo().join("operators"))
        .unwrap()
        .flatten()
    {
        let m = e.path().join("dora-node.yml");
        if !m.is_file() {
            continue;
        }
        n += 1;
        let out = Command::new(dora_exe())
            .args(["validate", "--node-manifest"])
            .arg(&m)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}: {}", m.display(), text(&out));
    }
    assert!(n >= 18, "{n} manifests");
}
