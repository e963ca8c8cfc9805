//! Atomic writes whose disk waits run on a thread of their own.
//!
//! A result file is written atomically ([`super::write_atomic`]): a temporary file beside
//! it, `fsync`, rename, `fsync` of the folder. Each `fsync` waits for the disk (a journal
//! commit, about a millisecond here), and while a command waits for one its threads have
//! nothing to compute: the end of a sweep, which writes its summary and then its maps one
//! after another, spent several milliseconds waiting per file.
//!
//! A [`CommitQueue`] keeps the writing with the caller and hands the waiting to a thread:
//! [`CommitQueue::write`] writes the temporary file and returns, and the thread makes it
//! durable and renames it over the target. Jobs are done in the order they were queued, so
//! a file queued after [`CommitQueue::sync`] (the last sync of a file written in the
//! background, such as the sweep CSV) is only put in place once that file is on the disk:
//! the sweep's summary never describes rows that a power cut could still take away.
//!
//! The guarantees of an atomic write are unchanged — a reader sees the old file or the
//! complete new one — and they hold when [`CommitQueue::finish`] returns `Ok`. After the
//! first error the queue puts nothing more in place (the later temporary files are
//! removed), as a run of plain atomic writes would have stopped there; `finish` returns
//! that error. Dropping the queue without `finish` still waits for its jobs.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::thread::JoinHandle;

use super::background_sync::BackgroundSync;
use super::files::{place, sync_dir, temp_path, write_new};
use crate::error::{Error, Result};

/// Atomic writes made durable and put in place on a thread of their own (module docs).
pub struct CommitQueue {
    jobs: Option<Sender<Job>>,
    thread: Option<JoinHandle<Result<()>>>,
}

impl std::fmt::Debug for CommitQueue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CommitQueue").finish_non_exhaustive()
    }
}

/// A job of the queue's thread.
enum Job {
    /// Sync `tmp` and rename it to `path`.
    Place { tmp: PathBuf, path: PathBuf },
    /// Wait for the last sync of the file `path`, written in the background.
    Sync { sync: BackgroundSync, path: PathBuf },
}

impl CommitQueue {
    /// Starts the queue's thread.
    ///
    /// Errors: [`Error::Io`] naming `dir` (the folder the files go to, for the message)
    /// when the thread cannot be started.
    pub fn new(dir: &Path) -> Result<Self> {
        let (jobs, receiver) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("commit-queue".into())
            .spawn(move || run(&receiver))
            .map_err(|e| Error::io(dir, e))?;
        Ok(CommitQueue {
            jobs: Some(jobs),
            thread: Some(thread),
        })
    }

    /// Writes `bytes` to a temporary file beside `path` now and queues its sync and
    /// rename to `path`.
    ///
    /// Errors: [`Error::Io`] when the temporary file cannot be written (nothing is
    /// queued then, and the temporary file is removed).
    pub fn write(&self, path: &Path, bytes: &[u8]) -> Result<()> {
        self.write_with(path, |tmp| write_new(tmp, bytes))
    }

    /// As [`CommitQueue::write`], with the temporary file made by `write` (it receives its
    /// path and must create the complete file there).
    pub fn write_with<F>(&self, path: &Path, write: F) -> Result<()>
    where
        F: FnOnce(&Path) -> Result<()>,
    {
        let tmp = temp_path(path);
        if let Err(e) = write(&tmp) {
            let _ = fs::remove_file(&tmp);
            return Err(e);
        }
        self.send(Job::Place {
            tmp,
            path: path.to_path_buf(),
        });
        Ok(())
    }

    /// Queues the last sync of the file `path` written in the background: files queued
    /// after it are put in place once it is on the disk.
    pub(super) fn sync(&self, sync: BackgroundSync, path: PathBuf) {
        self.send(Job::Sync { sync, path });
    }

    fn send(&self, job: Job) {
        // The thread only stops once the sender is gone, so the job always arrives.
        if let Some(jobs) = &self.jobs {
            let _ = jobs.send(job);
        }
    }

    /// Waits until every queued job is done: on `Ok`, every file queued is durable and in
    /// place. Errors: the first error of a job ([`Error::Io`] naming the file).
    pub fn finish(mut self) -> Result<()> {
        self.wait()
    }

    fn wait(&mut self) -> Result<()> {
        drop(self.jobs.take());
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(panic)) => std::panic::resume_unwind(panic),
            None => Ok(()),
        }
    }
}

impl Drop for CommitQueue {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.wait();
        }
    }
}

/// Runs `work` with the caller's queue `given`, or with a queue of its own (files going to
/// `dir`) that is finished before this returns: on `Ok`, the files it queued are in place.
/// Of an error of `work` and one of the queue, that of `work` is returned.
pub(crate) fn with_queue<T>(
    given: Option<&CommitQueue>,
    dir: &Path,
    work: impl FnOnce(&CommitQueue) -> Result<T>,
) -> Result<T> {
    match given {
        Some(queue) => work(queue),
        None => {
            let queue = CommitQueue::new(dir)?;
            let result = work(&queue);
            let done = queue.finish();
            result.and_then(|value| done.map(|()| value))
        }
    }
}

/// The queue's thread: the jobs in order until the queue is dropped; the folders of
/// renamed files are synced whenever no job waits (one folder sync for several files).
fn run(jobs: &Receiver<Job>) -> Result<()> {
    let mut failed: Option<Error> = None;
    let mut dirs: Vec<PathBuf> = Vec::new();
    loop {
        let job = match jobs.try_recv() {
            Ok(job) => job,
            Err(TryRecvError::Empty) => {
                sync_dirs(&mut dirs);
                match jobs.recv() {
                    Ok(job) => job,
                    Err(_) => break,
                }
            }
            Err(TryRecvError::Disconnected) => break,
        };
        match job {
            Job::Place { tmp, path } if failed.is_some() => {
                let _ = (fs::remove_file(&tmp), path);
            }
            Job::Place { tmp, path } => match place(&tmp, &path) {
                Ok(()) => {
                    let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
                    if !dirs.contains(&dir) {
                        dirs.push(dir);
                    }
                }
                Err(e) => {
                    let _ = fs::remove_file(&tmp);
                    failed = Some(e);
                }
            },
            Job::Sync { sync, path } => {
                if let Err(e) = sync.finish() {
                    failed.get_or_insert(Error::io(path, e));
                }
            }
        }
    }
    sync_dirs(&mut dirs);
    failed.map_or(Ok(()), Err)
}

fn sync_dirs(dirs: &mut Vec<PathBuf>) {
    for dir in dirs.drain(..) {
        sync_dir(&dir);
    }
}

#[cfg(test)]
mod tests {
    use super::super::files::entries;
    use super::*;
    use std::fs::File;
    use std::io::Write;

    #[test]
    fn every_queued_file_is_in_place_after_finish() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        // A file written in the background, queued for its last sync first.
        let csv = dir.join("rows.csv");
        let mut file = File::create(&csv).unwrap();
        file.write_all(b"a,b\n").unwrap();
        let sync = BackgroundSync::new(&file).unwrap();
        let queue = CommitQueue::new(dir).unwrap();
        queue.sync(sync, csv.clone());
        queue.write(&dir.join("summary.json"), b"{}\n").unwrap();
        for k in 0..5u8 {
            queue
                .write(&dir.join(format!("map{k}.png")), &[k; 1000])
                .unwrap();
        }
        // A target that exists is replaced as a whole.
        fs::write(dir.join("old.txt"), "old").unwrap();
        queue.write(&dir.join("old.txt"), b"new").unwrap();
        queue.finish().unwrap();
        assert_eq!(
            entries(dir),
            [
                "map0.png",
                "map1.png",
                "map2.png",
                "map3.png",
                "map4.png",
                "old.txt",
                "rows.csv",
                "summary.json"
            ]
        );
        assert_eq!(fs::read(dir.join("map3.png")).unwrap(), vec![3u8; 1000]);
        assert_eq!(fs::read_to_string(dir.join("old.txt")).unwrap(), "new");
    }

    #[test]
    fn a_file_queued_after_a_failing_sync_is_not_put_in_place() {
        // fdatasync of a pipe is refused (EINVAL) on Linux: the summary queued after the
        // rows' sync must then stay out, and the error names the rows' file.
        #[cfg(target_os = "linux")]
        {
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path();
            let (reader, _writer) = std::io::pipe().unwrap();
            let pipe = File::from(std::os::fd::OwnedFd::from(reader));
            let queue = CommitQueue::new(dir).unwrap();
            queue.write(&dir.join("before.txt"), b"b").unwrap();
            queue.sync(BackgroundSync::new(&pipe).unwrap(), dir.join("rows.csv"));
            queue.write(&dir.join("summary.json"), b"{}").unwrap();
            let err = queue.finish().unwrap_err();
            assert!(
                matches!(&err, Error::Io { path, .. } if path.ends_with("rows.csv")),
                "{err}"
            );
            assert_eq!(entries(dir), ["before.txt"]);
        }
    }

    #[test]
    fn a_failing_job_stops_the_later_ones_and_is_reported() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        // A target that cannot be replaced: a non-empty folder of that name.
        let blocked = dir.join("blocked.json");
        fs::create_dir_all(blocked.join("inside")).unwrap();
        let queue = CommitQueue::new(dir).unwrap();
        queue.write(&dir.join("first.png"), b"1").unwrap();
        queue.write(&blocked, b"2").unwrap();
        queue.write(&dir.join("after.png"), b"3").unwrap();
        let err = queue.finish().unwrap_err();
        assert!(
            matches!(&err, Error::Io { path, .. } if path == &blocked),
            "{err}"
        );
        // The file before the failure is in place; the one after it is not, and no
        // temporary file is left behind.
        assert_eq!(entries(dir), ["blocked.json", "first.png"]);
    }

    #[test]
    fn a_failing_write_queues_nothing_and_drop_waits_for_the_jobs() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        {
            let queue = CommitQueue::new(dir).unwrap();
            let err = queue
                .write(&dir.join("missing").join("x.png"), b"x")
                .unwrap_err();
            assert!(matches!(err, Error::Io { .. }), "{err}");
            queue.write(&dir.join("kept.png"), b"k").unwrap();
        }
        assert_eq!(entries(dir), ["kept.png"]);
    }

    #[test]
    fn with_queue_finishes_its_own_queue_and_leaves_a_given_one_open() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        with_queue(None, dir, |q| q.write(&dir.join("own.txt"), b"o")).unwrap();
        assert_eq!(entries(dir), ["own.txt"]);
        let given = CommitQueue::new(dir).unwrap();
        with_queue(Some(&given), dir, |q| q.write(&dir.join("given.txt"), b"g")).unwrap();
        given.finish().unwrap();
        assert_eq!(entries(dir), ["given.txt", "own.txt"]);
    }
}
