//! Simulator speed: `cargo bench -p feelforce-sim --bench sim` prints physics steps per second
//! (arm following a moving target, hand squeezing) and the rendering benchmark
//! ([`feelforce_sim::bench::rendering`]: both 640x480 cameras with the model's meshes and with
//! the simplified render meshes, in the same run). With `FF_SIM_SNAPSHOT=DIR` it also writes
//! each camera's image as a PPM file there.

use std::time::Instant;

use feelforce_sim::{HandCommand, PandaAssets, SceneSpec, Sim};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let spec = SceneSpec::default();
    let t0 = Instant::now();
    let mut sim = Sim::new(&PandaAssets::from_env().unwrap(), &spec).unwrap();
    let load_s = t0.elapsed().as_secs_f64();
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    // physics: 5 simulated seconds of a circling target with the hand squeezing
    sim.set_hand(HandCommand::Squeeze(10.0));
    let dt = 0.01;
    let steps_per_tick = (dt / sim.timestep_s()).round() as usize;
    let t0 = Instant::now();
    let mut ticks = 0;
    while sim.time_s() < 5.0 {
        let a = sim.time_s();
        let p = Vector3::new(0.5 + 0.1 * a.cos(), 0.1 * a.sin(), 0.6);
        sim.set_tcp_target(&Isometry3::from_parts(Translation3::from(p), down));
        sim.advance(dt);
        ticks += 1;
    }
    let phys = t0.elapsed().as_secs_f64();
    let steps = ticks * steps_per_tick;
    let report = feelforce_sim::bench::rendering(
        &PandaAssets::from_env().unwrap(),
        feelforce_sim::DEFAULT_RENDER_MESH_RATIO,
        60,
    )
    .unwrap();
    if let Some(dir) = std::env::var_os("FF_SIM_SNAPSHOT") {
        for (c, rgb) in sim
            .camera_names()
            .iter()
            .zip(sim.render_all(feelforce_sim::Channels::Rgb).unwrap())
        {
            let (w, h) = spec.image_px;
            let mut ppm = format!("P6\n{w} {h}\n255\n").into_bytes();
            ppm.extend_from_slice(&rgb);
            std::fs::write(std::path::Path::new(&dir).join(format!("{c}.ppm")), ppm).unwrap();
        }
    }
    println!("| measure | value | vs baseline |");
    println!("|---|---:|---:|");
    println!("| scene load (MJCF compile, meshes) | {:.2} s | |", load_s);
    println!(
        "| physics steps/s ({} s step, arm + hand + cube) | {:.0} | {:.1}x real time |",
        sim.timestep_s(),
        steps as f64 / phys,
        5.0 / phys
    );
    println!("\n{}", report.table());
}
