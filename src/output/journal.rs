//! The search journal: every computed evaluation of a search appended to a CSV, read back
//! as a cache to replay an interrupted search.

use std::sync::Mutex;

use crate::model::Layout;
use crate::placement::{Evaluation, SearchObserver};
use crate::{Error, Param, Result};

/// Outcomes by layout key (bit patterns of the starts): value and error message.
type JournalCache = std::collections::HashMap<Vec<u64>, (f64, Option<String>)>;

/// Journal of a search's evaluations: one CSV row per computed evaluation, appended and
/// handed to the operating system at once (no buffering), so a run killed at any point
/// leaves every finished evaluation on disk. Read back as a cache keyed by the exact
/// layout (bit patterns of the starts), it lets a resumed search replay the interrupted
/// one without evaluating again ([`SearchObserver`]).
///
/// File format (`optimize.journal.csv`):
/// ```text
/// # sfm-place search journal: <fingerprint of the search's settings, one line>
/// a1_m,…,aP_m,value,error
/// 0,0.255,-1.0345,            (numbers: shortest round-trip decimals, `inf` if failed)
/// ```
/// A last line without its newline (the kill struck mid-write) is dropped on resume.
/// Evaluations of one search are also memoised in memory: a layout met twice is
/// evaluated once.
#[derive(Debug)]
pub struct Journal {
    path: std::path::PathBuf,
    pairs: usize,
    file: Mutex<std::fs::File>,
    cache: std::sync::RwLock<JournalCache>,
    loaded: usize,
    failure: Mutex<Option<Error>>,
}

const JOURNAL_MAGIC: &str = "# sfm-place search journal: ";

impl Journal {
    /// A new, empty journal at `path` (an existing file is replaced) for a search of
    /// `pairs` pairs with settings `fingerprint` (one line of text that identifies the
    /// search: a resume with another fingerprint is refused).
    pub fn create(path: &std::path::Path, pairs: usize, fingerprint: &str) -> Result<Self> {
        use std::io::Write;
        assert!(!fingerprint.contains('\n'), "fingerprint must be one line");
        let mut file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut head = format!("{JOURNAL_MAGIC}{fingerprint}\n");
        for i in 1..=pairs {
            head.push_str(&format!("a{i}_m,"));
        }
        head.push_str("value,error\n");
        file.write_all(head.as_bytes())
            .map_err(|e| Error::io(path, e))?;
        Ok(Journal {
            path: path.to_path_buf(),
            pairs,
            file: Mutex::new(file),
            cache: Default::default(),
            loaded: 0,
            failure: Mutex::new(None),
        })
    }

    /// Reopens the journal at `path` to continue the search: loads its rows as the cache
    /// and appends after them. A missing file starts a new journal.
    ///
    /// Errors: [`Error::InvalidParameter`] (parameter [`Param::Resume`]) if the file is not a journal,
    /// was written by a search with another fingerprint, or a complete row does not parse;
    /// [`Error::Io`] on file errors.
    pub fn resume(path: &std::path::Path, pairs: usize, fingerprint: &str) -> Result<Self> {
        if !path.exists() {
            return Self::create(path, pairs, fingerprint);
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let bad = |reason: String| {
            Error::param(
                Param::Resume,
                format!("journal {}: {reason}", path.display()),
            )
        };
        // Complete lines only: a row cut by the kill is dropped (and cut off the file).
        let valid = text.rfind('\n').map_or(0, |i| i + 1);
        let mut lines = text[..valid].lines();
        let head = lines.next().unwrap_or("");
        let Some(found) = head.strip_prefix(JOURNAL_MAGIC) else {
            return Err(bad("not a search journal (first line)".into()));
        };
        if found != fingerprint {
            return Err(bad(format!(
                "written by a search with other settings; run without --resume to start \
                 afresh.\n  journal: {found}\n  now:     {fingerprint}"
            )));
        }
        let _header = lines.next();
        let mut cache = std::collections::HashMap::new();
        let mut loaded = 0;
        for (n, line) in lines.enumerate() {
            let mut rdr = csv::ReaderBuilder::new()
                .has_headers(false)
                .from_reader(line.as_bytes());
            let rec = rdr
                .records()
                .next()
                .and_then(|r| r.ok())
                .ok_or_else(|| bad(format!("row {} is not CSV", n + 1)))?;
            if rec.len() != pairs + 2 {
                return Err(bad(format!(
                    "row {} has {} fields, expected {}",
                    n + 1,
                    rec.len(),
                    pairs + 2
                )));
            }
            let num = |i: usize| {
                rec[i]
                    .parse::<f64>()
                    .map_err(|_| bad(format!("row {}: `{}` is not a number", n + 1, &rec[i])))
            };
            let key = (0..pairs)
                .map(|i| num(i).map(f64::to_bits))
                .collect::<Result<Vec<u64>>>()?;
            let value = num(pairs)?;
            let error = (!rec[pairs + 1].is_empty()).then(|| rec[pairs + 1].to_string());
            cache.entry(key).or_insert((value, error));
            loaded += 1;
        }
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        file.set_len(valid as u64).map_err(|e| Error::io(path, e))?;
        drop(file);
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        Ok(Journal {
            path: path.to_path_buf(),
            pairs,
            file: Mutex::new(file),
            cache: std::sync::RwLock::new(cache),
            loaded,
            failure: Mutex::new(None),
        })
    }

    /// Number of rows read back by [`Journal::resume`].
    pub fn loaded(&self) -> usize {
        self.loaded
    }

    /// The first write error, if any (a journal that could not be written does not stop
    /// the search, but the caller must not claim that it can be resumed).
    pub fn finish(self) -> Result<()> {
        match self.failure.into_inner().expect("journal lock") {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    fn key(layout: &Layout) -> Vec<u64> {
        layout.starts().iter().map(|a| a.to_bits()).collect()
    }

    /// Appends a computed evaluation and memoises it.
    fn append(&self, e: &Evaluation) {
        use std::io::Write;
        assert_eq!(
            e.layout.pairs(),
            self.pairs,
            "journal of {} pairs",
            self.pairs
        );
        let mut fields: Vec<String> = e
            .layout
            .starts()
            .iter()
            .map(|&a| crate::output::format_sweep_f64(a))
            .collect();
        fields.push(crate::output::format_sweep_f64(e.value));
        fields.push(e.error.clone().unwrap_or_default());
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&fields).expect("in-memory CSV write");
        let row = w.into_inner().expect("in-memory CSV flush");
        self.cache
            .write()
            .expect("journal cache lock")
            .entry(Self::key(&e.layout))
            .or_insert((e.value, e.error.clone()));
        let mut file = self.file.lock().expect("journal lock");
        if let Err(err) = file.write_all(&row) {
            let mut failure = self.failure.lock().expect("journal lock");
            if failure.is_none() {
                *failure = Some(Error::io(&self.path, err));
            }
        }
    }
}

impl SearchObserver for Journal {
    fn cached(&self, layout: &Layout) -> Option<(f64, Option<String>)> {
        self.cache
            .read()
            .expect("journal cache lock")
            .get(&Self::key(layout))
            .cloned()
    }

    fn evaluated(&self, evaluation: &Evaluation) {
        if !evaluation.replayed {
            self.append(evaluation);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::placement::{optimise_observed, Method, OptimiseParams, PlacementSpace};

    /// A search journalled, cut (last row half-written), resumed: the resumed search
    /// evaluates only what the journal lacks and ends with the same history.
    #[test]
    fn journal_resume_works() {
        let dir = std::env::temp_dir().join(format!("sfm-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("j.csv");
        let space = PlacementSpace::new(0.5, 0.05, 2, 0.0).unwrap();
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let f = |l: &Layout| -> Result<f64> {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let a = l.starts();
            if a[0] < 0.02 {
                return Err(Error::Numerical(
                    "too close, \"quoted\", to the root".into(),
                ));
            }
            Ok((a[0] - 0.1).powi(2) + (20.0 * a[1]).sin() * 1e-3 + 1.0 / 3.0)
        };
        let params = OptimiseParams::new(Method::NelderMead)
            .with_seed(4)
            .with_budget(400)
            .unwrap();
        let j = Journal::create(&path, 2, "test v1").unwrap();
        let full = optimise_observed(&space, &f, &params, &j).unwrap();
        j.finish().unwrap();
        let computed = calls.swap(0, std::sync::atomic::Ordering::Relaxed);
        assert!(computed < full.evaluations(), "duplicates are memoised");
        // Keep the header and the first 50 rows, then half a row.
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let cut = lines[..52].join("\n") + "\n" + &lines[52][..5];
        std::fs::write(&path, cut).unwrap();
        assert!(Journal::resume(&path, 2, "test v2").is_err());
        let j = Journal::resume(&path, 2, "test v1").unwrap();
        assert_eq!(j.loaded(), 50);
        let again = optimise_observed(&space, &f, &params, &j).unwrap();
        j.finish().unwrap();
        assert_eq!(
            calls.load(std::sync::atomic::Ordering::Relaxed),
            computed - 50
        );
        assert_eq!(full.history.len(), again.history.len());
        for (x, y) in full.history.iter().zip(&again.history) {
            assert_eq!(x.layout.starts(), y.layout.starts());
            assert_eq!(x.value.to_bits(), y.value.to_bits());
            assert_eq!(x.error, y.error);
        }
        // The repaired journal parses completely again.
        let j = Journal::resume(&path, 2, "test v1").unwrap();
        assert_eq!(j.loaded(), computed);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
