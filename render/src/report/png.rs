//! The pixels every PNG plot is drawn into, and their encoding.
//!
//! plotters draws into an RGB buffer (`BitMapBackend::with_buffer`), and the workspace's `image`
//! crate writes the PNG. plotters' own file encoder (its `bitmap_encoder` feature) would compile a
//! second, older `image` (0.24) beside the one the viewer and the tests use: about 45 s of a cold
//! build on a 2-core machine, for the same file.

use super::ReportError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// An RGB8 image of `size` pixels (width, height), white until drawn on.
pub struct PngBuffer {
    rgb: Vec<u8>,
    size: (u32, u32),
}

impl PngBuffer {
    /// A white image of `size` = (width, height) [px].
    pub fn new(size: (u32, u32)) -> Self {
        let len = size.0 as usize * size.1 as usize * 3;
        Self {
            rgb: vec![255; len],
            size,
        }
    }

    /// The drawing area over the whole image (plotters' root area).
    pub fn area(&mut self) -> DrawingArea<BitMapBackend<'_>, Shift> {
        BitMapBackend::with_buffer(&mut self.rgb, self.size).into_drawing_area()
    }

    /// Writes the image to `path` as a PNG; the error names the file.
    pub fn save(self, path: &Path) -> Result<(), ReportError> {
        image::save_buffer_with_format(
            path,
            &self.rgb,
            self.size.0,
            self.size.1,
            image::ExtendedColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .map_err(|e| ReportError::Draw {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_is_drawn_is_what_the_png_holds() {
        let dir = std::env::temp_dir().join(format!("rig-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("square.png");
        let mut png = PngBuffer::new((40, 30));
        let root = png.area();
        root.draw(&Rectangle::new([(10, 5), (20, 15)], RED.filled()))
            .expect("draw");
        root.present().expect("present");
        drop(root);
        png.save(&path).expect("save");
        let img = image::open(&path).expect("read back").to_rgb8();
        assert_eq!(img.dimensions(), (40, 30));
        assert_eq!(img.get_pixel(15, 10).0, [255, 0, 0], "inside the square");
        assert_eq!(img.get_pixel(30, 25).0, [255, 255, 255], "outside: white");
        let missing = dir.join("no-such-dir").join("x.png");
        let err = PngBuffer::new((4, 4)).save(&missing).expect_err("no dir");
        assert!(err.to_string().contains("no-such-dir"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
