//! Peak resident memory of this process (Linux `VmHWM`), and the memory
//! figures every report carries.

/// What a report says of memory: the process's peak and the prepared
/// scene's bytes per kept triangle.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct MemoryReport {
    /// Peak resident memory of the whole process (VmHWM), bytes.
    pub peak_rss_bytes: Option<u64>,
    /// Tree + corners + shading data per kept triangle (what the default
    /// watertight test keeps; the paper's records add 48 where they are made).
    pub bytes_per_triangle: f64,
}

impl MemoryReport {
    /// The peak so far, and the bytes per triangle of the scene `stats` describe.
    pub fn of(stats: &rtrt_core::BuildStats) -> MemoryReport {
        MemoryReport { peak_rss_bytes: peak_rss_bytes(), bytes_per_triangle: stats.bytes_per_triangle() }
    }
}

/// The process's peak resident set size in bytes (`VmHWM` in
/// `/proc/self/status`), or `None` where that file is not available.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    parse_vm_hwm(&s)
}

/// The `VmHWM:` line of a `/proc/<pid>/status` text, in bytes.
pub fn parse_vm_hwm(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let mut it = line["VmHWM:".len()..].split_whitespace();
    let n: u64 = it.next()?.parse().ok()?;
    let unit = match it.next().unwrap_or("kB") {
        "kB" | "KB" | "kb" => 1024,
        "mB" | "MB" => 1024 * 1024,
        "B" => 1,
        _ => return None,
    };
    Some(n * unit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_kb_line() {
        let s = "Name:\tx\nVmPeak:\t  2000 kB\nVmHWM:\t    1234 kB\nVmRSS:\t 1000 kB\n";
        assert_eq!(parse_vm_hwm(s), Some(1234 * 1024));
        assert_eq!(parse_vm_hwm("Name: x\n"), None);
    }

    #[test]
    fn this_process_has_a_peak() {
        if std::path::Path::new("/proc/self/status").exists() {
            assert!(peak_rss_bytes().unwrap() > 0);
        }
    }
}
