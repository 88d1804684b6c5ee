//! 8-bit grey and RGB images, PNG files, pixel conversion and image comparison.
//!
//! The conversions are those of `docs/ray-tracer.md` ("Pixels"): a colour channel `c`
//! becomes `floor(255·clamp(c, 0, 1) + 0.5)`, grey is `(77·r + 150·g + 29·b + 128) >> 8`
//! on the 8-bit values, a grey pixel travels as one 32-bit word and an RGB pixel as
//! `r | g << 8 | b << 16`. Comparison reports the pixels that differ, the largest
//! difference and the PSNR `10·log10(255²/MSE)` (∞ when identical).

use std::fmt;
use std::io::Cursor;
use std::path::Path;

/// Pixel layout of an [`Image`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    /// One 8-bit grey value per pixel (what the thesis sent).
    Grey,
    /// Three 8-bit values (r, g, b) per pixel.
    Rgb,
}

impl PixelFormat {
    /// Bytes per pixel.
    pub fn channels(self) -> usize {
        match self {
            PixelFormat::Grey => 1,
            PixelFormat::Rgb => 3,
        }
    }
}

impl fmt::Display for PixelFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PixelFormat::Grey => "grey",
            PixelFormat::Rgb => "rgb",
        })
    }
}

/// Why an image operation failed.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// Two images of different sizes were compared.
    #[error("image sizes differ: {0}×{1} vs {2}×{3}")]
    SizeMismatch(u32, u32, u32, u32),
    /// Two images of different pixel formats were compared.
    #[error("pixel formats differ: {0} vs {1}")]
    FormatMismatch(PixelFormat, PixelFormat),
    /// A buffer has the wrong length for the size.
    #[error("{what}: expected {expected} values for the image size, got {got}")]
    BadLength {
        /// Which buffer.
        what: &'static str,
        /// Values expected.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A pixel word has bits set outside its format.
    #[error("pixel word {index} is {word:#010x}, which is not a {format} pixel")]
    BadWord {
        /// Index of the word.
        index: usize,
        /// Its value.
        word: u32,
        /// The format it should be in.
        format: PixelFormat,
    },
    /// A PNG could not be decoded or has a layout this type does not hold.
    #[error("PNG: {0}")]
    Png(String),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        message: String,
    },
}

/// One colour channel in 0…1 (clamped) to 8 bits: `floor(255·clamp(c, 0, 1) + 0.5)`.
/// NaN becomes 0.
pub fn channel_to_u8(c: f64) -> u8 {
    if c.is_nan() {
        return 0;
    }
    (255.0 * c.clamp(0.0, 1.0) + 0.5).floor() as u8
}

/// Grey value of 8-bit RGB: `(77·r + 150·g + 29·b + 128) >> 8`.
pub fn grey_from_rgb(r: u8, g: u8, b: u8) -> u8 {
    ((77 * r as u32 + 150 * g as u32 + 29 * b as u32 + 128) >> 8) as u8
}

/// An RGB pixel as one 32-bit word: `r | g << 8 | b << 16`.
pub fn pack_rgb(rgb: [u8; 3]) -> u32 {
    rgb[0] as u32 | (rgb[1] as u32) << 8 | (rgb[2] as u32) << 16
}

/// The inverse of [`pack_rgb`] (the top byte is ignored).
pub fn unpack_rgb(word: u32) -> [u8; 3] {
    [word as u8, (word >> 8) as u8, (word >> 16) as u8]
}

/// An 8-bit image, rows top to bottom, pixels left to right.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    width: u32,
    height: u32,
    format: PixelFormat,
    data: Vec<u8>,
}

impl Image {
    /// A black image.
    pub fn new(format: PixelFormat, width: u32, height: u32) -> Image {
        Image {
            width,
            height,
            format,
            data: vec![0; width as usize * height as usize * format.channels()],
        }
    }

    /// An image from raw bytes (`channels` bytes per pixel, rows top to bottom).
    pub fn from_raw(
        format: PixelFormat,
        width: u32,
        height: u32,
        data: Vec<u8>,
    ) -> Result<Image, ImageError> {
        let expected = width as usize * height as usize * format.channels();
        if data.len() != expected {
            return Err(ImageError::BadLength {
                what: "raw bytes",
                expected,
                got: data.len(),
            });
        }
        Ok(Image {
            width,
            height,
            format,
            data,
        })
    }

    /// An image from pixel words as the firmware sends them: a grey pixel is a word in
    /// 0…255, an RGB pixel is `r | g << 8 | b << 16`. Any other bit set is an error.
    pub fn from_words(
        format: PixelFormat,
        width: u32,
        height: u32,
        words: &[u32],
    ) -> Result<Image, ImageError> {
        let expected = width as usize * height as usize;
        if words.len() != expected {
            return Err(ImageError::BadLength {
                what: "pixel words",
                expected,
                got: words.len(),
            });
        }
        let mask = match format {
            PixelFormat::Grey => 0xff,
            PixelFormat::Rgb => 0xff_ffff,
        };
        let mut img = Image::new(format, width, height);
        for (index, &word) in words.iter().enumerate() {
            if word & !mask != 0 {
                return Err(ImageError::BadWord {
                    index,
                    word,
                    format,
                });
            }
            match format {
                PixelFormat::Grey => img.data[index] = word as u8,
                PixelFormat::Rgb => {
                    img.data[3 * index..3 * index + 3].copy_from_slice(&unpack_rgb(word))
                }
            }
        }
        Ok(img)
    }

    /// The pixels as words, the inverse of [`Image::from_words`].
    pub fn to_words(&self) -> Vec<u32> {
        match self.format {
            PixelFormat::Grey => self.data.iter().map(|&g| g as u32).collect(),
            PixelFormat::Rgb => self
                .data
                .chunks_exact(3)
                .map(|p| pack_rgb([p[0], p[1], p[2]]))
                .collect(),
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Pixel format.
    pub fn format(&self) -> PixelFormat {
        self.format
    }

    /// Raw bytes, `format.channels()` per pixel.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    fn index(&self, x: u32, y: u32) -> Option<usize> {
        (x < self.width && y < self.height)
            .then(|| (y as usize * self.width as usize + x as usize) * self.format.channels())
    }

    /// The pixel as RGB (a grey pixel as three equal values); `None` outside the image.
    pub fn rgb(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        let i = self.index(x, y)?;
        Some(match self.format {
            PixelFormat::Grey => [self.data[i]; 3],
            PixelFormat::Rgb => [self.data[i], self.data[i + 1], self.data[i + 2]],
        })
    }

    /// The pixel as grey (an RGB pixel converted by [`grey_from_rgb`]); `None` outside.
    pub fn grey(&self, x: u32, y: u32) -> Option<u8> {
        let i = self.index(x, y)?;
        Some(match self.format {
            PixelFormat::Grey => self.data[i],
            PixelFormat::Rgb => grey_from_rgb(self.data[i], self.data[i + 1], self.data[i + 2]),
        })
    }

    /// Sets a pixel from RGB (converted to grey for a grey image); ignored outside.
    pub fn set_rgb(&mut self, x: u32, y: u32, rgb: [u8; 3]) {
        if let Some(i) = self.index(x, y) {
            match self.format {
                PixelFormat::Grey => self.data[i] = grey_from_rgb(rgb[0], rgb[1], rgb[2]),
                PixelFormat::Rgb => self.data[i..i + 3].copy_from_slice(&rgb),
            }
        }
    }

    /// Sets a pixel from grey (three equal values in an RGB image); ignored outside.
    pub fn set_grey(&mut self, x: u32, y: u32, g: u8) {
        if let Some(i) = self.index(x, y) {
            match self.format {
                PixelFormat::Grey => self.data[i] = g,
                PixelFormat::Rgb => self.data[i..i + 3].copy_from_slice(&[g; 3]),
            }
        }
    }

    /// The grey version of the image (a copy if it is grey already).
    pub fn to_grey(&self) -> Image {
        match self.format {
            PixelFormat::Grey => self.clone(),
            PixelFormat::Rgb => Image {
                width: self.width,
                height: self.height,
                format: PixelFormat::Grey,
                data: self
                    .data
                    .chunks_exact(3)
                    .map(|p| grey_from_rgb(p[0], p[1], p[2]))
                    .collect(),
            },
        }
    }

    /// The image as a PNG file in memory (8-bit grey or 8-bit RGB).
    pub fn encode_png(&self) -> Result<Vec<u8>, ImageError> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, self.width, self.height);
        enc.set_color(match self.format {
            PixelFormat::Grey => png::ColorType::Grayscale,
            PixelFormat::Rgb => png::ColorType::Rgb,
        });
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc
            .write_header()
            .map_err(|e| ImageError::Png(e.to_string()))?;
        w.write_image_data(&self.data)
            .map_err(|e| ImageError::Png(e.to_string()))?;
        w.finish().map_err(|e| ImageError::Png(e.to_string()))?;
        Ok(out)
    }

    /// Writes the image as a PNG file.
    pub fn write_png(&self, path: impl AsRef<Path>) -> Result<(), ImageError> {
        let path = path.as_ref();
        let bytes = self.encode_png()?;
        std::fs::write(path, bytes).map_err(|e| ImageError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// Decodes an 8-bit grey or RGB PNG (as [`Image::encode_png`] writes them).
    pub fn decode_png(bytes: &[u8]) -> Result<Image, ImageError> {
        let png_err = |e: png::DecodingError| ImageError::Png(e.to_string());
        let dec = png::Decoder::new(Cursor::new(bytes));
        let mut reader = dec.read_info().map_err(png_err)?;
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| ImageError::Png("image too large".into()))?;
        let mut buf = vec![0; size];
        let info = reader.next_frame(&mut buf).map_err(png_err)?;
        if info.bit_depth != png::BitDepth::Eight {
            return Err(ImageError::Png(format!(
                "bit depth {:?} is not 8",
                info.bit_depth
            )));
        }
        let format = match info.color_type {
            png::ColorType::Grayscale => PixelFormat::Grey,
            png::ColorType::Rgb => PixelFormat::Rgb,
            other => {
                return Err(ImageError::Png(format!(
                    "colour type {other:?} not supported"
                )))
            }
        };
        buf.truncate(info.buffer_size());
        // Rows may be padded to `line_size`; repack them tightly.
        let row = info.width as usize * format.channels();
        let data = if info.line_size == row {
            buf
        } else {
            buf.chunks(info.line_size)
                .flat_map(|r| r[..row.min(r.len())].iter().copied())
                .collect()
        };
        Image::from_raw(format, info.width, info.height, data)
    }

    /// Reads a PNG file.
    pub fn read_png(path: impl AsRef<Path>) -> Result<Image, ImageError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| ImageError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Image::decode_png(&bytes)
    }

    /// Compares two images of the same size and format (see [`Comparison`]).
    pub fn compare(&self, other: &Image) -> Result<Comparison, ImageError> {
        if (self.width, self.height) != (other.width, other.height) {
            return Err(ImageError::SizeMismatch(
                self.width,
                self.height,
                other.width,
                other.height,
            ));
        }
        if self.format != other.format {
            return Err(ImageError::FormatMismatch(self.format, other.format));
        }
        let ch = self.format.channels();
        let mut differing = 0;
        let mut max_diff = 0u8;
        let mut sum_sq = 0u64;
        for (a, b) in self.data.chunks_exact(ch).zip(other.data.chunks_exact(ch)) {
            let mut differs = false;
            for (&x, &y) in a.iter().zip(b) {
                let d = x.abs_diff(y);
                differs |= d != 0;
                max_diff = max_diff.max(d);
                sum_sq += d as u64 * d as u64;
            }
            differing += differs as usize;
        }
        let values = self.data.len();
        let mse = if values == 0 {
            0.0
        } else {
            sum_sq as f64 / values as f64
        };
        Ok(Comparison {
            pixels: values / ch,
            differing,
            max_diff,
            mse,
            psnr: psnr(mse),
        })
    }
}

/// PSNR in dB of a mean squared error on 8-bit values: `10·log10(255²/mse)`, ∞ for 0.
pub fn psnr(mse: f64) -> f64 {
    if mse <= 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0 * 255.0 / mse).log10()
    }
}

/// The difference between two images, on their 8-bit values.
///
/// For RGB images a pixel differs when any channel differs; the largest difference and
/// the mean squared error run over all channel values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// Pixels compared.
    pub pixels: usize,
    /// Pixels that differ.
    pub differing: usize,
    /// Largest absolute difference of one value.
    pub max_diff: u8,
    /// Mean squared difference per value.
    pub mse: f64,
    /// `10·log10(255²/mse)` in dB, `f64::INFINITY` when identical.
    pub psnr: f64,
}

impl Comparison {
    /// True when the images are identical.
    pub fn identical(&self) -> bool {
        self.differing == 0
    }
}

impl fmt::Display for Comparison {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} of {} pixels differ, max difference {}, PSNR ",
            self.differing, self.pixels, self.max_diff
        )?;
        if self.psnr.is_infinite() {
            write!(f, "∞ dB")
        } else {
            write!(f, "{:.2} dB", self.psnr)
        }
    }
}
