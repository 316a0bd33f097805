//! The sim's calibration agrees with MuJoCo's rendering; the human hand's keypoints put the
//! gripper point between the pads.

use feelforce_sim::observe::{Projector, calibration, human_keypoints, world_from_base};
use feelforce_sim::{HandCommand, PandaAssets, Sim, Task, TaskSetup};
use nalgebra::Point3;

fn assets() -> PandaAssets {
    PandaAssets::from_env().expect("FF_PANDA_ASSETS (run scripts/setup.sh, . ./.env.sh)")
}

#[test]
fn projected_objects_land_on_their_rendered_pixels() {
    let setup = TaskSetup::new(Task::Chips, 2);
    let spec = setup.scene(false);
    let mut sim = Sim::new(&assets(), &spec).unwrap();
    let calib = calibration(&spec).unwrap();
    let base_from_world = world_from_base(&spec).inverse();
    let bag = base_from_world * Point3::from(sim.body_pose("chips").unwrap().translation.vector);
    for cam in sim.camera_names() {
        let rgb = sim.render(&cam).unwrap();
        let c = calib.camera(&cam).unwrap();
        let px = c.project(&bag).expect("the bag is in view");
        let (w, _) = spec.image_px;
        let i = (px.y.round() as usize * w as usize + px.x.round() as usize) * 3;
        let (r, g, b) = (rgb[i], rgb[i + 1], rgb[i + 2]);
        // the bag is red (0.9 0.2 0.15; its sides are in the light's shade)
        let red =
            |r: u8, g: u8, b: u8| r > 40 && r as f64 > 2.5 * g as f64 && r as f64 > 2.5 * b as f64;
        assert!(red(r, g, b), "{cam} at {px:?}: rgb {r} {g} {b}");
        // and 80 px to the side is not
        let j = i + 80 * 3;
        assert!(
            !red(rgb[j], rgb[j + 1], rgb[j + 2]),
            "{cam}: the whole picture is red?"
        );
    }
}

#[test]
fn the_hand_keypoints_straddle_the_point_between_the_pads() {
    let setup = TaskSetup::new(Task::Bread, 1);
    let spec = setup.scene(true);
    let mut sim = Sim::new(&assets(), &spec).unwrap();
    // above the object, where the cameras look
    let start = sim.human_pose().unwrap();
    let above = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::from(setup.grasp_point() + nalgebra::Vector3::new(0.0, 0.0, 0.1)),
        start.rotation,
    );
    sim.set_human_target(&above).unwrap();
    sim.advance(1.5);
    let k = human_keypoints(&mut sim).unwrap();
    assert_eq!(k.len(), 9);
    let mid = Point3::from((k[4].coords + k[8].coords) / 2.0);
    let origin = Point3::from(sim.human_pose().unwrap().translation.vector);
    assert!((mid - origin).norm() < 1e-9);
    // open: the tips 10 cm + two finger radii apart
    assert!(((k[4] - k[8]).norm() - 0.116).abs() < 1e-6);
    let mut p = Projector::new(calibration(&spec).unwrap(), 0.0, 0.0, 1);
    let base_from_world = world_from_base(&spec).inverse();
    let base: Vec<_> = k.iter().map(|q| base_from_world * q).collect();
    let sets = p.project(5, 0, "ftf9", &base);
    assert_eq!(sets.len(), 2);
    assert!(sets.iter().all(|s| s.points.iter().all(|q| q.visible)));
}

#[test]
fn the_mpl_hand_is_drawn_with_its_tips_on_the_capsule_fingers() {
    let setup = TaskSetup::new(Task::Bread, 1);
    let mut spec = setup.scene(true);
    spec.human_hand_mpl = true;
    let mut sim = Sim::new(&assets(), &spec).unwrap();
    let table = sim.human_pinch_table().unwrap().clone();
    let (open, closed) = (table.rows[0].1, table.rows[table.rows.len() - 1].1);
    assert!(
        open > 0.09 && closed < 0.03,
        "tips {open} m open, {closed} m closed"
    );
    for cmd in [HandCommand::Width(0.1), HandCommand::Width(0.03)] {
        sim.set_human_hand(cmd).unwrap();
        sim.advance(1.0);
        let k = human_keypoints(&mut sim).unwrap();
        let pose = sim.human_pose().unwrap();
        let [qt, qi] = sim.human_fingers_m().unwrap();
        let r = feelforce_sim::scene::HUMAN_FINGER_RADIUS_M;
        let thumb = pose * Point3::new(0.0, -(r + qt), 0.0);
        let index = pose * Point3::new(0.0, r + qi, 0.0);
        let want = (index - thumb).norm().min(open);
        let mid = nalgebra::center(&thumb, &index);
        let got_mid = nalgebra::center(&k[4], &k[8]);
        assert!(
            (got_mid - mid).norm() < 1e-3,
            "{cmd:?}: tips' midpoint {} mm off",
            (got_mid - mid).norm() * 1e3
        );
        // the MPL thumb on the thumb's side (ftf9: 8 is the thumb tip, 4 the index tip)
        assert!(
            (k[8] - thumb).norm() < (k[8] - index).norm(),
            "{cmd:?}: thumb and index swapped"
        );
        // the wrist behind the tips (the hand's z runs along the fingers) and, turned by the
        // default -45 degrees, toward the robot (the hand's x is the world's)
        let wrist = pose.inverse() * k[0];
        assert!(
            wrist.z < -0.05 && wrist.x < -0.03,
            "{cmd:?}: wrist at {wrist:?} in the hand's frame"
        );
        assert!(
            ((k[4] - k[8]).norm() - want).abs() < 2e-3,
            "{cmd:?}: tips {} m apart, want {want}",
            (k[4] - k[8]).norm()
        );
    }
    assert!(sim.human_closure().unwrap() > 0.3);
}
