//! A pre-check of FLAC and Ogg metadata before Symphonia reads it. Symphonia allocates every
//! comment and picture field at the size the file declares (up to 4 GiB each) before finding
//! that the data ends; here every declared size must fit inside its block or packet, and every
//! block inside the file.

use crate::error::{FeatureError, Result};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

const VORBIS_COMMENT: u8 = 4;
const PICTURE: u8 = 6;

/// How far into a file Symphonia's probe looks for a format marker (its `PROBE_SEARCH_LIMIT`).
const PROBE_SEARCH_LIMIT: usize = 1 << 20;

/// Checks the metadata of a FLAC or Ogg stream whose marker the probe would find; other formats
/// pass unchecked.
pub(crate) fn check(path: &Path) -> Result<()> {
    let mut prefix = Vec::new();
    File::open(path)
        .and_then(|f| {
            f.take(PROBE_SEARCH_LIMIT as u64 + 4)
                .read_to_end(&mut prefix)
        })
        .map_err(|source| FeatureError::Io {
            path: path.into(),
            source,
        })?;
    let find = |marker: &[u8]| prefix.windows(4).position(|w| w == marker);
    if let Some(at) = find(b"fLaC") {
        check_flac_metadata(path, at as u64)?;
    }
    if let Some(at) = find(b"OggS") {
        check_ogg_metadata(path, at)?;
    }
    Ok(())
}

/// Walks the metadata blocks after the `fLaC` marker at byte `start`; errors name the first size
/// that does not fit.
fn check_flac_metadata(path: &Path, start: u64) -> Result<()> {
    let io = |source| FeatureError::Io {
        path: path.into(),
        source,
    };
    let malformed = |reason: String| FeatureError::Malformed {
        path: path.into(),
        reason,
    };
    let mut f = File::open(path).map_err(io)?;
    let file_len = f.metadata().map_err(io)?.len();
    let mut pos = start + 4;
    loop {
        f.seek(SeekFrom::Start(pos)).map_err(io)?;
        let mut header = [0u8; 4];
        if f.read_exact(&mut header).is_err() {
            return Err(malformed("the file ends inside its FLAC metadata".into()));
        }
        let last = header[0] & 0x80 != 0;
        let kind = header[0] & 0x7f;
        let len = u64::from(u32::from_be_bytes([0, header[1], header[2], header[3]]));
        if pos + 4 + len > file_len {
            return Err(malformed(format!(
                "a FLAC metadata block at byte {pos} declares {len} bytes, past the end of the file"
            )));
        }
        if kind == VORBIS_COMMENT || kind == PICTURE {
            let mut block = vec![0u8; len as usize];
            f.read_exact(&mut block).map_err(io)?;
            let check = if kind == VORBIS_COMMENT {
                check_comments(&block)
            } else {
                check_picture(&block)
            };
            check.map_err(|what| {
                malformed(format!("the FLAC metadata block at byte {pos}: {what}"))
            })?;
        }
        pos += 4 + len;
        if last {
            return Ok(());
        }
    }
}

/// Walks every Ogg page, reassembles the packets that carry metadata (Vorbis comment headers,
/// `OpusTags`, the metadata blocks of Ogg FLAC) and checks their declared sizes.
fn check_ogg_metadata(path: &Path, start: usize) -> Result<()> {
    let malformed = |reason: String| FeatureError::Malformed {
        path: path.into(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|source| FeatureError::Io {
        path: path.into(),
        source,
    })?;
    // Per stream serial: the packet being assembled (None while skipping one that carries no
    // metadata), whether the packet is the stream's first, and whether it is Ogg FLAC.
    struct StreamState {
        packet: Option<Vec<u8>>,
        at_packet_start: bool,
        first: bool,
        flac: bool,
    }
    let mut streams: std::collections::HashMap<u32, StreamState> = Default::default();
    let mut pos = start;
    while pos + 27 <= bytes.len() {
        if &bytes[pos..pos + 4] != b"OggS" {
            // Symphonia resynchronises on the next capture pattern; so does this walk.
            match bytes[pos + 1..].windows(4).position(|w| w == b"OggS") {
                Some(k) => {
                    pos += 1 + k;
                    continue;
                }
                None => break,
            }
        }
        let serial = u32::from_le_bytes(bytes[pos + 14..pos + 18].try_into().expect("4 bytes"));
        let segments = usize::from(bytes[pos + 26]);
        let table = pos + 27;
        let Some(lacing) = bytes.get(table..table + segments) else {
            break;
        };
        let mut data = table + segments;
        let stream = streams.entry(serial).or_insert(StreamState {
            packet: None,
            at_packet_start: true,
            first: true,
            flac: false,
        });
        for &lace in lacing {
            let end = (data + usize::from(lace)).min(bytes.len());
            let piece = &bytes[data.min(end)..end];
            if stream.at_packet_start {
                stream.packet = Some(Vec::new());
                stream.at_packet_start = false;
            }
            if let Some(p) = stream.packet.as_mut() {
                p.extend_from_slice(piece);
                // Only packets that begin like metadata are kept beyond their first bytes.
                if !could_be_metadata(&p[..p.len().min(8)], stream.first, stream.flac) {
                    stream.packet = None;
                }
            }
            data = end;
            if lace < 255 {
                if let Some(p) = stream.packet.take() {
                    if stream.first {
                        stream.flac = p.starts_with(b"\x7fFLAC");
                    } else {
                        check_packet(&p, stream.flac)
                            .map_err(|what| malformed(format!("an Ogg metadata packet: {what}")))?;
                    }
                }
                stream.first = false;
                stream.at_packet_start = true;
            }
        }
        pos = data;
    }
    Ok(())
}

/// Whether a packet beginning with `head` (its first bytes, up to 8) can be one the demuxer
/// parses as metadata: the `\x7fFLAC` mapping header as a stream's first packet, then Vorbis
/// comment headers, `OpusTags`, or (in Ogg FLAC) comment and picture blocks.
fn could_be_metadata(head: &[u8], first: bool, flac: bool) -> bool {
    let n = head.len().min(8);
    let prefix_of = |sig: &[u8]| sig[..n.min(sig.len())] == head[..n.min(sig.len())];
    if first {
        return prefix_of(b"\x7fFLAC");
    }
    if flac {
        return head
            .first()
            .is_none_or(|b| matches!(b & 0x7f, VORBIS_COMMENT | PICTURE));
    }
    prefix_of(b"\x03vorbis") || prefix_of(b"OpusTags")
}

fn check_packet(p: &[u8], flac: bool) -> std::result::Result<(), String> {
    if flac {
        // A FLAC metadata block: 4-byte header, then the block.
        let body = p.get(4..).unwrap_or_default();
        return match p.first().map(|b| b & 0x7f) {
            Some(VORBIS_COMMENT) => check_comments(body),
            Some(PICTURE) => check_picture(body),
            _ => Ok(()),
        };
    }
    if let Some(body) = p.strip_prefix(b"\x03vorbis") {
        return check_comments(body);
    }
    if let Some(body) = p.strip_prefix(b"OpusTags") {
        return check_comments(body);
    }
    Ok(())
}

/// Reads length-prefixed fields from a block, checking each against what is left.
struct Fields<'a> {
    data: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    fn u32(&mut self, big_endian: bool) -> std::result::Result<u32, String> {
        let b: [u8; 4] = self
            .data
            .get(self.at..self.at + 4)
            .and_then(|s| s.try_into().ok())
            .ok_or_else(|| "a field runs past the end of the block".to_string())?;
        self.at += 4;
        Ok(if big_endian {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    /// Skips a field of `n` declared bytes.
    fn skip(&mut self, n: u32, what: &str) -> std::result::Result<(), String> {
        let left = self.data.len() - self.at;
        if n as usize > left {
            return Err(format!(
                "{what} declares {n} bytes, the block holds {left} more"
            ));
        }
        self.at += n as usize;
        Ok(())
    }
}

fn check_comments(block: &[u8]) -> std::result::Result<(), String> {
    let mut f = Fields { data: block, at: 0 };
    let vendor = f.u32(false)?;
    f.skip(vendor, "the vendor string")?;
    let count = f.u32(false)?;
    for k in 0..count {
        let n = f.u32(false)?;
        f.skip(n, &format!("comment {k}"))?;
    }
    Ok(())
}

fn check_picture(block: &[u8]) -> std::result::Result<(), String> {
    let mut f = Fields { data: block, at: 0 };
    f.u32(true)?; // picture type
    let mime = f.u32(true)?;
    f.skip(mime, "the picture's media type")?;
    let description = f.u32(true)?;
    f.skip(description, "the picture's description")?;
    for _ in 0..4 {
        f.u32(true)?; // width, height, depth, colours
    }
    let data = f.u32(true)?;
    f.skip(data, "the picture data")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn comment_block(vendor: &[u8], comments: &[&[u8]], declared_first: Option<u32>) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend((vendor.len() as u32).to_le_bytes());
        b.extend(vendor);
        b.extend((comments.len() as u32).to_le_bytes());
        for (i, c) in comments.iter().enumerate() {
            let n = if i == 0 {
                declared_first.unwrap_or(c.len() as u32)
            } else {
                c.len() as u32
            };
            b.extend(n.to_le_bytes());
            b.extend(*c);
        }
        b
    }

    #[test]
    fn comment_sizes_must_fit_their_block() {
        let ok = comment_block(b"gesture", &[b"TITLE=a", b"ARTIST=b"], None);
        assert!(check_comments(&ok).is_ok());
        let lying = comment_block(b"gesture", &[b"TITLE=a"], Some(0xffff_ff00));
        let e = check_comments(&lying).unwrap_err();
        assert!(e.contains("comment 0 declares 4294967040 bytes"), "{e}");
        assert!(check_comments(&ok[..ok.len() - 3]).is_err());
    }

    #[test]
    fn a_block_past_the_end_of_the_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.flac");
        let mut bytes = b"fLaC".to_vec();
        bytes.extend([0x84, 0x00, 0x10, 0x00]); // last block, VORBIS_COMMENT, 4096 bytes
        bytes.extend([0u8; 100]);
        std::fs::write(&p, &bytes).unwrap();
        let e = check(&p).unwrap_err().to_string();
        assert!(
            e.contains("declares 4096 bytes, past the end of the file"),
            "{e}"
        );
    }

    /// One Ogg page holding `packets` whole (each under 255 bytes); the CRC is left zero.
    fn ogg_page(serial: u32, packets: &[&[u8]]) -> Vec<u8> {
        let mut page = b"OggS".to_vec();
        page.extend([0, 2]);
        page.extend([0u8; 8]);
        page.extend(serial.to_le_bytes());
        page.extend([0u8; 8]);
        page.push(packets.len() as u8);
        page.extend(packets.iter().map(|p| p.len() as u8));
        for p in packets {
            page.extend(*p);
        }
        page
    }

    #[test]
    fn an_ogg_vorbis_comment_declaring_more_than_its_packet_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let ident = b"\x01vorbis-identification".as_slice();
        for (declared, ok) in [(None, true), (Some(0xffff_ff00), false)] {
            let mut comment = b"\x03vorbis".to_vec();
            comment.extend(comment_block(b"gesture", &[b"TITLE=a"], declared));
            comment.push(1); // framing bit
            let p = dir.path().join("x.ogg");
            std::fs::write(&p, ogg_page(7, &[ident, &comment])).unwrap();
            let r = check(&p);
            assert_eq!(r.is_ok(), ok, "{r:?}");
            if let Err(e) = r {
                assert!(
                    e.to_string()
                        .contains("comment 0 declares 4294967040 bytes"),
                    "{e}"
                );
            }
        }
    }
}
