//! Fuzzes texture decoding: any bytes give a texture within the size limit whose
//! samples are finite colours, or a one-line error naming the file.
#![no_main]

use konstrukt_math::glam::{Vec2, Vec3};
use konstrukt_mesh::Texture;
use konstrukt_testkit::assert_one_line_naming;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|bytes: &[u8]| {
    let texture = match Texture::decode(bytes, Path::new("fuzz.png")) {
        Ok(t) => t,
        Err(e) => {
            assert_one_line_naming(&e, "fuzz.png");
            return;
        }
    };
    let (w, h) = (texture.width(), texture.height());
    assert!(w > 0 && h > 0, "empty texture {w}×{h}");
    assert!(
        w <= Texture::MAX_SIZE && h <= Texture::MAX_SIZE,
        "texture {w}×{h} is over the limit"
    );
    let uvs = [
        Vec2::ZERO,
        Vec2::ONE,
        Vec2::new(0.5, 0.5),
        Vec2::new(-3.7, 12.25),
        Vec2::new(1e30, -1e30),
        Vec2::new(f32::NAN, f32::INFINITY),
    ];
    for uv in uvs {
        let c = texture.sample(uv);
        assert!(c.is_finite(), "sample at {uv} is {c:?}");
        assert!(
            c.0.cmpge(Vec3::ZERO).all() && c.0.cmple(Vec3::ONE).all(),
            "sample at {uv} is {c:?}, outside 0..=1"
        );
    }
    let c = texture.texel(w - 1, h - 1);
    assert!(c.is_finite(), "last texel is {c:?}");
});
