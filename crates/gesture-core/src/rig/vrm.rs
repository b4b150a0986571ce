//! The VRM humanoid map: which node is which humanoid bone, so that a VRM whose node names
//! follow no convention still pairs with the motion's joints.
//!
//! - VRM 1.0: `extensions.VRMC_vrm.humanoid.humanBones` = `{"hips": {"node": 3}, …}`.
//! - VRM 0.x: `extensions.VRM.humanoid.humanBones` = `[{"bone": "hips", "node": 3}, …]`; its
//!   thumb bones (`Proximal`, `Intermediate`, `Distal`) are VRM 1.0's `Metacarpal`, `Proximal`,
//!   `Distal`.

use serde_json::Value;

/// The humanoid bone name (VRM 1.0's) of every node, where the file has a humanoid map.
/// Refused where the map names a node the file lacks.
pub(crate) fn humanoid(json: &Value, nodes: usize) -> Result<Vec<Option<String>>, String> {
    let mut out = vec![None; nodes];
    let ext = &json["extensions"];
    let mut put = |bone: &str, node: Option<u64>| -> Result<(), String> {
        let Some(node) = node else {
            return Ok(());
        };
        let slot = out
            .get_mut(node as usize)
            .ok_or_else(|| format!("the VRM humanoid map names a missing node {node} ({bone})"))?;
        *slot = Some(bone.to_string());
        Ok(())
    };
    if let Some(bones) = ext["VRMC_vrm"]["humanoid"]["humanBones"].as_object() {
        for (bone, b) in bones {
            put(bone, b["node"].as_u64())?;
        }
    } else if let Some(bones) = ext["VRM"]["humanoid"]["humanBones"].as_array() {
        for b in bones {
            if let Some(bone) = b["bone"].as_str() {
                put(&vrm0_name(bone), b["node"].as_u64())?;
            }
        }
    }
    Ok(out)
}

/// A VRM 0.x bone name as VRM 1.0 names the bone.
fn vrm0_name(bone: &str) -> String {
    for side in ["left", "right"] {
        let thumb = format!("{side}Thumb");
        if let Some(part) = bone.strip_prefix(&thumb) {
            let part = match part {
                "Proximal" => "Metacarpal",
                "Intermediate" => "Proximal",
                other => other,
            };
            return format!("{thumb}{part}");
        }
    }
    bone.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_versions_name_nodes() {
        let v1 = serde_json::json!({"extensions": {"VRMC_vrm": {"humanoid": {"humanBones": {
            "hips": {"node": 1}, "spine": {"node": 2}}}}}});
        assert_eq!(
            humanoid(&v1, 3).unwrap(),
            vec![None, Some("hips".into()), Some("spine".into())]
        );
        let v0 = serde_json::json!({"extensions": {"VRM": {"humanoid": {"humanBones": [
            {"bone": "leftThumbProximal", "node": 0}, {"bone": "hips", "node": 1}]}}}});
        assert_eq!(
            humanoid(&v0, 2).unwrap(),
            vec![Some("leftThumbMetacarpal".into()), Some("hips".into())]
        );
        assert!(humanoid(&v1, 2).is_err());
        assert_eq!(humanoid(&serde_json::json!({}), 1).unwrap(), vec![None]);
    }
}
