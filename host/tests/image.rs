//! Pixel conversion, words, PNG and comparison of `ppds_host::image`.

use ppds_host::image::{
    channel_to_u8, grey_from_rgb, pack_rgb, psnr, unpack_rgb, Image, ImageError, PixelFormat,
};

#[test]
fn channel_conversion_rounds_half_up_and_clamps() {
    assert_eq!(channel_to_u8(0.0), 0);
    assert_eq!(channel_to_u8(1.0), 255);
    assert_eq!(channel_to_u8(-3.0), 0);
    assert_eq!(channel_to_u8(7.0), 255);
    assert_eq!(channel_to_u8(0.5), 128); // 127.5 + 0.5 = 128
    assert_eq!(channel_to_u8(1.0 / 255.0), 1);
    assert_eq!(channel_to_u8(0.49 / 255.0), 0);
    assert_eq!(channel_to_u8(0.51 / 255.0), 1);
    assert_eq!(channel_to_u8(f64::NAN), 0);
    assert_eq!(channel_to_u8(f64::INFINITY), 255);
}

#[test]
fn grey_weights() {
    assert_eq!(grey_from_rgb(0, 0, 0), 0);
    assert_eq!(grey_from_rgb(255, 255, 255), 255);
    assert_eq!(grey_from_rgb(255, 0, 0), 77); // (19635 + 128) >> 8
    assert_eq!(grey_from_rgb(0, 255, 0), 149); // (38250 + 128) >> 8
    assert_eq!(grey_from_rgb(0, 0, 255), 29); // (7395 + 128) >> 8
    for g in 0..=255u8 {
        assert_eq!(grey_from_rgb(g, g, g), g);
    }
}

#[test]
fn words() {
    assert_eq!(pack_rgb([1, 2, 3]), 0x0003_0201);
    assert_eq!(unpack_rgb(0xff03_0201), [1, 2, 3]);
    let img = Image::from_words(PixelFormat::Rgb, 2, 1, &[0x0003_0201, 0x00ff_ffff]).unwrap();
    assert_eq!(img.rgb(0, 0), Some([1, 2, 3]));
    assert_eq!(img.to_words(), [0x0003_0201, 0x00ff_ffff]);
    let g = Image::from_words(PixelFormat::Grey, 2, 2, &[0, 1, 2, 255]).unwrap();
    assert_eq!(g.grey(1, 1), Some(255));
    assert_eq!(g.to_words(), [0, 1, 2, 255]);
    assert!(matches!(
        Image::from_words(PixelFormat::Grey, 1, 1, &[256]),
        Err(ImageError::BadWord { index: 0, .. })
    ));
    assert!(matches!(
        Image::from_words(PixelFormat::Rgb, 1, 1, &[0x0100_0000]),
        Err(ImageError::BadWord { .. })
    ));
    assert!(matches!(
        Image::from_words(PixelFormat::Grey, 2, 2, &[0; 3]),
        Err(ImageError::BadLength { .. })
    ));
}

#[test]
fn pixel_access_and_grey_conversion() {
    let mut img = Image::new(PixelFormat::Rgb, 3, 2);
    img.set_rgb(2, 1, [255, 0, 0]);
    img.set_grey(0, 0, 9);
    img.set_rgb(3, 0, [1, 1, 1]); // outside: ignored
    assert_eq!(img.rgb(2, 1), Some([255, 0, 0]));
    assert_eq!(img.rgb(0, 0), Some([9, 9, 9]));
    assert_eq!(img.grey(2, 1), Some(77));
    assert_eq!(img.rgb(3, 0), None);
    let g = img.to_grey();
    assert_eq!(g.format(), PixelFormat::Grey);
    assert_eq!(g.grey(2, 1), Some(77));
    assert_eq!(g.data().len(), 6);
}

#[test]
fn comparison() {
    let a = Image::new(PixelFormat::Grey, 10, 10);
    let same = a.compare(&a).unwrap();
    assert!(same.identical());
    assert_eq!(same.psnr, f64::INFINITY);
    assert_eq!(
        same.to_string(),
        "0 of 100 pixels differ, max difference 0, PSNR ∞ dB"
    );

    let mut b = a.clone();
    b.set_grey(3, 4, 10);
    let c = a.compare(&b).unwrap();
    assert_eq!((c.pixels, c.differing, c.max_diff), (100, 1, 10));
    assert_eq!(c.mse, 1.0); // 10² / 100
    assert!((c.psnr - 10.0 * 65025f64.log10()).abs() < 1e-12);
    assert_eq!(c.psnr, psnr(1.0));

    // RGB: a pixel differs when any channel does; MSE over all channel values.
    let x = Image::new(PixelFormat::Rgb, 2, 1);
    let mut y = x.clone();
    y.set_rgb(1, 0, [0, 6, 0]);
    let c = x.compare(&y).unwrap();
    assert_eq!((c.differing, c.max_diff), (1, 6));
    assert_eq!(c.mse, 6.0); // 36 / 6 values

    assert!(matches!(
        a.compare(&Image::new(PixelFormat::Grey, 10, 9)),
        Err(ImageError::SizeMismatch(10, 10, 10, 9))
    ));
    assert!(matches!(
        a.compare(&Image::new(PixelFormat::Rgb, 10, 10)),
        Err(ImageError::FormatMismatch(..))
    ));
}

#[test]
fn png_round_trip() {
    let mut rgb = Image::new(PixelFormat::Rgb, 5, 3);
    let mut grey = Image::new(PixelFormat::Grey, 5, 3);
    for y in 0..3 {
        for x in 0..5 {
            rgb.set_rgb(x, y, [x as u8 * 50, y as u8 * 100, 7]);
            grey.set_grey(x, y, (x * 3 + y) as u8 * 10);
        }
    }
    for img in [&rgb, &grey] {
        let bytes = img.encode_png().unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&Image::decode_png(&bytes).unwrap(), img);
    }
    let dir = std::env::temp_dir().join(format!("ppds-host-image-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("grey.png");
    grey.write_png(&path).unwrap();
    assert_eq!(Image::read_png(&path).unwrap(), grey);
    std::fs::remove_dir_all(&dir).unwrap();

    assert!(matches!(
        Image::decode_png(b"not a png"),
        Err(ImageError::Png(_))
    ));
    assert!(matches!(
        grey.write_png("/nonexistent/dir/x.png"),
        Err(ImageError::Io { .. })
    ));
}
