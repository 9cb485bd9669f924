//! The virtual D435i: depth (z16, millimetres) and aligned RGB by rasterising the scene's
//! triangles through the camera model, with the RealSense error model.
//!
//! Rasterising the flex triangles ourselves (rather than MuJoCo's OpenGL renderer through EGL or
//! OSMesa) needs no GL stack on a headless machine, is bit-identical run to run and machine to
//! machine, and costs a few milliseconds for the scene's ~2 000 triangles at 640×480 (see
//! `cargo bench -p garmentflow-sim`).
//!
//! Depth noise: σ(z) = z²·s/(f·b) (s: sub-pixel accuracy, f: focal length in pixels, b: baseline),
//! ≈ 1 mm at 0.5 m for the D435i; a pixel whose neighbour is nearer by more than
//! `edge_hole_step` is lost (depth 0), as stereo matching loses occluded edges.

use garmentflow_types::{CameraModel, TaggedPoint};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};

use crate::cell::SimCell;
use crate::world::{CellLayout, DepthNoise};
use garmentflow_types::rng::Rng;

/// A triangle in the base frame with its colour.
#[derive(Debug, Clone, Copy)]
pub struct Triangle {
    /// Corners, base frame.
    pub corners: [Vector3<f64>; 3],
    /// Base colour, RGB.
    pub colour: [u8; 3],
    /// Drawn this much nearer than it is, metres: the cloth's layers lie within a few
    /// millimetres of each other (and interpenetrate: no self-collision), so the band is drawn
    /// over the front panel and the front over the back, as their stacking order says.
    pub bias: f64,
}

/// One rendered frame: depth in raw units (`depth_scale` metres each, 0: no data) and RGB.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major raw depth.
    pub depth: Vec<u16>,
    /// Row-major RGB, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Where each garment's tagged region centre appears, in garment order.
    pub tags: Vec<TaggedPoint>,
}

/// A tag hidden by a surface nearer than its own depth by more than this is not visible, metres
/// (the region band is drawn a few millimetres proud, so a visible tag is within that of itself).
pub const TAG_OCCLUSION: f64 = 0.01;

/// Projects garment `g`'s tag through the camera; `metric` is the frame's noise-free depth.
pub fn tag_point(cell: &SimCell, g: usize, metric: &[f64]) -> TaggedPoint {
    let camera = &cell.layout.camera;
    let to_camera = base_to_camera(camera);
    let tag = cell.garments()[g].placed.mesh.tag;
    let p = to_camera * Point3::from(drawn_vertices(cell, g)[tag]);
    if p.z <= 0.0 {
        return TaggedPoint { u: -1.0, v: -1.0, visible: false };
    }
    let (u, v) = (camera.fx * p.x / p.z + camera.cx, camera.fy * p.y / p.z + camera.cy);
    let (w, h) = (camera.width as f64, camera.height as f64);
    let inside = u >= 0.0 && v >= 0.0 && u < w && v < h;
    let visible = inside && {
        let seen = metric[v.round().min(h - 1.0) as usize * camera.width as usize + u.round().min(w - 1.0) as usize];
        seen > 0.0 && seen >= p.z - TAG_OCCLUSION
    };
    TaggedPoint { u, v, visible }
}

/// Colours of the scene.
pub mod colours {
    use crate::garment::Region;

    /// Garment cloth (white).
    pub const CLOTH: [u8; 3] = [232, 232, 228];
    /// A collar band: the blue paint of the paper's collars (inside `config/regions/collar.yaml`'s
    /// `tag_colour`).
    pub const COLLAR: [u8; 3] = [30, 60, 205];
    /// A waistband: green paint (inside `config/regions/waistband.yaml`'s `tag_colour`), so that
    /// the two regions' labels never mix.
    pub const WAISTBAND: [u8; 3] = [40, 170, 60];

    /// The paint of a region's band.
    pub fn region(region: Region) -> [u8; 3] {
        match region {
            Region::Collar => COLLAR,
            Region::Waistband => WAISTBAND,
        }
    }
    /// Table top.
    pub const TABLE: [u8; 3] = [150, 120, 90];
    /// Floor.
    pub const FLOOR: [u8; 3] = [90, 90, 90];
    /// Peg.
    pub const PEG: [u8; 3] = [70, 70, 70];
    /// Gripper.
    pub const GRIPPER: [u8; 3] = [40, 40, 40];
    /// Arm links.
    pub const ARM: [u8; 3] = [180, 180, 190];
}

fn quad(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>, d: Vector3<f64>, colour: [u8; 3], out: &mut Vec<Triangle>) {
    out.push(Triangle { corners: [a, b, c], colour, bias: 0.0 });
    out.push(Triangle { corners: [a, c, d], colour, bias: 0.0 });
}

/// The six faces of a box of half-sizes `half` at `pose`.
pub fn box_triangles(pose: &Isometry3<f64>, half: [f64; 3], colour: [u8; 3], out: &mut Vec<Triangle>) {
    let corner = |sx: f64, sy: f64, sz: f64| (pose * Point3::new(sx * half[0], sy * half[1], sz * half[2])).coords;
    let c: Vec<Vector3<f64>> = (0..8)
        .map(|k| {
            corner(
                if k & 1 == 0 { -1.0 } else { 1.0 },
                if k & 2 == 0 { -1.0 } else { 1.0 },
                if k & 4 == 0 { -1.0 } else { 1.0 },
            )
        })
        .collect();
    for [a, b, cc, d] in [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]] {
        quad(c[a], c[b], c[cc], c[d], colour, out);
    }
}

/// A closed cylinder from `a` to `b` of radius `r`.
pub fn cylinder_triangles(a: Vector3<f64>, b: Vector3<f64>, r: f64, colour: [u8; 3], out: &mut Vec<Triangle>) {
    let axis = b - a;
    if axis.norm() < 1e-9 {
        return;
    }
    let w = axis.normalize();
    let helper = if w.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = w.cross(&helper).normalize();
    let v = w.cross(&u);
    const SIDES: usize = 12;
    let ring = |k: usize| {
        let t = k as f64 / SIDES as f64 * std::f64::consts::TAU;
        (u * t.cos() + v * t.sin()) * r
    };
    for k in 0..SIDES {
        let (p, q) = (ring(k), ring(k + 1));
        quad(a + p, a + q, b + q, b + p, colour, out);
        out.push(Triangle { corners: [a, a + p, a + q], colour, bias: 0.0 });
        out.push(Triangle { corners: [b, b + p, b + q], colour, bias: 0.0 });
    }
}

/// Every triangle of the scene as the camera would see it now: [`fixed_triangles`], then
/// [`moving_triangles`].
pub fn scene_triangles(cell: &SimCell) -> Vec<Triangle> {
    let mut out = fixed_triangles(&cell.layout);
    moving_triangles(cell, &mut out);
    out
}

/// The triangles that never move (floor, table, peg): drawn first, so a [`Raster`] draws them
/// once per camera.
pub fn fixed_triangles(layout: &CellLayout) -> Vec<Triangle> {
    let mut out = Vec::new();
    let t = &layout.table;
    let z = t.z;
    // The floor, far below, and the table top.
    let floor = z - 0.72;
    let big = 4.0;
    quad(
        Vector3::new(-big, -big, floor),
        Vector3::new(big, -big, floor),
        Vector3::new(big, big, floor),
        Vector3::new(-big, big, floor),
        colours::FLOOR,
        &mut out,
    );
    let centre = Isometry3::translation(t.centre[0], t.centre[1], z - 0.02);
    box_triangles(&centre, [t.size[0] / 2.0, t.size[1] / 2.0, 0.02], colours::TABLE, &mut out);
    // The peg.
    let (rod_a, rod_b) = layout.rod();
    let p = &layout.peg;
    let post = Isometry3::translation(p.post[0], p.post[1], z + p.height / 2.0);
    box_triangles(&post, [p.radius, p.radius, p.height / 2.0], colours::PEG, &mut out);
    let rod = Isometry3::translation((rod_a[0] + rod_b[0]) / 2.0, rod_a[1], rod_a[2]);
    box_triangles(&rod, [p.rod_length / 2.0, p.radius, p.radius], colours::PEG, &mut out);
    out
}

/// Appends the triangles that move (the arm, the gripper, the garments) as they are now.
pub fn moving_triangles(cell: &SimCell, out: &mut Vec<Triangle>) {
    let layout = &cell.layout;
    // The arm: a cylinder between consecutive joint frames, the gripper's palm and fingers.
    let frames = cell.arm.frames(&cell.joints());
    let mut previous = Vector3::zeros();
    for f in frames.iter() {
        let o = f.translation.vector;
        cylinder_triangles(previous, o, 0.045, colours::ARM, out);
        previous = o;
    }
    let g = &layout.gripper;
    let flange = cell.flange();
    let palm = g.tool_length - g.finger_length;
    box_triangles(
        &(flange * Translation3::new(0.0, 0.0, palm / 2.0)),
        [g.max_width / 2.0 + 0.015, 0.02, palm / 2.0],
        colours::GRIPPER,
        out,
    );
    let half = cell.gripper_width() / 2.0;
    for sign in [-1.0, 1.0] {
        let x = sign * (half + g.pad[0] / 2.0);
        box_triangles(
            &(flange * Translation3::new(x, 0.0, palm + g.finger_length / 2.0)),
            [g.pad[0] / 2.0, g.pad[1] / 2.0, g.finger_length / 2.0],
            colours::GRIPPER,
            out,
        );
    }
    for (i, garment) in cell.garments().iter().enumerate() {
        let v = drawn_vertices(cell, i);
        let mesh = &garment.placed.mesh;
        let paint = colours::region(garment.placed.spec.cut.region());
        for (k, tri) in mesh.triangles.iter().enumerate() {
            let (colour, bias) = if mesh.region_triangle[k] {
                (paint, 0.004)
            } else {
                (colours::CLOTH, if tri.iter().any(|&j| mesh.vertices[j][2] > 0.0) { 0.002 } else { 0.0 })
            };
            out.push(Triangle { corners: tri.map(|j| Vector3::from(v[j])), colour, bias });
        }
    }
}

/// Garment `g`'s vertices as drawn: the flex's, with the region band's raised by the layout's
/// `region_relief` along its camera-facing normal. The flex is a zero-thickness sheet, so a
/// band sewn flat on it lies flush with the body in depth, where a real collar (several plies,
/// interfaced, rolled over its stand) stands proud of it; the relief draws that top surface.
/// The physics is untouched: fingers meet the flex.
pub fn drawn_vertices(cell: &SimCell, g: usize) -> Vec<[f64; 3]> {
    let mut v = cell.vertices(g);
    let relief = cell.layout.region_relief;
    if relief <= 0.0 {
        return v;
    }
    let mesh = &cell.garments()[g].placed.mesh;
    let eye = Vector3::from(cell.layout.camera.extrinsics.translation);
    let mut normals = vec![Vector3::zeros(); v.len()];
    for (tri, _) in mesh.triangles.iter().zip(&mesh.region_triangle).filter(|(_, &r)| r) {
        let [a, b, c] = tri.map(|j| Vector3::from(v[j]));
        let mut n = (b - a).cross(&(c - a));
        if n.dot(&(eye - a)) < 0.0 {
            n = -n; // the side the camera sees
        }
        for &j in tri {
            normals[j] += n;
        }
    }
    for (j, n) in normals.iter().enumerate() {
        if let Some(n) = n.try_normalize(1e-12) {
            let p = Vector3::from(v[j]) + n * relief;
            v[j] = [p.x, p.y, p.z];
        }
    }
    v
}

/// The base frame seen from the camera: the inverse of its extrinsics.
fn base_to_camera(camera: &CameraModel) -> Isometry3<f64> {
    let e = &camera.extrinsics;
    Isometry3::from_parts(Translation3::from(e.translation), e.rotation).inverse()
}

/// Rasterises `triangles` through `camera`: nearest surface per pixel, Lambert-shaded colour.
/// Depth is noise-free, in metres (0: nothing).
pub fn rasterise(camera: &CameraModel, triangles: &[Triangle]) -> (Vec<f64>, Vec<u8>) {
    let mut picture = Picture::empty(camera);
    picture.draw(camera, &base_to_camera(camera), triangles, None);
    picture.finish();
    (picture.depth, picture.rgb)
}

/// One camera's picture, drawn frame after frame into the same buffers, with the scene's
/// [`fixed_triangles`] rasterised once: the moving triangles drawn over a copy of that give
/// the same picture as [`rasterise`] of the whole scene, bit for bit (triangles are drawn in
/// order, each pixel keeping the nearest, and the fixed ones come first), without redrawing
/// the floor and table, which cover the whole image, or allocating a frame's buffers anew.
#[derive(Debug, Clone)]
pub struct Raster {
    camera: CameraModel,
    to_camera: Isometry3<f64>,
    fixed: Picture,
    now: Picture,
    /// Per row, the columns the last frame's moving triangles may have drawn on (`lo > hi`:
    /// none): only those are put back from the fixed picture before the next frame.
    dirty: Vec<(usize, usize)>,
}

impl Raster {
    /// The fixed part of the picture through `camera`, drawn once.
    pub fn new(camera: &CameraModel, fixed: &[Triangle]) -> Self {
        let to_camera = base_to_camera(camera);
        let mut picture = Picture::empty(camera);
        picture.draw(camera, &to_camera, fixed, None);
        // Depth is only written while drawing (the nearest test reads `order`), so the
        // fixed picture's empty pixels can hold their final 0 already.
        picture.finish();
        let dirty = vec![CLEAN; camera.height as usize];
        Self { camera: camera.clone(), to_camera, now: picture.clone(), fixed: picture, dirty }
    }

    /// `moving` drawn over the fixed picture: metric depth (0: nothing) and RGB, row-major.
    pub fn draw(&mut self, moving: &[Triangle]) -> (&[f64], &[u8]) {
        let w = self.camera.width as usize;
        for (v, span) in self.dirty.iter_mut().enumerate() {
            let (lo, hi) = std::mem::replace(span, CLEAN);
            if lo <= hi {
                let (a, b) = (v * w + lo, v * w + hi + 1);
                self.now.depth[a..b].copy_from_slice(&self.fixed.depth[a..b]);
                self.now.order[a..b].copy_from_slice(&self.fixed.order[a..b]);
                self.now.rgb[3 * a..3 * b].copy_from_slice(&self.fixed.rgb[3 * a..3 * b]);
            }
        }
        self.now.draw(&self.camera, &self.to_camera, moving, Some(&mut self.dirty));
        (&self.now.depth, &self.now.rgb)
    }
}

/// A row nothing was drawn on.
const CLEAN: (usize, usize) = (usize::MAX, 0);

/// Depth, the depth order (depth less each triangle's bias) and colour, per pixel.
#[derive(Debug, Clone)]
struct Picture {
    depth: Vec<f64>,
    order: Vec<f64>,
    rgb: Vec<u8>,
}

impl Picture {
    fn empty(camera: &CameraModel) -> Self {
        let n = camera.width as usize * camera.height as usize;
        Self { depth: vec![f64::INFINITY; n], order: vec![f64::INFINITY; n], rgb: vec![0u8; n * 3] }
    }

    /// Pixels nothing was drawn on get depth 0.
    fn finish(&mut self) {
        for d in &mut self.depth {
            if !d.is_finite() {
                *d = 0.0;
            }
        }
    }

    /// Draws `triangles` over what is there; `dirty`, if given, widens each row's span to the
    /// columns tested on it.
    fn draw(
        &mut self,
        camera: &CameraModel,
        to_camera: &Isometry3<f64>,
        triangles: &[Triangle],
        mut dirty: Option<&mut [(usize, usize)]>,
    ) {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let (depth, order, rgb) = (&mut self.depth, &mut self.order, &mut self.rgb);
        for tri in triangles {
            let Some(Projected { s, inv_z, area, inv_area, colour }) = project(camera, to_camera, tri) else {
                continue;
            };
            let u0 = s.iter().map(|p| p.0).fold(f64::MAX, f64::min).ceil().max(0.0) as usize;
            let u1 = s.iter().map(|p| p.0).fold(f64::MIN, f64::max).floor().min((w - 1) as f64);
            let v0 = s.iter().map(|p| p.1).fold(f64::MAX, f64::min).ceil().max(0.0) as usize;
            let v1 = s.iter().map(|p| p.1).fold(f64::MIN, f64::max).floor().min((h - 1) as f64);
            if u1 < 0.0 || v1 < 0.0 {
                continue;
            }
            let (u1, v1) = (u1 as usize, v1 as usize);
            let edges = [(s[1], s[2]), (s[2], s[0]), (s[0], s[1])];
            for v in v0..=v1 {
                let Some((first, last)) = row_span(&edges, area, v as f64, u0, u1) else { continue };
                if let Some(dirty) = dirty.as_deref_mut() {
                    let span = &mut dirty[v];
                    *span = (span.0.min(first), span.1.max(last));
                }
                for u in first..=last {
                    let Some(z) = depth_at(&s, &inv_z, inv_area, u as f64, v as f64) else { continue };
                    let k = v * w + u;
                    if z - tri.bias < order[k] {
                        order[k] = z - tri.bias;
                        depth[k] = z;
                        rgb[3 * k..3 * k + 3].copy_from_slice(&colour);
                    }
                }
            }
        }
    }
}

/// A triangle through the camera: screen corners (pixels), inverse depths, signed screen area
/// and its inverse, and the Lambert-shaded colour.
struct Projected {
    s: [(f64, f64); 3],
    inv_z: [f64; 3],
    area: f64,
    inv_area: f64,
    colour: [u8; 3],
}

/// `tri` through the camera, or `None` if it is not drawn: a corner nearer than 5 cm (or
/// behind), or a sliver with no area.
fn project(camera: &CameraModel, to_camera: &Isometry3<f64>, tri: &Triangle) -> Option<Projected> {
    const NEAR: f64 = 0.05;
    let c = tri.corners.map(|p| (to_camera * Point3::from(p)).coords);
    if c.iter().any(|p| p.z <= NEAR) {
        return None;
    }
    let normal = (c[1] - c[0]).cross(&(c[2] - c[0]));
    let n = normal.norm();
    if n < 1e-12 {
        return None;
    }
    // Lambert with the light at the camera.
    let centre = (c[0] + c[1] + c[2]) / 3.0;
    let shade = 0.45 + 0.55 * (normal.dot(&centre).abs() / (n * centre.norm()));
    let colour = tri.colour.map(|x| (x as f64 * shade).round().min(255.0) as u8);
    let s = c.map(|p| (camera.fx * p.x / p.z + camera.cx, camera.fy * p.y / p.z + camera.cy));
    let inv_z = c.map(|p| 1.0 / p.z);
    let area = (s[1].0 - s[0].0) * (s[2].1 - s[0].1) - (s[2].0 - s[0].0) * (s[1].1 - s[0].1);
    if area.abs() < 1e-12 {
        return None;
    }
    Some(Projected { s, inv_z, area, inv_area: 1.0 / area, colour })
}

/// The depth at pixel `(x, y)` of the triangle with screen corners `s`, inverse depths `inv_z`
/// and inverse signed screen area `inv_area` (perspective-correct), or `None` outside it.
#[inline]
fn depth_at(s: &[(f64, f64); 3], inv_z: &[f64; 3], inv_area: f64, x: f64, y: f64) -> Option<f64> {
    let b0 = ((s[1].0 - x) * (s[2].1 - y) - (s[2].0 - x) * (s[1].1 - y)) * inv_area;
    let b1 = ((s[2].0 - x) * (s[0].1 - y) - (s[0].0 - x) * (s[2].1 - y)) * inv_area;
    let b2 = 1.0 - b0 - b1;
    if b0 < 0.0 || b1 < 0.0 || b2 < 0.0 {
        return None;
    }
    Some(1.0 / (b0 * inv_z[0] + b1 * inv_z[1] + b2 * inv_z[2]))
}

/// The columns of row `y` that may lie inside the triangle whose edges are `edges` (signed
/// screen area `area`), within `u0..=u1`: each edge function is linear along a row, so the
/// inside is an interval. It is widened by a pixel on each side and every pixel in it is still
/// tested exactly, so the picture is the same as testing the whole bounding box, in a fraction
/// of the time (the floor and table triangles span most of the image).
fn row_span(edges: &[((f64, f64), (f64, f64)); 3], area: f64, y: f64, u0: usize, u1: usize) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (u0 as f64, u1 as f64);
    for &((ax, ay), (bx, by)) in edges {
        // (ax - x)(by - y) - (bx - x)(ay - y) = slope·x + offset, inside where its sign is area's.
        let slope = (ay - y) - (by - y);
        let offset = ax * (by - y) - bx * (ay - y);
        let (slope, offset) = if area < 0.0 { (-slope, -offset) } else { (slope, offset) };
        if slope.abs() < 1e-6 {
            continue; // nearly level with the row: leave it to the exact test
        }
        let cross = -offset / slope;
        if slope > 0.0 {
            lo = lo.max(cross - 1.0);
        } else {
            hi = hi.min(cross + 1.0);
        }
    }
    if !(lo <= hi) {
        return None;
    }
    Some((lo.ceil().max(u0 as f64) as usize, hi.floor().min(u1 as f64) as usize))
}

/// Applies the D435i error model to metric depth and quantises it to raw units.
pub fn sensor_depth(camera: &CameraModel, noise: &DepthNoise, metric: &[f64], rng: &mut Rng) -> Vec<u16> {
    let mut raw = vec![0u16; metric.len()];
    sensor_depth_into(camera, noise, metric, rng, &mut raw);
    raw
}

/// [`sensor_depth`] written into `raw` (as long as `metric`; every value is written, so it may
/// hold anything before), e.g. straight into the buffer the frame is sent in.
pub fn sensor_depth_into(camera: &CameraModel, noise: &DepthNoise, metric: &[f64], rng: &mut Rng, raw: &mut [u16]) {
    let (w, h) = (camera.width as usize, camera.height as usize);
    // σ = z²·s/(f·b) and metres to raw units, as products (two divisions a pixel fewer)
    let sigma_per_z2 = noise.subpixel / (camera.fx * noise.baseline);
    let per_metre = 1.0 / camera.depth_scale;
    let step = noise.edge_hole_step;
    // Normal samples come in pairs; the second waits for the next pixel that needs one.
    let mut spare: Option<f64> = None;
    for v in 0..h {
        for u in 0..w {
            let k = v * w + u;
            let z = metric[k];
            raw[k] = 0;
            if !(z > 0.0) {
                continue; // nothing there (0), or no depth at all (NaN): a hole
            }
            // An occlusion edge: a neighbour much nearer hides this pixel from one of the two imagers.
            let nearer = |j: usize| metric[j] > 0.0 && z - metric[j] > step;
            let hole = (u > 0 && nearer(k - 1))
                || (u + 1 < w && nearer(k + 1))
                || (v > 0 && nearer(k - w))
                || (v + 1 < h && nearer(k + w));
            if hole {
                continue;
            }
            let normal = spare.take().unwrap_or_else(|| {
                let (a, b) = rng.normal_pair();
                spare = Some(b);
                a
            });
            let noisy = z + z * z * sigma_per_z2 * normal;
            raw[k] = round_non_negative(noisy * per_metre).clamp(1.0, u16::MAX as f64) as u16;
        }
    }
}

/// `x.round()` for 0 ≤ x < 2⁶⁴, bit for bit, without the call into libm that `f64::round` is
/// on baseline x86-64 (a sixth of a frame's noise pass): `x as u64` truncates, and `x - t` is
/// exact. Negative `x` gives 0 and larger ones 2⁶⁴, which the caller's clamp makes the same.
#[inline]
fn round_non_negative(x: f64) -> f64 {
    let t = x as u64 as f64;
    if x - t >= 0.5 {
        t + 1.0
    } else {
        t
    }
}

/// Renders what the camera sees now; `rng` draws the sensor noise.
pub fn render(cell: &SimCell, rng: &mut Rng) -> Frame {
    let camera = &cell.layout.camera;
    let (metric, rgb) = rasterise(camera, &scene_triangles(cell));
    let depth = sensor_depth(camera, &cell.layout.noise, &metric, rng);
    let tags = (0..cell.garments().len()).map(|g| tag_point(cell, g, &metric)).collect();
    Frame { width: camera.width, height: camera.height, depth, rgb, tags }
}

#[cfg(test)]
mod tests {
    use super::*;
    use garmentflow_types::CameraModel;

    /// Every pixel of the image tested with the same per-pixel rule: what the row spans must
    /// reproduce exactly.
    fn rasterise_every_pixel(camera: &CameraModel, triangles: &[Triangle]) -> Vec<f64> {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut depth = vec![0.0; w * h];
        let mut order = vec![f64::INFINITY; w * h];
        let to_camera = base_to_camera(camera);
        for tri in triangles {
            let Some(Projected { s, inv_z, inv_area, .. }) = project(camera, &to_camera, tri) else { continue };
            for v in 0..h {
                for u in 0..w {
                    let Some(z) = depth_at(&s, &inv_z, inv_area, u as f64, v as f64) else { continue };
                    let k = v * w + u;
                    if z - tri.bias < order[k] {
                        order[k] = z - tri.bias;
                        depth[k] = z;
                    }
                }
            }
        }
        depth
    }

    #[test]
    fn a_raster_draws_each_frame_as_the_whole_scene_rasterised_at_once() {
        let layout = crate::CellLayout::repository_default().unwrap();
        let mut cell = crate::scenario::Scenario::named("cr2", 4, None).unwrap().build(&layout).unwrap();
        let mut raster = Raster::new(&layout.camera, &fixed_triangles(&layout));
        // Frames with the arm in different places: what one frame's moving triangles covered
        // must be put back before the next.
        for joints in [
            [2.0, -1.3, 1.4, -1.67, -1.5708, 0.0],
            [0.3, -1.2, 1.6, -1.9, -1.5708, 0.4],
            [2.0, -1.3, 1.4, -1.67, -1.5708, 0.0],
        ] {
            cell.teleport_arm(joints);
            let mut moving = Vec::new();
            moving_triangles(&cell, &mut moving);
            let (depth, rgb) = raster.draw(&moving);
            let (whole_depth, whole_rgb) = rasterise(&layout.camera, &scene_triangles(&cell));
            let differing = depth.iter().zip(&whole_depth).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
            assert_eq!(differing, 0, "{differing} depth pixels differ at {joints:?}");
            assert!(rgb == whole_rgb.as_slice(), "the colours differ at {joints:?}");
        }
    }

    #[test]
    fn row_spans_give_the_same_picture_as_testing_every_pixel() {
        let layout = crate::CellLayout::repository_default().unwrap();
        let mut camera = layout.camera.clone();
        // A small image keeps the every-pixel reference quick; the triangles are the scene's
        // (floor, table, peg, arm, a garment) plus slivers and near-level edges.
        camera.width = 160;
        camera.height = 120;
        camera.fx /= 4.0;
        camera.fy /= 4.0;
        camera.cx /= 4.0;
        camera.cy /= 4.0;
        let cell = crate::scenario::Scenario::named("fd", 1, None).unwrap().build(&layout).unwrap();
        let mut triangles = scene_triangles(&cell);
        let mut rng = Rng::new(3);
        for _ in 0..300 {
            let centre = Vector3::new(rng.range(0.1, 1.0), rng.range(-0.6, 0.6), rng.range(-0.1, 0.3));
            let corner = |rng: &mut Rng, spread: f64| {
                centre + Vector3::new(rng.range(-spread, spread), rng.range(-spread, spread), rng.range(-0.01, 0.01))
            };
            let spread = if rng.uniform() < 0.5 { 0.02 } else { 0.3 };
            let a = corner(&mut rng, spread);
            let b = corner(&mut rng, spread);
            // every fifth a sliver: its third corner almost on the line through the first two
            let c = if rng.uniform() < 0.2 {
                a + (b - a) * 0.5 + Vector3::new(0.0, 1e-4, 0.0)
            } else {
                corner(&mut rng, spread)
            };
            triangles.push(Triangle { corners: [a, b, c], colour: [1, 2, 3], bias: rng.range(0.0, 0.004) });
        }
        let (depth, _) = rasterise(&camera, &triangles);
        let reference = rasterise_every_pixel(&camera, &triangles);
        let differing = depth.iter().zip(&reference).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
        assert_eq!(differing, 0, "{differing} of {} pixels differ", depth.len());
        assert!(depth.iter().filter(|&&z| z > 0.0).count() > depth.len() / 2, "the scene fills the view");
    }
}
