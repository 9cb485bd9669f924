//! Camera operator core: loads depth frames and the camera model, and checks that they agree.
//!
//! Today's source is a depth PNG on disk (as recorded from a D435i); the dataflow adds live and
//! replayed sources on top of the same checks.

use std::path::Path;

use garmentflow_types::png_io::{read_png, Channels, DecodedPng, Samples};
use garmentflow_types::{CameraModel, DepthImage, InputError};

/// A depth frame together with the camera model it was taken with.
#[derive(Debug, Clone)]
pub struct DepthFrame {
    /// The depth image, raw units.
    pub depth: DepthImage<'static>,
    /// The camera that took it.
    pub camera: CameraModel,
}

/// Reads a depth PNG: it must be 16-bit with one channel (metres = value × depth_scale, 0 = no data).
pub fn read_depth_png(path: &Path) -> Result<DepthImage<'static>, InputError> {
    depth_from_png(read_png(path)?, path)
}

/// A decoded PNG (read from `path`) as a depth image: it must be 16-bit with one channel.
pub fn depth_from_png(png: DecodedPng, path: &Path) -> Result<DepthImage<'static>, InputError> {
    if png.channels != Channels::Gray {
        return Err(InputError::new(
            path,
            format!("depth PNG must have one channel, found {} ({:?})", png.channels.count(), png.channels),
        ));
    }
    match png.samples {
        Samples::U16(data) => DepthImage::new(png.width, png.height, data)
            .ok_or_else(|| InputError::new(path, "depth PNG data does not match its declared size")),
        Samples::U8(_) => Err(InputError::new(path, "depth PNG must be 16-bit, found 8-bit")),
    }
}

/// Loads a depth PNG and a camera YAML and checks that the image has the camera's size.
pub fn load_depth_frame(depth_path: &Path, camera_path: &Path) -> Result<DepthFrame, InputError> {
    let camera = CameraModel::from_yaml_file(camera_path)?;
    let depth = read_depth_png(depth_path)?;
    if (depth.width, depth.height) != (camera.width, camera.height) {
        return Err(InputError::new(
            depth_path,
            format!(
                "depth image is {}x{} but {} declares {}x{}",
                depth.width,
                depth.height,
                camera_path.display(),
                camera.width,
                camera.height
            ),
        ));
    }
    Ok(DepthFrame { depth, camera })
}

#[cfg(test)]
mod tests {
    use super::*;
    use garmentflow_types::png_io::{write_gray16, write_gray8};

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("gf-camera-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn rejects_eight_bit_and_mismatched_depth() {
        let dir = scratch("bad");
        let d8 = dir.join("d8.png");
        write_gray8(&d8, 4, 3, &[1; 12]).unwrap();
        let e = read_depth_png(&d8).unwrap_err().to_string();
        assert!(e.contains("d8.png") && e.contains("16-bit"), "{e}");

        let d16 = dir.join("d16.png");
        write_gray16(&d16, 4, 3, &[500; 12]).unwrap();
        let cam = dir.join("cam.yaml");
        std::fs::write(&cam, "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [384, 0, 320, 0, 384, 236, 0, 0, 1]}\n").unwrap();
        let e = load_depth_frame(&d16, &cam).unwrap_err().to_string();
        assert!(e.contains("4x3") && e.contains("640x480"), "{e}");

        let missing = load_depth_frame(&dir.join("nope.png"), &cam).unwrap_err().to_string();
        assert!(missing.contains("nope.png"), "{missing}");
        std::fs::remove_dir_all(dir).ok();
    }
}
