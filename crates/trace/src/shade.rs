//! Whitted shading: the Whitted illumination model (ambient, Lambert and Phong specular
//! terms under shadow rays), with recursive reflection and refraction.

use crate::accel::{Hit, SceneAccel};
use konstrukt_math::Color;
use konstrukt_math::glam::{Vec3, Vec3A};
use konstrukt_math::{reflect, refract};

/// How the light transport is cut off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadeSettings {
    /// Bounces of reflection or refraction followed from a primary ray (5 by default;
    /// 0 gives direct light only).
    pub max_depth: u32,
    /// A secondary ray is not traced when its weight in the pixel (the product of the
    /// `k_r` and `k_t` factors on its way) is below this: it could not change the
    /// 8-bit result.
    pub min_weight: f32,
    /// Colour of rays that leave the scene.
    pub background: Color,
}

impl Default for ShadeSettings {
    fn default() -> Self {
        Self {
            max_depth: 5,
            min_weight: 0.5 / 255.0,
            background: Color::BLACK,
        }
    }
}

/// The distance secondary rays start off a surface at `p`, along the geometric normal:
/// the benchmark protocol's `1e-4·(1 + max|P|)`, which scales with the float spacing.
#[inline]
pub fn offset_scale(p: Vec3A) -> f32 {
    1e-4 * (1.0 + p.abs().max_element())
}

/// The light arriving along the ray `origin + t·dir` (unit `dir`) from the scene,
/// following reflections and refractions as `settings` allow.
///
/// At a hit with face colour `C` (times the part's texture, if any), the Whitted
/// illumination model with a Phong specular term:
/// I = k_a·I_a·C + Σ_i (k_d·I_i·(n·L_i)·C·vis_i + k_s·I_i·(S·R_i)^N) + k_r·I_r + k_t·I_t
/// with `k_r` the material's reflectivity, `k_t` the face's transparency (the
/// material's, or `1 − alpha` of a face painted a colour of its own: see
/// [`SceneAccel::face`]), `k_a·I_a` the scene's ambient level,
/// `k_d = k_a = 1 − k_r − k_t` (clamped at 0, so that a mirror or a pane of glass does
/// not also glow with its own colour), `S` the direction to the viewer and `R_i` the
/// mirror direction of the light. `vis_i` is [`SceneAccel::transmittance`]: glass in
/// the way lets `k_t` of the light through per surface it crosses. Refraction follows
/// Snell's law with `n₁/n₂ = 1/ior` entering a part and `ior` leaving it (parts sit in
/// air; overlapping glass parts are not nested media); total internal reflection sends
/// the transmitted share along the mirror ray. A reflected or transmitted ray past
/// `max_depth` bounces is not traced: the ambient level `I_a` stands in for its light.
pub fn radiance(scene: &SceneAccel, settings: &ShadeSettings, origin: Vec3A, dir: Vec3A) -> Color {
    radiance_from(scene, settings, origin, dir, 0, 1.0)
}

/// [`radiance`] for a ray `depth` bounces after the primary ray, whose share of the
/// pixel is `weight`.
fn radiance_from(
    scene: &SceneAccel,
    settings: &ShadeSettings,
    origin: Vec3A,
    dir: Vec3A,
    depth: u32,
    weight: f32,
) -> Color {
    match scene.closest(origin, dir, f32::INFINITY) {
        None => settings.background,
        Some(hit) => HitShading::new(scene, origin, dir, &hit).finish(
            scene,
            settings,
            depth,
            weight,
            |_, ray| scene.transmittance(ray.origin, ray.dir, ray.dist),
        ),
    }
}

/// A shadow ray: from `origin` along the unit `dir` to the light at `dist`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShadowRay {
    pub(crate) origin: Vec3A,
    pub(crate) dir: Vec3A,
    pub(crate) dist: f32,
}

/// What shading a hit needs, computed once from the hit: the packet renderer traces
/// the shadow rays of eight hits together between [`Self::shadow_ray`] and
/// [`Self::finish`], with exactly the arithmetic [`radiance`] does one ray at a time.
pub(crate) struct HitShading<'a> {
    dir: Vec3A,
    mat: &'a konstrukt_scene::Material,
    base: Color,
    entering: bool,
    /// Shading and geometric normal, turned to the side the ray came from.
    n: Vec3A,
    ng: Vec3A,
    /// Where secondary rays start, either side of the surface.
    outside: Vec3A,
    inside: Vec3A,
    kr: f32,
    kt: f32,
    kd: f32,
}

impl<'a> HitShading<'a> {
    /// The shading of `hit` on the ray `origin + t·dir`.
    #[inline]
    pub(crate) fn new(scene: &'a SceneAccel, origin: Vec3A, dir: Vec3A, hit: &Hit) -> Self {
        let surf = scene.surface(origin, dir, hit);
        let inst = &scene.instances[hit.instance as usize];
        let mat = &inst.material;
        let face = inst.face(hit.slot);
        let mut base = face.color;
        if let Some(tex) = &inst.texture {
            base = base * tex.sample(surf.uv);
        }

        // Turn both normals to the side the ray came from.
        let entering = dir.dot(surf.geometric) < 0.0;
        let (mut n, ng) = if entering {
            (surf.normal, surf.geometric)
        } else {
            (-surf.normal, -surf.geometric)
        };
        if dir.dot(n) >= 0.0 {
            // The interpolated normal faces away at a silhouette: shade with the true one.
            n = ng;
        }
        let eps = offset_scale(surf.position);
        let kr = mat.reflectivity;
        let kt = face.transparency;
        Self {
            dir,
            mat,
            base,
            entering,
            n,
            ng,
            outside: surf.position + ng * eps,
            inside: surf.position - ng * eps,
            kr,
            kt,
            kd: (1.0 - kr - kt).max(0.0),
        }
    }

    /// The shadow ray towards `light` and `n·L`, or `None` where the light cannot
    /// add anything (behind the surface, or at the point itself).
    #[inline]
    pub(crate) fn shadow_ray(&self, light: &konstrukt_scene::Light) -> Option<(ShadowRay, f32)> {
        let to_light = Vec3A::from(light.position) - self.outside;
        let dist = to_light.length();
        if dist <= 0.0 || !dist.is_finite() {
            return None;
        }
        let l = to_light / dist;
        let ndl = self.n.dot(l);
        if ndl <= 0.0 {
            return None;
        }
        let ray = ShadowRay {
            origin: self.outside,
            dir: l,
            dist,
        };
        Some((ray, ndl))
    }

    /// The light leaving the hit: `vis(light_index, ray)` is the visibility of each
    /// light's [`Self::shadow_ray`], asked in light order and only where it is `Some`.
    pub(crate) fn finish(
        &self,
        scene: &SceneAccel,
        settings: &ShadeSettings,
        depth: u32,
        weight: f32,
        mut vis: impl FnMut(usize, &ShadowRay) -> f32,
    ) -> Color {
        let (dir, mat, base, n, ng) = (self.dir, self.mat, self.base, self.n, self.ng);
        let (kr, kt, kd) = (self.kr, self.kt, self.kd);
        let to_eye = -dir;
        let mut sum = base * (kd * scene.ambient);
        for (li, light) in scene.lights.iter().enumerate() {
            let Some((ray, ndl)) = self.shadow_ray(light) else {
                continue;
            };
            let l = ray.dir;
            let vis = vis(li, &ray);
            if vis <= 0.0 {
                continue;
            }
            let radiance = light.radiance();
            sum += base * radiance * (kd * ndl * vis);
            if mat.specular > 0.0 {
                let r = reflect(Vec3::from(-l), Vec3::from(n));
                let s = Vec3::from(to_eye).dot(r).max(0.0);
                sum += radiance * (mat.specular * s.powf(mat.shininess) * vis);
            }
        }

        if depth >= settings.max_depth {
            // A ray not followed further brings back the ambient light, the model's
            // stand-in for light from everywhere, rather than black: glass that keeps
            // bouncing a ray inside would otherwise show dark specks where it runs out.
            let cut = kr + kt;
            if cut > 0.0 {
                sum += Color::grey(scene.ambient) * cut;
            }
        } else {
            let (outside, inside) = (self.outside, self.inside);
            let mirror = || {
                let r = Vec3A::from(reflect(Vec3::from(dir), Vec3::from(n)));
                // A bent normal can send the mirror ray into the surface; use the true one.
                if r.dot(ng) > 0.0 {
                    r
                } else {
                    Vec3A::from(reflect(Vec3::from(dir), Vec3::from(ng)))
                }
            };
            if kr > 0.0 && weight * kr >= settings.min_weight {
                let c = radiance_from(scene, settings, outside, mirror(), depth + 1, weight * kr);
                sum += c * kr;
            }
            if kt > 0.0 && weight * kt >= settings.min_weight {
                let eta = if self.entering {
                    1.0 / mat.ior
                } else {
                    mat.ior
                };
                let c = match refract(Vec3::from(dir), Vec3::from(n), eta) {
                    Some(t) if Vec3A::from(t).dot(ng) < 0.0 => {
                        radiance_from(scene, settings, inside, t.into(), depth + 1, weight * kt)
                    }
                    // Total internal reflection (or a bent normal refracting outwards).
                    _ => radiance_from(scene, settings, outside, mirror(), depth + 1, weight * kt),
                };
                sum += c * kt;
            }
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::GeometrySettings;
    use konstrukt_math::glam::Quat;
    use konstrukt_math::{Camera, Transform};
    use konstrukt_mesh::StandardPart;
    use konstrukt_scene::{Light, Material, RenderScene};
    use std::sync::Arc;

    fn slab_scene(light: Vec3) -> RenderScene {
        let mut rs = RenderScene::new(vec![Light::white(light)], 0.1, Camera::default());
        let floor = Transform::new(
            Vec3::new(0.0, -0.5, 0.0),
            Quat::IDENTITY,
            Vec3::new(20.0, 1.0, 20.0),
        );
        rs.push(
            0,
            Arc::new(StandardPart::Cube.generate()),
            floor,
            Material::default(),
            None,
        );
        rs
    }

    #[test]
    fn lit_floor_is_ambient_plus_lambert() {
        let rs = slab_scene(Vec3::new(0.0, 10.0, 0.0));
        let accel = SceneAccel::new(&rs, &GeometrySettings::default());
        let c = radiance(
            &accel,
            &ShadeSettings::default(),
            Vec3A::new(0.0, 5.0, 0.0),
            Vec3A::NEG_Y,
        );
        // 0.8·(0.1 + 1·1): the light straight above.
        assert!(
            (c.0 - Vec3::splat(0.88)).abs().max_element() < 1e-4,
            "{c:?}"
        );
        let miss = radiance(
            &accel,
            &ShadeSettings::default(),
            Vec3A::new(0.0, 5.0, 0.0),
            Vec3A::Y,
        );
        assert_eq!(miss, Color::BLACK);
    }

    #[test]
    fn coloured_lights_and_specular() {
        let mut rs = slab_scene(Vec3::new(0.0, 10.0, 0.0));
        rs.lights[0].color = Color::rgb(1.0, 0.0, 0.5);
        rs.instances[0].material.specular = 0.5;
        rs.instances[0].material.shininess = 10.0;
        let accel = SceneAccel::new(&rs, &GeometrySettings::default());
        let c = radiance(
            &accel,
            &ShadeSettings::default(),
            Vec3A::new(0.0, 5.0, 0.0),
            Vec3A::NEG_Y,
        );
        // Ambient 0.08 on every channel; Lambert 0.8·light; the highlight (S·R = 1)
        // adds 0.5·light.
        let want = Vec3::new(0.08 + 0.8 + 0.5, 0.08, 0.08 + 0.4 + 0.25);
        assert!((c.0 - want).abs().max_element() < 1e-4, "{c:?}");
    }
}
