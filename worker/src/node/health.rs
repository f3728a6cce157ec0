//! Liveness for container health checks, in images without a shell: a
//! running master or node rewrites a file while it is healthy (`touch`), and
//! `rtrt-worker health FILE` (`check`) succeeds only while that file is fresh.
//! A hung or disconnected process stops rewriting it and turns unhealthy.

use std::path::Path;
use std::time::{Duration, SystemTime};

/// Marks the process healthy now: rewrites `path` with the current time (the
/// write, not the text, is what [`check`] reads). A failed write is logged
/// once per failure and otherwise ignored: the check then reports it.
pub fn touch(path: &Path) {
    let now = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).unwrap_or_default().as_secs();
    if let Err(e) = std::fs::write(path, format!("{now}\n")) {
        tracing::warn!("cannot write the health file {}: {e}", path.display());
    }
}

/// `Ok` when `path` was rewritten at most `max_age` ago; otherwise why not,
/// for the health check's output.
pub fn check(path: &Path, max_age: Duration) -> Result<(), String> {
    let modified = std::fs::metadata(path)
        .and_then(|m| m.modified())
        .map_err(|e| format!("unhealthy: no health file {} ({e})", path.display()))?;
    let age = SystemTime::now().duration_since(modified).unwrap_or_default();
    if age > max_age {
        return Err(format!("unhealthy: {} last written {:.1} s ago", path.display(), age.as_secs_f64()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresh_file_is_healthy_stale_or_missing_is_not() {
        let path = std::env::temp_dir().join(format!("rtrt-health-test-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        assert!(check(&path, Duration::from_secs(5)).unwrap_err().contains("no health file"));
        touch(&path);
        assert_eq!(check(&path, Duration::from_secs(5)), Ok(()));
        std::thread::sleep(Duration::from_millis(50));
        assert!(check(&path, Duration::from_millis(10)).unwrap_err().contains("last written"));
        touch(&path);
        assert_eq!(check(&path, Duration::from_millis(40)), Ok(()), "a rewrite makes it fresh again");
        let _ = std::fs::remove_file(&path);
    }
}
