//! Direct triangulation of depth seeds (`Config::seed_triangulation_deg`).
//!
//! The depth filter fuses one measurement per frame and needs its inverse
//! depth deviation to shrink by `seed_convergence_ratio` before a seed becomes
//! a landmark. Under forward driving at 10 Hz that is too slow: seeds leave
//! the view, lose KLT or stray from the epipolar gate before they converge,
//! and the map starves while the pose prediction is still fine. Mature
//! systems (ORB-SLAM's local mapping) triangulate a point as soon as its
//! rays span enough angle instead; this does the same for a seed: once the
//! ray of its reference view and the ray of the current frame (rotation
//! compensated) span the configured angle, the point is triangulated from
//! the two views with their known poses (midpoint), refined by Gauss-Newton
//! on both reprojection errors, and accepted when it lies in front of both
//! cameras and reprojects within `seed_triangulation_px` in both.

use crate::camera::Camera;
use crate::depth_filter::Seed;
use crate::geometry::{Se3, Vec2, Vec3};
use crate::optimize::{refine_point, reprojection_error};
use crate::triangulation::triangulate_midpoint;

/// Gauss-Newton iterations of the two-view refinement (the midpoint is
/// already close; a few steps remove its bias towards the nearer ray).
const REFINE_ITERATIONS: u32 = 5;

/// The world point of `seed` seen at `px` from `t_c_w` (current frame), when
/// its rays span at least `min_angle` (radians) and the refined point
/// reprojects within `max_px` in the reference view and the current frame,
/// in front of both; `None` otherwise (the seed stays with the filter).
pub(super) fn triangulate_seed(
    cam: &Camera,
    seed: &Seed,
    t_c_w: &Se3,
    px: &Vec2,
    min_angle: f64,
    max_px: f64,
) -> Option<Vec3> {
    let fb = cam.unproject(px)?;
    // pose of the reference frame in the current one: X_cur = T X_ref
    let t_cur_ref = *t_c_w * seed.t_w_ref;
    let tri = triangulate_midpoint(&t_cur_ref, &seed.bearing, &fb)?;
    // checked on the rays first: a short baseline gives a point anywhere
    // along them, with no reprojection error to tell
    if !(tri.parallax >= min_angle && tri.depth_a > 0.0 && tri.depth_b > 0.0) {
        return None;
    }
    let t_ref_w = seed.t_w_ref.inverse();
    let ref_px = cam.project(&seed.bearing)?;
    let views = [(t_ref_w, ref_px), (*t_c_w, *px)];
    let start = seed.t_w_ref.transform(&tri.point_a);
    let p = refine_point(cam, &views, &start, REFINE_ITERATIONS).unwrap_or(start);
    for (t, uv) in views.iter() {
        // positive depth (project refuses points behind the camera) and a
        // small reprojection error in every view
        if !(t.transform(&p).z > 0.0 && reprojection_error(cam, t, &p, uv)? <= max_px) {
            return None;
        }
    }
    Some(p)
}

/// The view a landmark was born in as a seed, `(T_cam_world, pixel)`, for
/// its structure refinement (`Config::structure_anchor_view`): the keyframe
/// window keeps only the last `MAX_OBS` observations, and under forward
/// motion with a keyframe every frame or two that drops the first, widest
/// baseline view within a few frames, so a landmark's depth would be refined
/// from a few frames of baseline only. `None` when `point` does not
/// reproject within `max_px` there (landmarks from initialisation or
/// relocalisation carry no seed of their own; a track that jumped).
pub(super) fn anchor_view(
    cam: &Camera,
    seed: &Seed,
    point: &Vec3,
    max_px: f64,
) -> Option<(Se3, Vec2)> {
    let t_ref_w = seed.t_w_ref.inverse();
    let px = cam.project(&seed.bearing)?;
    (reprojection_error(cam, &t_ref_w, point, &px)? <= max_px).then_some((t_ref_w, px))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;

    fn camera() -> Camera {
        Camera::pinhole(640, 480, 400.0, 400.0, 320.0, 240.0)
    }

    #[test]
    fn recovers_a_point_once_the_angle_suffices() {
        let cam = camera();
        let p_w = Vec3::new(1.5, 0.3, 8.0);
        let t_w_ref = Se3::identity();
        // a seed at a wrong depth prior: only its ray matters
        let seed = Seed::new(t_w_ref, p_w.normalize(), 3.0, 1.0);
        let min_angle = 2f64.to_radians();
        let mut found = None;
        for k in 1..40 {
            // forward motion with a little yaw
            let t_w_c = Se3::new(
                So3::exp(&Vec3::new(0.0, 0.002 * k as f64, 0.0)),
                Vec3::new(0.0, 0.0, 0.25 * k as f64),
            );
            let t_c_w = t_w_c.inverse();
            let px = cam.project(&t_c_w.transform(&p_w)).unwrap();
            if let Some(p) = triangulate_seed(&cam, &seed, &t_c_w, &px, min_angle, 1.0) {
                found = Some((k, p));
                break;
            }
        }
        let (k, p) = found.expect("never triangulated");
        assert!(k > 1, "triangulated without parallax at frame {k}");
        assert!((p - p_w).norm() < 1e-6 * p_w.norm(), "{p:?}");
    }

    #[test]
    fn refuses_inconsistent_and_parallax_free_views() {
        let cam = camera();
        let p_w = Vec3::new(1.5, 0.3, 8.0);
        let seed = Seed::new(Se3::identity(), p_w.normalize(), 3.0, 1.0);
        let t_c_w = Se3::new(So3::identity(), Vec3::new(-2.0, 0.0, 0.0));
        let px = cam.project(&t_c_w.transform(&p_w)).unwrap();
        let a = 2f64.to_radians();
        assert!(triangulate_seed(&cam, &seed, &t_c_w, &px, a, 1.0).is_some());
        // the track moved off the epipolar line by 5 px
        let off = px + Vec2::new(0.0, 5.0);
        assert!(triangulate_seed(&cam, &seed, &t_c_w, &off, a, 1.0).is_none());
        // pure rotation: no baseline
        let rot = Se3::new(So3::exp(&Vec3::new(0.0, 0.1, 0.0)), Vec3::zeros());
        let pr = cam.project(&rot.transform(&p_w)).unwrap();
        assert!(triangulate_seed(&cam, &seed, &rot, &pr, a, 1.0).is_none());
        // diverging rays: the point would be behind the cameras
        let back = px + Vec2::new(200.0, 0.0);
        assert!(triangulate_seed(&cam, &seed, &t_c_w, &back, a, 1.0).is_none());
    }
}
