//! The image loader: mutations of a real PNG and a real JPEG frame (headers, chunk lengths,
//! markers, cut-offs) and raw bytes. Whatever the bytes, the decoder answers within the time
//! limit, never decodes more than the size it was asked for, and a JPEG it accepts ends in its
//! end-of-image marker.

use super::mutate::{apply, config, mutations, one_line, timed};
use image::DynamicImage;
use nao_camcal::scene::decode_image;
use proptest::prelude::*;
use std::sync::OnceLock;

const SIZE: (u32, u32) = (160, 120);

/// A small frame with lines on carpet, as PNG and as JPEG.
fn seeds() -> &'static (Vec<u8>, Vec<u8>) {
    static SEEDS: OnceLock<(Vec<u8>, Vec<u8>)> = OnceLock::new();
    SEEDS.get_or_init(|| {
        let frame = image::RgbImage::from_fn(SIZE.0, SIZE.1, |x, y| {
            let line = (55..60).contains(&y) || (x + y) % 50 < 3;
            image::Rgb(if line { [220, 220, 215] } else { [40, 120, 50] })
        });
        let mut png = Vec::new();
        DynamicImage::ImageRgb8(frame.clone())
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
            .encode_image(&frame)
            .unwrap();
        (png, jpeg)
    })
}

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    for expected in [Some(SIZE), None] {
        match timed("decode_image", || decode_image(bytes, expected))? {
            Ok(image) => {
                if let Some((w, h)) = expected {
                    prop_assert_eq!((image.width(), image.height()), (w, h));
                }
                prop_assert!(image.width() <= nao_camcal::scene::MAX_IMAGE_SIDE);
                prop_assert!(image.height() <= nao_camcal::scene::MAX_IMAGE_SIDE);
                if bytes.starts_with(&[0xFF, 0xD8]) {
                    prop_assert!(bytes.ends_with(&[0xFF, 0xD9]), "a cut JPEG was accepted");
                }
            }
            Err(e) => one_line(&format!("error: {e}"))?,
        }
    }
    Ok(())
}

#[test]
fn the_seeds_decode() {
    let (png, jpeg) = seeds();
    for seed in [png, jpeg] {
        assert_eq!(decode_image(seed, Some(SIZE)).unwrap().width(), SIZE.0);
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_mutated_png_decodes_or_is_refused_in_one_line(m in mutations()) {
        check(&apply(&seeds().0, &m))?;
    }

    #[test]
    fn a_mutated_jpeg_decodes_or_is_refused_in_one_line(m in mutations()) {
        check(&apply(&seeds().1, &m))?;
    }

    #[test]
    fn raw_bytes_are_refused_in_one_line(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        check(&bytes)?;
    }
}
