//! A recording file (`run.srec`) as pieces to damage: its file header, then its chunks, each
//! kept whole (framing and payload). Edits the way a damaged or tampered file differs from
//! the one the firmware wrote: chunks cut out, repeated, moved; bytes flipped, cut, inserted;
//! and, behind a good CRC, payloads changed or chunks renumbered (what only the reader's
//! checks of the content can catch).
//!
//! Owns: [`Pieces`] (parse a valid file, edit, put the bytes back together) and [`Op`], one
//! edit. Shared by the cargo-fuzz target `recording_reader` (through its check) and the
//! damage tests of `cargo test` (tests/record_damage.rs).
//! Never: checks anything (that is the reader's job and the check's), or panics on an index:
//! every index is taken modulo what is there, so any op applies to any file.

// Each user takes a part of it.
#![allow(dead_code)]

/// Bytes before the first chunk: magic, version, reserved.
pub const FILE_HEADER_LEN: usize = 12;

/// One chunk, whole.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Piece {
    pub tag: [u8; 4],
    pub bytes: Vec<u8>,
}

/// A recording's bytes as the file header and its chunks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pieces {
    pub header: Vec<u8>,
    pub chunks: Vec<Piece>,
    /// Version 2 chunks carry a sequence number (16-byte framing), version 1 not (12).
    pub numbered: bool,
}

/// One edit. Indices are chunk places (0 = the `HEAD`); piece `p` of the byte edits is the
/// file header for 0, else chunk `p - 1`. All are taken modulo what is there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    Remove(usize),
    /// A copy of chunk `i` inserted before place `j`.
    Duplicate(usize, usize),
    /// Chunk `i` taken out and put back at place `j`.
    Move(usize, usize),
    Swap(usize, usize),
    /// One byte of piece `p` XOR-ed with `mask` (0 is taken as 1).
    Flip {
        piece: usize,
        at: usize,
        mask: u8,
    },
    /// Piece `p` cut to `len` bytes.
    Cut {
        piece: usize,
        len: usize,
    },
    /// `n` copies of `byte` inserted into piece `p` at `at`.
    Insert {
        piece: usize,
        at: usize,
        n: usize,
        byte: u8,
    },
    /// One byte of chunk `i`'s payload XOR-ed with `mask`, and its CRC made good again.
    ResealFlip {
        chunk: usize,
        at: usize,
        mask: u8,
    },
    /// The last `n` bytes of chunk `i`'s payload cut, its length and CRC made good again.
    ResealCut {
        chunk: usize,
        n: usize,
    },
    /// Every chunk's sequence number set to its place, every CRC made good (version 2).
    Renumber,
}

impl Op {
    /// The edit changes content behind good CRCs (and sequence numbers): only the reader's
    /// checks of what the chunks say can refuse it, and a valid recording may come out.
    pub fn reseals(self) -> bool {
        matches!(
            self,
            Op::ResealFlip { .. } | Op::ResealCut { .. } | Op::Renumber
        )
    }
}

impl Pieces {
    /// Splits a file the firmware wrote (panics on anything else: the seeds are such files).
    pub fn parse(bytes: &[u8]) -> Pieces {
        assert!(bytes.len() >= FILE_HEADER_LEN, "a recording's header");
        let version = u16::from_le_bytes([bytes[8], bytes[9]]);
        let numbered = version >= 2;
        let framing = if numbered { 16 } else { 12 };
        let mut chunks = Vec::new();
        let mut at = FILE_HEADER_LEN;
        while at < bytes.len() {
            let len =
                u32::from_le_bytes([bytes[at + 4], bytes[at + 5], bytes[at + 6], bytes[at + 7]])
                    as usize;
            let end = at + framing + len;
            assert!(end <= bytes.len(), "a whole chunk at byte {at}");
            chunks.push(Piece {
                tag: [bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]],
                bytes: bytes[at..end].to_vec(),
            });
            at = end;
        }
        Pieces {
            header: bytes[..FILE_HEADER_LEN].to_vec(),
            chunks,
            numbered,
        }
    }

    /// The file's bytes.
    pub fn bytes(&self) -> Vec<u8> {
        let mut out = self.header.clone();
        for c in &self.chunks {
            out.extend_from_slice(&c.bytes);
        }
        out
    }

    fn framing(&self) -> usize {
        if self.numbered {
            16
        } else {
            12
        }
    }

    /// The place of the first chunk of kind `tag` at or after place `from`.
    pub fn find(&self, tag: &[u8; 4], from: usize) -> Option<usize> {
        (from..self.chunks.len()).find(|&i| &self.chunks[i].tag == tag)
    }

    /// Applies `op`; returns whether it changed anything behind good CRCs ([`Op::reseals`]).
    pub fn apply(&mut self, op: Op) -> bool {
        let n = self.chunks.len();
        match op {
            Op::Remove(i) if n > 0 => {
                self.chunks.remove(i % n);
            }
            Op::Duplicate(i, j) if n > 0 => {
                let c = self.chunks[i % n].clone();
                self.chunks.insert(j % (n + 1), c);
            }
            Op::Move(i, j) if n > 0 => {
                let c = self.chunks.remove(i % n);
                self.chunks.insert(j % n, c);
            }
            Op::Swap(i, j) if n > 0 => self.chunks.swap(i % n, j % n),
            Op::Flip { piece, at, mask } => {
                let p = self.piece_mut(piece);
                if !p.is_empty() {
                    let k = at % p.len();
                    p[k] ^= mask.max(1);
                }
            }
            Op::Cut { piece, len } => {
                let p = self.piece_mut(piece);
                let keep = len % (p.len() + 1);
                p.truncate(keep);
            }
            Op::Insert {
                piece,
                at,
                n: count,
                byte,
            } => {
                let p = self.piece_mut(piece);
                let k = at % (p.len() + 1);
                let fill = std::iter::repeat_n(byte, count % 65);
                p.splice(k..k, fill);
            }
            Op::ResealFlip { chunk, at, mask } if n > 0 => {
                let i = chunk % n;
                let framing = self.framing();
                let c = &mut self.chunks[i].bytes;
                if c.len() > framing {
                    let k = framing + at % (c.len() - framing);
                    c[k] ^= mask.max(1);
                }
                self.reseal(i);
            }
            Op::ResealCut { chunk, n: cut } if n > 0 => {
                let i = chunk % n;
                let framing = self.framing();
                let c = &mut self.chunks[i].bytes;
                let payload = c.len().saturating_sub(framing);
                c.truncate(c.len() - cut % (payload + 1));
                self.reseal(i);
            }
            Op::Renumber if self.numbered => {
                for i in 0..n {
                    let c = &mut self.chunks[i].bytes;
                    if c.len() >= 12 {
                        c[8..12].copy_from_slice(&(i as u32).to_le_bytes());
                    }
                    self.reseal(i);
                }
            }
            _ => return false,
        }
        op.reseals()
    }

    fn piece_mut(&mut self, piece: usize) -> &mut Vec<u8> {
        match piece % (self.chunks.len() + 1) {
            0 => &mut self.header,
            k => &mut self.chunks[k - 1].bytes,
        }
    }

    /// Chunk `i`'s length and CRC made to fit its payload again (a chunk cut into its
    /// framing is left as it is).
    pub fn reseal(&mut self, i: usize) {
        let framing = self.framing();
        let c = &mut self.chunks[i].bytes;
        if c.len() < framing {
            return;
        }
        let len = (c.len() - framing) as u32;
        c[4..8].copy_from_slice(&len.to_le_bytes());
        let mut h = crc32fast::Hasher::new();
        h.update(&c[..framing - 4]);
        h.update(&c[framing..]);
        let crc = h.finalize().to_le_bytes();
        c[framing - 4..framing].copy_from_slice(&crc);
    }

    /// Chunk `i`'s payload replaced by `payload`, resealed.
    pub fn set_payload(&mut self, i: usize, payload: &[u8]) {
        let framing = self.framing();
        let c = &mut self.chunks[i].bytes;
        c.truncate(framing);
        c.extend_from_slice(payload);
        self.reseal(i);
    }

    /// Chunk `i`'s payload.
    pub fn payload(&self, i: usize) -> &[u8] {
        &self.chunks[i].bytes[self.framing()..]
    }
}
