//! LZF (liblzf, Marc Lehmann), the compression of PCD `binary_compressed`.
//!
//! A stream of chunks: a control byte `c < 32` starts a literal run of `c + 1` bytes; otherwise
//! `len = c >> 5` (7 means "add the next byte") and the back reference is
//! `((c & 31) << 8 | next byte) + 1` bytes behind the output end, copying `len + 2` bytes (the
//! copy may overlap its own output).

use crate::error::{Error, Result};
use alloc::format;
use alloc::vec::Vec;

/// The largest expansion of one input byte: a 3-byte back reference copies 264 bytes.
pub(crate) const MAX_RATIO: usize = 88;

/// Decompress `input`, which must expand to exactly `expected` bytes.
///
/// Errors (all [`ErrorKind::Format`](crate::ErrorKind::Format)) name the input byte offset: a
/// literal run or a back reference past the end of the input, a back reference before the start
/// of the output, output longer or shorter than `expected`.
pub(crate) fn decompress(input: &[u8], expected: usize) -> Result<Vec<u8>> {
    if expected
        > input
            .len()
            .saturating_mul(MAX_RATIO)
            .saturating_add(MAX_RATIO)
    {
        return Err(Error::format(format!(
            "LZF: {} compressed bytes cannot expand to the {expected} bytes claimed",
            input.len()
        )));
    }
    let mut out: Vec<u8> = alloc::vec![0u8; expected];
    let mut op = 0usize;
    let mut ip = 0usize;
    while ip < input.len() {
        let at = ip;
        let ctrl = input[ip] as usize;
        ip += 1;
        if ctrl < 32 {
            let n = ctrl + 1;
            let Some(lit) = input.get(ip..ip + n) else {
                return Err(Error::format(format!(
                    "LZF: literal run of {n} bytes at input byte {at} runs past the end ({} bytes)",
                    input.len()
                )));
            };
            if op + n > expected {
                return Err(overflow(at, expected));
            }
            // Fast path: copy a fixed 32 bytes (the overshoot is overwritten later: every
            // output byte is written when `op` passes it).
            if let (Some(src), Some(dst)) = (input.get(ip..ip + 32), out.get_mut(op..op + 32)) {
                dst.copy_from_slice(src);
            } else {
                out[op..op + n].copy_from_slice(lit);
            }
            op += n;
            ip += n;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                let Some(&b) = input.get(ip) else {
                    return Err(cut(at));
                };
                len += b as usize;
                ip += 1;
            }
            let Some(&lo) = input.get(ip) else {
                return Err(cut(at));
            };
            ip += 1;
            len += 2;
            let dist = ((ctrl & 0x1f) << 8 | lo as usize) + 1;
            if dist > op {
                return Err(Error::format(format!(
                    "LZF: back reference at input byte {at} reaches {dist} bytes back but only \
                     {op} bytes are decoded"
                )));
            }
            if op + len > expected {
                return Err(overflow(at, expected));
            }
            let start = op - dist;
            if dist >= 16 && op + len + 16 <= expected {
                // 16-byte blocks, each reading only bytes already final (dist >= 16).
                let mut k = 0;
                while k < len {
                    let (head, tail) = out.split_at_mut(op + k);
                    tail[..16].copy_from_slice(&head[start + k..start + k + 16]);
                    k += 16;
                }
            } else if dist >= len {
                out.copy_within(start..start + len, op);
            } else {
                // Overlapping: the copy repeats the last `dist` bytes.
                let (head, tail) = out.split_at_mut(op);
                let src = &head[start..];
                for (k, d) in tail[..len].iter_mut().enumerate() {
                    *d = if k < dist { src[k] } else { 0 };
                }
                for k in dist..len {
                    tail[k] = tail[k - dist];
                }
            }
            op += len;
        }
    }
    if op != expected {
        return Err(Error::format(format!(
            "LZF: decoded {op} bytes, expected {expected}"
        )));
    }
    Ok(out)
}

fn cut(at: usize) -> Error {
    Error::format(format!(
        "LZF: back reference at input byte {at} is cut off by the end of the input"
    ))
}

fn overflow(at: usize, expected: usize) -> Error {
    Error::format(format!(
        "LZF: chunk at input byte {at} decodes past the {expected} bytes expected"
    ))
}

/// Compress `input` (a simple greedy liblzf-compatible encoder; one hash probe per position).
pub(crate) fn compress(input: &[u8]) -> Vec<u8> {
    const HBITS: u32 = 14;
    const MAX_OFF: usize = 1 << 13;
    const MAX_REF: usize = 264;
    let n = input.len();
    let mut out = Vec::with_capacity(n / 2 + 16);
    let mut table = alloc::vec![usize::MAX; 1 << HBITS];
    let mut lit_start = 0usize; // first input byte of the pending literal run
    let mut i = 0usize;
    let flush = |out: &mut Vec<u8>, from: usize, to: usize| {
        let mut s = from;
        while s < to {
            let k = (to - s).min(32);
            out.push((k - 1) as u8);
            out.extend_from_slice(&input[s..s + k]);
            s += k;
        }
    };
    while i + 2 < n {
        let v = (input[i] as u32) << 16 | (input[i + 1] as u32) << 8 | input[i + 2] as u32;
        let h = (v.wrapping_mul(0x9E37_79B1) >> (32 - HBITS)) as usize;
        let r = table[h];
        table[h] = i;
        if r != usize::MAX && i - r <= MAX_OFF && input[r..r + 3] == input[i..i + 3] {
            let max = (n - i).min(MAX_REF);
            let mut len = 3;
            while len < max && input[r + len] == input[i + len] {
                len += 1;
            }
            flush(&mut out, lit_start, i);
            let off = i - r - 1;
            let l = len - 2;
            if l < 7 {
                out.push((l << 5 | off >> 8) as u8);
            } else {
                out.push((7 << 5 | off >> 8) as u8);
                out.push((l - 7) as u8);
            }
            out.push((off & 0xff) as u8);
            i += len;
            lit_start = i;
        } else {
            i += 1;
        }
    }
    flush(&mut out, lit_start, n);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use crate::ErrorKind;

    #[test]
    fn known_stream() {
        // "abc" literal, then a reference 3 back of length 6 (overlapping): "abcabcabc".
        let z = [2, b'a', b'b', b'c', (4 << 5), 2];
        assert_eq!(decompress(&z, 9).unwrap(), b"abcabcabc");
        // Long form: len 7 + 1 + 2 = 10 copies of the previous byte.
        let z = [0, b'x', 7 << 5, 1, 0];
        assert_eq!(decompress(&z, 11).unwrap(), b"xxxxxxxxxxx");
    }

    #[test]
    fn round_trips() {
        let mut rng = Rng::new(3);
        for len in [0usize, 1, 2, 3, 5, 31, 32, 33, 100, 5000, 70_000] {
            // Mix of runs, repeats and noise.
            let mut d = Vec::with_capacity(len);
            while d.len() < len {
                match rng.below(3) {
                    0 => d.extend(core::iter::repeat_n(rng.below(256) as u8, rng.below(300))),
                    1 if d.len() > 10 => {
                        let s = rng.below(d.len() - 5);
                        let k = rng.below(d.len() - s).min(400);
                        d.extend_from_within(s..s + k);
                    }
                    _ => d.extend((0..rng.below(50)).map(|_| rng.below(256) as u8)),
                }
            }
            d.truncate(len);
            let z = compress(&d);
            assert_eq!(decompress(&z, d.len()).unwrap(), d, "len {len}");
        }
        let zeros = alloc::vec![0u8; 100_000];
        let z = compress(&zeros);
        assert!(z.len() < 1300, "{}", z.len());
        assert_eq!(decompress(&z, zeros.len()).unwrap(), zeros);
    }

    #[test]
    fn hostile() {
        let e = |z: &[u8], n| decompress(z, n).unwrap_err().kind();
        // Back reference before any output.
        assert_eq!(e(&[1 << 5, 0], 3), ErrorKind::Format);
        // Back reference further than the output.
        assert_eq!(e(&[0, b'a', 1 << 5, 5], 4), ErrorKind::Format);
        // Literal run past the end.
        assert_eq!(e(&[5, b'a'], 6), ErrorKind::Format);
        // Cut long reference.
        assert_eq!(e(&[0, b'a', 7 << 5], 20), ErrorKind::Format);
        // Too much / too little output.
        assert_eq!(e(&[2, 1, 2, 3], 2), ErrorKind::Format);
        assert_eq!(e(&[2, 1, 2, 3], 4), ErrorKind::Format);
        // Absurd claim does not allocate.
        assert_eq!(e(&[0, 1], usize::MAX), ErrorKind::Format);
        // Random garbage never panics.
        let mut rng = Rng::new(9);
        for _ in 0..2000 {
            let z: Vec<u8> = (0..rng.below(64)).map(|_| rng.below(256) as u8).collect();
            let _ = decompress(&z, rng.below(4000));
        }
    }
}
