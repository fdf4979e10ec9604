//! Where the view sits in the window and how it moves: the area the panel leaves and the
//! projection centred in it, what lies under the cursor (the status line), and the camera's
//! and the light's moves under the mouse.

use super::app::App;

impl App {
    /// What the panel leaves of the frame [x, y, width, height], while the controls are shown
    /// and the frame is the window's size (a refused resize leaves it scaled into the window).
    pub(super) fn free_area(&self) -> Option<[u32; 4]> {
        let running = self.running.as_ref()?;
        let [x, y, w, h] = running.controls.as_ref()?.free_rect_px()?;
        let size = running.window.inner_size();
        let camera = &self.view.camera;
        let fits = x + w <= camera.width && y + h <= camera.height;
        ((size.width, size.height) == (camera.width, camera.height) && fits).then_some([x, y, w, h])
    }

    /// Moves the projection's centre to the middle of what the panel leaves (the window's
    /// centre while the panel is hidden), so that the volume is not drawn under the panel: the
    /// free area then shows exactly what a render of its size shows.
    pub(super) fn centre_in_free_area(&mut self) {
        let free = self.free_area();
        let camera = &mut self.view.camera;
        camera.shift_px = match free {
            Some([x, y, w, h]) => [
                x as f64 + 0.5 * w as f64 - 0.5 * camera.width as f64,
                y as f64 + 0.5 * h as f64 - 0.5 * camera.height as f64,
            ],
            None => [0.0; 2],
        };
    }

    /// What lies under window point (x, y), as the status line says it; `None` off the
    /// volume, where the ray gathers too little opacity, or for a store streamed from disk
    /// (its voxels are not all in memory).
    pub(super) fn picked_at(&self, x: f64, y: f64) -> Option<String> {
        let volume = self.config.volume.in_memory()?;
        let camera = &self.view.camera;
        if !(0.0..camera.width as f64).contains(&x) || !(0.0..camera.height as f64).contains(&y) {
            return None;
        }
        crate::pick::pick(volume, &self.view, x, y).map(|p| p.describe())
    }

    pub(super) fn orbit(&mut self, yaw: f64, pitch: f64) {
        let basis = self.view.camera.basis();
        let cam = self.view.camera.orbited(basis.up, -yaw);
        let right = cam.basis().right;
        self.view.camera = cam.orbited(right, -pitch);
    }

    /// Turns the light (a headlight until first moved) about the camera's up and right axes.
    pub(super) fn move_light(&mut self, yaw: f64, pitch: f64) {
        let basis = self.view.camera.basis();
        let light = self
            .view
            .shading
            .light(self.view.camera.eye, self.view.camera.target);
        let turn = glam::DQuat::from_axis_angle(basis.up, yaw.to_radians())
            * glam::DQuat::from_axis_angle(basis.right, pitch.to_radians());
        self.view.shading.light_dir = Some((turn * light).to_array());
    }

    pub(super) fn zoom(&mut self, factor: f64) {
        let cam = &mut self.view.camera;
        cam.eye = cam.target + (cam.eye - cam.target) / factor.max(1e-3);
    }

    pub(super) fn pan(&mut self, dx: f64, dy: f64) {
        let footprint = self.view.camera.pixel_footprint();
        let basis = self.view.camera.basis();
        let shift = (basis.right * -dx + basis.up * dy) * footprint;
        self.view.camera.eye += shift;
        self.view.camera.target += shift;
    }
}
