//! Drawing previews of motion: the scene (motions on one time axis), one frame as pixels, and the
//! encoders (GIF, MP4 through ffmpeg, PNG contact sheet).

pub mod gif;
pub mod raster;
pub mod scene;
pub mod sheet;
pub mod video;
