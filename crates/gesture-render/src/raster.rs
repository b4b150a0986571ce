//! Drawing one frame of a scene: per motion a panel with a front view (x right, y up) and a side
//! view (−z right, y up) of the skeleton, bones as lines, joints as dots, on a white background.
//! Cameras are fitted once to each motion's bounding box over all frames, with one scale for all
//! motions so that sizes compare.

use crate::error::RenderError;
use crate::scene::{label, names, parent, point, Scene};
use gesture_core::Motion;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Colours on the 6-level RGB cube (multiples of 51), so the GIF palette holds them exactly.
const BACKGROUND: RGBColor = RGBColor(255, 255, 255);
const CENTRE: RGBColor = RGBColor(51, 51, 51);
const LEFT: RGBColor = RGBColor(51, 102, 204);
const RIGHT: RGBColor = RGBColor(204, 51, 51);
const FLOOR: RGBColor = RGBColor(204, 204, 204);

/// The two views of each panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum View {
    /// Seen from the front (+z): x to the right, y up.
    Front,
    /// Seen from the character's left (+x): −z to the right, y up.
    Side,
}

const VIEWS: [View; 2] = [View::Front, View::Side];

/// Maps a motion's positions into a view of `w`×`h` pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Camera {
    /// Centre of the motion's bounding box (cm).
    pub(crate) centre: [f32; 3],
    /// Lowest y over all frames (the floor line).
    pub(crate) floor: f32,
    /// Pixels per cm.
    pub(crate) scale: f32,
    /// 1 when the character faces +z, −1 when it faces −z (turned so the front view shows the
    /// front).
    pub(crate) facing: f32,
}

impl Camera {
    /// Pixel coordinates of `p` in `view` of a `w`×`h` area.
    pub(crate) fn project(&self, view: View, p: [f32; 3], w: u32, h: u32) -> (i32, i32) {
        let across = self.facing
            * match view {
                View::Front => p[0] - self.centre[0],
                View::Side => -(p[2] - self.centre[2]),
            };
        let up = p[1] - self.centre[1];
        let x = w as f32 / 2.0 + self.scale * across;
        let y = h as f32 / 2.0 - self.scale * up;
        (x.round() as i32, y.round() as i32)
    }
}

/// Fits one camera per motion: centred on its bounding box, and a shared scale that fits the
/// largest box into a `w`×`h` view with a margin.
pub(crate) fn fit_cameras(motions: &[Motion], w: u32, h: u32) -> Vec<Camera> {
    let boxes: Vec<([f32; 3], [f32; 3])> = motions.iter().map(bounding_box).collect();
    let mut across = 1e-3f32;
    let mut up = 1e-3f32;
    for (lo, hi) in &boxes {
        across = across.max(hi[0] - lo[0]).max(hi[2] - lo[2]);
        up = up.max(hi[1] - lo[1]);
    }
    let scale = 0.86 * (w as f32 / across).min(h as f32 / up);
    boxes
        .iter()
        .zip(motions)
        .map(|((lo, hi), m)| Camera {
            centre: [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a])),
            floor: lo[1],
            scale,
            facing: facing(m),
        })
        .collect()
}

/// Which way the character faces along z, from its left and right joints: the first frame's
/// sum of `Left* − Right*` in x points to its left, which is +x when it faces +z (y up).
/// 1 when no such pair is named.
pub(crate) fn facing(m: &Motion) -> f32 {
    let bare = |n: &str| n.rsplit(':').next().unwrap_or(n).to_ascii_lowercase();
    let names: Vec<String> = names(m).iter().map(|n| bare(n)).collect();
    let mut left_x = 0.0f32;
    for (j, n) in names.iter().enumerate() {
        let Some(rest) = n.strip_prefix("left") else {
            continue;
        };
        if let Some(r) = names
            .iter()
            .position(|o| o.strip_prefix("right") == Some(rest))
        {
            left_x += point(m, 0, j)[0] - point(m, 0, r)[0];
        }
    }
    if left_x < 0.0 {
        -1.0
    } else {
        1.0
    }
}

fn bounding_box(m: &Motion) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for row in m.rows().rows() {
        for (a, &v) in row.iter().enumerate() {
            let v = v as f32;
            lo[a % 3] = lo[a % 3].min(v);
            hi[a % 3] = hi[a % 3].max(v);
        }
    }
    if !lo[0].is_finite() {
        return ([0.0; 3], [0.0; 3]);
    }
    (lo, hi)
}

fn side_colour(name: &str) -> RGBColor {
    let lower = name.to_ascii_lowercase();
    let bare = lower.rsplit(':').next().unwrap_or(&lower);
    if bare.starts_with("left") || bare.starts_with("l_") {
        LEFT
    } else if bare.starts_with("right") || bare.starts_with("r_") {
        RIGHT
    } else {
        CENTRE
    }
}

/// Draws scenes frame by frame: sizes and cameras fixed once.
#[derive(Debug)]
pub(crate) struct Renderer<'a> {
    scene: &'a Scene,
    cameras: Vec<Camera>,
    /// Size of one view (pixels).
    view: (u32, u32),
    /// Whether text can be drawn (a font was found).
    text: bool,
    /// A skinned avatar drawn instead of the skeletons (one motion).
    pub(crate) avatar: Option<&'a gesture_core::rig::Avatar>,
}

impl<'a> Renderer<'a> {
    /// A renderer with views of `view` = (w, h) pixels; labels only when `text`.
    pub(crate) fn new(scene: &'a Scene, view: (u32, u32), text: bool) -> Renderer<'a> {
        Renderer {
            scene,
            cameras: fit_cameras(&scene.motions, view.0, view.1),
            view,
            text,
            avatar: None,
        }
    }

    /// Size of a whole frame: motions side by side, each a front and a side view.
    pub(crate) fn frame_size(&self) -> (u32, u32) {
        let panels = if self.avatar.is_some() {
            1
        } else {
            self.scene.motions.len() as u32
        };
        (panels * 2 * self.view.0, self.view.1)
    }

    /// Draws frame `k` into an RGB24 buffer of [`Self::frame_size`].
    pub(crate) fn draw_into(&self, k: usize, rgb: &mut [u8]) -> Result<(), RenderError> {
        let size = self.frame_size();
        if let Some(avatar) = self.avatar {
            crate::avatar_raster::draw(avatar, k, self.view, rgb);
            return Ok(());
        }
        let root = BitMapBackend::with_buffer(rgb, size).into_drawing_area();
        self.draw_on(k, &root)?;
        root.present().map_err(|e| draw_error(k, e))
    }

    /// Draws frame `k` on `area` (of [`Self::frame_size`]).
    pub(crate) fn draw_on<DB: DrawingBackend>(
        &self,
        k: usize,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), RenderError>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| draw_error(k, e);
        if let Some(avatar) = self.avatar {
            let (w, h) = self.frame_size();
            let mut rgb = vec![0u8; (w * h * 3) as usize];
            crate::avatar_raster::draw(avatar, k, self.view, &mut rgb);
            for (i, px) in rgb.chunks_exact(3).enumerate() {
                let (x, y) = ((i as u32 % w) as i32, (i as u32 / w) as i32);
                area.draw_pixel((x, y), &RGBColor(px[0], px[1], px[2]))
                    .map_err(err)?;
            }
            return Ok(());
        }
        area.fill(&BACKGROUND).map_err(err)?;
        let (w, h) = self.view;
        for (m, (motion, cam)) in self.scene.motions.iter().zip(&self.cameras).enumerate() {
            for (v, view) in VIEWS.iter().enumerate() {
                let x0 = ((2 * m + v) as u32 * w) as i32;
                let at = |p: [f32; 3]| {
                    let (x, y) = cam.project(*view, p, w, h);
                    (x + x0, y)
                };
                let floor = at([cam.centre[0], cam.floor, cam.centre[2]]).1;
                area.draw(&PathElement::new(
                    vec![(x0 + 8, floor), (x0 + w as i32 - 8, floor)],
                    FLOOR.stroke_width(1),
                ))
                .map_err(err)?;
                let joint_names = names(motion);
                for (j, name) in joint_names.iter().enumerate() {
                    if let Some(p) = parent(motion, j) {
                        let colour = side_colour(name);
                        area.draw(&PathElement::new(
                            vec![at(point(motion, k, p)), at(point(motion, k, j))],
                            colour.stroke_width(3),
                        ))
                        .map_err(err)?;
                    }
                }
                for (j, name) in joint_names.iter().enumerate() {
                    let colour = side_colour(name);
                    area.draw(&Circle::new(at(point(motion, k, j)), 3, colour.filled()))
                        .map_err(err)?;
                }
                if self.text {
                    let name = match view {
                        View::Front => "front",
                        View::Side => "side",
                    };
                    let caption = if v == 0 {
                        format!("{}  {name}", label(motion))
                    } else {
                        name.to_string()
                    };
                    area.draw(&Text::new(
                        caption,
                        (x0 + 8, 6),
                        ("sans-serif", 16).into_font().color(&BLACK),
                    ))
                    .map_err(err)?;
                }
            }
            if m > 0 {
                let x = (2 * m as u32 * w) as i32;
                area.draw(&PathElement::new(
                    vec![(x, 0), (x, h as i32)],
                    FLOOR.stroke_width(2),
                ))
                .map_err(err)?;
            }
        }
        if self.text {
            let t = self.scene.start + k as f64 / self.scene.fps;
            area.draw(&Text::new(
                format!("{t:.2} s"),
                (8, h as i32 - 22),
                ("sans-serif", 14).into_font().color(&BLACK),
            ))
            .map_err(err)?;
        }
        Ok(())
    }
}

/// A drawing backend's failure on frame `k`.
fn draw_error(k: usize, e: impl std::fmt::Display) -> RenderError {
    RenderError::Draw {
        frame: k,
        reason: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Timing;
    use ndarray::Array2;

    fn two_joint_scene(move_it: bool) -> Scene {
        let speed = if move_it { 20.0 } else { 0.0 };
        let positions = Array2::from_shape_fn((4, 6), |(t, c)| match c {
            1 => 100.0,
            3 => speed * t as f64,
            4 => 150.0,
            _ => 0.0,
        });
        let motion = Motion::new(positions, 20.0)
            .and_then(|m| m.with_names(vec!["Hips".into(), "LeftHand".into()]))
            .and_then(|m| m.with_parents(vec![None, Some(0)]))
            .expect("motion")
            .with_name("test");
        Scene::new(vec![motion], 20.0, Timing::default()).unwrap()
    }

    #[test]
    fn front_view_maps_x_right_and_y_up() {
        let cam = Camera {
            centre: [0.0, 100.0, 0.0],
            floor: 0.0,
            scale: 2.0,
            facing: 1.0,
        };
        assert_eq!(
            cam.project(View::Front, [0.0, 100.0, 0.0], 200, 100),
            (100, 50)
        );
        assert_eq!(
            cam.project(View::Front, [10.0, 110.0, 5.0], 200, 100),
            (120, 30)
        );
        // The side view looks from +x: +z goes to the left.
        assert_eq!(
            cam.project(View::Side, [10.0, 100.0, 5.0], 200, 100),
            (90, 50)
        );
        // A character facing −z is turned round: its left (−x) is on the right again.
        let back = Camera {
            facing: -1.0,
            ..cam
        };
        assert_eq!(
            back.project(View::Front, [-10.0, 100.0, 0.0], 200, 100),
            (120, 50)
        );
    }

    #[test]
    fn facing_comes_from_left_and_right_joints() {
        let arms = vec!["mixamorig:LeftArm".into(), "mixamorig:RightArm".into()];
        let mut m = two_joint_scene(false)
            .motions
            .remove(0)
            .with_names(arms)
            .expect("2 names");
        m.rows_mut().row_mut(0)[3] = -20.0; // right arm at −x: faces +z
        assert_eq!(facing(&m), 1.0);
        m.rows_mut().row_mut(0)[3] = 20.0;
        assert_eq!(facing(&m), -1.0);
    }

    #[test]
    fn cameras_fit_the_bounding_box_with_a_margin() {
        let scene = two_joint_scene(true);
        let cams = fit_cameras(&scene.motions, 100, 100);
        // x spans 0..60, y 100..150: x decides the scale.
        assert!((cams[0].scale - 0.86 * 100.0 / 60.0).abs() < 1e-4);
        assert_eq!(cams[0].centre, [30.0, 125.0, 0.0]);
        for k in 0..scene.frames() {
            for j in 0..2 {
                let (x, y) = cams[0].project(View::Front, point(&scene.motions[0], k, j), 100, 100);
                assert!((0..100).contains(&x) && (0..100).contains(&y), "{x} {y}");
            }
        }
    }

    fn frame(r: &Renderer, k: usize) -> Vec<u8> {
        let (w, h) = r.frame_size();
        let mut buf = vec![0u8; (w * h * 3) as usize];
        r.draw_into(k, &mut buf).unwrap();
        buf
    }

    #[test]
    fn drawn_pixels_follow_the_motion() {
        let moving = two_joint_scene(true);
        let r = Renderer::new(&moving, (64, 64), false);
        assert_eq!(r.frame_size(), (128, 64));
        let (a, b) = (frame(&r, 0), frame(&r, 3));
        assert!(a.iter().any(|&v| v != 255), "something is drawn");
        let blue = |buf: &[u8]| {
            buf.chunks(3)
                .filter(|p| p == &[LEFT.0, LEFT.1, LEFT.2])
                .count()
        };
        assert!(blue(&a) > 10, "the left hand's bone is blue");
        assert_ne!(a, b);
        let still = two_joint_scene(false);
        let r = Renderer::new(&still, (64, 64), false);
        assert_eq!(frame(&r, 0), frame(&r, 3));
    }
}
