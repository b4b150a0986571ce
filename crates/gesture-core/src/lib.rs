//! `gesture-core`: the motion side of gesture generation and the model runtime.
//!
//! Model bundles ([`bundle::Bundle`]) are validated once at load time; a [`generate::Generator`]
//! then turns speech into joint positions. The speech network is split at its recurrent layer
//! ([`onnx_split`]) so the frame-wise layers run once per recording and the GRU ([`recurrent`])
//! runs batched across all context windows.
#![deny(missing_docs)]

pub mod bundle;
pub mod generate;
pub mod network;
pub mod onnx_split;
pub mod recurrent;

pub use bundle::Bundle;
pub use generate::Generator;
