//! Runnable networks: the speech network split at its GRU (frame-wise part and head on tract,
//! the recurrence on our kernel), and plain graphs such as the motion decoder.

use crate::onnx_split::{split, GruOutput, SplitError};
use crate::recurrent::Gru;
use gesture_features::parallel::map_each;
use ndarray::{s, Array2, ArrayView2};
use std::sync::Arc;
use tract_onnx::pb::ModelProto;
use tract_onnx::prelude::*;

/// Errors of running or preparing a network (the caller names the file).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NetworkError {
    /// The graph could not be split at its recurrent layer.
    #[error(transparent)]
    Split(#[from] SplitError),
    /// tract rejected or failed to run a graph.
    #[error("{0}")]
    Tract(String),
    /// A tensor had an unexpected shape.
    #[error("shape mismatch: {0}")]
    Shape(String),
}

fn tract_err(e: impl std::fmt::Display) -> NetworkError {
    NetworkError::Tract(format!("{e:#}"))
}

type Plan = Arc<TypedRunnableModel>;

/// Loads `proto` with its single input given `shape` (symbolic axes as `None`).
fn plan(proto: &ModelProto, shape: &[Option<usize>]) -> Result<Plan, NetworkError> {
    let mut model = tract_onnx::onnx()
        .model_for_proto_model(proto)
        .map_err(tract_err)?;
    let dims: TVec<TDim> = shape
        .iter()
        .enumerate()
        .map(|(i, d)| match d {
            Some(n) => (*n).to_dim(),
            None => model.symbols.sym(&format!("n{i}")).to_dim(),
        })
        .collect();
    model = model
        .with_input_fact(0, f32::fact(dims).into())
        .map_err(tract_err)?;
    model
        .into_optimized()
        .map_err(tract_err)?
        .into_runnable()
        .map_err(tract_err)
}

/// Runs a plan on one f32 tensor, returning the output's shape and values.
fn run(plan: &Plan, shape: &[usize], data: &[f32]) -> Result<(Vec<usize>, Vec<f32>), NetworkError> {
    let input = Tensor::from_shape(shape, data).map_err(tract_err)?;
    let out = plan.run(tvec!(input.into())).map_err(tract_err)?;
    let t = out[0].clone().into_tensor();
    let view = t.try_as_plain_ram().map_err(tract_err)?;
    let values = view.as_slice::<f32>().map_err(tract_err)?.to_vec();
    Ok((t.shape().to_vec(), values))
}

/// A plain feed-forward graph with one `[batch, in]` input and one `[batch, out]` output.
pub(crate) struct Dense {
    plan: Plan,
    input: usize,
    output: usize,
}

impl Dense {
    /// Prepares `proto` for `[batch, input]` inputs.
    pub(crate) fn new(
        proto: &ModelProto,
        input: usize,
        output: usize,
    ) -> Result<Self, NetworkError> {
        Ok(Self {
            plan: plan(proto, &[None, Some(input)])?,
            input,
            output,
        })
    }

    /// Runs the graph on every row of `x`, [`CHUNK`] rows at a time: the rows are independent,
    /// and an hour of frames at once would hold every layer's activations for all of them.
    pub(crate) fn run(&self, x: ArrayView2<f32>) -> Result<Array2<f32>, NetworkError> {
        if x.ncols() != self.input {
            return Err(NetworkError::Shape(format!(
                "input has {} columns, not {}",
                x.ncols(),
                self.input
            )));
        }
        if x.nrows() <= CHUNK {
            return self.run_rows(x);
        }
        let mut out = Array2::<f32>::zeros((x.nrows(), self.output));
        for start in (0..x.nrows()).step_by(CHUNK) {
            let end = (start + CHUNK).min(x.nrows());
            let y = self.run_rows(x.slice(s![start..end, ..]))?;
            out.slice_mut(s![start..end, ..]).assign(&y);
        }
        Ok(out)
    }

    fn run_rows(&self, x: ArrayView2<f32>) -> Result<Array2<f32>, NetworkError> {
        let x = x.as_standard_layout();
        let (shape, v) = run(
            &self.plan,
            &[x.nrows(), self.input],
            x.as_slice().expect("standard"),
        )?;
        if shape != [x.nrows(), self.output] {
            return Err(NetworkError::Shape(format!(
                "output shape {shape:?}, expected [{}, {}]",
                x.nrows(),
                self.output
            )));
        }
        Ok(Array2::from_shape_vec((x.nrows(), self.output), v).expect("checked"))
    }
}

/// The speech network split at its GRU.
pub(crate) struct SpeechNet {
    pre: Option<Plan>,
    input: usize,
    gru: Gru,
    post: Plan,
    post_input: GruOutput,
    output: usize,
}

/// Windows processed together: bounds memory on long recordings (the projections of a chunk
/// are `chunk + 2C` frames × 3H per direction).
const CHUNK: usize = 512;

/// `a` and `b` side by side on the pool in scope when `side_by_side`, else one after the other:
/// work done while other threads wait on it (a bundle's networks prepared in the background)
/// must not take up other tasks, as a thread waiting in `rayon::join` does, since one of them
/// may be a waiter.
pub(crate) fn join_if<RA: Send, RB: Send>(
    side_by_side: bool,
    a: impl FnOnce() -> RA + Send,
    b: impl FnOnce() -> RB + Send,
) -> (RA, RB) {
    if side_by_side {
        rayon::join(a, b)
    } else {
        (a(), b())
    }
}

impl SpeechNet {
    /// Splits and prepares `proto` for `input` feature columns and `output` result columns; the
    /// two plans side by side on the pool in scope when `side_by_side` (see [`join_if`]).
    pub(crate) fn new(
        proto: &ModelProto,
        input: usize,
        output: usize,
        side_by_side: bool,
    ) -> Result<Self, NetworkError> {
        let sg = split(proto)?;
        if sg.batch_first {
            return Err(NetworkError::Shape(
                "GRU layout = 1 (batch first) is not supported".into(),
            ));
        }
        let dirs = sg.gru.directions().len();
        let post_shape = match sg.post_input {
            GruOutput::Final => vec![Some(dirs), None, Some(sg.gru.hidden())],
            GruOutput::Sequence => vec![None, Some(dirs), Some(1), Some(sg.gru.hidden())],
        };
        // Each plan is a run of tract's optimiser.
        let (pre, post) = join_if(
            side_by_side,
            || {
                if sg.pre.graph.as_ref().is_some_and(|g| g.node.is_empty()) {
                    Ok(None)
                } else {
                    plan(&sg.pre, &[Some(1), None, Some(input)]).map(Some)
                }
            },
            || plan(&sg.post, &post_shape),
        );
        let (pre, post) = (pre?, post?);
        Ok(Self {
            pre,
            input,
            gru: sg.gru,
            post,
            post_input: sg.post_input,
            output,
        })
    }

    /// Which GRU output the head reads: windows (`Final`) or whole sequences (`Sequence`).
    pub(crate) fn reads(&self) -> GruOutput {
        self.post_input
    }

    /// The frame-wise part on `x` (`[T, input]`): the GRU input of every frame, `[T, F]`.
    fn frames(&self, x: ArrayView2<f32>) -> Result<Array2<f32>, NetworkError> {
        let x = x.as_standard_layout();
        let Some(pre) = &self.pre else {
            return Ok(x.to_owned());
        };
        let t = x.nrows();
        let (shape, v) = run(pre, &[1, t, self.input], x.as_slice().expect("standard"))?;
        let f = self.gru.input();
        if shape.iter().product::<usize>() != t * f || !shape.contains(&t) {
            return Err(NetworkError::Shape(format!(
                "the layers before the GRU give {shape:?} for {t} frames; expected {t} × {f}"
            )));
        }
        Ok(Array2::from_shape_vec((t, f), v).expect("checked"))
    }

    fn head(&self, states: Vec<f32>, shape: &[usize]) -> Result<Array2<f32>, NetworkError> {
        let (oshape, v) = run(&self.post, shape, &states)?;
        let rows: usize = oshape.iter().product::<usize>() / self.output.max(1);
        if oshape.last() != Some(&self.output) {
            return Err(NetworkError::Shape(format!(
                "the network's output has shape {oshape:?}, expected … × {}",
                self.output
            )));
        }
        Ok(Array2::from_shape_vec((rows, self.output), v).expect("checked"))
    }

    /// Outputs for every window of `len` frames of `padded` (`[T + len − 1, input]`), sharing
    /// the frame-wise work: window `i` covers padded frames `i .. i + len`.
    pub(crate) fn windows(
        &self,
        padded: ArrayView2<f32>,
        len: usize,
    ) -> Result<Array2<f32>, NetworkError> {
        let n = padded.nrows().saturating_sub(len - 1);
        let mut out = Array2::<f32>::zeros((n, self.output));
        // The chunks are fixed whatever the threads, and independent: each is computed on a
        // thread of the pool in scope and put in its place, so the outputs do not depend on
        // how many threads there are.
        let chunk = |start: usize| -> Result<(usize, Array2<f32>), NetworkError> {
            let end = (start + CHUNK).min(n);
            let frames = self.frames(padded.slice(s![start..end + len - 1, ..]))?;
            let gx = self.gru.project(frames.view());
            let starts: Vec<usize> = (0..end - start).collect();
            let states = self.gru.final_states(&gx, &starts, len);
            let dirs = self.gru.directions().len();
            Ok((
                start,
                self.head(states, &[dirs, end - start, self.gru.hidden()])?,
            ))
        };
        let starts: Vec<usize> = (0..n).step_by(CHUNK).collect();
        let done = map_each(starts, chunk);
        for piece in done {
            let (start, y) = piece?;
            out.slice_mut(s![start..start + y.nrows(), ..]).assign(&y);
        }
        Ok(out)
    }

    /// The frame-wise part and the GRU's input projections of frames `x` (`[T, input]`): per
    /// direction `[T, 3H]`, each row from its own frame alone. A stream computes them once
    /// per frame and keeps them for the windows that cover the frame
    /// ([`windows_of_projected`](Self::windows_of_projected)).
    pub(crate) fn project(&self, x: ArrayView2<f32>) -> Result<Vec<Array2<f32>>, NetworkError> {
        let frames = self.frames(x)?;
        Ok(self.gru.project(frames.view()))
    }

    /// [`windows`](Self::windows) on frames already [projected](Self::project): window `i`
    /// covers rows `i .. i + len` of every direction's `gx`.
    pub(crate) fn windows_of_projected(
        &self,
        gx: &[Array2<f32>],
        len: usize,
    ) -> Result<Array2<f32>, NetworkError> {
        let n = gx.first().map_or(0, |g| g.nrows().saturating_sub(len - 1));
        let starts: Vec<usize> = (0..n).collect();
        let states = self.gru.final_states(gx, &starts, len);
        let dirs = self.gru.directions().len();
        self.head(states, &[dirs, n, self.gru.hidden()])
    }

    /// The same outputs computed window by window, each from scratch: the reference that the
    /// shared computation must equal.
    #[cfg(feature = "naive-reference")]
    pub(crate) fn windows_naive(
        &self,
        padded: ArrayView2<f32>,
        len: usize,
    ) -> Result<Array2<f32>, NetworkError> {
        let n = padded.nrows().saturating_sub(len - 1);
        let mut out = Array2::<f32>::zeros((n, self.output));
        for i in 0..n {
            let frames = self.frames(padded.slice(s![i..i + len, ..]))?;
            let gx = self.gru.project(frames.view());
            let states = self.gru.final_states(&gx, &[0], len);
            let y = self.head(states, &[self.gru.directions().len(), 1, self.gru.hidden()])?;
            out.row_mut(i).assign(&y.row(0));
        }
        Ok(out)
    }

    /// Length of the recurrent state that [`SpeechNet::sequence_from`] carries between pieces.
    pub(crate) fn state_len(&self) -> usize {
        self.gru.directions().len() * self.gru.hidden()
    }

    /// [`SpeechNet::sequence`] on the next frames of a sequence, continuing from `state`
    /// (zeros, [`SpeechNet::state_len`] long, at the start): the outputs of pieces run one
    /// after another equal those of one run over the whole. Needs a forward-only GRU.
    pub(crate) fn sequence_from(
        &self,
        x: ArrayView2<f32>,
        state: &mut [f32],
    ) -> Result<Array2<f32>, NetworkError> {
        if !self.gru.is_causal() {
            return Err(NetworkError::Shape(
                "the GRU runs backwards in time, so the network needs the whole recording and \
                 cannot stream"
                    .into(),
            ));
        }
        if state.len() != self.state_len() {
            return Err(NetworkError::Shape(format!(
                "the recurrent state has {} values, the GRU needs {}",
                state.len(),
                self.state_len()
            )));
        }
        if x.nrows() == 0 {
            return Ok(Array2::zeros((0, self.output)));
        }
        let frames = self.frames(x)?;
        let gx = self.gru.project(frames.view());
        self.head_per_step(self.gru.sequence_from(&gx, state))
    }

    /// One output per frame of `x` from a causal pass over the whole sequence (Aud2Motion).
    /// A forward-only GRU runs [`CHUNK`] frames at a time, carrying its state, so that a long
    /// recording's input projections are never held whole.
    pub(crate) fn sequence(&self, x: ArrayView2<f32>) -> Result<Array2<f32>, NetworkError> {
        if self.gru.is_causal() && x.nrows() > CHUNK {
            let mut state = vec![0.0; self.state_len()];
            let mut out = Array2::<f32>::zeros((x.nrows(), self.output));
            for start in (0..x.nrows()).step_by(CHUNK) {
                let end = (start + CHUNK).min(x.nrows());
                let y = self.sequence_from(x.slice(s![start..end, ..]), &mut state)?;
                out.slice_mut(s![start..end, ..]).assign(&y);
            }
            return Ok(out);
        }
        let frames = self.frames(x)?;
        let gx = self.gru.project(frames.view());
        self.head_per_step(self.gru.sequence(&gx))
    }

    /// The head on every step's hidden states (`[T, dirs·H]`, as ONNX's `Y`).
    fn head_per_step(&self, y: Array2<f32>) -> Result<Array2<f32>, NetworkError> {
        let (t, dirs, h) = (y.nrows(), self.gru.directions().len(), self.gru.hidden());
        let states = y
            .as_standard_layout()
            .as_slice()
            .expect("standard")
            .to_vec();
        self.head(states, &[t, dirs, 1, h])
    }
}
