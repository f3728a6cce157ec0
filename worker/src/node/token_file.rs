//! The shared token from a file (`--token-file PATH`), for the master and
//! the worker alike: a file (a Docker or Kubernetes secret, a root-only file
//! on bare metal) shows the token in no command line and no environment
//! listing (`ps e`, `docker inspect`), unlike `--token` and `RTRT_TOKEN`.

use std::io::Read;
use std::path::Path;

/// Longest token file read. A token is one line; anything longer is the
/// wrong file, refused without reading it whole.
pub const MAX_TOKEN_FILE_BYTES: u64 = 4096;

/// The token held in `path`: the file's text without surrounding
/// whitespace (so the newline `echo` or an editor leaves does not count).
/// Errors name the file: missing or unreadable, not UTF-8, empty, more than
/// one line, or longer than [`MAX_TOKEN_FILE_BYTES`].
pub fn read_token_file(path: &Path) -> Result<String, String> {
    let shown = path.display();
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read the token file {shown}: {e}"))?;
    let mut bytes = Vec::new();
    file.take(MAX_TOKEN_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read the token file {shown}: {e}"))?;
    if bytes.len() as u64 > MAX_TOKEN_FILE_BYTES {
        return Err(format!(
            "the token file {shown} is longer than {MAX_TOKEN_FILE_BYTES} bytes: it should hold the token alone"
        ));
    }
    let text = String::from_utf8(bytes).map_err(|_| format!("the token file {shown} is not UTF-8 text"))?;
    let token = text.trim();
    if token.is_empty() {
        return Err(format!("the token file {shown} is empty"));
    }
    if token.contains(['\n', '\r']) {
        return Err(format!("the token file {shown} holds more than one line: it should hold the token alone"));
    }
    Ok(token.to_string())
}

/// The token given either way: `token` (from `--token` or `RTRT_TOKEN`; empty
/// counts as unset) or the contents of `file`. `None` when neither is given;
/// an error when both are (which one was meant is unclear) or the file is bad.
pub fn resolve_token(token: Option<String>, file: Option<&Path>) -> Result<Option<String>, String> {
    let token = token.filter(|t| !t.is_empty());
    match (token, file) {
        (Some(_), Some(_)) => {
            Err("the token is given twice: use --token-file or --token/RTRT_TOKEN, not both".to_string())
        }
        (Some(t), None) => Ok(Some(t)),
        (None, Some(path)) => read_token_file(path).map(Some),
        (None, None) => Ok(None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::path::PathBuf;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A file removed when dropped.
    struct TempFile(PathBuf);
    impl TempFile {
        fn path(&self) -> &Path {
            &self.0
        }
    }
    impl Drop for TempFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }

    fn file_with(bytes: &[u8]) -> TempFile {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let f = TempFile(std::env::temp_dir().join(format!("rtrt-token-test-{}-{n}", std::process::id())));
        std::fs::write(f.path(), bytes).unwrap();
        f
    }

    #[test]
    fn token_is_the_file_text_without_its_newline() {
        let f = file_with(b"  s3cret-token\n");
        assert_eq!(read_token_file(f.path()).unwrap(), "s3cret-token");
        let f = file_with(b"s3cret-token\r\n");
        assert_eq!(resolve_token(None, Some(f.path())).unwrap().as_deref(), Some("s3cret-token"));
    }

    #[test]
    fn bad_token_files_are_refused_naming_the_file() {
        let missing = std::env::temp_dir().join("rtrt-no-such-token-file");
        let cases: Vec<(TempFile, &str)> = vec![
            (file_with(b" \n"), "is empty"),
            (file_with(b"one\ntwo\n"), "more than one line"),
            (file_with(&[0xff, 0xfe, b'a']), "not UTF-8"),
            (file_with(&vec![b'a'; MAX_TOKEN_FILE_BYTES as usize + 1]), "longer than"),
        ];
        for (f, want) in &cases {
            let e = read_token_file(f.path()).unwrap_err();
            assert!(e.contains(want) && e.contains(&f.path().display().to_string()), "{e}");
        }
        let e = read_token_file(&missing).unwrap_err();
        assert!(e.contains("cannot read the token file") && e.contains("rtrt-no-such-token-file"), "{e}");
    }

    #[test]
    fn token_given_twice_is_an_error_and_empty_counts_as_unset() {
        let f = file_with(b"from-file\n");
        assert!(resolve_token(Some("flag".into()), Some(f.path())).unwrap_err().contains("twice"));
        assert_eq!(resolve_token(Some(String::new()), Some(f.path())).unwrap().as_deref(), Some("from-file"));
        assert_eq!(resolve_token(Some("flag".into()), None).unwrap().as_deref(), Some("flag"));
        assert_eq!(resolve_token(None, None).unwrap(), None);
    }
}
