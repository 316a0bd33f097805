//! The paper's five force-sensitive tasks as scenes, each with a success rule read from the
//! physics, seeded layouts, and the scripted demonstrator that performs them.
//!
//! | task | objects | fails when |
//! |---|---|---|
//! | `bread` | a soft (compliant-contact) bread roll, a plate | squeezed above 6 N (crushed), not on the plate |
//! | `cups` | three stacked cups | squeezed above 3 N: the top cup deforms onto the next and the stack lifts |
//! | `egg` | an egg, a pot | squeezed above 10 N (broken), not in the pot |
//! | `chips` | a bag of chips, a plate | squeezed above 5 N (crushed), not on the plate |
//! | `cap` | a bottle with a screw cap | not twisted 1.2 rad before lifting (the bottle lifts with it); too little grip slips |
//!
//! Forces are the normal contact force of one finger on the object (what a fingertip AnySkin
//! feels), low-pass filtered over 30 ms so a touch is not a crush.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::scene::SceneSpec;
use crate::sim::Sim;
use crate::{Result, SimError};

/// A task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Task {
    /// Place soft bread on a plate.
    Bread,
    /// Unstack one cup from a stack of three.
    Cups,
    /// Place an egg in a pot.
    Egg,
    /// Place a bag of chips on a plate.
    Chips,
    /// Twist and lift a bottle cap.
    Cap,
}

impl Task {
    /// The five, in the paper's table order.
    pub const ALL: [Task; 5] = [Task::Bread, Task::Cups, Task::Egg, Task::Chips, Task::Cap];

    /// Short name (command lines, file names).
    pub fn name(self) -> &'static str {
        match self {
            Task::Bread => "bread",
            Task::Cups => "cups",
            Task::Egg => "egg",
            Task::Chips => "chips",
            Task::Cap => "cap",
        }
    }

    /// The paper's name of the task.
    pub fn title(self) -> &'static str {
        match self {
            Task::Bread => "Place soft bread on plate",
            Task::Cups => "Unstack one cup",
            Task::Egg => "Place egg in pot",
            Task::Chips => "Place bag of chips on plate",
            Task::Cap => "Twist and lift bottle cap",
        }
    }

    /// From [`Task::name`].
    pub fn parse(s: &str) -> Result<Task> {
        Task::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| {
                SimError::Model(format!(
                    "unknown task {s:?}: use one of {}",
                    Task::ALL.map(Task::name).join(", ")
                ))
            })
    }

    /// Finger force above which the object is ruined (crushed, broken, the stack bound), N.
    pub fn crush_n(self) -> Option<f64> {
        match self {
            Task::Bread => Some(6.0),
            Task::Cups => Some(3.0),
            Task::Egg => Some(10.0),
            Task::Chips => Some(5.0),
            Task::Cap => None,
        }
    }

    /// The force window a careful person grasps with, N (the demonstrator draws from it).
    pub fn safe_force_n(self) -> (f64, f64) {
        match self {
            Task::Bread => (2.0, 3.5),
            Task::Cups => (1.0, 2.0),
            Task::Egg => (3.0, 5.5),
            Task::Chips => (1.5, 3.0),
            Task::Cap => (5.0, 8.0),
        }
    }

    /// The textured objects' skins (material prefix, base colour).
    fn skins(self) -> &'static [(&'static str, [f64; 3])] {
        match self {
            Task::Bread => &[("bread", [0.85, 0.6, 0.3]), ("plate", [0.95, 0.95, 0.92])],
            Task::Chips => &[("chips", [0.9, 0.2, 0.15]), ("plate", [0.95, 0.95, 0.92])],
            Task::Egg => &[("egg", [0.96, 0.9, 0.8]), ("pot", [0.3, 0.3, 0.35])],
            Task::Cups => &[
                ("cup_bottom", [0.2, 0.3, 0.9]),
                ("cup_middle", [0.2, 0.5, 0.9]),
                ("cup_top", [0.2, 0.7, 0.9]),
            ],
            Task::Cap => &[("bottle", [0.3, 0.7, 0.4]), ("cap", [0.9, 0.9, 0.9])],
        }
    }

    /// The body that is grasped.
    pub fn grasped_body(self) -> &'static str {
        match self {
            Task::Bread => "bread",
            Task::Cups => "cup_top",
            Task::Egg => "egg",
            Task::Chips => "chips",
            Task::Cap => "cap",
        }
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Outcome {
    /// The task's success rule holds.
    Success,
    /// Squeezed above the task's force limit.
    Crushed,
    /// More than one cup lifted.
    LiftedStack,
    /// The bottle lifted with the cap.
    BottleLifted,
    /// Lifted, then lost before it reached the goal.
    Dropped,
    /// Never lifted (missed, slipped, or the cap did not come off).
    NotLifted,
    /// Lifted and kept, but not left at the goal.
    Misplaced,
}

impl Outcome {
    /// Short name (tables).
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Crushed => "crushed",
            Outcome::LiftedStack => "lifted the stack",
            Outcome::BottleLifted => "lifted the bottle",
            Outcome::Dropped => "dropped",
            Outcome::NotLifted => "not lifted",
            Outcome::Misplaced => "misplaced",
        }
    }

    /// Every outcome.
    pub const ALL: [Outcome; 7] = [
        Outcome::Success,
        Outcome::Crushed,
        Outcome::LiftedStack,
        Outcome::BottleLifted,
        Outcome::Dropped,
        Outcome::NotLifted,
        Outcome::Misplaced,
    ];

    /// From its [`Outcome::name`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.name() == s)
    }
}

/// A small seeded generator (xorshift64*).
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// Seeded; every seed gives its own sequence.
    pub fn new(seed: u64) -> Self {
        let mut r = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03 | 1);
        r.uniform();
        r
    }
    /// From a raw generator state (any non-zero value), unmixed.
    pub fn from_state(state: u64) -> Self {
        Rng(state.max(1))
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Standard normal.
    pub fn gauss(&mut self) -> f64 {
        let u = self.uniform().max(1e-12);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// One trial's layout: where the object and the goal are (world frame, on the table).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSetup {
    /// The task.
    pub task: Task,
    /// The seed the layout came from.
    pub seed: u64,
    /// Object centre, x and y, metres.
    pub object_xy: [f64; 2],
    /// Goal (plate, pot, or where the cup goes), x and y, metres.
    pub goal_xy: [f64; 2],
    /// Table top height, metres.
    pub table_top_m: f64,
}

/// A speckled skin for an object (MJCF texture and material `<name>_skin`): its colour with
/// darker random marks, so that the point tracker's features (SIFT, Lucas-Kanade) have
/// something to hold on to, as printed packaging or a crust has.
fn speckled(name: &str, rgb: [f64; 3]) -> String {
    let dark = rgb.map(|c| c * 0.35);
    let light = rgb.map(|c| (c * 1.25).min(1.0));
    format!(
        "    <texture name=\"{name}_skin\" type=\"cube\" builtin=\"gradient\" rgb1=\"{} {} {}\" rgb2=\"{} {} {}\" mark=\"random\" random=\"0.3\" markrgb=\"{} {} {}\" width=\"24\" height=\"24\"/>\n    <material name=\"{name}_skin\" texture=\"{name}_skin\"/>\n",
        light[0], light[1], light[2], rgb[0], rgb[1], rgb[2], dark[0], dark[1], dark[2]
    )
}

/// Object geometry per task: (half width across the grasp, half height).
fn object_half(task: Task) -> (f64, f64) {
    match task {
        Task::Bread => (0.024, 0.03),
        Task::Cups => (0.024, 0.025),
        Task::Egg => (0.022, 0.022),
        Task::Chips => (0.018, 0.05),
        Task::Cap => (0.016, 0.018),
    }
}

const BOTTLE_HALF_M: [f64; 3] = [0.03, 0.03, 0.06];
const PLATE_RADIUS_M: f64 = 0.09;
const PLATE_HALF_H_M: f64 = 0.005;
const POT_RADIUS_M: f64 = 0.075;
const POT_HEIGHT_M: f64 = 0.06;
/// Twist (radians) after which the cap's thread lets go.
pub const CAP_RELEASE_RAD: f64 = 1.2;
/// Twist the demonstrator turns the cap by, radians.
pub const CAP_TWIST_RAD: f64 = 1.8;

impl TaskSetup {
    /// A seeded layout: the object within +-4 cm of its place, the goal within +-3 cm.
    pub fn new(task: Task, seed: u64) -> Self {
        let mut r = Rng::new(seed ^ (task as u64) << 40);
        let (o, g) = match task {
            Task::Cups => ([0.5, -0.05], [0.5, 0.12]),
            Task::Cap => ([0.5, 0.0], [0.5, 0.0]),
            _ => ([0.5, -0.1], [0.5, 0.12]),
        };
        let object_xy = [o[0] + r.range(-0.04, 0.04), o[1] + r.range(-0.04, 0.04)];
        let goal_xy = if task == Task::Cap {
            object_xy
        } else {
            [g[0] + r.range(-0.03, 0.03), g[1] + r.range(-0.03, 0.03)]
        };
        Self {
            task,
            seed,
            object_xy,
            goal_xy,
            table_top_m: SceneSpec::default().table_top_m,
        }
    }

    /// Height of the object's centre at rest, world frame.
    fn object_z(&self) -> f64 {
        let top = self.table_top_m;
        match self.task {
            Task::Cups => top + 5.0 * object_half(Task::Cups).1,
            Task::Cap => top + 2.0 * BOTTLE_HALF_M[2] + 0.012 + object_half(Task::Cap).1,
            t => top + object_half(t).1,
        }
    }

    /// The scene: the default room with this task's objects (and the human hand if asked).
    pub fn scene(&self, human_hand: bool) -> SceneSpec {
        let mut spec = SceneSpec {
            boxes: vec![],
            human_hand,
            ..SceneSpec::default()
        };
        let [ox, oy] = self.object_xy;
        let [gx, gy] = self.goal_xy;
        let top = self.table_top_m;
        let (w, h) = object_half(self.task);
        let oz = self.object_z();
        let plate = format!(
            "    <body name=\"goal\" pos=\"{gx} {gy} {}\"><geom name=\"plate\" type=\"cylinder\" size=\"{PLATE_RADIUS_M} {PLATE_HALF_H_M}\" material=\"plate_skin\"/></body>\n",
            top + PLATE_HALF_H_M
        );
        spec.objects_xml = match self.task {
            Task::Bread => format!(
                "{plate}    <body name=\"bread\" pos=\"{ox} {oy} {oz}\"><freejoint/><geom name=\"bread\" type=\"box\" size=\"0.035 {w} {h}\" mass=\"0.03\" material=\"bread_skin\" solref=\"0.03 1\" solimp=\"0.6 0.95 0.008\" friction=\"1.2 0.02 0.001\"/></body>\n"
            ),
            Task::Chips => format!(
                "{plate}    <body name=\"chips\" pos=\"{ox} {oy} {oz}\"><freejoint/><geom name=\"chips\" type=\"box\" size=\"0.045 {w} {h}\" mass=\"0.04\" material=\"chips_skin\" solref=\"0.02 1\" solimp=\"0.8 0.95 0.005\"/></body>\n"
            ),
            Task::Egg => {
                let mut pot = format!(
                    "    <body name=\"goal\" pos=\"{gx} {gy} {top}\"><geom name=\"pot_bottom\" type=\"cylinder\" pos=\"0 0 0.004\" size=\"{POT_RADIUS_M} 0.004\" material=\"pot_skin\"/>"
                );
                for k in 0..12 {
                    let a = k as f64 * std::f64::consts::TAU / 12.0;
                    let (s, c) = a.sin_cos();
                    let r = POT_RADIUS_M;
                    pot.push_str(&format!(
                        "<geom type=\"box\" pos=\"{} {} {}\" euler=\"0 0 {a}\" size=\"0.004 {} {}\" material=\"pot_skin\"/>",
                        r * c,
                        r * s,
                        POT_HEIGHT_M / 2.0,
                        r * (std::f64::consts::PI / 12.0).tan() + 0.003,
                        POT_HEIGHT_M / 2.0
                    ));
                }
                pot.push_str("</body>\n");
                format!(
                    "{pot}    <body name=\"egg\" pos=\"{ox} {oy} {oz}\"><freejoint/><geom name=\"egg\" type=\"ellipsoid\" size=\"0.03 {w} {h}\" mass=\"0.06\" material=\"egg_skin\" condim=\"6\" friction=\"1.5 0.05 0.02\"/></body>\n"
                )
            }
            Task::Cups => {
                let mut x = String::new();
                for (i, name) in ["cup_bottom", "cup_middle", "cup_top"].iter().enumerate() {
                    x.push_str(&format!(
                        "    <body name=\"{name}\" pos=\"{ox} {oy} {}\"><freejoint/><geom name=\"{name}\" type=\"cylinder\" size=\"{w} {h}\" mass=\"0.012\" material=\"{name}_skin\" friction=\"1 0.02 0.001\"/></body>\n",
                        top + h * (1.0 + 2.0 * i as f64),
                    ));
                }
                x.push_str(&format!(
                    "    <body name=\"goal\" pos=\"{gx} {gy} {top}\"><site name=\"goal_mark\" size=\"0.01\" rgba=\"0 1 0 0.5\"/></body>\n"
                ));
                x
            }
            Task::Cap => {
                let [bx, by, bz] = BOTTLE_HALF_M;
                // a crate holds the bottle upright and keeps it from turning; it lifts out freely
                let c = bx + 0.003;
                let mut holder =
                    format!("    <body name=\"crate\" pos=\"{ox} {oy} {}\">", top + 0.02);
                for (dx, dy, sx, sy) in [
                    (c + 0.004, 0.0, 0.004, c + 0.008),
                    (-c - 0.004, 0.0, 0.004, c + 0.008),
                    (0.0, c + 0.004, c, 0.004),
                    (0.0, -c - 0.004, c, 0.004),
                ] {
                    holder.push_str(&format!(
                        "<geom type=\"box\" pos=\"{dx} {dy} 0\" size=\"{sx} {sy} 0.02\" rgba=\"0.45 0.35 0.25 1\" friction=\"0.3 0.005 0.0001\"/>"
                    ));
                }
                holder.push_str("</body>\n");
                holder
                    + &format!(
                        "    <body name=\"bottle\" pos=\"{ox} {oy} {}\"><freejoint/><geom name=\"bottle\" type=\"box\" size=\"{bx} {by} {bz}\" mass=\"1.0\" material=\"bottle_skin\" friction=\"1.5 0.02 0.001\"/><geom type=\"cylinder\" pos=\"0 0 {}\" size=\"0.014 0.006\" mass=\"0.01\" rgba=\"0.3 0.7 0.4 0.9\"/>\n      <body name=\"cap\" pos=\"0 0 {}\"><joint name=\"cap_twist\" type=\"hinge\" axis=\"0 0 1\" frictionloss=\"0.05\" damping=\"0.002\" armature=\"0.0005\"/><joint name=\"cap_lift\" type=\"slide\" axis=\"0 0 1\" range=\"0 0.2\" damping=\"0.01\"/><geom name=\"cap\" type=\"cylinder\" size=\"{w} {h}\" mass=\"0.02\" material=\"cap_skin\" friction=\"1.2 0.02 0.001\"/></body>\n    </body>\n",
                        top + bz,
                        bz + 0.006,
                        bz + 0.012 + h
                    )
            }
        };
        spec.objects_xml = spec
            .objects_xml
            .replace("<body name=", "<body childclass=\"object\" name=");
        spec.assets_xml = self
            .task
            .skins()
            .iter()
            .map(|(n, rgb)| speckled(n, *rgb))
            .collect();
        spec.equality_xml = match self.task {
            Task::Cups => {
                let d = -2.0 * object_half(Task::Cups).1;
                format!(
                    "    <weld name=\"cups_bind_top\" body1=\"cup_top\" body2=\"cup_middle\" relpose=\"0 0 {d} 1 0 0 0\" active=\"false\"/>\n    <weld name=\"cups_bind_middle\" body1=\"cup_middle\" body2=\"cup_bottom\" relpose=\"0 0 {d} 1 0 0 0\" active=\"false\"/>"
                )
            }
            Task::Cap => {
                "    <joint name=\"cap_thread\" joint1=\"cap_lift\" solref=\"0.005 1\"/>".into()
            }
            _ => String::new(),
        };
        spec
    }

    /// Where the TCP grasps the object (world frame, the object's rest position).
    pub fn grasp_point(&self) -> Vector3<f64> {
        let (_, h) = object_half(self.task);
        let z = self.object_z();
        let z = match self.task {
            // the upper half of a tall object
            Task::Chips => z + 0.5 * h,
            Task::Bread => z + 0.2 * h,
            // the cap's upper part: the fingertips clear the bottle's neck
            Task::Cap => z + 0.3 * h,
            _ => z,
        };
        Vector3::new(self.object_xy[0], self.object_xy[1], z)
    }

    /// Where the TCP lets go (world frame), for the tasks that place.
    pub fn release_point(&self) -> Vector3<f64> {
        let g = self.grasp_point();
        let above_rest = g.z - self.object_z();
        let (_, h) = object_half(self.task);
        let floor = match self.task {
            Task::Egg => self.table_top_m + 0.008,
            Task::Cups => self.table_top_m,
            _ => self.table_top_m + 2.0 * PLATE_HALF_H_M,
        };
        Vector3::new(
            self.goal_xy[0],
            self.goal_xy[1],
            floor + h + above_rest + 0.012,
        )
    }

    /// The object points the policy sees (scene keypoints): the object and the goal, world
    /// frame (the cap task: the cap and the bottle's base).
    pub fn object_points(&self, sim: &Sim) -> Result<Vec<Point3<f64>>> {
        self.object_point_names()
            .iter()
            .map(|n| sim.body_pose(n).map(|p| Point3::from(p.translation.vector)))
            .collect()
    }
}

impl TaskSetup {
    /// The scene points' names, in [`TaskSetup::object_points`]'s order: the bodies whose
    /// centres they are.
    pub fn object_point_names(&self) -> [&'static str; 2] {
        match self.task {
            Task::Cap => ["cap", "bottle"],
            Task::Cups => ["cup_top", "cup_bottom"],
            t => [t.grasped_body(), "goal"],
        }
    }
}

/// Watches a trial and decides its outcome from the physics.
#[derive(Debug, Clone)]
pub struct Monitor {
    setup: TaskSetup,
    object: Vec<usize>,
    fingers: Vec<usize>,
    filtered_n: f64,
    max_force_n: f64,
    crushed: bool,
    start: Vec<(String, Vector3<f64>)>,
    lifted_m: f64,
    lifted_once: bool,
    bottle_lifted: bool,
    others_lifted: bool,
    released: bool,
    t_last: Option<f64>,
}

/// Bodies whose start position the monitor keeps.
fn watched(task: Task) -> &'static [&'static str] {
    match task {
        Task::Cups => &["cup_top", "cup_middle", "cup_bottom"],
        Task::Cap => &["cap", "bottle"],
        Task::Bread => &["bread"],
        Task::Egg => &["egg"],
        Task::Chips => &["chips"],
    }
}

/// A lift counts from 3 cm above where the object started.
const LIFT_M: f64 = 0.03;

impl Monitor {
    /// Starts watching `sim` (call right after building it).
    pub fn new(setup: &TaskSetup, sim: &Sim) -> Result<Self> {
        let object = sim.body_geoms(setup.task.grasped_body())?;
        let mut fingers = sim.finger_geoms().to_vec();
        for g in ["human_thumb_pad", "human_index_pad"] {
            if let Ok(id) = sim.geom_id(g) {
                fingers.push(id);
            }
        }
        let start = watched(setup.task)
            .iter()
            .map(|b| Ok((b.to_string(), sim.body_pose(b)?.translation.vector)))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            setup: setup.clone(),
            object,
            fingers,
            filtered_n: 0.0,
            max_force_n: 0.0,
            crushed: false,
            start,
            lifted_m: 0.0,
            lifted_once: false,
            bottle_lifted: false,
            others_lifted: false,
            released: false,
            t_last: None,
        })
    }

    /// The largest filtered finger force on the object so far, N.
    pub fn max_force_n(&self) -> f64 {
        self.max_force_n
    }

    /// The filtered finger force on the object now, N.
    pub fn force_n(&self) -> f64 {
        self.filtered_n
    }

    fn rise(&self, sim: &Sim, body: &str) -> Result<f64> {
        let s = self
            .start
            .iter()
            .find(|(n, _)| n == body)
            .map(|(_, p)| *p)
            .ok_or_else(|| SimError::Model(format!("{body} is not watched")))?;
        Ok(sim.body_pose(body)?.translation.vector.z - s.z)
    }

    /// Observes the physics after a step (or a few): forces, lifts, the cups binding under a
    /// squeeze, the cap's thread letting go after enough twist.
    pub fn observe(&mut self, sim: &mut Sim) -> Result<()> {
        let t = sim.time_s();
        let dt = self.t_last.map_or(sim.timestep_s(), |l| (t - l).max(0.0));
        self.t_last = Some(t);
        let per_finger = self
            .fingers
            .iter()
            .map(|f| sim.contact_normal_force_n(&[*f], Some(&self.object)))
            .fold(0.0, f64::max);
        let a = (dt / 0.03).min(1.0);
        self.filtered_n += a * (per_finger - self.filtered_n);
        self.max_force_n = self.max_force_n.max(self.filtered_n);
        if let Some(limit) = self.setup.task.crush_n()
            && self.filtered_n > limit
            && !self.crushed
        {
            self.crushed = true;
            if self.setup.task == Task::Cups {
                // the squeezed cup deforms onto the one below: the stack moves as one
                sim.set_equality("cups_bind_top", true)?;
                sim.set_equality("cups_bind_middle", true)?;
            }
        }
        let body = self.setup.task.grasped_body();
        let rise = self.rise(sim, body)?;
        self.lifted_m = self.lifted_m.max(rise);
        self.lifted_once |= rise > LIFT_M;
        match self.setup.task {
            Task::Cups => {
                self.others_lifted |= self.rise(sim, "cup_middle")? > 0.015;
            }
            Task::Cap => {
                self.bottle_lifted |= self.rise(sim, "bottle")? > 0.02;
                let twist = sim.joint_position("cap_twist")?.abs();
                if !self.released && twist >= CAP_RELEASE_RAD {
                    self.released = true;
                    sim.set_equality("cap_thread", false)?;
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// The outcome at the end of the trial.
    pub fn outcome(&self, sim: &Sim) -> Result<Outcome> {
        let task = self.setup.task;
        match task {
            Task::Cups if self.others_lifted => return Ok(Outcome::LiftedStack),
            Task::Cap if self.bottle_lifted => return Ok(Outcome::BottleLifted),
            _ => {}
        }
        if self.crushed {
            return Ok(Outcome::Crushed);
        }
        if !self.lifted_once {
            return Ok(Outcome::NotLifted);
        }
        let p = sim.body_pose(task.grasped_body())?.translation.vector;
        let g = self.setup.goal_xy;
        let off_goal = ((p.x - g[0]).powi(2) + (p.y - g[1]).powi(2)).sqrt();
        let rest = self.start[0].1;
        Ok(match task {
            Task::Cap => {
                if sim.joint_position("cap_lift")? > 0.03 {
                    Outcome::Success
                } else {
                    Outcome::Dropped
                }
            }
            Task::Cups => {
                let moved = ((p.x - rest.x).powi(2) + (p.y - rest.y).powi(2)).sqrt();
                let on_table = p.z < self.setup.table_top_m + 0.05;
                if moved > 0.06 && on_table {
                    Outcome::Success
                } else if on_table {
                    Outcome::Dropped
                } else {
                    Outcome::Misplaced
                }
            }
            _ => {
                let (radius, floor) = match task {
                    Task::Egg => (POT_RADIUS_M - 0.01, self.setup.table_top_m),
                    _ => (
                        PLATE_RADIUS_M - 0.01,
                        self.setup.table_top_m + 2.0 * PLATE_HALF_H_M,
                    ),
                };
                let resting = p.z - floor < object_half(task).1 + 0.02;
                if off_goal < radius && resting {
                    Outcome::Success
                } else if resting || p.z < self.setup.table_top_m + 0.1 {
                    Outcome::Dropped
                } else {
                    Outcome::Misplaced
                }
            }
        })
    }
}

/// What the hand does from a waypoint on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Grip {
    /// Open wide.
    Open,
    /// Close and squeeze with this finger force, N.
    Squeeze(f64),
}

/// A scripted way through a task: TCP poses (world frame) at times, and the grip from each on.
#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    /// (time s, TCP pose, grip on the way to this waypoint), times increasing.
    pub waypoints: Vec<(f64, Isometry3<f64>, Grip)>,
}

/// How the scripted demonstrator varies between demos.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    /// Duration scale noise, as a fraction (0.15: each segment 0.85-1.15x).
    pub timing: f64,
    /// Waypoint jitter, metres (standard deviation).
    pub jitter_m: f64,
    /// Squeeze force, N: `None` draws from the task's safe window.
    pub force_n: Option<f64>,
}

impl Default for Style {
    fn default() -> Self {
        Self {
            timing: 0.15,
            jitter_m: 0.003,
            force_n: None,
        }
    }
}

impl Script {
    /// The demonstrator's way through `setup`, starting at `start` (the TCP's pose; its
    /// rotation is kept, but for the cap's twist).
    pub fn demonstrate(setup: &TaskSetup, start: &Isometry3<f64>, style: Style, seed: u64) -> Self {
        let mut r = Rng::new(seed.wrapping_add(0x5EED));
        let (lo, hi) = setup.task.safe_force_n();
        let force = style.force_n.unwrap_or_else(|| r.range(lo, hi));
        let rot = start.rotation;
        let mut t = 0.0;
        let mut w = vec![(0.0, *start, Grip::Open)];
        let mut add =
            |r: &mut Rng, dur: f64, p: Vector3<f64>, rot: UnitQuaternion<f64>, g: Grip| {
                t += dur * (1.0 + style.timing * r.range(-1.0, 1.0));
                let j = Vector3::new(r.gauss(), r.gauss(), r.gauss() * 0.5) * style.jitter_m;
                w.push((t, Isometry3::from_parts(Translation3::from(p + j), rot), g));
            };
        let grasp = setup.grasp_point();
        let above = grasp + Vector3::new(0.0, 0.0, 0.1);
        add(&mut r, 1.8, above, rot, Grip::Open);
        add(&mut r, 1.0, grasp, rot, Grip::Open);
        // hold still while closing
        add(&mut r, 0.8, grasp, rot, Grip::Squeeze(force));
        match setup.task {
            Task::Cap => {
                // twist about the cap's axis: the hand's offset from it turns along
                let held = w.last().map_or(grasp, |x| x.1.translation.vector);
                let mut p = held;
                let mut turned = rot;
                for k in 1..=3 {
                    let turn = UnitQuaternion::from_axis_angle(
                        &Vector3::z_axis(),
                        -CAP_TWIST_RAD * k as f64 / 3.0,
                    );
                    p = grasp + turn * (held - grasp);
                    turned = turn * rot;
                    t += 0.55 * (1.0 + style.timing * r.range(-1.0, 1.0));
                    w.push((
                        t,
                        Isometry3::from_parts(Translation3::from(p), turned),
                        Grip::Squeeze(force),
                    ));
                }
                let up = Isometry3::from_parts(
                    Translation3::from(p + Vector3::new(0.0, 0.0, 0.12)),
                    turned,
                );
                t += 1.0 + style.timing * r.range(-1.0, 1.0);
                w.push((t, up, Grip::Squeeze(force)));
                w.push((t + 0.8, up, Grip::Squeeze(force)));
            }
            _ => {
                let lift = grasp + Vector3::new(0.0, 0.0, 0.12);
                add(&mut r, 1.0, lift, rot, Grip::Squeeze(force));
                let release = setup.release_point();
                let over = Vector3::new(release.x, release.y, lift.z);
                add(&mut r, 1.6, over, rot, Grip::Squeeze(force));
                add(&mut r, 1.0, release, rot, Grip::Squeeze(force));
                add(&mut r, 0.3, release, rot, Grip::Open);
                add(&mut r, 0.6, release, rot, Grip::Open);
                add(
                    &mut r,
                    0.8,
                    release + Vector3::new(0.0, 0.0, 0.1),
                    rot,
                    Grip::Open,
                );
            }
        }
        Script { waypoints: w }
    }

    /// Length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.waypoints.last().map_or(0.0, |w| w.0)
    }

    /// The TCP pose (minimum-jerk between waypoints) and the grip at `t_s`.
    pub fn at(&self, t_s: f64) -> (Isometry3<f64>, Grip) {
        let w = &self.waypoints;
        let i = w.partition_point(|x| x.0 <= t_s);
        if i == 0 {
            return (w[0].1, w[0].2);
        }
        if i >= w.len() {
            let l = w[w.len() - 1];
            return (l.1, l.2);
        }
        let (t0, p0, _) = w[i - 1];
        let (t1, p1, g1) = w[i];
        let s = ((t_s - t0) / (t1 - t0).max(1e-9)).clamp(0.0, 1.0);
        let s = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let pos = p0.translation.vector.lerp(&p1.translation.vector, s);
        let rot = p0.rotation.slerp(&p1.rotation, s);
        // a segment's grip is its end's: close while holding still, open on arrival
        (Isometry3::from_parts(Translation3::from(pos), rot), g1)
    }
}

/// A disturbance during a trial (the paper's test on the bag of chips), applied by the
/// simulator as a person's hand would.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Disturbance {
    /// Someone holds the object down (3 N) for a second once the gripper starts closing.
    HoldDown,
    /// Someone presses on the held object from above (4 N) for a second, half a second after
    /// the lift.
    Press,
    /// The object is turned by 25 degrees about the vertical before the trial starts.
    Reorient,
}

impl Disturbance {
    /// All three.
    pub const ALL: [Disturbance; 3] = [
        Disturbance::HoldDown,
        Disturbance::Press,
        Disturbance::Reorient,
    ];

    /// From its name (`hold`, `press`, `reorient`).
    pub fn parse(s: &str) -> std::result::Result<Self, String> {
        match s {
            "hold" => Ok(Disturbance::HoldDown),
            "press" => Ok(Disturbance::Press),
            "reorient" => Ok(Disturbance::Reorient),
            _ => Err(format!("disturbance {s:?}: use hold, press or reorient")),
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Disturbance::HoldDown => "hold",
            Disturbance::Press => "press",
            Disturbance::Reorient => "reorient",
        }
    }
}

impl std::fmt::Display for Disturbance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
