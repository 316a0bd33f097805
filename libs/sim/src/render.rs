//! Offscreen rendering at camera rate on the CPU (EGL, Mesa's llvmpipe): a render model whose
//! meshes are simplified copies of the physics model's (same bodies, joints and cameras, so the
//! physics state maps onto it one to one), drawn with its own state; and a camera whose scene
//! did not move since its last frame gives that frame again instead of drawing it.
//!
//! Measured (docs/performance.md, "Simulator rendering"): llvmpipe's cost per frame here is
//! mostly per-vertex work (with the model's meshes a 160x120 frame cost 70% of a 640x480 one,
//! and llvmpipe's thread count changed nothing), and the Panda's visual meshes have 133 000
//! triangles. The cameras are drawn in turn from one context, on one core: the other is left to
//! the physics and the perception nodes.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use mujoco_rs::wrappers::mj_auxiliary::MjVfs;

use feelforce_schemas::Pixels;

use crate::{Result, SimError};

/// The name of the render model's MJCF in its virtual file system.
const RENDER_XML: &str = "feelforce_render.xml";

/// The pose of everything that moves, copied from the physics to each render thread.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Pose {
    pub qpos: Vec<f64>,
    pub mocap_pos: Vec<[f64; 3]>,
    pub mocap_quat: Vec<[f64; 4]>,
}

impl Pose {
    pub(crate) fn of(data: &MjData<Arc<MjModel>>) -> Self {
        Self {
            qpos: data.qpos().to_vec(),
            mocap_pos: data.mocap_pos().to_vec(),
            mocap_quat: data.mocap_quat().to_vec(),
        }
    }
}

/// The order of a frame's colour channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channels {
    /// Red, green, blue (what OpenGL reads).
    Rgb,
    /// Blue, green, red (OpenCV's and the camera source's order).
    Bgr,
}

/// A camera's last frame: the pose and channel order it was drawn at.
type LastFrame = (Arc<Pose>, Channels, Pixels);

/// Mesh and texture files by name.
type Files = Arc<Vec<(String, Vec<u8>)>>;

/// The renderer: one offscreen context and the render model's own state, and each camera's
/// last frame.
pub(crate) struct Renderers {
    data: MjData<Arc<MjModel>>,
    renderer: MjRenderer,
    cameras: Vec<usize>,
    last: Vec<Option<LastFrame>>,
    /// Frames drawn and frames given again unchanged, over all cameras.
    pub drawn: u64,
    pub reused: u64,
}

impl Renderers {
    /// An offscreen renderer of `model`'s cameras (ids).
    pub(crate) fn start(
        model: Arc<MjModel>,
        cameras: &[usize],
        (w, h): (u32, u32),
    ) -> Result<Self> {
        let renderer = MjRenderer::builder()
            .width(w)
            .height(h)
            .build(&model)
            .map_err(|e| SimError::Render(format!("{e:?}")))?;
        Ok(Self {
            data: MjData::new(model),
            renderer,
            cameras: cameras.to_vec(),
            last: vec![None; cameras.len()],
            drawn: 0,
            reused: 0,
        })
    }

    /// Renders the cameras at the positions `which` of the camera list (all when empty) at
    /// `pose`, one after the other, frames in that order.
    pub(crate) fn render(
        &mut self,
        pose: Pose,
        which: &[usize],
        channels: Channels,
    ) -> Result<Vec<Pixels>> {
        let err = |e: &dyn std::fmt::Debug| SimError::Render(format!("{e:?}"));
        let pose = Arc::new(pose);
        let chosen: Vec<usize> = if which.is_empty() {
            (0..self.cameras.len()).collect()
        } else {
            which.to_vec()
        };
        let n = (self.data.qpos().len(), self.data.mocap_pos().len());
        if (pose.qpos.len(), pose.mocap_pos.len()) != n {
            return Err(SimError::Render(format!(
                "the render model has {} positions and {} mocap bodies, the physics {} and {}",
                n.0,
                n.1,
                pose.qpos.len(),
                pose.mocap_pos.len()
            )));
        }
        let mut posed = false;
        let mut out = Vec::with_capacity(chosen.len());
        for i in chosen {
            if let Some((p, c, rgb)) = &self.last[i]
                && **p == *pose
                && *c == channels
            {
                self.reused += 1;
                out.push(rgb.clone());
                continue;
            }
            if !posed {
                self.data.qpos_mut().copy_from_slice(&pose.qpos);
                self.data.mocap_pos_mut().copy_from_slice(&pose.mocap_pos);
                self.data.mocap_quat_mut().copy_from_slice(&pose.mocap_quat);
                self.data.forward_kinematics();
                posed = true;
            }
            self.renderer
                .set_camera(MjvCamera::new_fixed(self.cameras[i]));
            self.renderer
                .sync_data(&mut self.data)
                .map_err(|e| err(&e))?;
            self.renderer.render().map_err(|e| err(&e))?;
            let mut px = self
                .renderer
                .rgb_flat()
                .ok_or_else(|| SimError::Render("the renderer gave no RGB buffer".into()))?
                .to_vec();
            if channels == Channels::Bgr {
                for p in px.chunks_exact_mut(3) {
                    p.swap(0, 2);
                }
            }
            let px = Pixels::from(px);
            self.last[i] = Some((pose.clone(), channels, px.clone()));
            self.drawn += 1;
            out.push(px);
        }
        Ok(out)
    }
}

/// An OBJ mesh reduced to `ratio` of its triangles (at least 64), positions and texture
/// coordinates kept, normals left for MuJoCo to compute (its default excludes faces at sharp
/// angles, so the CAD meshes' edges stay sharp). Faces with more than three corners are split
/// into fans; `mtllib`/`usemtl` lines are dropped (MuJoCo's materials come from the MJCF).
pub fn simplify_obj(text: &str, ratio: f32) -> std::result::Result<String, String> {
    let mut pos: Vec<[f32; 3]> = Vec::new();
    let mut uv: Vec<[f32; 2]> = Vec::new();
    // unified vertices: (position index, texture index or usize::MAX)
    let mut key_of: HashMap<(usize, usize), u32> = HashMap::new();
    let mut verts: Vec<(usize, usize)> = Vec::new();
    let mut indices: Vec<u32> = Vec::new();
    let num = |s: Option<&str>, line: usize| -> std::result::Result<f32, String> {
        s.and_then(|s| s.parse::<f32>().ok())
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("line {line}: a number is missing or malformed"))
    };
    for (ln, line) in text.lines().enumerate() {
        let ln = ln + 1;
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => pos.push([
                num(it.next(), ln)?,
                num(it.next(), ln)?,
                num(it.next(), ln)?,
            ]),
            Some("vt") => uv.push([num(it.next(), ln)?, num(it.next(), ln)?]),
            Some("f") => {
                let mut corners = Vec::new();
                for c in it {
                    let mut parts = c.split('/');
                    let resolve =
                        |s: Option<&str>, n: usize| -> std::result::Result<usize, String> {
                            let i: i64 = s
                                .filter(|s| !s.is_empty())
                                .ok_or_else(|| format!("line {ln}: a face corner has no index"))?
                                .parse()
                                .map_err(|_| format!("line {ln}: a face index is not a number"))?;
                            let i = if i < 0 { n as i64 + i } else { i - 1 };
                            usize::try_from(i)
                                .ok()
                                .filter(|&i| i < n)
                                .ok_or_else(|| format!("line {ln}: face index {i} out of range"))
                        };
                    let p = resolve(parts.next(), pos.len())?;
                    let t = match parts.next() {
                        Some(s) if !s.is_empty() => resolve(Some(s), uv.len())?,
                        _ => usize::MAX,
                    };
                    let next = verts.len() as u32;
                    let id = *key_of.entry((p, t)).or_insert(next);
                    if id == next {
                        verts.push((p, t));
                    }
                    corners.push(id);
                }
                if corners.len() < 3 {
                    return Err(format!("line {ln}: a face with fewer than 3 corners"));
                }
                for k in 1..corners.len() - 1 {
                    indices.extend_from_slice(&[corners[0], corners[k], corners[k + 1]]);
                }
            }
            _ => {}
        }
    }
    if indices.is_empty() {
        return Err("no faces".into());
    }
    let vpos: Vec<[f32; 3]> = verts.iter().map(|&(p, _)| pos[p]).collect();
    let tris = indices.len() / 3;
    let target = ((tris as f32 * ratio.clamp(0.0, 1.0)) as usize).max(64.min(tris)) * 3;
    let kept = if target >= indices.len() {
        indices
    } else {
        meshopt::simplify_decoder(
            &indices,
            &vpos,
            target,
            1.0, // no error bound: the triangle count decides
            meshopt::SimplifyOptions::None,
            None,
        )
    };
    // write only the vertices still used
    let mut new_id: HashMap<u32, usize> = HashMap::new();
    let mut order = Vec::new();
    for &i in &kept {
        let n = new_id.len();
        new_id.entry(i).or_insert_with(|| {
            order.push(i);
            n
        });
    }
    let textured = verts.iter().all(|&(_, t)| t != usize::MAX);
    let mut out = String::with_capacity(order.len() * 60 + kept.len() * 12);
    use std::fmt::Write as _;
    for &i in &order {
        let p = vpos[i as usize];
        let _ = writeln!(out, "v {} {} {}", p[0], p[1], p[2]);
    }
    if textured {
        for &i in &order {
            let t = uv[verts[i as usize].1];
            let _ = writeln!(out, "vt {} {}", t[0], t[1]);
        }
    }
    for f in kept.chunks_exact(3) {
        let [a, b, c] = [f[0], f[1], f[2]].map(|i| new_id[&i] + 1);
        if textured {
            let _ = writeln!(out, "f {a}/{a} {b}/{b} {c}/{c}");
        } else {
            let _ = writeln!(out, "f {a} {b} {c}");
        }
    }
    Ok(out)
}

/// The simplified mesh files of an assets folder at a ratio, made once per process.
fn simplified_files(dir: &Path, ratio: f32) -> Result<Files> {
    type Cache = Mutex<HashMap<(PathBuf, u32), Files>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let key = (dir.to_path_buf(), ratio.to_bits());
    let cache = CACHE.get_or_init(Default::default);
    if let Some(f) = cache.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
        return Ok(f.clone());
    }
    let mut files = Vec::new();
    let entries =
        std::fs::read_dir(dir).map_err(|e| SimError::Assets(format!("{}: {e}", dir.display())))?;
    for e in entries {
        let e = e.map_err(|e| SimError::Assets(format!("{}: {e}", dir.display())))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let path = e.path();
        let lower = name.to_ascii_lowercase();
        let read = || {
            std::fs::read(&path).map_err(|e| SimError::Assets(format!("{}: {e}", path.display())))
        };
        if lower.ends_with(".obj") {
            let text = String::from_utf8(read()?)
                .map_err(|_| SimError::Assets(format!("{}: not UTF-8 text", path.display())))?;
            let small = simplify_obj(&text, ratio)
                .map_err(|e| SimError::Assets(format!("{}: {e}", path.display())))?;
            files.push((name, small.into_bytes()));
        } else if [".png", ".stl", ".msh"].iter().any(|x| lower.ends_with(x)) {
            files.push((name, read()?));
        }
    }
    let files = Arc::new(files);
    cache
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(key, files.clone());
    Ok(files)
}

/// Compiles the render model: `xml` (the scene written with no mesh or texture folder) with the
/// assets folder's meshes simplified to `ratio`, from a virtual file system.
pub(crate) fn render_model(xml: &str, assets_dir: &Path, ratio: f32) -> Result<MjModel> {
    let files = simplified_files(assets_dir, ratio)?;
    let mut vfs = MjVfs::new();
    let vfs_err = |what: &str, e: &dyn std::fmt::Debug| {
        SimError::Model(format!("render model, adding {what}: {e:?}"))
    };
    for (name, bytes) in files.iter() {
        vfs.add_from_buffer(name, bytes)
            .map_err(|e| vfs_err(name, &e))?;
    }
    vfs.add_from_buffer(RENDER_XML, xml.as_bytes())
        .map_err(|e| vfs_err(RENDER_XML, &e))?;
    MjModel::from_xml_vfs(RENDER_XML, &vfs)
        .map_err(|e| SimError::Model(format!("render model: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> String {
        // an n x n grid of quads on z = 0, with texture coordinates
        let mut s = String::from("mtllib x.mtl\n");
        for j in 0..=n {
            for i in 0..=n {
                s += &format!(
                    "v {} {} 0\nvt {} {}\n",
                    i,
                    j,
                    i as f32 / n as f32,
                    j as f32 / n as f32
                );
            }
        }
        for j in 0..n {
            for i in 0..n {
                let a = j * (n + 1) + i + 1;
                let (b, c, d) = (a + 1, a + n + 2, a + n + 1);
                s += &format!("f {a}/{a} {b}/{b} {c}/{c} {d}/{d}\n");
            }
        }
        s
    }

    #[test]
    fn simplified_mesh_has_fewer_triangles_and_the_same_extent() {
        let src = grid(40); // 3200 triangles
        let out = simplify_obj(&src, 0.1).unwrap();
        let faces = out.lines().filter(|l| l.starts_with("f ")).count();
        assert!((2..=320).contains(&faces), "{faces} faces");
        let xs: Vec<f32> = out
            .lines()
            .filter(|l| l.starts_with("v "))
            .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
            .collect();
        let (lo, hi) = xs
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        assert_eq!((lo, hi), (0.0, 40.0), "the border is kept");
        assert!(out.lines().any(|l| l.starts_with("vt ")));
        assert!(!out.contains("mtllib"));
    }

    #[test]
    fn ratio_one_keeps_every_triangle() {
        let out = simplify_obj(&grid(4), 1.0).unwrap();
        assert_eq!(out.lines().filter(|l| l.starts_with("f ")).count(), 32);
    }

    #[test]
    fn malformed_obj_is_an_error_naming_the_line() {
        let e = simplify_obj("v 0 0 0\nv 1 0 0\nf 1 2 9\n", 0.5).unwrap_err();
        assert!(e.contains("line 3") && e.contains("out of range"), "{e}");
        let e = simplify_obj("v 0 nan 0\n", 0.5).unwrap_err();
        assert!(e.contains("line 1"), "{e}");
        assert!(simplify_obj("", 0.5).unwrap_err().contains("no faces"));
    }
}
