//! One guard for every child process a test starts: [`Proc`].

use std::borrow::BorrowMut;
use std::io::Read;
use std::path::Path;
use std::process::{Child, ChildStdin, Command, ExitStatus, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long anything a test waits for may take before the test gives up on it (never reached
/// when things work; no assertion is about speed).
pub const PATIENCE: Duration = Duration::from_secs(120);

/// One output pipe of a child, read to its end by a thread into a buffer.
#[derive(Debug)]
struct Pipe {
    buf: Arc<Mutex<Vec<u8>>>,
    reader: Option<JoinHandle<()>>,
}

impl Pipe {
    fn read(mut from: impl Read + Send + 'static) -> Pipe {
        let buf = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&buf);
        let reader = std::thread::spawn(move || {
            let mut chunk = [0u8; 4096];
            while let Ok(n) = from.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                sink.lock()
                    .expect("pipe buffer")
                    .extend_from_slice(&chunk[..n]);
            }
        });
        Pipe {
            buf,
            reader: Some(reader),
        }
    }

    fn text(&self) -> String {
        String::from_utf8_lossy(&self.buf.lock().expect("pipe buffer")).into_owned()
    }

    /// Everything the child wrote, once the pipe is closed (the child has exited).
    fn finish(&mut self) -> Vec<u8> {
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        std::mem::take(&mut *self.buf.lock().expect("pipe buffer"))
    }
}

/// A child process under a test's watch: standard input closed (or kept by
/// [`Proc::spawn_with_stdin`]), both outputs read by threads while it runs, so a chatty
/// process never blocks on a full pipe and cannot pass for a hang; killed (SIGKILL, also when
/// stopped) and reaped when dropped, so a failing test leaves no process behind; and given a
/// patience ([`PATIENCE`] unless [`Proc::patience`] says otherwise) after which waiting for it
/// kills it and fails the test.
#[derive(Debug)]
#[must_use = "the process is killed when this is dropped"]
pub struct Proc {
    child: Option<Child>,
    out: Pipe,
    err: Pipe,
    patience: Duration,
}

impl Proc {
    /// Starts `c` with standard input closed and both outputs read.
    pub fn spawn(mut c: impl BorrowMut<Command>) -> Proc {
        Proc::start(c.borrow_mut().stdin(Stdio::null()))
    }

    /// Starts `c` with its standard input a pipe, returned to the caller to write (or drop).
    pub fn spawn_with_stdin(mut c: impl BorrowMut<Command>) -> (Proc, ChildStdin) {
        let mut p = Proc::start(c.borrow_mut().stdin(Stdio::piped()));
        let stdin = p
            .child
            .as_mut()
            .and_then(|c| c.stdin.take())
            .expect("piped stdin");
        (p, stdin)
    }

    fn start(c: &mut Command) -> Proc {
        let mut child = c
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{:?} starts: {e}", c.get_program()));
        let out = Pipe::read(child.stdout.take().expect("piped stdout"));
        let err = Pipe::read(child.stderr.take().expect("piped stderr"));
        Proc {
            child: Some(child),
            out,
            err,
            patience: PATIENCE,
        }
    }

    /// How long [`Proc::finish`], [`Proc::output`] and the waits may take.
    pub fn patience(mut self, limit: Duration) -> Proc {
        self.patience = limit;
        self
    }

    fn child(&mut self) -> &mut Child {
        self.child.as_mut().expect("a live process")
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().expect("a live process").id()
    }

    /// Sends signal `s` to the process.
    pub fn signal(&self, s: nix::sys::signal::Signal) {
        let pid = nix::unistd::Pid::from_raw(i32::try_from(self.pid()).expect("a pid"));
        nix::sys::signal::kill(pid, s).unwrap_or_else(|e| panic!("{s} to {}: {e}", self.pid()));
    }

    /// Kills the process (SIGKILL) and reaps it.
    pub fn kill(&mut self) {
        let c = self.child();
        c.kill().expect("SIGKILL the process");
        let _ = c.wait();
    }

    /// Whether it has exited (it is reaped then).
    pub fn exited(&mut self) -> bool {
        self.child().try_wait().expect("try_wait").is_some()
    }

    /// What it has written on stderr so far.
    pub fn stderr(&self) -> String {
        self.err.text()
    }

    /// Waits until `done()` holds, failing the test (naming `what`, with the process's stderr)
    /// when the process exits first or after its patience.
    pub fn wait_until(&mut self, what: &str, done: impl FnMut() -> bool) {
        self.wait_until_within(what, self.patience, done);
    }

    /// [`Proc::wait_until`] with a patience of its own, `limit`.
    pub fn wait_until_within(
        &mut self,
        what: &str,
        limit: Duration,
        mut done: impl FnMut() -> bool,
    ) {
        let t0 = Instant::now();
        while !done() {
            if self.exited() {
                // What it wrote last may still be on its way through the pipe.
                std::thread::sleep(Duration::from_millis(100));
                assert!(
                    done(),
                    "the process exited before {what}: {}",
                    self.stderr()
                );
                return;
            }
            assert!(
                t0.elapsed() < limit,
                "{what} did not happen within {limit:?}; stderr: {}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits until `p` exists (a secret, a first checkpoint, a run's folder), as
    /// [`Proc::wait_until`].
    pub fn wait_for_file(&mut self, p: &Path) {
        self.wait_until(&format!("{} appeared", p.display()), || p.exists());
    }

    /// Waits until the process has written a line containing `needle` on stderr, as
    /// [`Proc::wait_until`].
    pub fn wait_for_stderr(&mut self, needle: &str) {
        let buf = Arc::clone(&self.err.buf);
        self.wait_until(&format!("{needle:?} on stderr"), || {
            String::from_utf8_lossy(&buf.lock().expect("pipe buffer")).contains(needle)
        });
    }

    /// Waits for the exit (at most the patience, then it is killed and the test fails, naming
    /// `what`) and returns the status and everything it wrote.
    pub fn output(mut self, what: &str) -> Output {
        let mut c = self.child.take().expect("a live process");
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = c.try_wait().expect("try_wait") {
                break s;
            }
            if t0.elapsed() > self.patience {
                let _ = c.kill();
                let _ = c.wait();
                panic!(
                    "{what}: still running after {:?} (a hang); stderr: {}",
                    self.patience,
                    self.stderr()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        Output {
            status,
            stdout: self.out.finish(),
            stderr: self.err.finish(),
        }
    }

    /// [`Proc::output`]'s status and stderr.
    pub fn finish(self, what: &str) -> (ExitStatus, String) {
        let o = self.output(what);
        (o.status, String::from_utf8_lossy(&o.stderr).into_owned())
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Runs `c` to its end (standard input closed, both outputs read while it runs), or kills it
/// after `limit` and fails naming `what`: a hang is a failure, not a stuck suite.
pub fn output_within(c: Command, limit: Duration, what: &str) -> Output {
    Proc::spawn(c).patience(limit).output(what)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::harness::command::hermetic;

    #[test]
    fn a_chatty_process_is_read_to_its_end_and_not_taken_for_a_hang() {
        let mut c = hermetic("sh");
        c.args([
            "-c",
            "head -c 1000000 /dev/zero; head -c 1000000 /dev/zero >&2",
        ]);
        let o = output_within(c, Duration::from_secs(20), "a chatty process");
        assert!(o.status.success());
        assert_eq!(o.stdout.len(), 1_000_000);
        assert_eq!(o.stderr.len(), 1_000_000);
    }

    #[test]
    fn a_hang_is_killed_after_its_patience_and_fails_the_test() {
        let mut c = hermetic("sleep");
        c.arg("30");
        let t0 = Instant::now();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            output_within(c, Duration::from_millis(300), "sleep 30")
        }));
        assert!(r.is_err(), "a hang must fail");
        assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
    }

    #[test]
    fn a_dropped_process_is_killed_and_reaped() {
        let mut c = hermetic("sleep");
        c.arg("30");
        let p = Proc::spawn(c);
        let proc_dir = format!("/proc/{}", p.pid());
        drop(p);
        assert!(!Path::new(&proc_dir).exists(), "{proc_dir} lives on");
    }
}
