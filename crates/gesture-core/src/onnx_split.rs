//! Splitting a speech network's ONNX graph at its recurrent layer: the frame-wise part before the
//! GRU node, the GRU's weights and attributes (run by [`crate::recurrent`]), and the part after it
//! that acts on the GRU's output. Running the frame-wise part once per recording instead of once
//! per 61-frame window is what makes window inference cheap.

use crate::recurrent::{Activation, Gru, GruDirection, GruShapeError};
use ndarray::{Array1, Array2};
use std::collections::{HashMap, HashSet};
use tract_onnx::pb::{self, ModelProto, NodeProto, ValueInfoProto};

/// What went wrong while reading or splitting a graph. The caller adds the file name.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SplitError {
    /// The bytes are not an ONNX model.
    #[error("not an ONNX model: {0}")]
    Parse(String),
    /// The graph has no GRU node, or more than one.
    #[error("expected exactly one GRU node, found {0}")]
    GruCount(usize),
    /// The graph is not of the shape the runtime can split.
    #[error("{0}")]
    Unsupported(String),
}

impl From<GruShapeError> for SplitError {
    fn from(e: GruShapeError) -> Self {
        SplitError::Unsupported(e.to_string())
    }
}

/// The output of the GRU node the rest of the network reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum GruOutput {
    /// `Y`: every step's hidden state `[seq, dirs, batch, H]`.
    Sequence,
    /// `Y_h`: the final hidden state `[dirs, batch, H]`.
    Final,
}

/// A speech network split at its GRU node.
pub(crate) struct SplitGraph {
    /// Nodes from the graph input to the GRU's `X`.
    pub(crate) pre: ModelProto,
    /// The GRU.
    pub(crate) gru: Gru,
    /// Whether the GRU reads its input as `[batch, seq, feature]` (`layout = 1`).
    pub(crate) batch_first: bool,
    /// Nodes from the GRU's output to the graph output.
    pub(crate) post: ModelProto,
    /// Which GRU output `post` reads.
    pub(crate) post_input: GruOutput,
}

/// A float32 graph input of `rank` symbolic axes (the runtime fixes the shape when loading).
fn float_input(name: &str, rank: usize) -> ValueInfoProto {
    use pb::tensor_shape_proto::{dimension::Value, Dimension};
    let dim = (0..rank)
        .map(|i| Dimension {
            value: Some(Value::DimParam(format!("d{i}"))),
            ..Default::default()
        })
        .collect();
    ValueInfoProto {
        name: name.to_string(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: 1,
                shape: Some(pb::TensorShapeProto { dim }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// Decodes ONNX bytes. Weights kept in external files are refused: a bundle's graphs carry
/// their weights, and nothing but the graph files and `bundle.json` is read.
pub(crate) fn parse(bytes: &[u8]) -> Result<ModelProto, SplitError> {
    use tract_onnx::prelude::Framework;
    let model = tract_onnx::onnx()
        .proto_model_for_read(&mut &bytes[..])
        .map_err(|e| SplitError::Parse(format!("{e:#}")))?;
    let external = model.graph.as_ref().and_then(|g| {
        g.initializer
            .iter()
            .find(|t| t.data_location == Some(1) || !t.external_data.is_empty())
    });
    if let Some(t) = external {
        let file = t
            .external_data
            .iter()
            .find(|e| e.key == "location")
            .map_or("another file", |e| e.value.as_str());
        return Err(SplitError::Unsupported(format!(
            "tensor '{}' keeps its data in {file}; save the graph as one file \
             (onnx.save(model, path, save_as_external_data=False))",
            t.name
        )));
    }
    Ok(model)
}

/// Whether tensor `name` of `graph` is all zeros by construction: a zero constant, a
/// `ConstantOfShape` of zero, or zeros reshaped, expanded, sliced, cast or transposed — the
/// patterns PyTorch's legacy and dynamo exporters use for a GRU's initial state.
fn is_zero(graph: &pb::GraphProto, consts: &HashMap<&str, &pb::TensorProto>, name: &str) -> bool {
    let mut name = name;
    // A bounded walk up the chain of shape-only operations.
    for _ in 0..64 {
        if let Some(t) = consts.get(name) {
            return tensor_f32(t).is_ok_and(|(_, v)| v.iter().all(|&x| x == 0.0));
        }
        let Some(node) = graph
            .node
            .iter()
            .find(|n| n.output.iter().any(|o| o == name))
        else {
            return false;
        };
        match node.op_type.as_str() {
            "ConstantOfShape" => {
                return match attr(node, "value").and_then(|a| a.t.as_ref()) {
                    None => true,
                    Some(t) => tensor_f32(t).is_ok_and(|(_, v)| v.iter().all(|&x| x == 0.0)),
                }
            }
            "Expand" | "Slice" | "Reshape" | "Transpose" | "Identity" | "Unsqueeze" | "Squeeze"
            | "Cast" | "Tile" => match node.input.first() {
                Some(first) if !first.is_empty() => name = first,
                _ => return false,
            },
            _ => return false,
        }
    }
    false
}

/// The model made of `nodes` (indices into `model`'s graph, in order) with the initializers they
/// read, and the given graph inputs and outputs.
fn subgraph(
    model: &ModelProto,
    nodes: &[usize],
    inputs: Vec<ValueInfoProto>,
    outputs: Vec<ValueInfoProto>,
) -> ModelProto {
    let graph = model.graph.as_ref().expect("checked by the caller");
    let used: HashSet<&str> = nodes
        .iter()
        .flat_map(|&i| graph.node[i].input.iter().map(String::as_str))
        .collect();
    let mut g = graph.clone();
    g.node = nodes.iter().map(|&i| graph.node[i].clone()).collect();
    g.initializer.retain(|t| used.contains(t.name.as_str()));
    g.input = inputs;
    g.output = outputs;
    g.value_info.clear();
    let mut m = model.clone();
    m.graph = Some(g);
    m
}

/// The node that computes each tensor of `graph`, by tensor name.
fn producers(graph: &pb::GraphProto) -> HashMap<&str, usize> {
    graph
        .node
        .iter()
        .enumerate()
        .flat_map(|(i, n)| n.output.iter().map(move |o| (o.as_str(), i)))
        .collect()
}

/// Evaluates tensor `name` of `model` when it is computed from initializers and constants only
/// (no graph input among its ancestors), by running that part of the graph with tract.
fn fold_constant(model: &ModelProto, name: &str) -> Option<(Vec<usize>, Vec<f32>)> {
    use tract_onnx::prelude::*;
    let graph = model.graph.as_ref()?;
    let initializers: HashSet<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let producer = producers(graph);
    let mut nodes = HashSet::new();
    let mut stack = vec![name];
    while let Some(t) = stack.pop() {
        if t.is_empty() || initializers.contains(t) {
            continue;
        }
        // Anything else without a producer is a graph input: not a constant.
        let &i = producer.get(t)?;
        if nodes.insert(i) {
            stack.extend(graph.node[i].input.iter().map(String::as_str));
        }
    }
    let mut order: Vec<usize> = nodes.into_iter().collect();
    order.sort_unstable();
    let output = ValueInfoProto {
        name: name.to_string(),
        ..Default::default()
    };
    let m = subgraph(model, &order, Vec::new(), vec![output]);
    let plan = tract_onnx::onnx()
        .model_for_proto_model(&m)
        .ok()?
        .into_optimized()
        .ok()?
        .into_runnable()
        .ok()?;
    let out = plan.run(tvec!()).ok()?;
    let t = out.first()?.clone().into_tensor();
    let values = t.try_as_plain_ram().ok()?.as_slice::<f32>().ok()?.to_vec();
    Some((t.shape().to_vec(), values))
}

/// Float tensor data of an initializer or a Constant node's value.
fn tensor_f32(t: &pb::TensorProto) -> Result<(Vec<usize>, Vec<f32>), SplitError> {
    if t.data_type != 1 {
        return Err(SplitError::Unsupported(format!(
            "tensor '{}' has ONNX data type {}, expected float32",
            t.name, t.data_type
        )));
    }
    let dims: Vec<usize> = t.dims.iter().map(|&d| d.max(0) as usize).collect();
    let n: usize = dims.iter().product();
    let data: Vec<f32> = if !t.raw_data.is_empty() {
        t.raw_data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    } else {
        t.float_data.clone()
    };
    if data.len() != n {
        return Err(SplitError::Unsupported(format!(
            "tensor '{}' declares {n} values but holds {}",
            t.name,
            data.len()
        )));
    }
    Ok((dims, data))
}

fn attr<'a>(node: &'a NodeProto, name: &str) -> Option<&'a pb::AttributeProto> {
    node.attribute.iter().find(|a| a.name == name)
}

/// Splits `model` at its single GRU node.
///
/// The steps, in the order their errors are reported: find the GRU (`find_gru`), check the
/// network's interface (`check_interface`) and the GRU's unsupported inputs
/// (`check_gru_inputs`), read its weights (`read_gru`), divide the other nodes between the two
/// sides (`partition`), and build the graphs before (`frame_wise_graph`) and after
/// (`head_graph`) it.
pub(crate) fn split(model: &ModelProto) -> Result<SplitGraph, SplitError> {
    let graph = model
        .graph
        .as_ref()
        .ok_or_else(|| SplitError::Parse("no graph".into()))?;
    let gi = find_gru(graph)?;
    let gru_node = &graph.node[gi];
    check_interface(graph)?;
    let consts = constants(graph);
    check_gru_inputs(graph, &consts, gru_node)?;
    let (gru, batch_first) = read_gru(model, &consts, gru_node)?;
    let parts = partition(graph, gi)?;
    let pre = frame_wise_graph(model, &parts);
    let post = head_graph(model, &parts);
    Ok(SplitGraph {
        pre,
        gru,
        batch_first,
        post,
        post_input: parts.post_input,
    })
}

/// The index of the graph's one GRU node.
fn find_gru(graph: &pb::GraphProto) -> Result<usize, SplitError> {
    let grus: Vec<usize> = graph
        .node
        .iter()
        .enumerate()
        .filter(|(_, n)| n.op_type == "GRU")
        .map(|(i, _)| i)
        .collect();
    if grus.len() != 1 {
        return Err(SplitError::GruCount(grus.len()));
    }
    Ok(grus[0])
}

/// The graph's inputs that are not initializers: the inputs a caller feeds.
fn fed_inputs(graph: &pb::GraphProto) -> impl Iterator<Item = &ValueInfoProto> {
    graph
        .input
        .iter()
        .filter(|i| !graph.initializer.iter().any(|t| t.name == i.name))
}

/// The network must have exactly one fed input and one output.
fn check_interface(graph: &pb::GraphProto) -> Result<(), SplitError> {
    if fed_inputs(graph).count() != 1 {
        return Err(SplitError::Unsupported(
            "the speech network must have exactly one input".into(),
        ));
    }
    if graph.output.len() != 1 {
        return Err(SplitError::Unsupported(
            "the speech network must have exactly one output".into(),
        ));
    }
    Ok(())
}

/// The constants of `graph` by name: its initializers and the values of its Constant nodes.
fn constants(graph: &pb::GraphProto) -> HashMap<&str, &pb::TensorProto> {
    let mut consts: HashMap<&str, &pb::TensorProto> = graph
        .initializer
        .iter()
        .map(|t| (t.name.as_str(), t))
        .collect();
    for n in &graph.node {
        if n.op_type == "Constant" {
            if let (Some(out), Some(t)) = (
                n.output.first(),
                attr(n, "value").and_then(|a| a.t.as_ref()),
            ) {
                consts.insert(out.as_str(), t);
            }
        }
    }
    consts
}

/// Input `k` of `node`, unless it is absent or left empty (ONNX's way of omitting an optional
/// input).
fn node_input(node: &NodeProto, k: usize) -> Option<&String> {
    node.input.get(k).filter(|s| !s.is_empty())
}

/// Refuses what the kernel does not implement: `sequence_lens`, an initial state that is not
/// provably zero, and `clip`.
fn check_gru_inputs(
    graph: &pb::GraphProto,
    consts: &HashMap<&str, &pb::TensorProto>,
    gru_node: &NodeProto,
) -> Result<(), SplitError> {
    if node_input(gru_node, 4).is_some() {
        return Err(SplitError::Unsupported(
            "GRU sequence_lens inputs are not supported".into(),
        ));
    }
    // PyTorch's exporters always pass an initial state, computed as zeros of the batch's shape.
    if let Some(h0) = node_input(gru_node, 5) {
        if !is_zero(graph, consts, h0) {
            return Err(SplitError::Unsupported(format!(
                "the GRU's initial_h ('{h0}') is not provably zero; only a zero initial state is \
                 supported"
            )));
        }
    }
    if attr(gru_node, "clip").is_some() {
        return Err(SplitError::Unsupported(
            "the GRU 'clip' attribute is not supported".into(),
        ));
    }
    Ok(())
}

/// The shape and values of the GRU's weight input `k` (`what` names it in messages): a
/// constant, or a tensor folded from constants.
fn gru_weight(
    model: &ModelProto,
    consts: &HashMap<&str, &pb::TensorProto>,
    gru_node: &NodeProto,
    k: usize,
    what: &str,
) -> Result<(Vec<usize>, Vec<f32>), SplitError> {
    let name = node_input(gru_node, k)
        .ok_or_else(|| SplitError::Unsupported(format!("the GRU has no {what} input")))?;
    match consts.get(name.as_str()) {
        Some(t) => tensor_f32(t),
        // The dynamo exporter reorders PyTorch's gates with Slice/Concat of the weights.
        None => fold_constant(model, name).ok_or_else(|| {
            SplitError::Unsupported(format!(
                "the GRU's {what} ('{name}') is not computed from constants alone"
            ))
        }),
    }
}

/// The GRU node's attributes and weights, checked against each other, as our kernel's [`Gru`],
/// and whether the node reads its input batch first (`layout = 1`).
fn read_gru(
    model: &ModelProto,
    consts: &HashMap<&str, &pb::TensorProto>,
    gru_node: &NodeProto,
) -> Result<(Gru, bool), SplitError> {
    let hidden = attr(gru_node, "hidden_size").map(|a| a.i as usize);
    let direction = attr(gru_node, "direction")
        .map(|a| String::from_utf8_lossy(&a.s).into_owned())
        .unwrap_or_else(|| "forward".into());
    let lbr = attr(gru_node, "linear_before_reset").is_some_and(|a| a.i != 0);
    let batch_first = attr(gru_node, "layout").is_some_and(|a| a.i != 0);
    let (wd, w) = gru_weight(model, consts, gru_node, 1, "W")?;
    let (rd, r) = gru_weight(model, consts, gru_node, 2, "R")?;
    if wd.len() != 3 || rd.len() != 3 || wd[1] % 3 != 0 {
        return Err(SplitError::Unsupported(format!(
            "GRU W {wd:?} / R {rd:?} have unexpected shapes"
        )));
    }
    let (dirs, h3, inp) = (wd[0], wd[1], wd[2]);
    let h = h3 / 3;
    if hidden.is_some_and(|hs| hs != h) || rd != [dirs, h3, h] {
        return Err(SplitError::Unsupported(format!(
            "GRU hidden_size {hidden:?} does not match W {wd:?} and R {rd:?}"
        )));
    }
    let b = match node_input(gru_node, 3) {
        Some(_) => {
            let (bd, b) = gru_weight(model, consts, gru_node, 3, "B")?;
            if bd != [dirs, 2 * h3] {
                return Err(SplitError::Unsupported(format!("GRU B has shape {bd:?}")));
            }
            b
        }
        None => vec![0.0; dirs * 2 * h3],
    };
    let expected_dirs = match direction.as_str() {
        "forward" | "reverse" => 1,
        "bidirectional" => 2,
        other => return Err(SplitError::Unsupported(format!("GRU direction '{other}'"))),
    };
    if dirs != expected_dirs {
        return Err(SplitError::Unsupported(format!(
            "GRU direction '{direction}' with {dirs} weight sets"
        )));
    }
    let acts = gru_activations(gru_node, dirs)?;
    let mut directions = Vec::with_capacity(dirs);
    for d in 0..dirs {
        let wm = Array2::from_shape_vec((h3, inp), w[d * h3 * inp..(d + 1) * h3 * inp].to_vec())
            .expect("sizes checked");
        let rm = Array2::from_shape_vec((h3, h), r[d * h3 * h..(d + 1) * h3 * h].to_vec())
            .expect("sizes checked");
        let bd = &b[d * 2 * h3..(d + 1) * 2 * h3];
        let reverse = direction == "reverse" || d == 1;
        directions.push(GruDirection::new(
            wm,
            rm,
            Array1::from(bd[..h3].to_vec()),
            Array1::from(bd[h3..].to_vec()),
            acts[2 * d],
            acts[2 * d + 1],
            reverse,
        )?);
    }
    Ok((Gru::new(directions, lbr)?, batch_first))
}

/// The gate (f) and candidate (g) activations of each of `dirs` directions, in that order:
/// ONNX's `activations` with their `activation_alpha` / `activation_beta`, Sigmoid and Tanh when
/// not given.
fn gru_activations(gru_node: &NodeProto, dirs: usize) -> Result<Vec<Activation>, SplitError> {
    let names: Vec<String> = attr(gru_node, "activations")
        .map(|a| {
            a.strings
                .iter()
                .map(|s| String::from_utf8_lossy(s).into_owned())
                .collect()
        })
        .unwrap_or_default();
    let alphas = attr(gru_node, "activation_alpha")
        .map(|a| a.floats.clone())
        .unwrap_or_default();
    let betas = attr(gru_node, "activation_beta")
        .map(|a| a.floats.clone())
        .unwrap_or_default();
    let (mut ai, mut bi) = (0usize, 0usize);
    let mut acts = Vec::new();
    for d in 0..dirs {
        for (k, default) in [(0, "Sigmoid"), (1, "Tanh")] {
            let name = names.get(2 * d + k).map(String::as_str).unwrap_or(default);
            let takes = name.eq_ignore_ascii_case("hardsigmoid");
            let mut params = std::iter::empty::<f32>();
            let act = if takes {
                let alpha = alphas.get(ai).copied().unwrap_or(0.2);
                let beta = betas.get(bi).copied().unwrap_or(0.5);
                ai += 1;
                bi += 1;
                Activation::HardSigmoid { alpha, beta }
            } else {
                Activation::from_onnx(name, &mut params).ok_or_else(|| {
                    SplitError::Unsupported(format!("GRU activation '{name}' is not supported"))
                })?
            };
            acts.push(act);
        }
    }
    Ok(acts)
}

/// How the nodes other than the GRU divide between its two sides.
struct Partition<'g> {
    /// The nodes that compute the GRU's input `X`, in graph order.
    pre_nodes: Vec<usize>,
    /// The fed graph input, which the frame-wise part reads.
    graph_input: &'g ValueInfoProto,
    /// Name of the GRU's input `X`.
    x_name: &'g str,
    /// The nodes between the GRU's output and the graph output, in graph order.
    post_nodes: Vec<usize>,
    /// Which GRU output the head reads.
    post_input: GruOutput,
    /// Name of that output.
    gru_out_name: &'g str,
    /// Name of the graph output.
    out_name: &'g str,
}

/// The nodes (in graph order) that `roots` depend on, not looking past tensors in `stop`.
fn ancestors(
    graph: &pb::GraphProto,
    producer: &HashMap<&str, usize>,
    roots: &[&str],
    stop: &HashSet<&str>,
) -> Vec<usize> {
    let mut seen = HashSet::new();
    let mut stack: Vec<&str> = roots.to_vec();
    while let Some(t) = stack.pop() {
        if stop.contains(t) {
            continue;
        }
        if let Some(&i) = producer.get(t) {
            if seen.insert(i) {
                stack.extend(graph.node[i].input.iter().map(String::as_str));
            }
        }
    }
    let mut v: Vec<usize> = seen.into_iter().collect();
    v.sort_unstable();
    v
}

/// Divides the nodes around the GRU node `gi`: the frame-wise part is every ancestor of `X`;
/// the head every ancestor of the graph output, stopping at the GRU's outputs. Refuses graphs
/// where the sides mix: the GRU feeding its own input, the output depending on the GRU other
/// than through `Y` or `Y_h` (or on both, or on neither), or the head reading the graph input.
fn partition(graph: &pb::GraphProto, gi: usize) -> Result<Partition<'_>, SplitError> {
    let gru_node = &graph.node[gi];
    let producer = producers(graph);
    let x_name: &str = node_input(gru_node, 0)
        .ok_or_else(|| SplitError::Unsupported("the GRU has no X".into()))?;
    let pre_nodes = ancestors(graph, &producer, &[x_name], &HashSet::new());
    if pre_nodes.contains(&gi) {
        return Err(SplitError::Unsupported(
            "the GRU feeds its own input".into(),
        ));
    }
    let y = gru_node
        .output
        .first()
        .filter(|s| !s.is_empty())
        .map(String::as_str);
    let y_h = gru_node
        .output
        .get(1)
        .filter(|s| !s.is_empty())
        .map(String::as_str);
    let stop: HashSet<&str> = y.into_iter().chain(y_h).collect();
    let out_name = graph.output[0].name.as_str();
    let post_nodes = ancestors(graph, &producer, &[out_name], &stop);
    if post_nodes.contains(&gi) {
        return Err(SplitError::Unsupported(
            "the output depends on the GRU's weights".into(),
        ));
    }
    let reads = |name: Option<&str>| {
        name.is_some_and(|n| {
            post_nodes
                .iter()
                .any(|&i| graph.node[i].input.iter().any(|s| s == n))
        }) || name == Some(out_name)
    };
    let post_input = match (reads(y), reads(y_h)) {
        (false, true) => GruOutput::Final,
        (true, false) => GruOutput::Sequence,
        (true, true) => {
            return Err(SplitError::Unsupported(
                "the network reads both Y and Y_h of the GRU".into(),
            ))
        }
        (false, false) => {
            return Err(SplitError::Unsupported(
                "the output does not depend on the GRU".into(),
            ))
        }
    };
    let graph_input = fed_inputs(graph)
        .next()
        .expect("counted by check_interface");
    for &i in &post_nodes {
        if graph.node[i].input.iter().any(|s| s == &graph_input.name) {
            return Err(SplitError::Unsupported(
                "a layer after the GRU reads the network input: the graph cannot be split".into(),
            ));
        }
    }
    let gru_out_name = match post_input {
        GruOutput::Final => y_h.expect("read above"),
        GruOutput::Sequence => y.expect("read above"),
    };
    Ok(Partition {
        pre_nodes,
        graph_input,
        x_name,
        post_nodes,
        post_input,
        gru_out_name,
        out_name,
    })
}

/// The frame-wise part: from the graph input to the GRU's `X`.
fn frame_wise_graph(model: &ModelProto, parts: &Partition<'_>) -> ModelProto {
    subgraph(
        model,
        &parts.pre_nodes,
        vec![parts.graph_input.clone()],
        vec![ValueInfoProto {
            name: parts.x_name.to_string(),
            ..Default::default()
        }],
    )
}

/// The head: from the GRU output it reads (a float input of that output's rank) to the graph
/// output.
fn head_graph(model: &ModelProto, parts: &Partition<'_>) -> ModelProto {
    let post_rank = match parts.post_input {
        GruOutput::Final => 3,
        GruOutput::Sequence => 4,
    };
    subgraph(
        model,
        &parts.post_nodes,
        vec![float_input(parts.gru_out_name, post_rank)],
        vec![ValueInfoProto {
            name: parts.out_name.to_string(),
            ..Default::default()
        }],
    )
}
