//! Hermetic test folders ([`TestDir`]) and the small file helpers around them.

use std::ops::Deref;
use std::path::{Path, PathBuf};

/// A test's temporary folder (`ridega-test-<tag>-<random>` in the temporary folder), removed
/// with everything in it when dropped; kept, and its path printed, when dropped by a failing
/// (panicking) test, to look at. Derefs to its path. Keep it in a variable for as long as the
/// folder is used: `temp_dir("x").join("r")` would remove the folder at once.
#[derive(Debug)]
#[must_use = "the folder is removed when this is dropped"]
pub struct TestDir(Option<tempfile::TempDir>);

impl Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.as_ref().expect("a live test folder").path()
    }
}

impl AsRef<Path> for TestDir {
    fn as_ref(&self) -> &Path {
        self
    }
}

impl AsRef<std::ffi::OsStr> for TestDir {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.as_os_str()
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        if let Some(d) = self.0.take() {
            if std::thread::panicking() {
                eprintln!("test folder kept: {}", d.keep().display());
            }
        }
    }
}

/// A fresh, empty temp dir unique to this call, removed when the returned guard is dropped.
pub fn temp_dir(tag: &str) -> TestDir {
    let d = tempfile::Builder::new()
        .prefix(&format!("ridega-test-{tag}-"))
        .tempdir()
        .expect("temp dir");
    TestDir(Some(d))
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write temp file");
    p
}

/// The text of a file (panics naming it).
pub fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A JSON file, parsed (panics naming it).
pub fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&read(p)).unwrap_or_else(|e| panic!("{} is not JSON: {e}", p.display()))
}

/// The names of the files in a directory, sorted.
pub fn dir_entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}
