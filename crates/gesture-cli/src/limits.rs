//! The input limits every command that reads untrusted files exposes as options: defaults guard
//! against hostile or mistaken files, and each can be raised for unusual but genuine input.

use clap::Args;
use gesture_core::bvh::BvhLimits;
use gesture_core::BundleLimits;
use gesture_features::AudioLimits;

const MIB: u64 = 1 << 20;

/// Limits on audio files.
#[derive(Debug, Clone, Args)]
#[command(next_help_heading = "Input limits")]
pub struct AudioLimitArgs {
    /// Longest audio accepted, in seconds.
    #[arg(long, value_name = "S", default_value_t = AudioLimits::DEFAULT.max_seconds)]
    pub max_audio_seconds: f64,
    /// Highest audio sample rate accepted, in Hz.
    #[arg(long, value_name = "HZ", default_value_t = AudioLimits::DEFAULT.max_sample_rate)]
    pub max_sample_rate: u32,
    /// Most audio channels accepted.
    #[arg(long, value_name = "N", default_value_t = AudioLimits::DEFAULT.max_channels)]
    pub max_channels: usize,
}

impl AudioLimitArgs {
    /// The limits the decoder applies.
    pub fn limits(&self) -> AudioLimits {
        AudioLimits {
            max_seconds: self.max_audio_seconds,
            max_sample_rate: self.max_sample_rate,
            max_channels: self.max_channels,
        }
    }
}

/// Limits on BVH files.
#[derive(Debug, Clone, Args)]
#[command(next_help_heading = "Input limits")]
pub struct BvhLimitArgs {
    /// Most joints (end sites included) a BVH hierarchy may have.
    #[arg(long, value_name = "N", default_value_t = BvhLimits::DEFAULT.max_joints)]
    pub max_bvh_joints: usize,
    /// Most frames a BVH file may declare.
    #[arg(long, value_name = "N", default_value_t = BvhLimits::DEFAULT.max_frames)]
    pub max_bvh_frames: usize,
    /// Largest BVH file read, in MiB.
    #[arg(long, value_name = "MB", default_value_t = BvhLimits::DEFAULT.max_bytes / MIB)]
    pub max_bvh_mb: u64,
}

impl BvhLimitArgs {
    /// The limits the parser applies.
    pub fn limits(&self) -> BvhLimits {
        BvhLimits {
            max_joints: self.max_bvh_joints,
            max_frames: self.max_bvh_frames,
            max_bytes: self.max_bvh_mb.saturating_mul(MIB),
        }
    }
}

/// Limits on model bundles.
#[derive(Debug, Clone, Args)]
#[command(next_help_heading = "Input limits")]
pub struct BundleLimitArgs {
    /// Largest ONNX graph a model bundle may hold, in MiB.
    #[arg(long, value_name = "MB", default_value_t = BundleLimits::DEFAULT.max_onnx_bytes / MIB)]
    pub max_onnx_mb: u64,
    /// Most elements of one tensor an ONNX graph may store or build from a constant shape.
    #[arg(long, value_name = "N", default_value_t = BundleLimits::DEFAULT.max_tensor_elements)]
    pub max_tensor_elements: u64,
}

impl BundleLimitArgs {
    /// The limits bundle loading applies.
    pub fn limits(&self) -> BundleLimits {
        BundleLimits {
            max_onnx_bytes: self.max_onnx_mb.saturating_mul(MIB),
            max_tensor_elements: self.max_tensor_elements,
        }
    }
}
