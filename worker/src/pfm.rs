//! Portable float maps (PFM), for the depth and normal AOVs.
//!
//! Written by hand: the format is a three-line text header and raw floats,
//! and the common image crates do not write it. Rows go bottom to top, as
//! the format prescribes; a negative scale means little-endian.

use std::io::Write;
use std::path::Path;

/// Writes a single-channel PFM (`Pf`) of `width` x `height` values given top row first.
pub fn write_gray(path: &Path, width: u32, height: u32, values: &[f32]) -> std::io::Result<()> {
    write(path, "Pf", width, height, 1, values)
}

/// Writes a three-channel PFM (`PF`) given top row first.
pub fn write_rgb(path: &Path, width: u32, height: u32, values: &[[f32; 3]]) -> std::io::Result<()> {
    let flat: Vec<f32> = values.iter().flatten().copied().collect();
    write(path, "PF", width, height, 3, &flat)
}

fn write(path: &Path, magic: &str, width: u32, height: u32, channels: usize, values: &[f32]) -> std::io::Result<()> {
    let row = width as usize * channels;
    assert_eq!(values.len(), row * height as usize, "PFM size");
    let mut out = Vec::with_capacity(values.len() * 4 + 32);
    write!(out, "{magic}\n{width} {height}\n-1.0\n")?;
    for r in (0..height as usize).rev() {
        for v in &values[r * row..(r + 1) * row] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(path, out)
}

/// Reads a PFM back: (width, height, channels, values top row first). For tests.
pub fn read(path: &Path) -> std::io::Result<(u32, u32, usize, Vec<f32>)> {
    let bytes = std::fs::read(path)?;
    let bad = || std::io::Error::new(std::io::ErrorKind::InvalidData, "not a PFM file");
    let mut lines = 0;
    let mut header_end = 0;
    for (i, b) in bytes.iter().enumerate() {
        if *b == b'\n' {
            lines += 1;
            if lines == 3 {
                header_end = i + 1;
                break;
            }
        }
    }
    let header = std::str::from_utf8(&bytes[..header_end]).map_err(|_| bad())?;
    let mut it = header.split_whitespace();
    let channels = match it.next() {
        Some("Pf") => 1,
        Some("PF") => 3,
        _ => return Err(bad()),
    };
    let w: u32 = it.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
    let h: u32 = it.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
    let row = w as usize * channels;
    let data = &bytes[header_end..];
    if data.len() != row * h as usize * 4 {
        return Err(bad());
    }
    let mut vals = vec![0.0; row * h as usize];
    for r in 0..h as usize {
        let src = (h as usize - 1 - r) * row;
        for c in 0..row {
            let o = (src + c) * 4;
            vals[r * row + c] = f32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]]);
        }
    }
    Ok((w, h, channels, vals))
}
