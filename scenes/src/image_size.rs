//! The largest image a command accepts (`render`, `bench`, `accuracy`, the
//! master), checked before any work: a size the machine cannot hold is a
//! clear error, not a failed allocation. Here, below every command's crate,
//! so that each checks by the same rule.

/// The default of `--max-pixels`: 8192 x 8192 pixels (64 Mi), about 192 MiB
/// of 8-bit RGB for one frame and 1 GiB more with depth and normals.
pub const DEFAULT_MAX_PIXELS: u64 = 8192 * 8192;

/// Checks a `width` x `height` image against `max_pixels`, with an error
/// naming the flags.
pub fn check(width: u32, height: u32, max_pixels: u64) -> Result<(), String> {
    if width == 0 || height == 0 {
        return Err("--width and --height must be at least 1".into());
    }
    let pixels = u64::from(width) * u64::from(height);
    if pixels > max_pixels {
        return Err(format!(
            "{width}x{height} is {pixels} pixels, more than --max-pixels {max_pixels} allows \
             (raise --max-pixels if this machine can hold such an image)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_up_to_the_limit_pass_and_larger_ones_are_refused() {
        assert!(check(8192, 8192, DEFAULT_MAX_PIXELS).is_ok());
        assert!(check(1, 1, 1).is_ok());
        let e = check(100_000, 100_000, DEFAULT_MAX_PIXELS).unwrap_err();
        assert!(e.contains("--max-pixels") && e.contains("100000x100000"), "{e}");
        assert!(check(8193, 8192, DEFAULT_MAX_PIXELS).is_err());
        assert!(check(0, 5, DEFAULT_MAX_PIXELS).is_err());
        assert!(check(u32::MAX, u32::MAX, u64::MAX).is_ok(), "no overflow");
    }
}
