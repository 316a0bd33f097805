//! Images shown to OpenCV without copying, and the conversions that must copy.

use feelforce_schemas::{Header, Image, ImageEncoding};
use feelforce_vision::convert::{image_from_mat, image_from_vec, mat_from_image, mat_view};
use feelforce_vision::opencv::core::{CV_8UC1, CV_8UC3, Vec3b};
use feelforce_vision::opencv::prelude::*;

fn image(encoding: ImageEncoding, bpp: usize) -> Image {
    Image {
        header: Header::new(1, "camera_1"),
        encoding,
        width: 4,
        height: 3,
        data: (0..(12 * bpp) as u32)
            .map(|i| (i * 7 % 251) as u8)
            .collect(),
    }
}

#[test]
fn bgr8_and_mono8_images_are_viewed_in_place() {
    for (enc, bpp, typ) in [
        (ImageEncoding::Bgr8, 3, CV_8UC3),
        (ImageEncoding::Mono8, 1, CV_8UC1),
    ] {
        let img = image(enc, bpp);
        let view = mat_view(&img).unwrap();
        assert_eq!(view.data(), img.data.as_ptr(), "{enc:?}: no copy");
        assert_eq!((view.cols(), view.rows(), view.typ()), (4, 3, typ));
        assert_eq!(view.data_bytes().unwrap(), &img.data[..]);
        // the same pixels as the owned conversion
        let owned = mat_from_image(&img).unwrap();
        assert_eq!(owned.data_bytes().unwrap(), view.data_bytes().unwrap());
    }
}

#[test]
fn rgb8_images_are_converted_to_bgr() {
    let img = image(ImageEncoding::Rgb8, 3);
    let view = mat_view(&img).unwrap();
    assert_ne!(view.data(), img.data.as_ptr());
    let px = view.at_2d::<Vec3b>(0, 0).unwrap();
    assert_eq!(
        [px[0], px[1], px[2]],
        [img.data[2], img.data[1], img.data[0]]
    );
}

#[test]
fn a_wrong_byte_count_is_an_error_not_a_view_past_the_buffer() {
    let mut img = image(ImageEncoding::Bgr8, 3);
    img.data = img.data[..35].into();
    let e = mat_view(&img).err().unwrap().to_string();
    assert!(e.contains("35 bytes") && e.contains("expected 36"), "{e}");
    let e = image_from_vec(vec![0; 10], 4, 3, ImageEncoding::Bgr8, Header::new(0, "c"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("10 bytes"), "{e}");
    assert!(image_from_vec(vec![0; 10], 4, 3, ImageEncoding::Jpeg, Header::new(0, "c")).is_err());
}

#[test]
fn a_vec_becomes_an_image_without_a_copy_and_a_mat_with_one() {
    let data = vec![9u8; 36];
    let ptr = data.as_ptr();
    let img = image_from_vec(data, 4, 3, ImageEncoding::Bgr8, Header::new(0, "c")).unwrap();
    assert_eq!(img.data.as_ptr(), ptr);
    let m = mat_from_image(&img).unwrap();
    let back = image_from_mat(&m, Header::new(0, "c"), false).unwrap();
    assert_eq!(back.data, img.data);
    assert_ne!(
        back.data.as_ptr(),
        m.data(),
        "a Mat's pixels are copied once"
    );
}
