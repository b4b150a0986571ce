//! Drawing motion: skeleton previews, the HTML viewer page and the evaluation's plots.
//!
//! - A [`Scene`] holds the [`Motion`]s one preview shows on a shared time axis: loaded from
//!   `.bvh` / `.npy` files with [`Scene::load`] (cut and resampled as a [`Timing`] says), or
//!   built from motions in memory with [`Scene::new`] (one generated motion: [`Scene::of`]).
//! - A [`Drawing`] draws a scene as skeletons (per motion a front and a side view) in a
//!   [`Format`] chosen by [`RenderOptions`]: an animated GIF into any writer
//!   ([`Drawing::write_gif`]), a PNG contact sheet or an MP4 with the speech through ffmpeg into
//!   a file ([`Drawing::write_file`]; [`check_ffmpeg`] first).
//! - A [`viewer::Page`] is one self-contained HTML page that plays a scene in 3D with the speech;
//!   [`viewer::Page::avatar`] plays it on the user's skinned avatar instead (WebGL2).
//! - [`plot::draw`] draws the speed histograms of an evaluation report.
//!
//! Every failure is a [`RenderError`]; [`RenderError::is_usage`] tells a bad request (options,
//! missing files, no ffmpeg) from a bad input. Functions that can go on after a problem tell a
//! `warn` callback of it ([`Warning`]) rather than print anything.
//!
//! Draw two frames of a one-bone skeleton as a GIF in memory:
//!
//! ```
//! use gesture_core::Motion;
//! use gesture_render::{Drawing, Format, RenderOptions, Scene};
//! use ndarray::Array2;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // [frames, joints·3] in cm, y up: the hand moves right.
//! let rows = Array2::from_shape_fn((2, 6), |(t, c)| match c {
//!     1 => 100.0,
//!     3 => 20.0 * t as f64,
//!     4 => 150.0,
//!     _ => 0.0,
//! });
//! let motion = Motion::new(rows, 20.0)?
//!     .with_names(vec!["Hips".into(), "LeftHand".into()])?
//!     .with_parents(vec![None, Some(0)])?
//!     .with_name("wave");
//! let scene = Scene::of(motion)?;
//! let options = RenderOptions {
//!     format: Format::Gif,
//!     view: (64, 64),
//!     ..RenderOptions::default()
//! };
//! let drawing = Drawing::new(&scene, &options, |w| eprintln!("warning: {w}"))?;
//! let mut gif = Vec::new();
//! drawing.write_gif(&mut gif)?;
//! assert!(gif.starts_with(b"GIF89a"));
//! # Ok(()) }
//! ```
//!
//! Files: a BVH take as an MP4 with its speech, then as a viewer page:
//!
//! ```no_run
//! use gesture_core::bvh::BvhLimits;
//! use gesture_render::viewer::Page;
//! use gesture_render::{check_ffmpeg, Drawing, RenderOptions, Scene, Timing, Warning};
//! use std::path::PathBuf;
//!
//! let warn = |w: Warning| eprintln!("warning: {w}");
//! let take = [PathBuf::from("take.bvh")];
//! let scene = Scene::load(&take, &[], Timing::default(), &BvhLimits::DEFAULT, warn)?;
//! check_ffmpeg()?;
//! let options = RenderOptions {
//!     audio: Some("take.wav".into()),
//!     ..RenderOptions::default()
//! };
//! Drawing::new(&scene, &options, warn)?.write_file("take.mp4".as_ref())?;
//! let page = Page::new(&scene, Some("take.wav".as_ref()))?;
//! std::fs::write("take.html", page.html())?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![deny(missing_docs)]

mod avatar;
mod avatar_raster;
mod drawing;
mod error;
mod font;
mod gif;
pub mod plot;
mod raster;
mod scene;
mod sheet;
mod video;
pub mod viewer;

pub use drawing::{Drawing, Format, RenderOptions, VIEW_SIZES};
pub use error::{RenderError, Warning};
pub use scene::{Scene, Timing};
pub use video::check_ffmpeg;
