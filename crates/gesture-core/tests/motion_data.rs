//! BVH reading, FK, resampling and positions → BVH on the real files in `../shared/data`.
//! These tests fail (not skip) when the data is missing.

use gesture_core::bvh::{self, Bvh, ParseErrorKind};
use gesture_core::fk::forward_kinematics;
use gesture_core::resample::resample_take;
use gesture_core::retarget::positions_to_bvh;
use gesture_core::Motion;
use std::path::{Path, PathBuf};

fn shared() -> PathBuf {
    let dir = match std::env::var_os("GESTURE_SHARED") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"),
    };
    assert!(
        dir.join("data").is_dir(),
        "{}/data is missing: these tests need the real motion files",
        dir.display()
    );
    dir.join("data")
}

fn zeggs_path() -> PathBuf {
    shared().join("paired/zeggs/067_Speech_2_x_1_0.bvh")
}

fn load(path: &Path) -> Bvh {
    bvh::read_file(path).unwrap_or_else(|e| panic!("{e}"))
}

/// Frame lines after `Frame Time:`, counted by a plain text scan (independent of the parser).
fn count_frame_lines(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let mut after = false;
    let mut n = 0;
    for line in text.lines() {
        if after && !line.trim().is_empty() {
            n += 1;
        }
        if line.trim_start().starts_with("Frame Time") {
            after = true;
        }
    }
    n
}

fn bvh_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            bvh_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "bvh") {
            out.push(p);
        }
    }
}

#[test]
fn every_real_file_loads_with_the_documented_shape() {
    // Joint counts, frame counts and rates as data/README.md and the file headers state them.
    let expected: &[(&str, usize, usize, f64)] = &[
        ("bandai/dataset-1_bow_normal_001.bvh", 22, 138, 30.0),
        ("bandai/dataset-1_guide_normal_001.bvh", 22, 86, 30.0),
        ("bandai/dataset-1_respond_normal_001.bvh", 22, 106, 30.0),
        (
            "bandai/dataset-2_raise-up-both-hands_normal_001.bvh",
            22,
            51,
            30.0,
        ),
        (
            "bandai/dataset-2_wave-both-hands_normal_001.bvh",
            22,
            201,
            30.0,
        ),
        (
            "bandai/dataset-2_wave-left-hand_active_011.bvh",
            22,
            19,
            30.0,
        ),
        ("misc/mixamo_rig.bvh", 55, 69, 30.0),
        ("misc/mocapbank_crlf.bvh", 19, 455, 30.0),
    ];
    let mut files = Vec::new();
    bvh_files(&shared().join("bvh"), &mut files);
    files.sort();
    assert_eq!(
        files.len(),
        expected.len(),
        "files under data/bvh: {files:?}"
    );
    let mut cases: Vec<(PathBuf, usize, usize, f64)> = expected
        .iter()
        .map(|(p, j, f, r)| (shared().join("bvh").join(p), *j, *f, *r))
        .collect();
    cases.push((zeggs_path(), 75, 2065, 30.0));
    for (path, joints, frames, fps) in cases {
        let b = load(&path);
        println!(
            "{}: {} joints + {} end sites, {} frames, {:.4} fps, {} channels",
            path.file_name().unwrap().to_string_lossy(),
            b.skeleton.joint_count(),
            b.skeleton.len() - b.skeleton.joint_count(),
            b.frames(),
            b.fps(),
            b.skeleton.channel_count()
        );
        assert_eq!(b.skeleton.joint_count(), joints, "{}", path.display());
        assert_eq!(b.frames(), frames, "{}", path.display());
        assert_eq!(b.frames(), count_frame_lines(&path), "{}", path.display());
        assert!(
            (b.fps() - fps).abs() < 1e-3,
            "{}: {}",
            path.display(),
            b.fps()
        );
        assert!(b.motion.iter().all(|v| v.is_finite()));
    }
    let mixamo = load(&shared().join("bvh/misc/mixamo_rig.bvh"));
    assert_eq!(mixamo.skeleton.joints()[0].name, "mixamorig:Hips");
    let bandai = load(&shared().join("bvh/bandai/dataset-1_bow_normal_001.bvh"));
    assert!(bandai
        .skeleton
        .joints()
        .iter()
        .all(|j| j.end_site || j.channels.len() == 6));
}

/// Checks that every bone of `b`'s skeleton keeps its rest length (relative spread ≤ 1e-4) in
/// `p`; returns the bones checked and the worst relative spread.
fn assert_rigid(b: &Bvh, p: &Motion) -> (usize, f64) {
    let mut worst = 0.0f64;
    let mut bones = 0;
    for (j, joint) in b.skeleton.joints().iter().enumerate() {
        let Some(parent) = joint.parent else { continue };
        let lengths: Vec<f64> = p
            .rows()
            .rows()
            .into_iter()
            .map(|r| {
                (0..3)
                    .map(|a| (r[3 * j + a] - r[3 * parent + a]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
        let rest = joint.offset.iter().map(|v| v * v).sum::<f64>().sqrt();
        if rest < 1e-9 {
            continue;
        }
        let max = lengths.iter().cloned().fold(f64::MIN, f64::max);
        let min = lengths.iter().cloned().fold(f64::MAX, f64::min);
        let spread = (max - min) / mean;
        worst = worst.max(spread);
        bones += 1;
        assert!(
            spread <= 1e-4,
            "{}: lengths {min}..{max} (rest {rest})",
            joint.name
        );
        assert!(((mean - rest) / rest).abs() < 1e-4, "{}", joint.name);
    }
    (bones, worst)
}

#[test]
fn zeggs_bone_lengths_are_constant() {
    let b = load(&zeggs_path());
    let (bones, worst) = assert_rigid(&b, &forward_kinematics(&b).unwrap());
    println!("ZEGGS: {bones} bones, worst relative length spread {worst:.3e} over 2065 frames");
}

#[test]
fn zeggs_resampled_in_rotations_keeps_bone_lengths_and_round_trips_exactly() {
    let b = load(&zeggs_path());
    let take = resample_take(&b, 20.0).unwrap();
    assert_eq!(take.frames(), 1377);
    assert!((take.fps() - 20.0).abs() < 1e-9);
    let p = forward_kinematics(&take).unwrap();
    let (bones, worst) = assert_rigid(&b, &p);
    println!("ZEGGS slerp-resampled to 20 fps: {bones} bones, worst length spread {worst:.3e}");
    assert!(worst < 1e-9, "{worst}");

    // Frames that coincide with capture frames are the capture's positions.
    let native = forward_kinematics(&b).unwrap();
    for k in (0..1377).step_by(2) {
        let d = (&p.rows().row(k) - &native.rows().row(3 * k / 2))
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(d < 1e-9, "frame {k}: {d}");
    }
    // Between them (odd frames), slerp and linear interpolation of positions agree except where
    // a bone turns fast and the linear midpoint shortens it.
    let linear = native.resampled(20.0).unwrap();
    let odd = ndarray::s![1..;2, ..];
    let mut gaps: Vec<f64> = (&p.rows().slice(odd) - &linear.rows().slice(odd))
        .exact_chunks((1, 3))
        .into_iter()
        .map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt())
        .collect();
    gaps.sort_by(f64::total_cmp);
    let median = gaps[gaps.len() / 2];
    println!(
        "slerp vs linear positions, interpolated frames: median {median:.2e} cm, max {:.2} cm",
        gaps[gaps.len() - 1]
    );
    assert!(median < 0.05, "{median}");

    // Rigid positions go back onto the skeleton exactly.
    let mut centred = p.clone();
    gesture_core::motion::hip_center(centred.rows_mut(), 0).unwrap();
    let out = positions_to_bvh(&b.skeleton, &centred).unwrap();
    let back =
        forward_kinematics(&bvh::parse_str(&bvh::to_string(&out).unwrap()).unwrap()).unwrap();
    let err = (&centred.rows() - &back.rows())
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    println!("slerp-resampled, hip-centred: positions -> BVH -> FK max error {err:.2e} cm");
    assert!(err < 1e-3, "{err}");
}

#[test]
fn zeggs_resamples_to_1377_frames_at_20_fps() {
    let b = load(&zeggs_path());
    let p = forward_kinematics(&b).unwrap();
    let r = p.resampled(20.0).unwrap();
    // 2064 frames × (1/30 s) = 68.8 s → k = 0..=1376 at 20 fps.
    assert_eq!(r.frames(), 1377);
    // Every second output frame lies on an input frame (k/20 = 3k/2 · 1/30).
    for k in (0..1377).step_by(2) {
        let i = 3 * k / 2;
        let d = (&r.rows().row(k) - &p.rows().row(i))
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(d < 1e-9, "frame {k}");
    }
    // Odd frames are the midpoints of two input frames.
    let k = 1001;
    let mid = (&p.rows().row(1501) + &p.rows().row(1502)) * 0.5;
    assert!((&r.rows().row(k) - &mid).iter().all(|v| v.abs() < 1e-9));
}

/// Mean norm of the n-th finite difference per joint, over joints and frames (per frame).
fn mean_diff_norm(p: &Motion, order: usize) -> f64 {
    let mut d = p.rows().to_owned();
    for _ in 0..order {
        let n = d.nrows();
        d = &d.slice(ndarray::s![1..n, ..]) - &d.slice(ndarray::s![0..n - 1, ..]);
    }
    let joints = p.joint_count();
    let mut sum = 0.0;
    for row in d.rows() {
        for j in 0..joints {
            sum += (0..3).map(|a| row[3 * j + a].powi(2)).sum::<f64>().sqrt();
        }
    }
    sum / (d.nrows() * joints) as f64
}

#[test]
fn zeggs_ground_truth_speed_acceleration_jerk() {
    let b = load(&zeggs_path());
    let all = forward_kinematics(&b).unwrap();
    let names = b.skeleton.joint_names();
    let p = all.resampled(20.0).unwrap().select(&names).unwrap();
    assert_eq!(p.joint_count(), 75);
    let fps = 20.0f64;
    let labels = [
        ("speed", "cm/s"),
        ("acceleration", "cm/s²"),
        ("jerk", "cm/s³"),
    ];
    let mut per_second = [0.0; 3];
    for (k, (what, unit)) in labels.iter().enumerate() {
        let per_frame = mean_diff_norm(&p, k + 1);
        per_second[k] = per_frame * fps.powi(k as i32 + 1);
        println!(
            "ZEGGS ground truth, 75 joints @20 fps: mean {what} {:.3} cm/frame^{} = {:.2} {unit}",
            per_frame,
            k + 1,
            per_second[k]
        );
    }
    // SPEC §6: ≈ 48 cm/s mean joint speed for this take at 20 fps.
    assert!(
        (per_second[0] - 48.0).abs() < 2.0,
        "speed {}",
        per_second[0]
    );
    assert!(per_second[1] > per_second[0] && per_second[2] > per_second[1]);
}

/// positions → BVH text → parse → FK; returns the worst joint distance (file units).
fn round_trip_error(b: &Bvh) -> (f64, String) {
    let p = forward_kinematics(b).unwrap();
    let out = positions_to_bvh(&b.skeleton, &p).unwrap();
    let text = bvh::to_string(&out).unwrap();
    let back = bvh::parse_str(&text).unwrap();
    assert_eq!(back.skeleton.names(), b.skeleton.names());
    assert_eq!(back.frames(), b.frames());
    let q = forward_kinematics(&back).unwrap();
    let mut worst = (0.0f64, String::new());
    for f in 0..p.frames() {
        for (j, name) in p.names().unwrap().iter().enumerate() {
            let d = (0..3)
                .map(|a| (p.rows()[[f, 3 * j + a]] - q.rows()[[f, 3 * j + a]]).powi(2))
                .sum::<f64>()
                .sqrt();
            if d > worst.0 {
                worst = (d, format!("{name} frame {f}"));
            }
        }
    }
    worst
}

#[test]
fn round_trip_positions_bvh_fk_zeggs_and_bandai() {
    for path in [
        zeggs_path(),
        shared().join("bvh/bandai/dataset-2_wave-both-hands_normal_001.bvh"),
        shared().join("bvh/misc/mocapbank_crlf.bvh"),
    ] {
        let b = load(&path);
        let (err, at) = round_trip_error(&b);
        println!(
            "{}: positions -> BVH -> FK max error {err:.2e} cm (at {at})",
            path.file_name().unwrap().to_string_lossy()
        );
        assert!(err <= 0.5, "{}: {err} at {at}", path.display());
    }
}

#[test]
fn round_trip_of_resampled_hip_centred_zeggs() {
    // `gesture-cli motion --resample positions`: FK, 20 fps by interpolation of positions, hips
    // at the origin, then onto the file's
    // skeleton with its fixed rest offsets. Interpolation shortens bones that turn fast between
    // two capture frames (the right hand turns ~100° between frames 628 and 629, so its finger
    // bones shrink from 9.1 to 7.0 cm at 20 fps frame 419): there bone lengths do not hold and
    // the round trip cannot be exact there. The median stays exact, the 99th percentile within
    // 0.5 cm.
    let b = load(&zeggs_path());
    let mut p = forward_kinematics(&b).unwrap().resampled(20.0).unwrap();
    gesture_core::motion::hip_center(p.rows_mut(), 0).unwrap();
    let out = positions_to_bvh(&b.skeleton, &p).unwrap();
    let back = bvh::parse_str(&bvh::to_string(&out).unwrap()).unwrap();
    assert!((back.fps() - 20.0).abs() < 1e-9);
    let q = forward_kinematics(&back).unwrap();
    let mut errors: Vec<f64> = (&p.rows() - &q.rows())
        .exact_chunks((1, 3))
        .into_iter()
        .map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt())
        .collect();
    errors.sort_by(f64::total_cmp);
    let quantile = |q: f64| errors[((errors.len() - 1) as f64 * q) as usize];
    let over = errors.iter().filter(|&&e| e > 0.5).count();
    println!(
        "ZEGGS @20 fps hip-centred: positions -> BVH -> FK error median {:.2e}, p99 {:.2e}, \
         p99.9 {:.2e}, max {:.2} cm; {over} of {} joint-frames over 0.5 cm",
        quantile(0.5),
        quantile(0.99),
        quantile(0.999),
        errors[errors.len() - 1],
        errors.len()
    );
    assert!(quantile(0.5) < 1e-3);
    assert!(quantile(0.99) <= 0.5);
}

#[test]
fn written_bvh_reads_back_identically() {
    let b = load(&shared().join("bvh/misc/mixamo_rig.bvh"));
    let back = bvh::parse_str(&bvh::to_string(&b).unwrap()).unwrap();
    assert_eq!(back.skeleton, b.skeleton);
    let worst = (&back.motion - &b.motion)
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(worst < 1e-6, "{worst}");
}

/// A small valid file; the malformed variants below break one line of it.
const SMALL: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 90 0 0 0 0 1 2 3
0 91 0 0 0 0 4 5 6
0 92 0 0 0 0 7 8 9
";

fn with_line(n: usize, text: &str) -> String {
    SMALL
        .lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == n { text } else { l })
        .collect::<Vec<_>>()
        .join("\n")
}

fn parse_error(text: &str) -> (usize, ParseErrorKind) {
    let e = bvh::parse_str(text).expect_err("should fail");
    println!("{e}");
    (e.line().unwrap(), e.parse_kind().unwrap().clone())
}

#[test]
fn malformed_files_report_the_line() {
    assert!(bvh::parse_str(SMALL).is_ok());

    let no_motion: String = SMALL.lines().take(15).collect::<Vec<_>>().join("\n");
    assert_eq!(parse_error(&no_motion), (15, ParseErrorKind::MissingMotion));

    let (line, kind) = parse_error(&with_line(20, "0 91 0 0 0 0 4 5"));
    assert_eq!(line, 20);
    assert!(matches!(
        kind,
        ParseErrorKind::FrameLength {
            frame: 1,
            expected: 9,
            got: 8
        }
    ));

    let (line, kind) = parse_error(&with_line(21, "0 92 0 0 0 x7 7 8 9"));
    assert_eq!(line, 21);
    assert_eq!(kind, ParseErrorKind::NotANumber { token: "x7".into() });

    let (line, kind) = parse_error(&with_line(8, "    OFFSET 0 ten 0"));
    assert_eq!(line, 8);
    assert!(matches!(kind, ParseErrorKind::NotANumber { .. }));

    for bad in ["nan", "inf", "-Infinity", "NaN"] {
        let (line, kind) = parse_error(&with_line(19, &format!("0 90 0 0 {bad} 0 1 2 3")));
        assert_eq!(line, 19);
        assert_eq!(kind, ParseErrorKind::NonFinite { token: bad.into() });
    }

    let short: String = SMALL.lines().take(20).collect::<Vec<_>>().join("\n");
    assert_eq!(
        parse_error(&short),
        (
            17,
            ParseErrorKind::TooFewFrames {
                declared: 3,
                found: 2
            }
        )
    );

    let (line, kind) = parse_error(&with_line(
        5,
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Wrotation",
    ));
    assert_eq!(line, 5);
    assert!(matches!(kind, ParseErrorKind::UnknownChannel { .. }));

    // CRLF line endings do not shift the numbers.
    let crlf = with_line(20, "0 91 0 0 0 0 4 5").replace('\n', "\r\n");
    assert_eq!(parse_error(&crlf).0, 20);
}

#[test]
fn damaged_real_file_reports_file_and_line() {
    let src = shared().join("bvh/misc/mocapbank_crlf.bvh");
    let text = std::fs::read_to_string(&src).unwrap();
    let lines: Vec<&str> = text.split("\r\n").collect();
    let motion = lines.iter().position(|l| l.trim() == "MOTION").unwrap();
    // Break the 101st frame line (1-based line number motion + 3 + 100 + 1).
    let target = motion + 3 + 100;
    let mut damaged: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    let mut tokens: Vec<&str> = lines[target].split_whitespace().collect();
    tokens[4] = "1.2.3";
    damaged[target] = tokens.join(" ");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("damaged.bvh");
    std::fs::write(&path, damaged.join("\r\n")).unwrap();
    let e = bvh::read_file(&path).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert_eq!(e.line(), Some(target + 1));
    assert!(
        msg.contains("damaged.bvh") && msg.contains("1.2.3"),
        "{msg}"
    );
}

#[test]
fn captured_motion_is_not_refitted_and_varying_bones_are() {
    use gesture_core::fit::fit_offsets;
    use gesture_core::motion::Joint;
    for path in [
        zeggs_path(),
        shared().join("bvh/bandai/dataset-2_wave-both-hands_normal_001.bvh"),
    ] {
        let b = load(&path);
        let mut p = forward_kinematics(&b).unwrap();
        let names = p.names().unwrap().to_vec();
        assert_eq!(names, b.skeleton.names());
        let joints: Vec<Joint> = b
            .skeleton
            .joints()
            .iter()
            .map(|j| Joint {
                name: j.name.clone(),
                parent: j.parent,
                offset: j.offset,
            })
            .collect();
        // A capture (its positions rounded to f32, as a .npy holds them) keeps its skeleton;
        // only Bandai's hips, which translate below a fixed root, change length.
        p.round_to_f32();
        match fit_offsets(&joints, p.rows()) {
            None => assert!(path == zeggs_path()),
            Some(fitted) => {
                for (k, joint) in joints.iter().enumerate() {
                    if joint.name != "Hips" {
                        assert_eq!(fitted[k], joint.offset, "{}", joint.name);
                    }
                }
            }
        }
        // Stretch one bone on one frame: the skeleton is refitted, that bone to its median.
        let j = joints.iter().rposition(|j| j.parent.is_some()).unwrap();
        for a in 0..3 {
            p.rows_mut()[[0, 3 * j + a]] += 5.0;
        }
        let fitted = fit_offsets(&joints, p.rows()).expect("a bone changed length");
        let rest = |o: &[f64; 3]| (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt();
        for (k, joint) in joints.iter().enumerate().filter(|(_, j)| j.name != "Hips") {
            assert!(
                (rest(&fitted[k]) - rest(&joint.offset)).abs() < 1e-3,
                "{}: {} → {}",
                joint.name,
                rest(&joint.offset),
                rest(&fitted[k])
            );
        }
    }
}

#[test]
fn retargeting_is_the_same_to_the_bit_on_any_number_of_threads() {
    // Long motions are retargeted on the pool's threads, the trunk first and the limbs side by
    // side (gesture_core::retarget); the channels must not depend on how many there are. The
    // captures' bones are stretched frame by frame, as a network's are, so that the two-bone
    // reach and the several-children fit do real work.
    for path in [
        zeggs_path(),
        shared().join("bvh/bandai/dataset-2_wave-both-hands_normal_001.bvh"),
        shared().join("bvh/misc/mixamo_rig.bvh"),
    ] {
        let b = load(&path);
        let mut p = forward_kinematics(&b).unwrap();
        let (frames, cols) = p.rows().dim();
        for f in 0..frames {
            for c in 0..cols {
                p.rows_mut()[[f, c]] += 0.4 * ((f * 31 + c * 17) as f64 * 0.1).sin();
            }
        }
        let on = |threads: usize| {
            let pool = gesture_features::parallel::pool(threads).unwrap();
            pool.install(|| positions_to_bvh(&b.skeleton, &p).unwrap())
        };
        let one = on(1);
        let bits = |m: &Bvh| -> Vec<u64> { m.motion.iter().map(|v| v.to_bits()).collect() };
        for threads in [2, 3, 8] {
            let other = on(threads);
            assert_eq!(other.skeleton, one.skeleton);
            assert!(
                bits(&other) == bits(&one),
                "{}: the channels differ on {threads} threads",
                path.display()
            );
        }
        println!(
            "{}: {frames} frames, the same on 1, 2, 3 and 8 threads",
            path.file_name().unwrap().to_string_lossy()
        );
    }
}
