//! Procedural garments: front and back panels on a square lattice, stitched into a closed garment
//! along their seams, with a band (collar or waistband) sewn along the neck or waist opening whose
//! vertices carry the region label. Each band is painted in its region's tag colour (collars blue,
//! waistbands green, as the region profiles in `config/regions/` say).
//!
//! Coordinates are the garment's own, lying flat: `x` across, `y` from hem to neck (waist), `z` out
//! of the front panel; the back panel lies at `z = 0`, the front at `z = LAYER_GAP`.

use serde::{Deserialize, Serialize};

/// Distance between the flattened front and back panels, metres.
pub const LAYER_GAP: f64 = 0.008;

/// What a garment is cut as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Cut {
    /// Torso, sleeves and a collar band around the neck.
    Shirt,
    /// Waist, two legs and a waistband (trousers, shorts).
    Trousers,
    /// Waist, one tube flaring towards the hem, and a waistband.
    Skirt,
}

/// The structural region a garment's band is: what it is grasped by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Region {
    /// A shirt's collar.
    Collar,
    /// The waistband of trousers, shorts and skirts.
    Waistband,
}

impl Region {
    /// The name a region profile gives it (its `region:` field).
    pub fn name(self) -> &'static str {
        match self {
            Region::Collar => "collar",
            Region::Waistband => "waistband",
        }
    }
}

impl Cut {
    /// The region this cut's band is.
    pub fn region(self) -> Region {
        match self {
            Cut::Shirt => Region::Collar,
            Cut::Trousers | Cut::Skirt => Region::Waistband,
        }
    }
}

/// A skirt's waist, as a fraction of its hem width (`width`).
const SKIRT_WAIST: f64 = 0.75;

/// One garment variant: its cut, size, fabric and region band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GarmentSpec {
    /// The variant's name (the paper's garment codes: TS, S1, ... D2, or a trouser name).
    pub name: String,
    /// Shirt or trousers.
    pub cut: Cut,
    /// Torso (waist) width, metres.
    pub width: f64,
    /// Hem to shoulder (waist to leg end), metres.
    pub length: f64,
    /// Sleeve length from the shoulder (0: sleeveless); ignored for trousers.
    #[serde(default)]
    pub sleeve_length: f64,
    /// Sleeve width at the shoulder, metres.
    #[serde(default = "default_sleeve_width")]
    pub sleeve_width: f64,
    /// Sleeve angle below the horizontal, degrees (long sleeves hang lower).
    #[serde(default)]
    pub sleeve_drop_deg: f64,
    /// Neck opening width (or the gap between the legs for trousers), metres.
    #[serde(default = "default_neck_width")]
    pub neck_width: f64,
    /// How deep the front neck opening is cut, metres.
    #[serde(default = "default_neck_depth")]
    pub neck_depth: f64,
    /// Width of the region band (collar height, waistband width), metres.
    pub band_width: f64,
    /// Extra band width at the front ends of the collar (pointed collars), metres.
    #[serde(default)]
    pub band_points: f64,
    /// Total mass, kg.
    pub mass: f64,
    /// Fabric damping (the flex's Rayleigh damping): stiffer, heavier fabrics settle faster.
    pub damping: f64,
    /// Fabric friction coefficient.
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Lattice spacing, metres: the resolution of the cloth.
    pub spacing: f64,
}

fn default_sleeve_width() -> f64 {
    0.16
}
fn default_neck_width() -> f64 {
    0.16
}
fn default_neck_depth() -> f64 {
    0.08
}
fn default_friction() -> f64 {
    0.9
}

/// The flat triangle mesh of a garment.
#[derive(Debug, Clone, PartialEq)]
pub struct GarmentMesh {
    /// Vertex positions in the garment frame.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[usize; 3]>,
    /// Per vertex: does it belong to the region (the collar or waistband)?
    pub region: Vec<bool>,
    /// Per triangle: is it part of the region band?
    pub region_triangle: Vec<bool>,
    /// The tagged region centre: the band's middle vertex at the back of the neck (or waist),
    /// the point the paper's Predicted-Point baselines are trained to find.
    pub tag: usize,
}

impl GarmentMesh {
    /// Number of region vertices.
    pub fn region_count(&self) -> usize {
        self.region.iter().filter(|&&r| r).count()
    }
}

/// A problem with a garment specification.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpecError(pub String);

impl std::fmt::Display for SpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SpecError {}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Layer {
    Back = 0,
    Front = 1,
}

impl GarmentSpec {
    /// Checks that the numbers make a garment.
    pub fn validate(&self) -> Result<(), SpecError> {
        let positive = [
            ("width", self.width),
            ("length", self.length),
            ("band_width", self.band_width),
            ("mass", self.mass),
            ("spacing", self.spacing),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(SpecError(format!("garment {}: {name} must be a positive number, not {v}", self.name)));
            }
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(SpecError(format!("garment {}: damping must be ≥ 0", self.name)));
        }
        if self.spacing > self.width / 4.0 || self.spacing > self.length / 4.0 {
            return Err(SpecError(format!(
                "garment {}: spacing {} leaves fewer than 4 cells across",
                self.name, self.spacing
            )));
        }
        if self.neck_width >= self.width * 0.8 {
            return Err(SpecError(format!("garment {}: neck_width must be below 0.8 × width", self.name)));
        }
        Ok(())
    }

    /// Coordinates of `(x, y)` along a sleeve (from the shoulder corner) and across it (down from
    /// its top edge); both sleeves by mirror symmetry.
    fn sleeve_coords(&self, x: f64, y: f64) -> (f64, f64) {
        let a = self.sleeve_drop_deg.to_radians();
        let (px, py) = (x.abs() - (self.width / 2.0 - self.spacing), y - self.length);
        (px * a.cos() - py * a.sin(), -px * a.sin() - py * a.cos())
    }

    fn in_sleeve(&self, x: f64, y: f64) -> bool {
        if self.sleeve_length <= 0.0 {
            return false;
        }
        let (along, across) = self.sleeve_coords(x, y);
        (0.0..=self.sleeve_length + self.spacing).contains(&along) && (0.0..=self.sleeve_width).contains(&across)
    }

    /// Is the cell centred at `(x, y)` cloth in `layer`?
    fn inside(&self, layer: Layer, x: f64, y: f64) -> bool {
        match self.cut {
            Cut::Shirt => {
                let torso = x.abs() <= self.width / 2.0 && (0.0..=self.length).contains(&y);
                (torso || self.in_sleeve(x, y)) && !self.in_neck(layer, x, y)
            }
            Cut::Trousers => {
                let waist_top = self.length - self.rise();
                let in_outline = x.abs() <= self.width / 2.0 && (0.0..=self.length).contains(&y);
                in_outline && (y >= waist_top || x.abs() >= self.neck_width / 2.0)
            }
            Cut::Skirt => {
                // Narrowest at the waist (the top), the full width at the hem.
                let flare = SKIRT_WAIST + (1.0 - SKIRT_WAIST) * (1.0 - y / self.length);
                x.abs() <= self.width / 2.0 * flare && (0.0..=self.length).contains(&y)
            }
        }
    }

    /// Trousers: waist to crotch.
    fn rise(&self) -> f64 {
        (self.length * 0.3).max(4.0 * self.spacing)
    }

    /// Inside the neck opening of `layer` (a half-ellipse cut from the top edge).
    fn in_neck(&self, layer: Layer, x: f64, y: f64) -> bool {
        let depth = match layer {
            Layer::Front => self.neck_depth,
            Layer::Back => (self.neck_depth * 0.35).max(self.spacing * 1.2).min(self.neck_depth),
        };
        let (a, b) = (self.neck_width / 2.0, depth.max(1e-6));
        let (dx, dy) = (x / a, (y - self.length) / b);
        dx * dx + dy * dy <= 1.0
    }

    /// Is a boundary vertex at `(x, y)` on an opening (hem, cuff, neck, waist, leg end) rather than
    /// a seam? `near_hole`: it borders a cell cut away by the neck.
    fn on_opening(&self, x: f64, y: f64, near_hole: bool) -> bool {
        let s = self.spacing;
        match self.cut {
            Cut::Shirt => {
                if near_hole || y < 0.5 * s {
                    return true;
                }
                if self.sleeve_length > 0.0 && x.abs() > self.width / 2.0 - s {
                    let (along, _) = self.sleeve_coords(x, y);
                    return along >= self.sleeve_length + 0.25 * s;
                }
                false
            }
            Cut::Trousers | Cut::Skirt => y > self.length - 0.5 * s || y < 0.5 * s,
        }
    }

    /// Builds the garment's mesh.
    pub fn mesh(&self) -> Result<GarmentMesh, SpecError> {
        self.validate()?;
        let s = self.spacing;
        let reach = if self.cut == Cut::Shirt { self.sleeve_length + self.sleeve_width } else { 0.0 };
        let x0 = -self.width / 2.0 - reach - s;
        let y0 = -s;
        let nx = ((2.0 * (self.width / 2.0 + reach + s)) / s).ceil() as usize + 1;
        let ny = ((self.length + 2.0 * s) / s).ceil() as usize + 1;
        let at = |i: usize, j: usize| (x0 + i as f64 * s, y0 + j as f64 * s);
        // The lattice is anchored so that x = 0 and y = 0 are grid lines (symmetry about x = 0).
        let x_shift = {
            let k = (-x0 / s).round();
            -x0 - k * s
        };
        let at = |i: usize, j: usize| {
            let (x, y) = at(i, j);
            (x + x_shift, y)
        };
        let cell = |layer: Layer, i: usize, j: usize| {
            if i + 1 >= nx || j + 1 >= ny {
                return false;
            }
            let (x, y) = at(i, j);
            self.inside(layer, x + s / 2.0, y + s / 2.0)
        };
        let hole = |layer: Layer, i: usize, j: usize| {
            if i + 1 >= nx || j + 1 >= ny || self.cut != Cut::Shirt {
                return false;
            }
            let (x, y) = at(i, j);
            let (cx, cy) = (x + s / 2.0, y + s / 2.0);
            cx.abs() <= self.width / 2.0 && cy <= self.length && self.in_neck(layer, cx, cy)
        };
        // Cells around vertex (i, j): (i-1, j-1), (i, j-1), (i-1, j), (i, j).
        let around = |i: usize, j: usize| {
            let mut v = Vec::with_capacity(4);
            for (di, dj) in [(1, 1), (0, 1), (1, 0), (0, 0)] {
                if i >= di && j >= dj {
                    v.push((i - di, j - dj));
                }
            }
            v
        };
        let mut vertices = Vec::new();
        let mut index = vec![[usize::MAX; 2]; nx * ny];
        let mut opening = vec![[false; 2]; nx * ny];
        for layer in [Layer::Back, Layer::Front] {
            let z = if layer == Layer::Front { LAYER_GAP } else { 0.0 };
            for j in 0..ny {
                for i in 0..nx {
                    let cells = around(i, j);
                    let used = cells.iter().filter(|&&(a, b)| cell(layer, a, b)).count();
                    if used == 0 {
                        continue;
                    }
                    let boundary = used < 4 || cells.len() < 4;
                    let near_hole = cells.iter().any(|&(a, b)| hole(layer, a, b));
                    let (x, y) = at(i, j);
                    let open = boundary && self.on_opening(x, y, near_hole);
                    opening[j * nx + i][layer as usize] = open;
                    if layer == Layer::Front && boundary && !open {
                        let back = index[j * nx + i][0];
                        if back != usize::MAX && !opening[j * nx + i][0] {
                            // A seam: front and back share the vertex.
                            index[j * nx + i][1] = back;
                            continue;
                        }
                    }
                    index[j * nx + i][layer as usize] = vertices.len();
                    vertices.push([x, y, z]);
                }
            }
        }
        let mut triangles = Vec::new();
        for layer in [Layer::Back, Layer::Front] {
            let l = layer as usize;
            for j in 0..ny - 1 {
                for i in 0..nx - 1 {
                    if !cell(layer, i, j) {
                        continue;
                    }
                    let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                    let [a, b, c, d] = corners.map(|(p, q)| index[q * nx + p][l]);
                    // A front cell whose diagonal joins two seam vertices would repeat the back
                    // cell's diagonal: split it along the other one.
                    let shared =
                        corners.map(|(p, q)| layer == Layer::Front && index[q * nx + p][0] == index[q * nx + p][1]);
                    if shared[0] && shared[2] {
                        if shared[1] && shared[3] {
                            continue;
                        }
                        triangles.push([a, b, d]);
                        triangles.push([b, c, d]);
                    } else {
                        triangles.push([a, b, c]);
                        triangles.push([a, c, d]);
                    }
                }
            }
        }
        let mut region = vec![false; vertices.len()];
        let mut region_triangle = vec![false; triangles.len()];
        let mut tag = None;
        for layer in [Layer::Back, Layer::Front] {
            let l = layer as usize;
            // The band's inner edge: the opening's vertices of this layer, in order along it.
            let mut edge: Vec<usize> = Vec::new();
            for j in 0..ny {
                for i in 0..nx {
                    let k = index[j * nx + i][l];
                    if k == usize::MAX || !opening[j * nx + i][l] {
                        continue;
                    }
                    let (x, y) = (vertices[k][0], vertices[k][1]);
                    let on_band = match self.cut {
                        Cut::Shirt => {
                            around(i, j).iter().any(|&(a, b)| hole(layer, a, b))
                                && y > self.length - self.neck_depth - s
                        }
                        Cut::Trousers | Cut::Skirt => y > self.length - 0.5 * s,
                    };
                    if on_band && x.abs() <= self.width / 2.0 {
                        edge.push(k);
                    }
                }
            }
            let centre = [0.0, self.length + if layer == Layer::Back { 0.1 } else { 0.0 }];
            let angle = |k: usize| (vertices[k][1] - centre[1]).atan2(vertices[k][0] - centre[0]);
            match self.cut {
                Cut::Shirt => edge.sort_by(|&a, &b| angle(a).total_cmp(&angle(b))),
                Cut::Trousers | Cut::Skirt => edge.sort_by(|&a, &b| vertices[a][0].total_cmp(&vertices[b][0])),
            }
            edge.dedup();
            if edge.len() < 2 {
                continue;
            }
            let z_out = if layer == Layer::Front { LAYER_GAP * 2.0 } else { -LAYER_GAP };
            let mut outer = Vec::with_capacity(edge.len());
            let n = edge.len();
            for (m, &k) in edge.iter().enumerate() {
                let [x, y, _] = vertices[k];
                let dir = match self.cut {
                    Cut::Shirt => {
                        let (dx, dy) = (x - centre[0], y - centre[1]);
                        let len = (dx * dx + dy * dy).sqrt().max(1e-9);
                        [dx / len, dy / len]
                    }
                    Cut::Trousers | Cut::Skirt => [0.0, -1.0],
                };
                // Pointed collars: wider towards the front ends.
                let end = (m as f64 / (n - 1) as f64 - 0.5).abs() * 2.0;
                let w = self.band_width + if layer == Layer::Front { self.band_points * end * end } else { 0.0 };
                outer.push(vertices.len());
                vertices.push([x + dir[0] * w, y + dir[1] * w, z_out]);
                region.push(true);
                region[k] = true;
            }
            for m in 0..n - 1 {
                let (a, b, c, d) = (edge[m], edge[m + 1], outer[m + 1], outer[m]);
                triangles.push([a, b, c]);
                triangles.push([a, c, d]);
                region_triangle.push(true);
                region_triangle.push(true);
            }
            if layer == Layer::Back {
                tag = Some(outer[n / 2]);
            }
        }
        let tag = tag.ok_or_else(|| SpecError(format!("{}: the band has no back half to tag", self.name)))?;
        Ok(GarmentMesh { vertices, triangles, region, region_triangle, tag })
    }
}

/// The eleven garments of the paper's set (TS, S1, S2: shirts; L1, L2: long-sleeved shirts;
/// P1, P2: polos; C1, C2: coats; D1, D2: denim jackets), then the waistband garments: trousers,
/// shorts and a skirt.
pub fn catalogue() -> Vec<GarmentSpec> {
    let shirt =
        |name: &str, width: f64, length: f64, sleeve: f64, drop: f64, band: f64, mass: f64, damping: f64| GarmentSpec {
            name: name.into(),
            cut: Cut::Shirt,
            width,
            length,
            sleeve_length: sleeve,
            sleeve_width: (width * 0.32).min(0.17),
            sleeve_drop_deg: drop,
            neck_width: width * 0.34,
            neck_depth: 0.07,
            band_width: band,
            band_points: 0.0,
            mass,
            damping,
            friction: 0.9,
            spacing: 0.045,
        };
    let mut all = vec![
        shirt("TS", 0.46, 0.62, 0.14, 20.0, 0.045, 0.22, 0.02),
        shirt("S1", 0.44, 0.60, 0.13, 20.0, 0.040, 0.20, 0.02),
        shirt("S2", 0.50, 0.66, 0.15, 20.0, 0.045, 0.24, 0.02),
        shirt("L1", 0.46, 0.66, 0.42, 55.0, 0.045, 0.28, 0.03),
        shirt("L2", 0.50, 0.70, 0.46, 55.0, 0.050, 0.30, 0.03),
        shirt("P1", 0.48, 0.64, 0.16, 20.0, 0.050, 0.25, 0.03),
        shirt("P2", 0.52, 0.66, 0.17, 20.0, 0.055, 0.27, 0.03),
        shirt("C1", 0.56, 0.76, 0.48, 55.0, 0.070, 0.60, 0.08),
        shirt("C2", 0.58, 0.80, 0.50, 55.0, 0.075, 0.70, 0.08),
        shirt("D1", 0.52, 0.64, 0.44, 55.0, 0.060, 0.55, 0.06),
        shirt("D2", 0.54, 0.66, 0.46, 55.0, 0.065, 0.60, 0.06),
    ];
    // Polos and coats have pointed collars; long garments get a coarser lattice to keep the
    // vertex count (and the simulation's cost) near the short shirts'.
    for g in &mut all {
        if g.name.starts_with('P') || g.name.starts_with('C') {
            g.band_points = 0.03;
        }
        if g.sleeve_length > 0.3 {
            g.spacing = 0.05;
        }
    }
    let waisted = |name: &str, cut: Cut, width: f64, length: f64, leg_gap: f64, mass: f64, damping: f64| GarmentSpec {
        name: name.into(),
        cut,
        width,
        length,
        sleeve_length: 0.0,
        sleeve_width: default_sleeve_width(),
        sleeve_drop_deg: 0.0,
        neck_width: leg_gap,
        neck_depth: default_neck_depth(),
        band_width: 0.05,
        band_points: 0.0,
        mass,
        damping,
        friction: 0.9,
        spacing: 0.05,
    };
    all.push(waisted("trousers", Cut::Trousers, 0.42, 0.80, 0.06, 0.45, 0.05));
    let mut shorts = waisted("shorts", Cut::Trousers, 0.44, 0.46, 0.05, 0.25, 0.04);
    shorts.spacing = 0.045;
    all.push(shorts);
    // `width` is a skirt's hem; its waist is SKIRT_WAIST of that.
    let mut skirt = waisted("skirt", Cut::Skirt, 0.56, 0.55, 0.0, 0.22, 0.03);
    skirt.band_width = 0.04;
    skirt.spacing = 0.045;
    all.push(skirt);
    all
}

/// A catalogue garment by name.
pub fn by_name(name: &str) -> Option<GarmentSpec> {
    catalogue().into_iter().find(|g| g.name == name)
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    fn edge_uses(mesh: &GarmentMesh) -> HashMap<(usize, usize), usize> {
        let mut uses = HashMap::new();
        for t in &mesh.triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *uses.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        uses
    }

    #[test]
    fn every_catalogue_garment_builds_a_sound_mesh() {
        for g in catalogue() {
            let m = g.mesh().unwrap();
            assert!(m.vertices.len() > 100 && m.vertices.len() < 700, "{}: {} vertices", g.name, m.vertices.len());
            for t in &m.triangles {
                assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2], "{}: degenerate triangle", g.name);
                assert!(t.iter().all(|&k| k < m.vertices.len()));
            }
            // A manifold (possibly with boundary): no edge borders more than two triangles.
            let uses = edge_uses(&m);
            let over = uses.values().filter(|&&n| n > 2).count();
            assert_eq!(over, 0, "{}: {over} edges shared by more than two triangles", g.name);
            // Every vertex is used.
            let mut used = vec![false; m.vertices.len()];
            m.triangles.iter().flatten().for_each(|&k| used[k] = true);
            assert!(used.iter().all(|&u| u), "{}: unused vertices", g.name);
            assert!(m.region_count() >= 10, "{}: only {} region vertices", g.name, m.region_count());
            // The tag is on the band, at the back, in the middle.
            let t = m.vertices[m.tag];
            assert!(m.region[m.tag] && t[2] < 0.0, "{}: the tag {t:?} is not on the band's back half", g.name);
            assert!(t[0].abs() <= g.spacing, "{}: the tag is {:.3} m off the middle", g.name, t[0]);
        }
    }

    #[test]
    fn the_panels_are_stitched_into_a_closed_garment() {
        let m = by_name("TS").unwrap().mesh().unwrap();
        // Shared seam vertices: triangles of both layers use them.
        let front = |k: usize| m.vertices[k][2] > LAYER_GAP / 2.0;
        let mut both = 0;
        for k in 0..m.vertices.len() {
            let layers: Vec<bool> =
                m.triangles.iter().filter(|t| t.contains(&k)).map(|t| t.iter().any(|&v| front(v))).collect();
            if layers.contains(&true) && layers.contains(&false) {
                both += 1;
            }
        }
        assert!(both > 20, "only {both} seam vertices");
        // The side seams are closed: at mid-height, the outermost vertex is shared by both panels.
        let uses = edge_uses(&m);
        let boundary = uses.values().filter(|&&n| n == 1).count();
        let total = uses.len();
        assert!(boundary * 5 < total, "{boundary} of {total} edges on the boundary: the panels are not stitched");
    }

    #[test]
    fn the_collar_band_lies_around_the_neck_on_top() {
        let g = by_name("P1").unwrap();
        let m = g.mesh().unwrap();
        for (k, v) in m.vertices.iter().enumerate() {
            if m.region[k] {
                assert!(v[1] > g.length - g.neck_depth - g.band_width - 2.0 * g.spacing, "collar vertex at y {}", v[1]);
                assert!(v[0].abs() < g.neck_width / 2.0 + g.band_width + 0.05 + g.spacing);
            }
        }
        // The band's own vertices are above the front panel.
        assert!(m.vertices.iter().any(|v| v[2] > LAYER_GAP * 1.5));
    }

    #[test]
    fn trousers_shorts_and_the_skirt_carry_a_waistband_across_the_waist() {
        for name in ["trousers", "shorts", "skirt"] {
            let g = by_name(name).unwrap();
            assert_eq!(g.cut.region(), Region::Waistband);
            let m = g.mesh().unwrap();
            let band: Vec<&[f64; 3]> = m.vertices.iter().zip(&m.region).filter(|(_, &r)| r).map(|(v, _)| v).collect();
            let lowest = band.iter().map(|v| v[1]).fold(f64::MAX, f64::min);
            assert!(lowest > g.length - g.band_width - g.spacing, "{name}: waistband reaches down to y {lowest}");
            // Across the whole waist, not a patch of it.
            let span =
                band.iter().map(|v| v[0]).fold(f64::MIN, f64::max) - band.iter().map(|v| v[0]).fold(f64::MAX, f64::min);
            let waist = if g.cut == Cut::Skirt { g.width * SKIRT_WAIST } else { g.width };
            assert!(span > waist - 2.0 * g.spacing, "{name}: the band spans {span:.2} m of a {waist:.2} m waist");
        }
        // The skirt is one tube: no gap between legs below the waist.
        let skirt = by_name("skirt").unwrap();
        assert!(skirt.inside(Layer::Front, 0.0, 0.05) && !by_name("trousers").unwrap().inside(Layer::Front, 0.0, 0.05));
    }

    #[test]
    fn shirts_are_grasped_by_the_collar_the_rest_by_the_waistband() {
        for g in catalogue() {
            let want = if g.cut == Cut::Shirt { "collar" } else { "waistband" };
            assert_eq!(g.cut.region().name(), want, "{}", g.name);
        }
    }

    #[test]
    fn bad_specs_are_refused_with_the_reason() {
        let mut g = by_name("TS").unwrap();
        g.spacing = 0.0;
        assert!(g.mesh().unwrap_err().0.contains("spacing"));
        let mut g = by_name("TS").unwrap();
        g.mass = f64::NAN;
        assert!(g.mesh().unwrap_err().0.contains("mass"));
    }
}
