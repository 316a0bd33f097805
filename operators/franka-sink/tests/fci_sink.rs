//! The sink's FCI backend against the loopback emulator: connecting, following targets, and the
//! errors a user sees when the robot goes away or there is none.

use std::time::{Duration, Instant};

use clap::Parser;
use feelforce_franka_emulator::{Emulator, EmulatorConfig};
use feelforce_franka_sink::fci::FciArm;
use feelforce_franka_sink::{Arm, Config, SinkError};
use nalgebra::{Translation3, Vector3};

fn config(robot: &str, gripper: &str) -> Config {
    Config::parse_from([
        "ff-franka-sink",
        "--backend",
        "fci",
        "--robot-ip",
        robot,
        "--gripper-ip",
        gripper,
        "--realtime",
        "false",
        "--connect-timeout-s",
        "2",
    ])
}

#[test]
fn a_lost_connection_is_a_robot_error_naming_it() {
    let emu = Emulator::start(EmulatorConfig::default()).expect("emulator");
    let mut arm =
        FciArm::connect(&config(&emu.robot_address(), &emu.gripper_address())).expect("connect");
    let start = arm.current_pose().expect("pose").expect("known");
    assert!((start.translation.vector - Vector3::new(0.307, 0.0, 0.487)).norm() < 1e-6);
    let target = Translation3::new(0.02, 0.0, -0.02) * start;
    arm.send_pose(&target).expect("target");
    std::thread::sleep(Duration::from_millis(300));
    emu.drop_udp(true);
    let t = Instant::now();
    let err = loop {
        std::thread::sleep(Duration::from_millis(50));
        if let Err(e) = arm.send_pose(&target).and_then(|_| arm.state().map(|_| ())) {
            break e;
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "no error 10 s after the robot went silent"
        );
    };
    assert!(matches!(err, SinkError::Robot(_)), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("lost") || msg.contains("Timeout") || msg.contains("UDP"),
        "{msg}"
    );
}

#[test]
fn nothing_listening_is_a_connect_error_within_the_timeout() {
    // A port nobody listens on (bound, then released).
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port();
    let t = Instant::now();
    let err = FciArm::connect(&config(&format!("127.0.0.1:{port}"), "none"))
        .err()
        .expect("no robot");
    assert!(
        t.elapsed() < Duration::from_secs(3),
        "took {:?}",
        t.elapsed()
    );
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("127.0.0.1:{port}")) && msg.contains("FF_SINK_ROBOT_IP"),
        "{msg}"
    );
}

#[test]
fn a_peer_that_never_answers_the_handshake_times_out() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = listener.local_addr().expect("addr");
    let _hold = std::thread::spawn(move || {
        let conns: Vec<_> = listener.incoming().take(2).collect();
        std::thread::sleep(Duration::from_secs(10));
        drop(conns);
    });
    let t = Instant::now();
    let err = FciArm::connect(&config(&addr.to_string(), "none"))
        .err()
        .expect("silent peer");
    assert!(
        t.elapsed() < Duration::from_secs(5),
        "took {:?}",
        t.elapsed()
    );
    assert!(err.to_string().contains("no FCI handshake answer"), "{err}");
}
