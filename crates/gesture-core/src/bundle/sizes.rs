//! Checks an ONNX graph's declared tensor sizes before any runtime allocates from them: every
//! stored tensor must hold the data its dimensions declare, and no tensor (stored, or made by
//! `ConstantOfShape` / `Expand` from a constant shape) may exceed the element limit.

use std::collections::HashMap;
use tract_onnx::pb;

/// Bytes per element of an ONNX data type (`None` for strings and unknown types).
fn element_bytes(data_type: i32) -> Option<u64> {
    Some(match data_type {
        2 | 3 | 9 => 1,        // uint8, int8, bool
        4 | 5 | 10 | 16 => 2,  // uint16, int16, float16, bfloat16
        1 | 6 | 12 => 4,       // float, int32, uint32
        7 | 11 | 13 | 14 => 8, // int64, double, uint64, complex64
        15 => 16,              // complex128
        _ => return None,
    })
}

/// Elements a tensor declares, or `None` when a dimension is negative or the product overflows.
fn declared_elements(dims: &[i64]) -> Option<u64> {
    dims.iter().try_fold(1u64, |acc, &d| {
        u64::try_from(d).ok().and_then(|d| acc.checked_mul(d))
    })
}

/// Elements of data a tensor actually holds in its typed fields.
fn typed_elements(t: &pb::TensorProto) -> u64 {
    let complex = matches!(t.data_type, 14 | 15);
    let n = t.float_data.len()
        + t.int32_data.len()
        + t.int64_data.len()
        + t.double_data.len()
        + t.uint64_data.len()
        + t.string_data.len();
    if complex {
        n as u64 / 2
    } else {
        n as u64
    }
}

/// One stored tensor: its dimensions must be sane, within `max_elements`, and match its data.
fn check_stored(t: &pb::TensorProto, what: &str, max_elements: u64) -> Result<(), String> {
    let n = declared_elements(&t.dims).ok_or_else(|| {
        format!(
            "{what} '{}' declares impossible dimensions {:?}",
            t.name, t.dims
        )
    })?;
    if n > max_elements {
        return Err(format!(
            "{what} '{}' declares {n} elements (dimensions {:?}), more than the limit of \
             {max_elements}",
            t.name, t.dims
        ));
    }
    let held = if !t.raw_data.is_empty() {
        match element_bytes(t.data_type) {
            Some(b) => t.raw_data.len() as u64 / b,
            None => return Ok(()),
        }
    } else {
        typed_elements(t)
    };
    if held != n {
        return Err(format!(
            "{what} '{}' declares {n} elements (dimensions {:?}) but holds {held}",
            t.name, t.dims
        ));
    }
    Ok(())
}

/// Integer values of a stored tensor (int64 or int32, raw or typed).
fn int_values(t: &pb::TensorProto) -> Vec<i64> {
    match t.data_type {
        7 if !t.raw_data.is_empty() => t
            .raw_data
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect(),
        7 => t.int64_data.clone(),
        6 if !t.raw_data.is_empty() => t
            .raw_data
            .chunks_exact(4)
            .map(|c| i64::from(i32::from_le_bytes(c.try_into().expect("4 bytes"))))
            .collect(),
        6 => t.int32_data.iter().map(|&v| i64::from(v)).collect(),
        _ => Vec::new(),
    }
}

/// Checks `graph` and its subgraphs.
pub(crate) fn check_graph(graph: &pb::GraphProto, max_elements: u64) -> Result<(), String> {
    let mut consts: HashMap<&str, &pb::TensorProto> = HashMap::new();
    for t in &graph.initializer {
        check_stored(t, "initializer", max_elements)?;
        consts.insert(t.name.as_str(), t);
    }
    for node in &graph.node {
        for a in &node.attribute {
            if let Some(t) = &a.t {
                check_stored(
                    t,
                    &format!("{} node '{}' tensor", node.op_type, node.name),
                    max_elements,
                )?;
            }
            for t in &a.tensors {
                check_stored(
                    t,
                    &format!("{} node '{}' tensor", node.op_type, node.name),
                    max_elements,
                )?;
            }
            for g in a.g.iter().chain(&a.graphs) {
                check_graph(g, max_elements)?;
            }
        }
        if node.op_type == "Constant" {
            if let (Some(out), Some(t)) = (
                node.output.first(),
                node.attribute.iter().find_map(|a| a.t.as_ref()),
            ) {
                consts.insert(out.as_str(), t);
            }
        }
        // Operations that build a tensor of a shape given as data.
        let shape_input = match node.op_type.as_str() {
            "ConstantOfShape" => node.input.first(),
            "Expand" => node.input.get(1),
            _ => None,
        };
        if let Some(t) = shape_input.and_then(|name| consts.get(name.as_str())) {
            let shape = int_values(t);
            let n = declared_elements(&shape).unwrap_or(u64::MAX);
            if n > max_elements {
                return Err(format!(
                    "{} node '{}' makes a tensor of shape {shape:?} ({}), more than the limit of \
                     {max_elements} elements",
                    node.op_type,
                    node.name,
                    if n == u64::MAX {
                        "impossible".to_string()
                    } else {
                        format!("{n} elements")
                    }
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tensor(name: &str, dims: Vec<i64>, floats: Vec<f32>) -> pb::TensorProto {
        pb::TensorProto {
            name: name.into(),
            dims,
            data_type: 1,
            float_data: floats,
            ..Default::default()
        }
    }

    #[test]
    fn stored_tensors_must_hold_what_they_declare() {
        let ok = tensor("w", vec![2, 3], vec![0.0; 6]);
        assert!(check_stored(&ok, "initializer", 100).is_ok());
        let short = tensor("w", vec![2, 3], vec![0.0; 5]);
        let e = check_stored(&short, "initializer", 100).unwrap_err();
        assert!(
            e.contains("declares 6 elements") && e.contains("holds 5"),
            "{e}"
        );
        let huge = tensor("w", vec![1 << 40, 1 << 40], vec![]);
        let e = check_stored(&huge, "initializer", 1 << 28).unwrap_err();
        assert!(e.contains("impossible dimensions"), "{e}");
        let big = tensor("w", vec![1 << 20, 1 << 20], vec![]);
        let e = check_stored(&big, "initializer", 1 << 28).unwrap_err();
        assert!(e.contains("more than the limit"), "{e}");
        let negative = tensor("w", vec![-1, 3], vec![]);
        assert!(check_stored(&negative, "initializer", 100).is_err());
    }

    #[test]
    fn constant_of_shape_with_a_giant_constant_shape_is_refused() {
        let shape = pb::TensorProto {
            name: "shape".into(),
            dims: vec![2],
            data_type: 7,
            int64_data: vec![100_000, 100_000],
            ..Default::default()
        };
        let node = pb::NodeProto {
            op_type: "ConstantOfShape".into(),
            name: "zeros".into(),
            input: vec!["shape".into()],
            output: vec!["z".into()],
            ..Default::default()
        };
        let graph = pb::GraphProto {
            initializer: vec![shape],
            node: vec![node],
            ..Default::default()
        };
        let e = check_graph(&graph, 1 << 28).unwrap_err();
        assert!(e.contains("10000000000 elements"), "{e}");
        assert!(check_graph(&graph, 10_000_000_000).is_ok());
    }
}
