//! A file made durable while it is being written: `fdatasync` on a thread of its own.
//!
//! The sweep file is appended to chunk by chunk for seconds to hours. Syncing it only at
//! the end leaves its whole content to reach the disk after the last row — tens of ms for
//! a few MB, all of it spent after the computation — and leaves the rows of a long run
//! exposed to a power cut until then. [`BackgroundSync`] instead syncs a second handle of
//! the file whenever asked ([`BackgroundSync::request`], after each chunk is written), on
//! a thread that only waits for the disk: requests that arrive while a sync runs are
//! covered by the next one, so the writer never waits and at most one sync is in flight.
//! [`BackgroundSync::finish`] syncs once more and returns the first error: when it
//! returns `Ok`, everything written before it is on the disk.

use std::fs::File;
use std::io;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;

/// Background `fdatasync` of one file (module docs).
pub(super) struct BackgroundSync {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

#[derive(Default)]
struct Shared {
    state: Mutex<State>,
    changed: Condvar,
}

/// Requests are numbered: `wanted` is the last one made, `synced` the last one a finished
/// sync covers (a sync started after request k covers every write before request k).
#[derive(Default)]
struct State {
    wanted: u64,
    synced: u64,
    stop: bool,
    error: Option<io::Error>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // The state stays consistent at every unlock; a panic elsewhere does not break it.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl BackgroundSync {
    /// Starts the thread on a second handle of `file` (the writer keeps its own).
    pub(super) fn new(file: &File) -> io::Result<Self> {
        let handle = file.try_clone()?;
        let shared = Arc::new(Shared::default());
        let worker = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("sweep-sync".into())
            .spawn(move || run(&handle, &worker))?;
        Ok(BackgroundSync {
            shared,
            thread: Some(thread),
        })
    }

    /// Asks for a sync of everything written so far; returns at once.
    pub(super) fn request(&self) {
        let mut st = self.shared.lock();
        st.wanted += 1;
        self.shared.changed.notify_all();
    }

    /// Syncs everything written so far, stops the thread and returns the first error of
    /// any sync.
    pub(super) fn finish(mut self) -> io::Result<()> {
        self.request();
        self.stop();
        match self.shared.lock().error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Lets the thread finish the requests made and waits for it.
    fn stop(&mut self) {
        self.shared.lock().stop = true;
        self.shared.changed.notify_all();
        if let Some(t) = self.thread.take() {
            // The thread only syncs and records errors: it cannot panic but on a broken
            // invariant of the standard library; pass such a panic on.
            if let Err(p) = t.join() {
                std::panic::resume_unwind(p);
            }
        }
    }
}

impl Drop for BackgroundSync {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The thread: sync whenever a request is newer than the last sync; end on `stop` once
/// every request is covered.
fn run(file: &File, shared: &Shared) {
    let mut st = shared.lock();
    loop {
        if st.wanted > st.synced {
            let target = st.wanted;
            drop(st);
            let result = file.sync_data();
            st = shared.lock();
            st.synced = target;
            if let Err(e) = result {
                st.error.get_or_insert(e);
            }
            shared.changed.notify_all();
        } else if st.stop {
            return;
        } else {
            st = shared.changed.wait(st).unwrap_or_else(|p| p.into_inner());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn every_request_is_covered_and_the_file_is_complete() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.csv");
        let mut file = File::create(&path).unwrap();
        let sync = BackgroundSync::new(&file).unwrap();
        let mut expected = Vec::new();
        for k in 0..200 {
            let line = format!("{k},{}\n", k * k);
            file.write_all(line.as_bytes()).unwrap();
            expected.extend_from_slice(line.as_bytes());
            sync.request();
        }
        {
            let st = sync.shared.lock();
            assert_eq!(st.wanted, 200);
            assert!(st.synced <= st.wanted);
        }
        let shared = Arc::clone(&sync.shared);
        sync.finish().unwrap();
        let st = shared.lock();
        assert_eq!(
            (st.wanted, st.synced),
            (201, 201),
            "the last request is covered"
        );
        assert_eq!(std::fs::read(&path).unwrap(), expected);
    }

    #[test]
    fn a_failing_sync_is_reported() {
        // fdatasync of a pipe is refused (EINVAL) on Linux.
        #[cfg(target_os = "linux")]
        {
            let (reader, _writer) = std::io::pipe().unwrap();
            let file = File::from(std::os::fd::OwnedFd::from(reader));
            let sync = BackgroundSync::new(&file).unwrap();
            sync.request();
            assert!(sync.finish().is_err());
        }
    }

    #[test]
    fn dropping_without_finish_stops_the_thread() {
        let dir = tempfile::tempdir().unwrap();
        let file = File::create(dir.path().join("g")).unwrap();
        let sync = BackgroundSync::new(&file).unwrap();
        sync.request();
        let shared = Arc::clone(&sync.shared);
        drop(sync);
        let st = shared.lock();
        assert!(st.stop && st.synced == st.wanted);
    }
}
