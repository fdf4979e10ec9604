//! The pinhole camera of the scene contract: view and Vulkan projection matrices and the ray
//! through each pixel centre. Pure CPU.
//!
//! World space is right-handed. Clip space is Vulkan's: y down, depth 0..1. Row 0 of an image is
//! its top, and the ray of pixel (px, py) passes through the pixel's centre (px + ½, py + ½).
//! The projection's centre (where the target appears) is the image centre moved by `shift_px`:
//! the viewer moves it left by half its panel, so that the volume sits in the area the panel
//! leaves, and every drawing and the reference project the same way.

use glam::{DMat4, DVec3, Mat4};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub up: DVec3,
    pub fov_y_deg: f64,
    pub width: u32,
    pub height: u32,
    /// Pixels by which the projection's centre sits right of and below the image centre.
    pub shift_px: [f64; 2],
}

/// An orthonormal frame: `forward` points from the eye to the target.
#[derive(Clone, Copy, Debug)]
pub struct Basis {
    pub right: DVec3,
    pub up: DVec3,
    pub forward: DVec3,
}

impl Camera {
    /// A view that frames a box of `extent` centred at the origin: its bounding sphere fills 90 %
    /// of the smaller image side, seen from the front-right and a little above, with +z up (the
    /// superior direction of RAS scans).
    pub fn framing(extent: [f64; 3], width: u32, height: u32) -> Camera {
        let radius = 0.5 * DVec3::from(extent).length();
        let fov_y_deg: f64 = 30.0;
        let aspect = width as f64 / height as f64;
        let half = (fov_y_deg.to_radians() / 2.0).tan() * aspect.min(1.0);
        let distance = radius / (0.9 * half.atan()).sin();
        let direction = DVec3::new(0.45, 1.0, 0.35).normalize();
        Camera {
            eye: direction * distance,
            target: DVec3::ZERO,
            up: DVec3::Z,
            fov_y_deg,
            width,
            height,
            shift_px: [0.0; 2],
        }
    }

    /// A camera looking at the origin from `direction`, at the distance where a length `voxel`
    /// covers `magnification` pixels at the origin (30° vertical field of view).
    pub fn at_magnification(
        direction: DVec3,
        up: DVec3,
        voxel: f64,
        magnification: f64,
        width: u32,
        height: u32,
    ) -> Camera {
        let fov_y_deg: f64 = 30.0;
        let footprint = voxel / magnification;
        let distance = footprint * height as f64 / (2.0 * (fov_y_deg.to_radians() / 2.0).tan());
        Camera {
            eye: direction.normalize() * distance,
            target: DVec3::ZERO,
            up,
            fov_y_deg,
            width,
            height,
            shift_px: [0.0; 2],
        }
    }

    /// The world size of one pixel at the target's distance.
    pub fn pixel_footprint(&self) -> f64 {
        let distance = (self.eye - self.target).length();
        2.0 * distance * (self.fov_y_deg.to_radians() / 2.0).tan() / self.height as f64
    }

    pub fn basis(&self) -> Basis {
        let forward = (self.target - self.eye).normalize();
        let right = forward.cross(self.up).normalize();
        let up = right.cross(forward);
        Basis { right, up, forward }
    }

    /// Where the projection's centre lies in Vulkan NDC (x right, y down).
    pub fn centre_ndc(&self) -> [f64; 2] {
        [
            2.0 * self.shift_px[0] / self.width as f64,
            2.0 * self.shift_px[1] / self.height as f64,
        ]
    }

    /// The unit direction of the ray through the centre of pixel (px, py).
    pub fn ray_direction(&self, px: u32, py: u32) -> DVec3 {
        self.ray_through(px as f64 + 0.5, py as f64 + 0.5)
    }

    /// The unit direction of the ray through the image point (x, y), in pixels from the image's
    /// top-left corner (a pixel's centre is at + ½).
    pub fn ray_through(&self, x: f64, y: f64) -> DVec3 {
        let b = self.basis();
        let tan_half = (self.fov_y_deg.to_radians() / 2.0).tan();
        let aspect = self.width as f64 / self.height as f64;
        let [cx, cy] = self.centre_ndc();
        let ndc_x = 2.0 * x / self.width as f64 - 1.0 - cx;
        let ndc_y = 1.0 - 2.0 * y / self.height as f64 + cy;
        (b.forward + b.right * (ndc_x * tan_half * aspect) + b.up * (ndc_y * tan_half)).normalize()
    }

    /// World → Vulkan clip space, with near and far planes around a sphere of `radius` at the
    /// origin (nothing outside it is drawn).
    pub fn view_projection(&self, radius: f64) -> Mat4 {
        let distance = (self.eye - DVec3::ZERO).length();
        let near = (distance - radius).max(radius * 1e-3) * 0.5;
        let far = distance + 2.0 * radius;
        let view = DMat4::look_at_rh(self.eye, self.target, self.up);
        let mut proj = DMat4::perspective_rh(
            self.fov_y_deg.to_radians(),
            self.width as f64 / self.height as f64,
            near,
            far,
        );
        proj.y_axis.y = -proj.y_axis.y;
        // The shift moves every point's NDC by the same amount: x' = x + c·w before the divide.
        let [cx, cy] = self.centre_ndc();
        let shift = DMat4::from_translation(DVec3::new(cx, cy, 0.0));
        (shift * proj * view).as_mat4()
    }

    /// The camera turned by `degrees` about `axis` through the target.
    pub fn orbited(&self, axis: DVec3, degrees: f64) -> Camera {
        let rotation = glam::DQuat::from_axis_angle(axis.normalize(), degrees.to_radians());
        Camera {
            eye: self.target + rotation * (self.eye - self.target),
            up: rotation * self.up,
            ..*self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_projection_keeps_the_whole_bounding_sphere_between_near_and_far() {
        let radius = 10.0;
        let camera = Camera {
            eye: DVec3::new(0.0, -20.0, 0.0),
            target: DVec3::ZERO,
            up: DVec3::Z,
            fov_y_deg: 60.0,
            width: 64,
            height: 64,
            shift_px: [0.0; 2],
        };
        let m = camera.view_projection(radius).as_dmat4();
        for p in [
            DVec3::new(0.0, -radius, 0.0),
            DVec3::new(0.0, radius, 0.0),
            DVec3::ZERO,
        ] {
            let clip = m * p.extend(1.0);
            let depth = clip.z / clip.w;
            assert!((0.0..=1.0).contains(&depth), "{p}: depth {depth}");
        }
    }

    #[test]
    fn centre_ray_is_forward_and_projection_agrees_with_rays() {
        let cam = Camera {
            eye: DVec3::new(1.0, 2.0, 5.0),
            target: DVec3::ZERO,
            up: DVec3::Y,
            fov_y_deg: 40.0,
            width: 64,
            height: 32,
            shift_px: [0.0; 2],
        };
        let vp = cam.view_projection(2.0).as_dmat4();
        for (px, py) in [(0, 0), (63, 0), (10, 31), (40, 12)] {
            let point = cam.eye + cam.ray_direction(px, py) * 4.0;
            let clip = vp * point.extend(1.0);
            let ndc = clip.truncate() / clip.w;
            let sx = (ndc.x + 1.0) / 2.0 * 64.0;
            let sy = (ndc.y + 1.0) / 2.0 * 32.0;
            // The matrix is f32 (what the GPU gets): a thousandth of a pixel.
            assert!((sx - (px as f64 + 0.5)).abs() < 1e-3, "{sx} vs {px}");
            assert!((sy - (py as f64 + 0.5)).abs() < 1e-3, "{sy} vs {py}");
            assert!(ndc.z > 0.0 && ndc.z < 1.0);
        }
    }

    #[test]
    fn a_shifted_centre_moves_the_target_and_the_rays_with_it() {
        let cam = Camera {
            shift_px: [-12.0, 5.0],
            ..Camera::framing([2.0, 1.0, 1.5], 96, 64)
        };
        let vp = cam.view_projection(2.0).as_dmat4();
        let to_pixel = |p: DVec3| {
            let clip = vp * p.extend(1.0);
            let ndc = clip.truncate() / clip.w;
            ((ndc.x + 1.0) / 2.0 * 96.0, (ndc.y + 1.0) / 2.0 * 64.0)
        };
        // The target appears at the shifted centre, and its ray there is the forward axis.
        let (tx, ty) = to_pixel(cam.target);
        assert!(
            (tx - 36.0).abs() < 1e-3 && (ty - 37.0).abs() < 1e-3,
            "{tx}, {ty}"
        );
        assert!(cam.ray_through(36.0, 37.0).dot(cam.basis().forward) > 1.0 - 1e-12);
        for (px, py) in [(0, 0), (95, 3), (10, 63), (70, 30)] {
            let (sx, sy) = to_pixel(cam.eye + cam.ray_direction(px, py) * 3.0);
            assert!((sx - (px as f64 + 0.5)).abs() < 1e-3, "{sx} vs {px}");
            assert!((sy - (py as f64 + 0.5)).abs() < 1e-3, "{sy} vs {py}");
        }
    }

    #[test]
    fn magnification_sets_the_pixel_footprint() {
        let cam = Camera::at_magnification(DVec3::Z, DVec3::Y, 0.5, 2.0, 100, 80);
        assert!((cam.pixel_footprint() - 0.25).abs() < 1e-12);
    }

    #[test]
    fn up_is_row_zero() {
        let cam = Camera::framing([2.0, 2.0, 2.0], 16, 16);
        let top = cam.ray_direction(8, 0);
        assert!(top.dot(cam.basis().up) > 0.0);
    }
}
