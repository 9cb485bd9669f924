//! PNG decoding and encoding for depth images and masks, with errors that name the file.

use std::io::Cursor;
use std::path::Path;

use crate::error::InputError;

/// The channel layout of a decoded PNG (palettes are expanded to RGB or RGBA).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channels {
    /// One grey channel.
    Gray,
    /// Grey and alpha.
    GrayAlpha,
    /// Red, green, blue.
    Rgb,
    /// Red, green, blue, alpha.
    Rgba,
}

impl Channels {
    /// Number of channels per pixel.
    pub fn count(self) -> usize {
        match self {
            Channels::Gray => 1,
            Channels::GrayAlpha => 2,
            Channels::Rgb => 3,
            Channels::Rgba => 4,
        }
    }
}

/// A decoded PNG: samples are 8-bit bytes or, for 16-bit files, native `u16` values.
#[derive(Debug, Clone)]
pub struct DecodedPng {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Channel layout.
    pub channels: Channels,
    /// Samples, interleaved per pixel, row-major.
    pub samples: Samples,
}

/// Sample storage of a decoded PNG.
#[derive(Debug, Clone)]
pub enum Samples {
    /// 8-bit samples (1-, 2- and 4-bit files are expanded to 8 bits).
    U8(Vec<u8>),
    /// 16-bit samples.
    U16(Vec<u16>),
}

/// The most pixels an image may claim: 4096 × 4096, well above any camera frame this project
/// reads (a D435i's colour stream is at most 1920 × 1080). A header claiming more is refused
/// before anything is allocated for it.
pub const MAX_PIXELS: u64 = 4096 * 4096;
/// The longest side an image may claim. A strip a pixel wide and 160 000 tall holds few pixels
/// but decodes row by row, each row paying the per-row cost seven times when interlaced (found
/// by the `png_image` fuzz target: 0.3 s for a 2 KB file under the sanitiser).
pub const MAX_SIDE: u32 = 8192;

/// The largest PNG file read (a 4096 × 4096 16-bit RGBA image stored uncompressed is 128 MiB).
pub const MAX_PNG_BYTES: u64 = 128 << 20;

/// Why PNG bytes could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum PngError {
    /// The header is not a PNG's.
    #[error("not a valid PNG: {0}")]
    NotPng(#[source] png::DecodingError),
    /// The header claims more pixels than [`MAX_PIXELS`], or a side longer than [`MAX_SIDE`].
    #[error(
        "the PNG claims {width}x{height} pixels, more than the {MAX_PIXELS} (at most {MAX_SIDE} a side) this reads"
    )]
    TooLarge {
        /// Claimed width.
        width: u32,
        /// Claimed height.
        height: u32,
    },
    /// The image data is damaged or truncated.
    #[error("corrupt PNG data: {0}")]
    Corrupt(#[source] png::DecodingError),
    /// A palette image the decoder could not expand.
    #[error("indexed PNG could not be expanded")]
    Indexed,
}

/// Reads a file of at most [`MAX_PNG_BYTES`].
fn read_bytes(path: &Path) -> Result<Vec<u8>, InputError> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|e| InputError::io(path, "cannot read file", e))?;
    let mut bytes = Vec::new();
    file.take(MAX_PNG_BYTES + 1).read_to_end(&mut bytes).map_err(|e| InputError::io(path, "cannot read file", e))?;
    if bytes.len() as u64 > MAX_PNG_BYTES {
        return Err(InputError::new(path, format!("larger than {} MiB: not an image this reads", MAX_PNG_BYTES >> 20)));
    }
    Ok(bytes)
}

/// Refuses a header claiming more than [`MAX_PIXELS`] or a side over [`MAX_SIDE`].
fn check_size(info: &png::Info) -> Result<(), PngError> {
    if u64::from(info.width) * u64::from(info.height) > MAX_PIXELS || info.width.max(info.height) > MAX_SIDE {
        return Err(PngError::TooLarge { width: info.width, height: info.height });
    }
    Ok(())
}

/// Reads and decodes a PNG file.
pub fn read_png(path: &Path) -> Result<DecodedPng, InputError> {
    let bytes = read_bytes(path)?;
    decode_png(&bytes).map_err(|e| {
        let message = e.to_string();
        InputError { source: Some(Box::new(e)), ..InputError::new(path, message) }
    })
}

/// Decodes PNG bytes, refusing headers that claim more than [`MAX_PIXELS`] before allocating.
pub fn decode_png(bytes: &[u8]) -> Result<DecodedPng, PngError> {
    let mut decoder = png::Decoder::new(Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(PngError::NotPng)?;
    check_size(reader.info())?;
    let size = reader
        .output_buffer_size()
        .ok_or(PngError::TooLarge { width: reader.info().width, height: reader.info().height })?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf).map_err(PngError::Corrupt)?;
    buf.truncate(info.buffer_size());
    let channels = match info.color_type {
        png::ColorType::Grayscale => Channels::Gray,
        png::ColorType::GrayscaleAlpha => Channels::GrayAlpha,
        png::ColorType::Rgb => Channels::Rgb,
        png::ColorType::Rgba => Channels::Rgba,
        png::ColorType::Indexed => return Err(PngError::Indexed),
    };
    let samples = match info.bit_depth {
        png::BitDepth::Sixteen => Samples::U16(buf.chunks_exact(2).map(|b| u16::from_be_bytes([b[0], b[1]])).collect()),
        _ => Samples::U8(buf),
    };
    Ok(DecodedPng { width: info.width, height: info.height, channels, samples })
}

/// Decodes a one-channel 16-bit PNG of `width × height` (a depth frame) straight into `out`
/// (`width × height` values, e.g. the buffer the frame is sent in), refusing any other kind or
/// size of image before a pixel is decoded.
pub fn read_gray16_into(path: &Path, width: u32, height: u32, out: &mut [u16]) -> Result<(), InputError> {
    decode_gray16_into(&read_bytes(path)?, path, width, height, out)
}

/// [`read_gray16_into`] on a file's bytes (read from `path`).
pub fn decode_gray16_into(
    bytes: &[u8],
    path: &Path,
    width: u32,
    height: u32,
    out: &mut [u16],
) -> Result<(), InputError> {
    let fail = |message: String| InputError::new(path, message);
    let mut reader =
        png::Decoder::new(Cursor::new(&bytes[..])).read_info().map_err(|e| fail(format!("not a valid PNG: {e}")))?;
    let (w, h) = (reader.info().width, reader.info().height);
    if (w, h) != (width, height) {
        return Err(fail(format!("depth is {w}x{h} but the camera is {width}x{height}")));
    }
    match reader.output_color_type() {
        (png::ColorType::Grayscale, png::BitDepth::Sixteen) => {}
        (colour, depth) => {
            return Err(fail(format!("depth PNG must be 16-bit with one channel, found {colour:?} {depth:?}")))
        }
    }
    if out.len() != width as usize * height as usize {
        return Err(fail(format!("{} values do not hold a {width}x{height} frame", out.len())));
    }
    reader.next_frame(bytemuck::cast_slice_mut(out)).map_err(|e| fail(format!("corrupt PNG data: {e}")))?;
    for v in out.iter_mut() {
        *v = u16::from_be(*v); // PNG stores 16-bit samples big-endian
    }
    Ok(())
}

/// Writes a one-channel 16-bit PNG (a depth image).
pub fn write_gray16(path: &Path, width: u32, height: u32, data: &[u16]) -> Result<(), InputError> {
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_be_bytes()).collect();
    write_png(path, width, height, png::ColorType::Grayscale, png::BitDepth::Sixteen, &bytes)
}

/// Writes a one-channel 8-bit PNG (a mask).
pub fn write_gray8(path: &Path, width: u32, height: u32, data: &[u8]) -> Result<(), InputError> {
    write_png(path, width, height, png::ColorType::Grayscale, png::BitDepth::Eight, data)
}

/// Writes an interleaved 8-bit RGB PNG (a colour frame).
pub fn write_rgb8(path: &Path, width: u32, height: u32, data: &[u8]) -> Result<(), InputError> {
    write_png(path, width, height, png::ColorType::Rgb, png::BitDepth::Eight, data)
}

fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    bytes: &[u8],
) -> Result<(), InputError> {
    let fail = |e: &dyn std::fmt::Display| InputError::new(path, format!("cannot write PNG: {e}"));
    // Whole or not at all: a PNG cut short by a crash is never left where a reader looks.
    let mut file = crate::AtomicFile::create(path)?;
    let mut encoder = png::Encoder::new(&mut file, width, height);
    encoder.set_color(color);
    encoder.set_depth(depth);
    let mut writer = encoder.write_header().map_err(|e| fail(&e))?;
    writer.write_image_data(bytes).map_err(|e| fail(&e))?;
    writer.finish().map_err(|e| fail(&e))?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sixteen_bit_round_trip() {
        let dir = std::env::temp_dir().join(format!("gf-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("d.png");
        write_gray16(&path, 3, 2, &[0, 1, 700, 65535, 256, 2]).unwrap();
        let png = read_png(&path).unwrap();
        assert_eq!((png.width, png.height, png.channels), (3, 2, Channels::Gray));
        match png.samples {
            Samples::U16(v) => assert_eq!(v, vec![0, 1, 700, 65535, 256, 2]),
            Samples::U8(_) => panic!("expected 16-bit samples"),
        }
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn a_depth_frame_decodes_into_a_given_buffer_and_only_if_it_fits() {
        let dir = std::env::temp_dir().join(format!("gf-png-into-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (depth, mask) = (dir.join("d.png"), dir.join("m.png"));
        write_gray16(&depth, 3, 2, &[0, 1, 700, 65535, 256, 2]).unwrap();
        write_gray8(&mask, 3, 2, &[0; 6]).unwrap();
        let mut out = [9u16; 6];
        read_gray16_into(&depth, 3, 2, &mut out).unwrap();
        assert_eq!(out, [0, 1, 700, 65535, 256, 2]);
        let err = read_gray16_into(&depth, 640, 480, &mut [0; 6]).unwrap_err().to_string();
        assert!(err.contains("d.png") && err.contains("depth is 3x2 but the camera is 640x480"), "{err}");
        let err = read_gray16_into(&mask, 3, 2, &mut out).unwrap_err().to_string();
        assert!(err.contains("must be 16-bit with one channel"), "{err}");
        assert!(read_gray16_into(&depth, 3, 2, &mut [0; 5]).is_err(), "a buffer of the wrong size");
        std::fs::remove_dir_all(dir).ok();
    }

    /// A small valid PNG whose IHDR is rewritten to claim `width × height` (CRC fixed up).
    fn claiming(width: u32, height: u32) -> Vec<u8> {
        let dir = std::env::temp_dir().join(format!("gf-png-claim-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write_gray16(&dir.join("s.png"), 2, 2, &[1, 2, 3, 4]).unwrap();
        let mut bytes = std::fs::read(dir.join("s.png")).unwrap();
        std::fs::remove_dir_all(dir).ok();
        // Signature (8), length (4), "IHDR" (4), then width and height.
        bytes[16..20].copy_from_slice(&width.to_be_bytes());
        bytes[20..24].copy_from_slice(&height.to_be_bytes());
        let crc = bytes[12..29].iter().fold(!0u32, |mut c, &b| {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 == 1 { (c >> 1) ^ 0xEDB8_8320 } else { c >> 1 };
            }
            c
        });
        bytes[29..33].copy_from_slice(&(!crc).to_be_bytes());
        bytes
    }

    #[test]
    fn a_header_claiming_a_huge_image_is_refused_before_allocating() {
        let e = decode_png(&claiming(20_000, 20_000)).unwrap_err();
        assert!(matches!(e, PngError::TooLarge { width: 20_000, height: 20_000 }), "{e}");
        // At the limit the header passes; the (missing) data is then corrupt, not a panic.
        assert!(matches!(decode_png(&claiming(4096, 4096)), Err(PngError::Corrupt(_))));
        // A strip of few pixels but a side past the limit (what the fuzz target timed out on).
        assert!(matches!(decode_png(&claiming(1, 164_064)), Err(PngError::TooLarge { width: 1, height: 164_064 })));
        assert!(matches!(decode_png(&claiming(1, 8192)), Err(PngError::Corrupt(_))));
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        assert!(decode_png(b"definitely not a png").is_err());
        let mut truncated = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut truncated, 4, 4);
            enc.set_color(png::ColorType::Grayscale);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&[7u8; 16]).unwrap();
        }
        truncated.truncate(truncated.len() - 20);
        assert!(decode_png(&truncated).is_err());
    }
}
