//! A picture of one grasp: what each stage of perception made of a depth frame, drawn over it
//! (`garmentflow grasp --overlay out.png`), with a legend strip under the image.
//!
//! The depth is shown in grey, near bright and far dark (no data black), equalised over the
//! depths around the region so that the cloth's folds show; the segmenter's mask is tinted red,
//! the kept region (largest cluster, dilated) blue over it, the skeleton yellow; the centre is a
//! magenta ring, the N candidates cyan dots, the chosen grasp point a green disc, and the
//! gripper's approach (Z, 5 cm, orange) and closing (X, ±3 cm, violet) axes are projected from
//! the grasp point. A point model's grasp shows its predicted pixel and patch instead.

use std::path::Path;

use garmentflow_types::{CameraModel, DepthImage, Mask, Pixel, Point3};
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::VizError;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the font the project's pictures use as `sans-serif` (once per process). It ships
/// in the crate, so pictures and charts look the same on every machine.
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Height of the legend strip under the image, pixels.
const LEGEND_HEIGHT: u32 = 72;

const MASK_TINT: RGBColor = RGBColor(230, 60, 50);
const REGION_TINT: RGBColor = RGBColor(40, 110, 255);
const SKELETON: RGBColor = RGBColor(255, 220, 0);
const CENTRE: RGBColor = RGBColor(255, 0, 220);
const CANDIDATE: RGBColor = RGBColor(0, 230, 230);
const GRASP: RGBColor = RGBColor(40, 220, 60);
// The axes in colours no mask uses.
const APPROACH: RGBColor = RGBColor(255, 150, 0);
const CLOSING: RGBColor = RGBColor(170, 60, 255);

/// What perception made of one frame, in the camera's own terms (pixels and camera-frame metres).
pub struct GraspOverlay<'a> {
    /// The camera the frame came from (projects the 3-D points onto the image).
    pub camera: &'a CameraModel,
    /// The depth frame.
    pub depth: &'a DepthImage<'a>,
    /// The segmenter's whole mask, when there was one (the region before clustering).
    pub mask: Option<&'a Mask>,
    /// The kept cluster after dilation.
    pub region: &'a Mask,
    /// The skeleton of the region.
    pub skeleton: &'a Mask,
    /// The skeleton's centre pixel (or the pixel a point model predicted).
    pub centre: Pixel,
    /// What the legend calls `centre`: "centre", "predicted point".
    pub centre_name: &'static str,
    /// The candidates around the centre (or the patch around the predicted point), camera frame.
    pub candidates: Vec<Point3>,
    /// What the legend calls `candidates`: "candidates", "patch".
    pub candidates_name: &'static str,
    /// The chosen grasp point, camera frame.
    pub grasp: Point3,
    /// The gripper's approach direction (Z), camera frame, unit length.
    pub approach: Point3,
    /// The gripper's closing direction (X), camera frame, unit length.
    pub closing: Point3,
    /// One line under the image: the strategy and what it chose.
    pub caption: String,
}

impl GraspOverlay<'_> {
    /// Size of the picture: the image with the legend strip under it.
    pub fn size(&self) -> (u32, u32) {
        (self.depth.width, self.depth.height + LEGEND_HEIGHT)
    }

    /// Draws the picture as row-major 8-bit RGB of [`Self::size`].
    pub fn render(&self) -> Result<Vec<u8>, VizError> {
        let (w, h) = (self.depth.width, self.depth.height);
        if w == 0 || h == 0 {
            return Err(VizError("the depth image is empty".into()));
        }
        for (name, m) in [("mask", self.mask), ("region", Some(self.region)), ("skeleton", Some(self.skeleton))] {
            if let Some(m) = m.filter(|m| (m.width, m.height) != (w, h)) {
                return Err(VizError(format!("the {name} is {}×{}, the depth {w}×{h}", m.width, m.height)));
            }
        }
        let (pw, ph) = self.size();
        let mut pixels = self.background(pw, ph);
        register_font();
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (pw, ph)).into_drawing_area();
            let fail = |e: &dyn std::fmt::Display| VizError(format!("cannot draw: {e}"));
            let at = |p: &Point3| self.project(p);
            for c in self.candidates.iter().filter_map(at) {
                root.draw(&Circle::new(c, 2, CANDIDATE.filled())).map_err(|e| fail(&e))?;
            }
            let centre = (self.centre.u as i32, self.centre.v as i32);
            root.draw(&Circle::new(centre, 6, CENTRE.stroke_width(2))).map_err(|e| fail(&e))?;
            if let Some(g) = at(&self.grasp) {
                let closing = [self.grasp - 0.03 * self.closing, self.grasp + 0.03 * self.closing];
                if let [Some(a), Some(b)] = closing.map(|p| at(&p)) {
                    root.draw(&PathElement::new(vec![a, b], CLOSING.stroke_width(3))).map_err(|e| fail(&e))?;
                }
                if let Some(tip) = at(&(self.grasp + 0.05 * self.approach)) {
                    root.draw(&PathElement::new(vec![g, tip], APPROACH.stroke_width(3))).map_err(|e| fail(&e))?;
                }
                root.draw(&Circle::new(g, 5, GRASP.filled())).map_err(|e| fail(&e))?;
                root.draw(&Circle::new(g, 5, BLACK.stroke_width(1))).map_err(|e| fail(&e))?;
            }
            self.legend(&root, h as i32).map_err(|e| fail(&e))?;
            root.present().map_err(|e| fail(&e))?;
        }
        Ok(pixels)
    }

    /// Draws the picture into a PNG file; errors name the file.
    pub fn write_png(&self, path: &Path) -> Result<(), VizError> {
        let pixels = self.render().map_err(|e| VizError(format!("{}: {e}", path.display())))?;
        let (w, h) = self.size();
        garmentflow_types::png_io::write_rgb8(path, w, h, &pixels).map_err(|e| VizError(e.to_string()))
    }

    /// The pixel a camera-frame point projects to; `None` behind the camera or off the image.
    fn project(&self, p: &Point3) -> Option<(i32, i32)> {
        if p.z <= 0.0 {
            return None;
        }
        let u = self.camera.fx * p.x / p.z + self.camera.cx;
        let v = self.camera.fy * p.y / p.z + self.camera.cy;
        let inside = u >= 0.0 && v >= 0.0 && u < self.depth.width as f64 && v < self.depth.height as f64;
        inside.then_some((u.round() as i32, v.round() as i32))
    }

    /// The window whose depths set the grey scale: around the region (and the mask) with a
    /// margin, so that the scale is spent on the cloth rather than on the room; the whole image
    /// when both are empty.
    fn focus(&self) -> (u32, u32, u32, u32) {
        const MARGIN: u32 = 80;
        let (w, h) = (self.depth.width, self.depth.height);
        let boxes = [Some(self.region), self.mask].into_iter().flatten().filter_map(Mask::bounding_box);
        let Some((u0, v0, u1, v1)) = boxes.reduce(|a, b| (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3)))
        else {
            return (0, 0, w - 1, h - 1);
        };
        (u0.saturating_sub(MARGIN), v0.saturating_sub(MARGIN), (u1 + MARGIN).min(w - 1), (v1 + MARGIN).min(h - 1))
    }

    /// The depth in grey with the masks tinted over it, and a dark strip for the legend.
    fn background(&self, pw: u32, ph: u32) -> Vec<u8> {
        let mut pixels = vec![24u8; (pw * ph * 3) as usize];
        let ranks = DepthRanks::of(&self.depth.data, self.depth.width, self.focus());
        for (i, &d) in self.depth.data.iter().enumerate() {
            let grey = if d == 0 { 0.0 } else { 50.0 + 205.0 * (1.0 - ranks.quantile(d)) };
            let mut rgb = [grey; 3];
            let tint = |rgb: &mut [f64; 3], c: RGBColor, alpha: f64| {
                for (x, t) in rgb.iter_mut().zip([c.0, c.1, c.2]) {
                    *x = (1.0 - alpha) * *x + alpha * t as f64;
                }
            };
            if self.mask.is_some_and(|m| m.data[i] != 0) {
                tint(&mut rgb, MASK_TINT, 0.45);
            }
            if self.region.data[i] != 0 {
                tint(&mut rgb, REGION_TINT, 0.5);
            }
            if self.skeleton.data[i] != 0 {
                rgb = [SKELETON.0 as f64, SKELETON.1 as f64, SKELETON.2 as f64];
            }
            pixels[3 * i..3 * i + 3].copy_from_slice(&rgb.map(|x| x.round().clamp(0.0, 255.0) as u8));
        }
        pixels
    }

    fn legend<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
        top: i32,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let text = ("sans-serif", 13).into_font().color(&WHITE);
        // Only what the picture shows: a point model's grasp has no mask, region or skeleton.
        let mut entries: Vec<(&str, RGBColor)> = Vec::new();
        if self.mask.is_some() {
            entries.push(("mask", MASK_TINT));
        }
        if self.region.count() > 0 {
            entries.push(("kept region", REGION_TINT));
        }
        if self.skeleton.count() > 0 {
            entries.push(("skeleton", SKELETON));
        }
        entries.extend([
            (self.centre_name, CENTRE),
            (self.candidates_name, CANDIDATE),
            ("grasp point", GRASP),
            ("approach Z", APPROACH),
            ("closing X", CLOSING),
        ]);
        // Two rows of four: the names fit at 640 pixels across.
        let column = (self.depth.width as i32 / 4).max(110);
        for (k, (name, colour)) in entries.iter().enumerate() {
            let x = 8 + (k % 4) as i32 * column;
            let y = top + 8 + (k / 4) as i32 * 18;
            root.draw(&Rectangle::new([(x, y), (x + 12, y + 12)], colour.filled()))?;
            root.draw(&Text::new(name.to_string(), (x + 17, y - 1), text.clone()))?;
        }
        root.draw(&Text::new(self.caption.clone(), (8, top + 48), ("sans-serif", 15).into_font().color(&WHITE)))?;
        Ok(())
    }
}

/// The nonzero depths inside a window, sorted: a depth's grey is its rank among them (histogram
/// equalisation), so millimetre folds on a table show as well as a garment a metre away does.
struct DepthRanks(Vec<u16>);

impl DepthRanks {
    /// The depths inside `window` (`(u0, v0, u1, v1)`, inclusive) of a row-major image `width` wide.
    fn of(depth: &[u16], width: u32, window: (u32, u32, u32, u32)) -> Self {
        let (u0, v0, u1, v1) = window;
        let mut valid: Vec<u16> = (v0..=v1)
            .flat_map(|v| (u0..=u1).map(move |u| (v * width + u) as usize))
            .map(|i| depth[i])
            .filter(|&d| d != 0)
            .collect();
        valid.sort_unstable();
        Self(valid)
    }

    /// The fraction of the window's depths nearer than `d` (0 when the window has none).
    fn quantile(&self, d: u16) -> f64 {
        self.0.partition_point(|&x| x < d) as f64 / self.0.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> CameraModel {
        let text = "image_width: 64\nimage_height: 48\ncamera_matrix: {rows: 3, cols: 3, data: [50, 0, 32, 0, 50, 24, 0, 0, 1]}\n\
                    distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n";
        CameraModel::from_yaml_str(text, Path::new("test.yaml")).unwrap()
    }

    /// A grasp at `grasp` (camera frame) approached along the optical axis, no candidates.
    fn overlay<'a>(
        camera: &'a CameraModel,
        depth: &'a DepthImage<'a>,
        region: &'a Mask,
        skeleton: &'a Mask,
        grasp: Point3,
    ) -> GraspOverlay<'a> {
        GraspOverlay {
            camera,
            depth,
            mask: None,
            region,
            skeleton,
            centre: Pixel::new(20, 15),
            centre_name: "centre",
            candidates: vec![],
            candidates_name: "candidates",
            grasp,
            approach: Point3::new(0.0, 0.0, 1.0),
            closing: Point3::new(1.0, 0.0, 0.0),
            caption: "ours".into(),
        }
    }

    #[test]
    fn the_picture_shows_the_region_the_skeleton_and_the_grasp_where_they_are() {
        let camera = camera();
        let depth = DepthImage::new(64, 48, vec![700; 64 * 48]).unwrap();
        let region = Mask::from_pixels(64, 48, (10..30).flat_map(|u| (10..20).map(move |v| Pixel::new(u, v))));
        let skeleton = Mask::from_pixels(64, 48, (12..28).map(|u| Pixel::new(u, 15)));
        // A grasp straight in front of pixel (40, 30): x = (40 − 32)·0.7 / 50.
        let grasp = Point3::new(8.0 * 0.7 / 50.0, 6.0 * 0.7 / 50.0, 0.7);
        let overlay = overlay(&camera, &depth, &region, &skeleton, grasp);
        let pixels = overlay.render().unwrap();
        assert_eq!(overlay.size(), (64, 48 + LEGEND_HEIGHT));
        let at = |u: usize, v: usize| &pixels[3 * (v * 64 + u)..3 * (v * 64 + u) + 3];
        assert_eq!(at(20, 15), [255, 220, 0], "the skeleton is yellow");
        let region_px = at(12, 18);
        assert!(region_px[2] > region_px[0], "the region is tinted blue: {region_px:?}");
        assert_eq!(at(40, 30), [GRASP.0, GRASP.1, GRASP.2], "the grasp point is a green disc where it projects");
        let plain = at(2, 2);
        assert!(plain[0] == plain[1] && plain[1] == plain[2], "elsewhere the depth in grey: {plain:?}");
    }

    #[test]
    fn a_mask_of_another_size_is_refused() {
        let camera = camera();
        let depth = DepthImage::new(64, 48, vec![700; 64 * 48]).unwrap();
        let (region, skeleton) = (Mask::empty(32, 24), Mask::empty(64, 48));
        let e = overlay(&camera, &depth, &region, &skeleton, Point3::new(0.0, 0.0, 0.7)).render().unwrap_err();
        assert!(e.0.contains("region is 32×24"), "{e}");
    }
}
