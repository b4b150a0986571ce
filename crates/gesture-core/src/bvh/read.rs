//! BVH parser: hierarchy by recursive descent over whitespace tokens, then one frame per line.

use super::error::{BvhError, ParseErrorKind};
use super::{Bvh, BvhLimits};
use crate::skeleton::{Channel, Joint, Skeleton};
use ndarray::Array2;
use std::collections::HashSet;
use std::path::Path;

/// Deepest joint nesting accepted (guards the recursion against hostile files).
const MAX_DEPTH: usize = 512;

/// Reads and parses a BVH file within the default [`BvhLimits`]; errors name the file and the
/// line.
pub fn read_file(path: impl AsRef<Path>) -> Result<Bvh, BvhError> {
    read_file_with(path, &BvhLimits::DEFAULT)
}

/// Reads and parses a BVH file; a file beyond `limits` is refused before its frames are read.
pub fn read_file_with(path: impl AsRef<Path>, limits: &BvhLimits) -> Result<Bvh, BvhError> {
    let path = path.as_ref();
    let io = |source| BvhError::Io {
        path: path.to_path_buf(),
        source,
    };
    let size = std::fs::metadata(path).map_err(io)?.len();
    if size > limits.max_bytes {
        return Err(BvhError::TooLarge {
            path: path.to_path_buf(),
            size,
            limit: limits.max_bytes,
        });
    }
    let bytes = std::fs::read(path).map_err(io)?;
    let text = String::from_utf8_lossy(&bytes);
    parse_named(&text, &path.display().to_string(), limits)
}

/// Parses BVH text held in memory (errors name the source `<string>`).
pub fn parse_str(text: &str) -> Result<Bvh, BvhError> {
    parse_str_with(text, &BvhLimits::DEFAULT)
}

/// Parses BVH text held in memory within `limits`.
pub fn parse_str_with(text: &str, limits: &BvhLimits) -> Result<Bvh, BvhError> {
    parse_named(text, "<string>", limits)
}

fn parse_named(text: &str, name: &str, limits: &BvhLimits) -> Result<Bvh, BvhError> {
    let mut p = Parser {
        lines: text.lines().collect(),
        li: 0,
        toks: Vec::new(),
        ti: 0,
        started: false,
        name,
        limits,
    };
    p.parse()
}

struct Parser<'a> {
    lines: Vec<&'a str>,
    /// Index of the current line (0-based).
    li: usize,
    toks: Vec<&'a str>,
    ti: usize,
    started: bool,
    name: &'a str,
    limits: &'a BvhLimits,
}

impl<'a> Parser<'a> {
    fn err(&self, line: usize, kind: ParseErrorKind) -> BvhError {
        BvhError::Parse {
            source_name: self.name.to_string(),
            line,
            kind,
        }
    }

    /// 1-based number of the current line.
    fn line_no(&self) -> usize {
        self.li + 1
    }

    fn last_line_no(&self) -> usize {
        self.lines.len().max(1)
    }

    /// Next token and its 1-based line, or `None` at the end of the text.
    fn next(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if self.started && self.ti < self.toks.len() {
                let t = self.toks[self.ti];
                self.ti += 1;
                return Some((self.li + 1, t));
            }
            if self.started {
                self.li += 1;
            }
            self.started = true;
            if self.li >= self.lines.len() {
                return None;
            }
            self.toks = self.lines[self.li].split_whitespace().collect();
            self.ti = 0;
        }
    }

    fn peek(&mut self) -> Option<(usize, &'a str)> {
        let save = (self.li, self.ti, self.started, self.toks.clone());
        let t = self.next();
        (self.li, self.ti, self.started, self.toks) = save;
        t
    }

    fn expect(&mut self, word: &str) -> Result<usize, BvhError> {
        match self.next() {
            Some((line, t)) if t.eq_ignore_ascii_case(word) => Ok(line),
            Some((line, t)) => Err(self.err(
                line,
                ParseErrorKind::Unexpected {
                    expected: format!("'{word}'"),
                    found: t.to_string(),
                },
            )),
            None => Err(self.err(
                self.last_line_no(),
                ParseErrorKind::UnexpectedEof {
                    expected: format!("'{word}'"),
                },
            )),
        }
    }

    /// The remaining tokens of the current line.
    fn rest_of_line(&mut self) -> Vec<&'a str> {
        let rest = self.toks[self.ti.min(self.toks.len())..].to_vec();
        self.ti = self.toks.len();
        rest
    }

    fn number(&mut self, what: &str) -> Result<f64, BvhError> {
        match self.next() {
            Some((line, t)) => parse_number(t).map_err(|k| self.err(line, k)),
            None => Err(self.err(
                self.last_line_no(),
                ParseErrorKind::UnexpectedEof {
                    expected: what.to_string(),
                },
            )),
        }
    }

    fn parse(&mut self) -> Result<Bvh, BvhError> {
        self.expect("HIERARCHY")?;
        self.expect("ROOT")?;
        let mut joints = Vec::new();
        let mut names = HashSet::new();
        self.joint_body(None, &mut joints, &mut names, 0)?;
        match self.next() {
            None => return Err(self.err(self.last_line_no(), ParseErrorKind::MissingMotion)),
            Some((_, t)) if t.eq_ignore_ascii_case("MOTION") => {}
            Some((line, t)) => {
                return Err(self.err(
                    line,
                    ParseErrorKind::Unexpected {
                        expected: "'MOTION' (one ROOT per file)".into(),
                        found: t.to_string(),
                    },
                ))
            }
        }
        let skeleton = Skeleton::new(joints).map_err(|e| {
            let line = self.line_no();
            self.err(line, ParseErrorKind::Skeleton(e))
        })?;

        let frames_line = self.expect("Frames:")?;
        let frames = match self.next() {
            Some((line, t)) => t.parse::<usize>().map_err(|_| {
                self.err(
                    line,
                    ParseErrorKind::BadFrameCount {
                        token: t.to_string(),
                    },
                )
            })?,
            None => {
                return Err(self.err(
                    self.last_line_no(),
                    ParseErrorKind::UnexpectedEof {
                        expected: "frame count".into(),
                    },
                ))
            }
        };
        if frames > self.limits.max_frames {
            return Err(self.err(
                frames_line,
                ParseErrorKind::Limit {
                    what: format!("Frames: declares {frames} frames"),
                    setting: "max-bvh-frames",
                    limit: self.limits.max_frames,
                },
            ));
        }
        self.expect("Frame")?;
        self.expect("Time:")?;
        let frame_time = self.number("frame time")?;
        let ft_line = self.line_no();
        if frame_time <= 0.0 {
            return Err(self.err(ft_line, ParseErrorKind::BadFrameTime { value: frame_time }));
        }
        if let Some(extra) = self.rest_of_line().first() {
            return Err(self.err(
                ft_line,
                ParseErrorKind::Unexpected {
                    expected: "end of line after the frame time".into(),
                    found: extra.to_string(),
                },
            ));
        }

        let channels = skeleton.channel_count();
        let mut data = Vec::with_capacity(frames.saturating_mul(channels).min(1 << 28));
        let mut found = 0usize;
        for li in self.li + 1..self.lines.len() {
            let text = self.lines[li];
            if text.trim().is_empty() {
                continue;
            }
            let line = li + 1;
            if found == frames {
                return Err(self.err(line, ParseErrorKind::TooManyFrames { declared: frames }));
            }
            let before = data.len();
            for t in text.split_whitespace() {
                data.push(parse_number(t).map_err(|k| self.err(line, k))?);
            }
            let got = data.len() - before;
            if got != channels {
                return Err(self.err(
                    line,
                    ParseErrorKind::FrameLength {
                        frame: found,
                        expected: channels,
                        got,
                    },
                ));
            }
            found += 1;
        }
        if found < frames {
            return Err(self.err(
                frames_line,
                ParseErrorKind::TooFewFrames {
                    declared: frames,
                    found,
                },
            ));
        }
        let motion = Array2::from_shape_vec((frames, channels), data)
            .map_err(|_| self.err(frames_line, ParseErrorKind::MissingMotion))?;
        Ok(Bvh {
            skeleton,
            frame_time,
            motion,
        })
    }

    /// Parses `name { OFFSET … CHANNELS … children }` after a `ROOT`/`JOINT` keyword.
    fn joint_body(
        &mut self,
        parent: Option<usize>,
        joints: &mut Vec<Joint>,
        names: &mut HashSet<String>,
        depth: usize,
    ) -> Result<(), BvhError> {
        let line = self.line_no();
        if depth > MAX_DEPTH {
            return Err(self.err(line, ParseErrorKind::TooDeep { max: MAX_DEPTH }));
        }
        let name = self.rest_of_line().join(" ");
        if name.is_empty() {
            return Err(self.err(
                line,
                ParseErrorKind::Unexpected {
                    expected: "a joint name on the ROOT/JOINT line".into(),
                    found: "end of line".into(),
                },
            ));
        }
        names.insert(name.clone());
        self.expect("{")?;
        self.expect("OFFSET")?;
        let offset = self.offset()?;
        let mut channels = Vec::new();
        if matches!(self.peek(), Some((_, t)) if t.eq_ignore_ascii_case("CHANNELS")) {
            self.next();
            channels = self.channels()?;
        }
        let index = joints.len();
        self.check_joint_count(index + 1, line)?;
        joints.push(Joint {
            name: name.clone(),
            parent,
            offset,
            channels,
            end_site: false,
        });
        loop {
            match self.next() {
                Some((_, "}")) => return Ok(()),
                Some((_, t)) if t.eq_ignore_ascii_case("JOINT") => {
                    self.joint_body(Some(index), joints, names, depth + 1)?;
                }
                Some((_, t)) if t.eq_ignore_ascii_case("End") => {
                    self.rest_of_line();
                    self.expect("{")?;
                    self.expect("OFFSET")?;
                    let offset = self.offset()?;
                    self.expect("}")?;
                    let mut end_name = format!("{name}_End");
                    let mut k = 2;
                    while names.contains(&end_name) {
                        end_name = format!("{name}_End{k}");
                        k += 1;
                    }
                    names.insert(end_name.clone());
                    self.check_joint_count(joints.len() + 1, self.line_no())?;
                    joints.push(Joint {
                        name: end_name,
                        parent: Some(index),
                        offset,
                        channels: Vec::new(),
                        end_site: true,
                    });
                }
                Some((line, t)) => {
                    return Err(self.err(
                        line,
                        ParseErrorKind::Unexpected {
                            expected: "'JOINT', 'End Site' or '}'".into(),
                            found: t.to_string(),
                        },
                    ))
                }
                None => {
                    return Err(self.err(
                        self.last_line_no(),
                        ParseErrorKind::UnexpectedEof {
                            expected: format!("'}}' closing joint '{name}'"),
                        },
                    ))
                }
            }
        }
    }

    fn check_joint_count(&self, count: usize, line: usize) -> Result<(), BvhError> {
        if count > self.limits.max_joints {
            return Err(self.err(
                line,
                ParseErrorKind::Limit {
                    what: format!(
                        "{} or more joints",
                        self.limits.max_joints.saturating_add(1)
                    ),
                    setting: "max-bvh-joints",
                    limit: self.limits.max_joints,
                },
            ));
        }
        Ok(())
    }

    fn offset(&mut self) -> Result<[f64; 3], BvhError> {
        Ok([
            self.number("OFFSET x")?,
            self.number("OFFSET y")?,
            self.number("OFFSET z")?,
        ])
    }

    fn channels(&mut self) -> Result<Vec<Channel>, BvhError> {
        let line = self.line_no();
        let (nline, ntok) = self.next().ok_or_else(|| {
            self.err(
                line,
                ParseErrorKind::UnexpectedEof {
                    expected: "channel count".into(),
                },
            )
        })?;
        let n: usize = ntok.parse().map_err(|_| {
            self.err(
                nline,
                ParseErrorKind::BadChannels {
                    reason: format!("'{ntok}' is not a channel count"),
                },
            )
        })?;
        if n > 6 {
            return Err(self.err(
                nline,
                ParseErrorKind::BadChannels {
                    reason: format!("{n} channels (at most 6)"),
                },
            ));
        }
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            match self.next() {
                Some((l, t)) => {
                    let c = Channel::from_bvh_name(t).ok_or_else(|| {
                        self.err(
                            l,
                            ParseErrorKind::UnknownChannel {
                                name: t.to_string(),
                            },
                        )
                    })?;
                    if out.contains(&c) {
                        return Err(self.err(
                            l,
                            ParseErrorKind::BadChannels {
                                reason: format!("'{t}' appears twice"),
                            },
                        ));
                    }
                    out.push(c);
                }
                None => {
                    return Err(self.err(
                        self.last_line_no(),
                        ParseErrorKind::UnexpectedEof {
                            expected: format!("{n} channel names"),
                        },
                    ))
                }
            }
        }
        Ok(out)
    }
}

fn parse_number(t: &str) -> Result<f64, ParseErrorKind> {
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(ParseErrorKind::NonFinite {
            token: t.to_string(),
        }),
        Err(_) => Err(ParseErrorKind::NotANumber {
            token: t.to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 10 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Spine\n  {\n    OFFSET 0 5 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n      OFFSET 0 3 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.05\n0 10 0 0 0 0 1 2 3\n0 11 0 0 0 0 4 5 6\n";

    #[test]
    fn parses_a_small_file() {
        let b = parse_str(SMALL).unwrap();
        assert_eq!(b.skeleton.names(), vec!["Hips", "Spine", "Spine_End"]);
        assert_eq!(b.skeleton.joint_count(), 2);
        assert_eq!(b.frames(), 2);
        assert!((b.fps() - 20.0).abs() < 1e-12);
        assert_eq!(b.motion[[1, 8]], 6.0);
    }

    #[test]
    fn limits_refuse_frames_and_joints_before_reading_them() {
        let few = BvhLimits {
            max_frames: 1,
            ..BvhLimits::DEFAULT
        };
        let e = parse_str_with(SMALL, &few).unwrap_err();
        assert_eq!(e.line(), Some(17));
        assert!(e.to_string().contains("max-bvh-frames limit of 1"), "{e}");
        let narrow = BvhLimits {
            max_joints: 2,
            ..BvhLimits::DEFAULT
        };
        let e = parse_str_with(SMALL, &narrow).unwrap_err();
        assert!(e.to_string().contains("max-bvh-joints limit of 2"), "{e}");
        let exact = BvhLimits {
            max_joints: 3,
            max_frames: 2,
            max_bytes: SMALL.len() as u64,
        };
        assert_eq!(
            parse_str_with(SMALL, &exact).unwrap(),
            parse_str(SMALL).unwrap()
        );
    }

    #[test]
    fn crlf_is_accepted() {
        let b = parse_str(&SMALL.replace('\n', "\r\n")).unwrap();
        assert_eq!(b.frames(), 2);
    }
}
