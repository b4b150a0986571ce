"""Motion on the user's own skeleton (issue 16): `--rig` retargets onto a BVH rig. Checked with
NumPy's own forward kinematics of what the tool wrote: every paired bone whose parent joint has
one child points the way the model's (or the capture's) bone points, within 2° on average and 5°
at the 99th percentile; bones leaving a joint with several children share its rotation (their
figures are printed); unpaired joints stay at rest; the output has the rig's joints and
hierarchy. Rigs: Mixamo's (T-pose), and one the test derives from it in an A-pose with other
proportions and Unreal mannequin names."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from test_motion_reference import CLI, DATA, ZEGGS, numpy_fk, read_bvh

TRINITY = DATA / "speech" / "trinity" / "audio3_20sec.wav"
MIXAMO = DATA / "bvh" / "misc" / "mixamo_rig.bvh"

# Mixamo / CMU names → Unreal mannequin names, for the derived rig.
UNREAL = {"Hips": "pelvis", "Spine": "spine_01", "Spine1": "spine_02", "Spine2": "spine_03",
          "Neck": "neck_01", "Head": "head"}
for _side, _s in (("Left", "l"), ("Right", "r")):
    UNREAL.update({f"{_side}Shoulder": f"clavicle_{_s}", f"{_side}Arm": f"upperarm_{_s}",
                   f"{_side}ForeArm": f"lowerarm_{_s}", f"{_side}Hand": f"hand_{_s}",
                   f"{_side}UpLeg": f"thigh_{_s}", f"{_side}Leg": f"calf_{_s}",
                   f"{_side}Foot": f"foot_{_s}", f"{_side}ToeBase": f"ball_{_s}"})
    for _f, _u in (("Thumb", "thumb"), ("Index", "index"), ("Middle", "middle"),
                   ("Ring", "ring"), ("Pinky", "pinky")):
        for _k in (1, 2, 3):
            UNREAL[f"{_side}Hand{_f}{_k}"] = f"{_u}_0{_k}_{_s}"


def bare(name: str) -> str:
    return name.split(":")[-1]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([CLI, *args], capture_output=True, text=True, check=False)


def positions(path: Path) -> tuple[list[str], np.ndarray]:
    names, _, flat = numpy_fk(path)
    return names, flat.reshape(len(flat), len(names), 3)


def direction_errors(
    rig_names: list[str], rig_parents: list[int], rig_pos: np.ndarray,
    src_names: list[str], src_pos: np.ndarray, pairs: dict[str, str],
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Angles (degrees, every frame) between each paired rig bone and the source bone between
    the same joints: one array for bones whose parent joint has one child, and a dict of the
    others."""
    kids: dict[int, int] = {}
    for p in rig_parents:
        kids[p] = kids.get(p, 0) + 1
    one, several = [], {}
    for j, p in enumerate(rig_parents):
        if p < 0 or rig_names[j] not in pairs or rig_names[p] not in pairs:
            continue
        s_child, s_parent = src_names.index(pairs[rig_names[j]]), src_names.index(pairs[rig_names[p]])
        ds = src_pos[:, s_child] - src_pos[:, s_parent]
        dt = rig_pos[:, j] - rig_pos[:, p]
        cos = (ds * dt).sum(1) / np.linalg.norm(ds, axis=1) / np.linalg.norm(dt, axis=1)
        ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        if kids[p] == 1:
            one.append(ang)
        else:
            several[f"{rig_names[p]}→{rig_names[j]}"] = ang
    return np.concatenate(one), several


def check_rig_output(out: Path, rig: Path) -> tuple[list, np.ndarray]:
    """The output has the rig's joints, hierarchy and offsets; unpaired joints never turn."""
    got, _, values = read_bvh(out)
    want, _, _ = read_bvh(rig)
    assert [n.name for n in got] == [n.name for n in want]
    assert [n.parent for n in got] == [n.parent for n in want]
    for g, w in zip(got, want):
        assert np.allclose(g.offset, w.offset, atol=1e-4), g.name
    return got, values


def rest_channels(nodes: list, values: np.ndarray, joint: str) -> np.ndarray:
    col = 0
    for n in nodes:
        if n.name == joint:
            rot = [k for k, c in enumerate(n.channels) if c.endswith("rotation")]
            return values[:, [col + k for k in rot]]
        col += len(n.channels)
    raise KeyError(joint)


def model_motion(tmp_path: Path) -> tuple[list[str], np.ndarray]:
    assert run("generate", str(TRINITY), "-o", str(tmp_path / "model.npy")).returncode == 0
    side = json.loads((tmp_path / "model.json").read_text())
    pos = np.load(tmp_path / "model.npy").astype(np.float64)
    return side["joints"], pos.reshape(len(pos), len(side["joints"]), 3)


def report(label: str, one: np.ndarray, several: dict[str, np.ndarray]) -> None:
    print(f"\n{label}: one-child bones {one.mean():.3f}° mean, {np.percentile(one, 99):.3f}° p99")
    for name, ang in several.items():
        print(f"  {name}: {ang.mean():.2f}° mean, {np.percentile(ang, 99):.2f}° p99")


def test_model_motion_onto_the_mixamo_rig(tmp_path: Path) -> None:
    src_names, src = model_motion(tmp_path)
    out = tmp_path / "mixamo.bvh"
    proc = run("generate", str(TRINITY), "--rig", str(MIXAMO), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    nodes, values = check_rig_output(out, MIXAMO)
    names, pos = positions(out)
    assert pos.shape[0] == src.shape[0]
    # Same-named joints pair, and the rig's last spine joint is the model's last (Spine3).
    pairs = {n: bare(n) for n in names if bare(n) in src_names and not bare(n).startswith("Spine")}
    pairs["mixamorig:Spine2"] = "Spine3"
    one, several = direction_errors(names, [n.parent for n in nodes], pos, src_names, src, pairs)
    report("model → Mixamo", one, several)
    assert len(one) >= 25
    assert one.mean() <= 2.0 and np.percentile(one, 99) <= 5.0
    # The model has no legs, eyes or head top: those joints stay at rest, and so do the hips
    # (their legs would swing with them); the model is hip-centred, so the root stands where the
    # rig's first frame puts it.
    for joint in ["mixamorig:LeftUpLeg", "mixamorig:RightFoot", "mixamorig:LeftEye",
                  "mixamorig:HeadTop_End", "mixamorig:Hips"]:
        assert np.abs(rest_channels(nodes, values, joint)).max() < 1e-6, joint
    _, _, rig_values = read_bvh(MIXAMO)
    assert np.abs(values[:, :3] - rig_values[0, :3]).max() < 1e-3


def a_pose_rig(tmp_path: Path) -> Path:
    """Mixamo's rig with Unreal names, arms lowered 45° into an A-pose (the offsets below the
    shoulders turned about the bone's forward axis), arms 25 % longer and the spine 15 %
    shorter: other rest pose, other proportions."""
    text = MIXAMO.read_text()
    head, motion = text.split("MOTION", 1)
    nodes, _, _ = read_bvh(MIXAMO)
    side_of = {}
    for i, n in enumerate(nodes):
        p = n.parent
        while p >= 0 and "Shoulder" not in nodes[p].name:
            p = nodes[p].parent
        side_of[i] = None if p < 0 else (1 if "Left" in nodes[p].name else -1)
    lines, k = [], -1
    for line in head.splitlines():
        words = line.split()
        if words and words[0] in ("ROOT", "JOINT"):
            k += 1
            name = bare(words[1])
            line = line.replace(words[1], UNREAL.get(name, name))
        elif words and words[0] == "End":
            k += 1
        elif words and words[0] == "OFFSET" and k > 0:
            o = np.array([float(v) for v in words[1:4]])
            if side_of[k] is not None and "Shoulder" not in nodes[k].name:
                o = Rotation.from_euler("z", -45 * side_of[k], degrees=True).apply(o) * 1.25
            elif bare(nodes[k].name).startswith(("Spine", "Neck")):
                o = o * 0.85
            line = line[: line.index("OFFSET")] + "OFFSET " + " ".join(f"{v:.6f}" for v in o)
        lines.append(line)
    rig = tmp_path / "a_pose.bvh"
    rig.write_text("\n".join(lines) + "\nMOTION" + motion)
    return rig


def test_model_motion_onto_an_a_pose_rig_with_other_names(tmp_path: Path) -> None:
    src_names, src = model_motion(tmp_path)
    rig = a_pose_rig(tmp_path)
    out = tmp_path / "unreal.bvh"
    proc = run("generate", str(TRINITY), "--rig", str(rig), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    nodes, _ = check_rig_output(out, rig)
    names, pos = positions(out)
    back = {v: k for k, v in UNREAL.items()}
    pairs = {n: back[n] for n in names if n in back and back[n] in src_names
             and not back[n].startswith("Spine")}
    pairs["spine_03"] = "Spine3"
    one, several = direction_errors(names, [n.parent for n in nodes], pos, src_names, src, pairs)
    report("model → A-pose Unreal-named rig", one, several)
    assert len(one) >= 25
    assert one.mean() <= 2.0 and np.percentile(one, 99) <= 5.0


def test_capture_onto_the_mixamo_rig(tmp_path: Path) -> None:
    """`motion --rig`: the ZEGGS capture (with legs) onto Mixamo's skeleton."""
    out = tmp_path / "zeggs_on_mixamo.bvh"
    proc = run("motion", str(ZEGGS), "--rig", str(MIXAMO), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    nodes, _ = check_rig_output(out, MIXAMO)
    assert run("motion", str(ZEGGS), "-o", str(tmp_path / "z.npy")).returncode == 0
    side = json.loads((tmp_path / "z.json").read_text())
    src = np.load(tmp_path / "z.npy").astype(np.float64).reshape(-1, len(side["joints"]), 3)
    names, pos = positions(out)
    assert pos.shape[0] == src.shape[0]
    pairs = {n: bare(n) for n in names if bare(n) in side["joints"] and not bare(n).startswith("Spine")}
    pairs["mixamorig:Spine2"] = "Spine3"
    one, several = direction_errors(names, [n.parent for n in nodes], pos, side["joints"], src, pairs)
    report("ZEGGS → Mixamo", one, several)
    assert any("UpLeg" in n for n in pairs) and len(one) >= 30
    assert one.mean() <= 2.0 and np.percentile(one, 99) <= 5.0


def scaled_rig(tmp_path: Path, k: float) -> Path:
    """Mixamo's rig with every offset, and its first frame's root position, times `k`."""
    head, motion = MIXAMO.read_text().split("MOTION", 1)
    lines = []
    for line in head.splitlines():
        words = line.split()
        if words and words[0] == "OFFSET":
            o = [float(v) * k for v in words[1:4]]
            line = line[: line.index("OFFSET")] + "OFFSET " + " ".join(f"{v:.6f}" for v in o)
        lines.append(line)
    frames = motion.strip().splitlines()
    first = frames[2].split()
    first[:3] = [f"{float(v) * k:.6f}" for v in first[:3]]
    rig = tmp_path / f"mixamo_x{k:g}.bvh"
    rig.write_text("\n".join(lines) + "\nMOTION\nFrames: 1\n" + frames[1] + "\n" + " ".join(first) + "\n")
    return rig


def test_the_root_moves_scaled_to_the_rig_or_stays_in_place(tmp_path: Path) -> None:
    """`motion --rig` on the ZEGGS capture, whose hips walk about: the rig's root moves along the
    capture's hip path scaled by one factor, the ratio of the skeletons' sizes (a rig twice as
    big moves exactly twice as far); `--in-place` keeps it where the rig stands."""
    assert run("motion", str(ZEGGS), "-o", str(tmp_path / "z.npy")).returncode == 0
    side = json.loads((tmp_path / "z.json").read_text())
    src = np.load(tmp_path / "z.npy").astype(np.float64).reshape(-1, len(side["joints"]), 3)
    hips = src[:, side["joints"].index("Hips")] - src[0, side["joints"].index("Hips")]
    assert np.abs(hips).max() > 20.0  # the capture does move its hips

    def root_path(rig: Path, *flags: str) -> np.ndarray:
        out = tmp_path / f"on_{rig.stem}{''.join(flags)}.bvh"
        proc = run("motion", str(ZEGGS), "--rig", str(rig), "-o", str(out), *flags)
        assert proc.returncode == 0, proc.stderr
        pos = positions(out)[1]
        start = positions(rig)[1][0, 0]
        assert np.allclose(pos[0, 0], start, atol=1e-3), "the root starts where the rig stands"
        return pos[:, 0] - start

    factors = []
    for rig in (MIXAMO, scaled_rig(tmp_path, 2.0)):
        moved = root_path(rig)
        k = float((moved * hips).sum() / (hips * hips).sum())
        assert np.abs(moved - k * hips).max() < 1e-3, "the root follows the hips' path"
        factors.append(k)
    # The tool sizes the skeletons by all their paired bones; limbs and trunk alone give a
    # ratio within 10 % of it (the skeletons' proportions differ).
    rig_names, rig_pos = positions(MIXAMO)
    bare_names = [bare(n) for n in rig_names]
    bones = [("LeftArm", "LeftForeArm"), ("LeftForeArm", "LeftHand"), ("LeftUpLeg", "LeftLeg"),
             ("LeftLeg", "LeftFoot"), ("Hips", "Neck"), ("Neck", "Head")]

    def size(pos: np.ndarray, names: list[str]) -> float:
        return sum(float(np.median(np.linalg.norm(pos[:, names.index(b)] - pos[:, names.index(a)],
                                                  axis=-1))) for a, b in bones)

    ratio = size(rig_pos[:1], bare_names) / size(src, side["joints"])
    print(f"\nroot scale {factors[0]:.4f} (limb and trunk ratio {ratio:.4f}), "
          f"rig x2: {factors[1]:.4f}")
    assert abs(factors[0] / ratio - 1.0) < 0.1
    assert abs(factors[1] / factors[0] - 2.0) < 1e-4
    assert np.abs(root_path(MIXAMO, "--in-place")).max() < 1e-6


def test_unknown_names_need_a_map(tmp_path: Path) -> None:
    text = MIXAMO.read_text()
    odd = tmp_path / "odd.bvh"
    odd.write_text(text.replace("mixamorig:", "bone_").replace("Hips", "Root"))
    out = tmp_path / "odd_out.bvh"
    proc = run("generate", str(TRINITY), "--rig", str(odd), "-o", str(out))
    assert proc.returncode != 0 and not out.exists()
    assert "cannot pair the skeletons' joints" in proc.stderr, proc.stderr
    assert "bone_Root" in proc.stderr and "--rig-map" in proc.stderr, proc.stderr
    # A map pairs them: here the same pairs the names would give.
    names = [n.name for n in read_bvh(odd)[0] if not n.name.endswith("_End")]
    pairs = {n: n.replace("bone_", "").replace("Root", "Hips") for n in names}
    pairs = {k: v for k, v in pairs.items()
             if v in ("Hips", "Spine", "Neck", "Head") or v.startswith(("Left", "Right"))}
    pairs = {k: v for k, v in pairs.items() if "Eye" not in v and "Leg" not in v
             and "Foot" not in v and "Toe" not in v}
    (tmp_path / "map.json").write_text(json.dumps(pairs))
    proc = run("generate", str(TRINITY), "--rig", str(odd), "--rig-map",
               str(tmp_path / "map.json"), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert [n.name for n in read_bvh(out)[0]] == [n.name for n in read_bvh(odd)[0]]
    # A map naming a joint the rig lacks is refused, naming it.
    (tmp_path / "bad.json").write_text(json.dumps({"nope": "Hips"}))
    proc = run("generate", str(TRINITY), "--rig", str(odd), "--rig-map",
               str(tmp_path / "bad.json"), "-o", str(out), "--force")
    assert proc.returncode != 0 and "the rig has no joint 'nope'" in proc.stderr, proc.stderr


def test_a_rig_that_is_not_a_skeleton_is_refused(tmp_path: Path) -> None:
    one = tmp_path / "one.bvh"
    one.write_text("HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition "
                   "Zposition\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 1\n"
                   "Frame Time: 0.05\n0 0 0\n")
    glb = tmp_path / "avatar.glb"
    glb.write_bytes(b"glTF")
    fbx = tmp_path / "avatar.fbx"
    fbx.write_bytes(b"Kaydara FBX Binary")
    for rig, message in [(one, "the rig is not a skeleton"), (glb, "avatar.glb as a rig: malformed GLB"),
                         (fbx, "rigs are read from .bvh, .glb, .gltf or .vrm files")]:
        proc = run("generate", str(TRINITY), "--rig", str(rig), "-o", str(tmp_path / "x.bvh"))
        assert proc.returncode != 0 and message in proc.stderr, proc.stderr
        assert not (tmp_path / "x.bvh").exists()
    proc = run("generate", str(TRINITY), "--rig", str(MIXAMO), "-o", str(tmp_path / "x.npy"))
    assert proc.returncode == 2 and "written as .bvh, .glb or .gltf" in proc.stderr, proc.stderr


def test_motion_on_the_rig_as_glb(tmp_path: Path) -> None:
    """`--rig … -o x.glb`: the rig's animation as glTF, which the Khronos validator accepts, with
    a node per rig joint and the same frames as the BVH."""
    from test_gltf import validate

    glb = tmp_path / "mixamo.glb"
    proc = run("generate", str(TRINITY), "--rig", str(MIXAMO), "-o", str(glb))
    assert proc.returncode == 0, proc.stderr
    report = validate(glb, tmp_path)
    assert report["issues"]["numErrors"] == 0
    assert report["info"]["animationCount"] == 1 and report["info"]["hasSkins"]
    # The GLB's JSON chunk: a node for every rig joint, named as the rig names it.
    data = glb.read_bytes()
    length = int.from_bytes(data[12:16], "little")
    doc = json.loads(data[20 : 20 + length])
    node_names = {n.get("name") for n in doc["nodes"]}
    assert {n.name for n in read_bvh(MIXAMO)[0]} <= node_names
    proc = run("motion", str(ZEGGS), "--rig", str(MIXAMO), "-o", str(tmp_path / "z.gltf"))
    assert proc.returncode == 0, proc.stderr
    assert validate(tmp_path / "z.gltf", tmp_path)["issues"]["numErrors"] == 0


def test_the_package_writes_the_bytes_the_cli_writes(tmp_path: Path) -> None:
    """`gesture.Motion.save(path, rig=…)` is the same library call as `generate --rig`."""
    import gesture
    import pytest

    motion = gesture.Generator().generate(str(TRINITY))
    for ext in ("bvh", "glb"):
        cli_out, py_out = tmp_path / f"cli.{ext}", tmp_path / f"py.{ext}"
        assert run("generate", str(TRINITY), "--rig", str(MIXAMO), "-o", str(cli_out)).returncode == 0
        motion.save(py_out, rig=MIXAMO)
        assert py_out.read_bytes() == cli_out.read_bytes(), ext
    with pytest.raises(gesture.OutputError, match="force=True"):
        motion.save(tmp_path / "py.bvh", rig=MIXAMO)
    odd = tmp_path / "odd.bvh"
    odd.write_text(MIXAMO.read_text().replace("mixamorig:", "bone_").replace("Hips", "Root"))
    with pytest.raises(gesture.MotionError, match="cannot pair the skeletons' joints"):
        motion.save(tmp_path / "odd_out.bvh", rig=odd)
    with pytest.raises(gesture.ArgumentError, match="need rig="):
        motion.save(tmp_path / "x.bvh", in_place=True)
    assert not (tmp_path / "odd_out.bvh").exists() and not (tmp_path / "x.bvh").exists()
