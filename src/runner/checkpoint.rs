//! The checkpoint file, `checkpoint/iter-NNNN.ckpt`: the optimiser's whole
//! state after row NNNN's update, in a compact binary form that `--resume`
//! checks before it trusts a byte of it.
//!
//! ```text
//! offset  size  field
//!      0     8  magic "CRTOCKPT"
//!      8     4  format version, u32 little-endian (FORMAT)
//!     12     8  payload length in bytes, u64 little-endian
//!     20    32  SHA-256 of the payload
//!     52     n  payload: the Checkpoint serialised with postcard, then
//!               zlib-compressed (level 1: about half the size, in tens of ms)
//! ```
//!
//! postcard writes no field names, so the payload's meaning is the layout
//! of the checkpointed types: [`FORMAT`] must change with any change to
//! them, and `tests/checkpoint_format.rs` pins that layout. Checkpoints of
//! older builds, `iter-NNNN.json`, are still read.

use std::io::{Read, Write};
use std::path::Path;

use flate2::Compression;
use flate2::read::ZlibDecoder;
use flate2::write::ZlibEncoder;
use serde::Serialize;
use serde::de::DeserializeOwned;
use sha2::{Digest, Sha256};

use super::artifacts::ArtifactError;

/// The file's first bytes.
pub const MAGIC: &[u8; 8] = b"CRTOCKPT";
/// The version of the payload's layout this build writes and reads.
pub const FORMAT: u32 = 1;
/// The extension of binary checkpoints (older builds wrote `.json`).
pub const EXTENSION: &str = "ckpt";

const HEADER: usize = 8 + 4 + 8 + 32;

/// The checkpoint file's bytes for `value`.
pub fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    let state = postcard::to_stdvec(value).expect("checkpoints serialise");
    let mut zlib = ZlibEncoder::new(Vec::with_capacity(state.len() / 2), Compression::fast());
    zlib.write_all(&state).expect("writing to memory");
    let payload = zlib.finish().expect("writing to memory");
    let mut bytes = Vec::with_capacity(HEADER + payload.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&Sha256::digest(&payload));
    bytes.extend_from_slice(&payload);
    bytes
}

/// The value in a checkpoint file's `bytes` (read from `path`), or why it
/// cannot be trusted.
pub fn decode<T: DeserializeOwned>(path: &Path, bytes: &[u8]) -> Result<T, ArtifactError> {
    let refuse = |problem: String| ArtifactError::Checkpoint {
        path: path.to_path_buf(),
        problem,
    };
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return Err(refuse(format!(
            "it is not a crto checkpoint (it does not start with {:?}, or is shorter than the \
             {HEADER}-byte header)",
            std::str::from_utf8(MAGIC).unwrap_or_default()
        )));
    }
    let format = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if format != FORMAT {
        return Err(refuse(format!(
            "it is in checkpoint format {format}, and this crto ({}) reads format {FORMAT}",
            env!("CARGO_PKG_VERSION")
        )));
    }
    let length = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
    let payload = &bytes[HEADER..];
    if payload.len() as u64 != length {
        return Err(refuse(format!(
            "it is truncated or extended: its header announces {length} bytes of state, the file \
             holds {}",
            payload.len()
        )));
    }
    if Sha256::digest(payload)[..] != bytes[20..52] {
        return Err(refuse(
            "its checksum does not match its contents: the file is corrupted".into(),
        ));
    }
    let mut state = Vec::with_capacity(2 * payload.len());
    ZlibDecoder::new(payload)
        .read_to_end(&mut state)
        .map_err(|e| {
            refuse(format!(
                "its contents do not decompress ({e}), though its checksum matches"
            ))
        })?;
    postcard::from_bytes(&state).map_err(|e| {
        refuse(format!(
            "its contents do not decode as format {FORMAT} ({e}), though its checksum matches: \
             it was written by a build whose checkpoint layout differs"
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, serde::Deserialize)]
    struct State {
        iteration: usize,
        values: Vec<f64>,
    }

    fn state() -> State {
        State {
            iteration: 7,
            values: vec![0.1, -2.5e-300, f64::MAX, 1.0 / 3.0],
        }
    }

    fn refused(bytes: &[u8]) -> String {
        decode::<State>(Path::new("c.ckpt"), bytes)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_checkpoint_round_trips_to_the_bit() {
        let bytes = encode(&state());
        assert_eq!(&bytes[..8], MAGIC);
        assert_eq!(
            decode::<State>(Path::new("c.ckpt"), &bytes).unwrap(),
            state()
        );
    }

    #[test]
    fn a_damaged_checkpoint_is_refused_with_its_reason() {
        let bytes = encode(&state());
        let text = refused(&bytes[..bytes.len() - 1]);
        assert!(
            text.contains("c.ckpt") && text.contains("truncated"),
            "{text}"
        );
        let mut flipped = bytes.clone();
        *flipped.last_mut().unwrap() ^= 1;
        assert!(refused(&flipped).contains("checksum does not match"));
        let mut other = bytes.clone();
        other[8..12].copy_from_slice(&(FORMAT + 1).to_le_bytes());
        let text = refused(&other);
        assert!(text.contains(&format!("format {}", FORMAT + 1)), "{text}");
        assert!(refused(b"{\"iteration\": 3}").contains("not a crto checkpoint"));
        assert!(refused(b"").contains("not a crto checkpoint"));
    }
}
