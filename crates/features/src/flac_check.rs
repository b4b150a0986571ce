//! A pre-check of FLAC metadata before Symphonia reads it. Symphonia allocates every comment and
//! picture field at the size the file declares (up to 4 GiB each) before finding that the file
//! ends; here every declared size must fit inside its block and every block inside the file.

use crate::error::{FeatureError, Result};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

const VORBIS_COMMENT: u8 = 4;
const PICTURE: u8 = 6;

/// Walks the metadata blocks after the `fLaC` marker; errors name the first size that does not
/// fit.
pub(crate) fn check_flac_metadata(path: &Path) -> Result<()> {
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
    let mut pos = 4u64;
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
        let e = check_flac_metadata(&p).unwrap_err().to_string();
        assert!(
            e.contains("declares 4096 bytes, past the end of the file"),
            "{e}"
        );
    }
}
