//! BehaviorTree.CPP 4's tree logs, written from a garmentflow tree's transitions
//! ([`garmentflow_behaviors::Transition`]) so that Groot2 replays a run of ours as one of
//! BT.CPP's:
//!
//! - the SQLite logger's `.db3` ([`SqliteLog`]): tables `Definitions` (a session per run: its
//!   date and the tree's XML with node UIDs), `Nodes` (each node's UID and full path) and
//!   `Transitions` (µs timestamp, session, node UID, duration, status), in BT.CPP's schema;
//! - FileLogger2's `.btlog` ([`BtLog`]): the `BTCPP4-FileLogger2` header, the tree's XML, the
//!   first timestamp, then 9 bytes per transition.
//!
//! Timestamps are microseconds since the Unix epoch, as BT.CPP's loggers write them on Linux;
//! statuses are BT.CPP's numbers (IDLE 0, RUNNING 1, SUCCESS 2, FAILURE 3).

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use garmentflow_behaviors::{NodeStatus, Transition};
use rusqlite::{params, Connection};

/// What can go wrong writing a tree log; each names its file.
#[derive(Debug, thiserror::Error)]
pub enum TreeLogError {
    /// SQLite refused an operation.
    #[error("{path}: SQLite: {source}")]
    Sqlite {
        /// The file.
        path: PathBuf,
        /// SQLite's error.
        source: rusqlite::Error,
    },
    /// The file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A name BT.CPP's logger (and so Groot2) would not take.
    #[error("{0}: a tree log is a `.db3` file (BT.CPP's SQLite logger and Groot2 expect the extension)")]
    Extension(PathBuf),
}

/// Checks that `path` can name a tree log: a `.db3` file, as BT.CPP's logger and Groot2 expect.
pub fn check_path(path: &Path) -> Result<(), TreeLogError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("db3") => Ok(()),
        _ => Err(TreeLogError::Extension(path.into())),
    }
}

/// One transition as a log row: when (µs since the epoch), which node, its new status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamped {
    /// Microseconds since the Unix epoch.
    pub us: i64,
    /// The node's UID.
    pub uid: u16,
    /// The status before.
    pub from: NodeStatus,
    /// The new status.
    pub to: NodeStatus,
}

impl Stamped {
    /// `t` stamped at `us`.
    pub fn at(t: &Transition, us: i64) -> Self {
        Self { us, uid: t.uid, from: t.from, to: t.to }
    }
}

/// The SQLite logger's file: one session (a `Definitions` row) per [`SqliteLog::create`].
pub struct SqliteLog {
    path: PathBuf,
    db: Connection,
    session: i64,
    /// The last timestamp written: timestamps are the table's key, so each is made later than
    /// the one before, as BT.CPP does.
    last_us: i64,
    /// When each node last started running (for a transition's `duration`).
    started: HashMap<u16, i64>,
}

impl SqliteLog {
    /// Opens `path` (a `.db3`), keeping earlier sessions when `append`, else emptying its
    /// tables as BT.CPP does; records this session's tree (`xml`, with UIDs) and its nodes'
    /// paths.
    pub fn create(path: &Path, xml: &str, nodes: &[(u16, String)], append: bool) -> Result<Self, TreeLogError> {
        check_path(path)?;
        let fail = |source| TreeLogError::Sqlite { path: path.into(), source };
        let mut db = Connection::open(path).map_err(fail)?;
        // A viewer may read the file while a run writes it: with a write-ahead log neither waits
        // for the other.
        db.execute_batch("PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL;").map_err(fail)?;
        db.execute_batch(
            "CREATE TABLE IF NOT EXISTS Transitions (timestamp INTEGER PRIMARY KEY NOT NULL, \
             session_id INTEGER NOT NULL, node_uid INTEGER NOT NULL, duration INTEGER, \
             state INTEGER NOT NULL, extra_data VARCHAR);
             CREATE TABLE IF NOT EXISTS Nodes (session_id INTEGER NOT NULL, fullpath VARCHAR, \
             node_uid INTEGER NOT NULL);
             CREATE TABLE IF NOT EXISTS Definitions (session_id INTEGER PRIMARY KEY AUTOINCREMENT, \
             date TEXT NOT NULL, xml_tree TEXT NOT NULL);",
        )
        .map_err(fail)?;
        if !append {
            db.execute_batch("DELETE FROM Transitions; DELETE FROM Definitions; DELETE FROM Nodes;").map_err(fail)?;
        }
        let tx = db.transaction().map_err(fail)?;
        tx.execute("INSERT INTO Definitions (date, xml_tree) VALUES (datetime('now','localtime'), ?1)", [xml])
            .map_err(fail)?;
        let session = tx.last_insert_rowid();
        for (uid, fullpath) in nodes {
            tx.execute("INSERT INTO Nodes VALUES (?1, ?2, ?3)", params![session, fullpath, uid]).map_err(fail)?;
        }
        // An appended session starts after the last one's transitions.
        let last_us: i64 =
            tx.query_row("SELECT COALESCE(MAX(timestamp), 0) FROM Transitions", [], |r| r.get(0)).map_err(fail)?;
        tx.commit().map_err(fail)?;
        Ok(Self { path: path.into(), db, session, last_us, started: HashMap::new() })
    }

    /// This session's id.
    pub fn session(&self) -> i64 {
        self.session
    }

    /// Writes `batch` (one tick's transitions, in order) in one transaction.
    pub fn write(&mut self, batch: &[Stamped]) -> Result<(), TreeLogError> {
        if batch.is_empty() {
            return Ok(());
        }
        let path = self.path.clone();
        let fail = |source| TreeLogError::Sqlite { path: path.clone(), source };
        let tx = self.db.transaction().map_err(fail)?;
        for t in batch {
            let us = t.us.max(self.last_us + 1);
            self.last_us = us;
            // BT.CPP: a run's length is logged when it ends; every other transition has 0.
            let duration = match (t.from, t.to) {
                (NodeStatus::Idle, NodeStatus::Running) => {
                    self.started.insert(t.uid, us);
                    0
                }
                (NodeStatus::Running, to) if to != NodeStatus::Running => {
                    us - self.started.get(&t.uid).copied().unwrap_or(0)
                }
                _ => 0,
            };
            tx.execute(
                "INSERT INTO Transitions VALUES (?1, ?2, ?3, ?4, ?5, '')",
                params![us, self.session, t.uid, duration, t.to.code()],
            )
            .map_err(fail)?;
        }
        tx.commit().map_err(fail)
    }
}

impl Drop for SqliteLog {
    fn drop(&mut self) {
        // As BT.CPP's logger does on closing; a failure leaves the file as valid as before.
        let _ = self.db.execute_batch("PRAGMA optimize;");
    }
}

/// The magic bytes that open a FileLogger2 file.
pub const BTLOG_MAGIC: &[u8] = b"BTCPP4-FileLogger2";

/// FileLogger2's `.btlog` file.
pub struct BtLog {
    path: PathBuf,
    file: std::io::BufWriter<std::fs::File>,
    first_us: i64,
}

impl BtLog {
    /// Creates `path`: the header, the tree's `xml` (with UIDs) and `first_us`, the time the
    /// records count from.
    pub fn create(path: &Path, xml: &str, first_us: i64) -> Result<Self, TreeLogError> {
        let fail = |source| TreeLogError::Io { path: path.into(), source };
        let mut file = std::io::BufWriter::new(std::fs::File::create(path).map_err(fail)?);
        let len = i32::try_from(xml.len()).map_err(|_| fail(std::io::Error::other("the tree's XML exceeds 2 GiB")))?;
        file.write_all(BTLOG_MAGIC).map_err(fail)?;
        file.write_all(&[1]).map_err(fail)?; // the format's protocol version
        file.write_all(&len.to_le_bytes()).map_err(fail)?;
        file.write_all(xml.as_bytes()).map_err(fail)?;
        file.write_all(&first_us.to_le_bytes()).map_err(fail)?;
        file.flush().map_err(fail)?;
        Ok(Self { path: path.into(), file, first_us })
    }

    /// Appends `batch`, 9 bytes each: µs since the first timestamp (6 bytes), UID (2), status
    /// (1), little-endian; flushed, so that the file is whole after every tick.
    pub fn write(&mut self, batch: &[Stamped]) -> Result<(), TreeLogError> {
        let fail = |source| TreeLogError::Io { path: self.path.clone(), source };
        for t in batch {
            let since = (t.us - self.first_us).clamp(0, (1 << 48) - 1) as u64;
            let mut record = [0u8; 9];
            record[..6].copy_from_slice(&since.to_le_bytes()[..6]);
            record[6..8].copy_from_slice(&t.uid.to_le_bytes());
            record[8] = t.to.code();
            self.file.write_all(&record).map_err(fail)?;
        }
        self.file.flush().map_err(fail)
    }
}

/// Batches waiting for the writer thread; beyond this the newest are dropped (and counted).
const QUEUED_BATCHES: usize = 4096;

/// Both logs of one run — `<name>.db3` (a session appended to earlier runs') and `<name>.btlog`
/// (this run's alone) — written on a thread of their own, so that a slow disk or a reader
/// holding the database never holds up the caller (the executive's tick).
pub struct TreeLog {
    session: i64,
    batches: Option<std::sync::mpsc::SyncSender<Vec<Stamped>>>,
    writer: Option<std::thread::JoinHandle<()>>,
    dropped: u64,
}

impl TreeLog {
    /// Creates `db3` (a fresh session, earlier ones kept) and the `.btlog` beside it for a
    /// tree written as `xml` with nodes `nodes`, starting at `first_us`.
    pub fn create(db3: &Path, xml: &str, nodes: &[(u16, String)], first_us: i64) -> Result<Self, TreeLogError> {
        check_path(db3)?;
        if let Some(dir) = db3.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| TreeLogError::Io { path: dir.into(), source })?;
        }
        let mut sqlite = SqliteLog::create(db3, xml, nodes, true)?;
        let mut btlog = BtLog::create(&db3.with_extension("btlog"), xml, first_us)?;
        let session = sqlite.session();
        let (batches, queued) = std::sync::mpsc::sync_channel::<Vec<Stamped>>(QUEUED_BATCHES);
        let writer = std::thread::Builder::new()
            .name("tree log".into())
            .spawn(move || {
                for batch in queued {
                    if let Err(e) = sqlite.write(&batch).and_then(|()| btlog.write(&batch)) {
                        eprintln!("warning: the tree log stops here: {e}");
                        return;
                    }
                }
            })
            .map_err(|source| TreeLogError::Io { path: db3.into(), source })?;
        Ok(Self { session, batches: Some(batches), writer: Some(writer), dropped: 0 })
    }

    /// The `.db3`'s session for this run.
    pub fn session(&self) -> i64 {
        self.session
    }

    /// Hands one tick's transitions to the writer; false when they were dropped (the writer
    /// is behind by [`QUEUED_BATCHES`] ticks, or stopped on an error it reported).
    pub fn write(&mut self, batch: Vec<Stamped>) -> bool {
        if batch.is_empty() {
            return true;
        }
        let sent = self.batches.as_ref().is_some_and(|b| b.try_send(batch).is_ok());
        self.dropped += u64::from(!sent);
        sent
    }

    /// How many ticks' transitions were dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

impl Drop for TreeLog {
    fn drop(&mut self) {
        // Everything queued is written before the files close.
        self.batches.take();
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gf-treelog-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn t(us: i64, uid: u16, from: NodeStatus, to: NodeStatus) -> Stamped {
        Stamped { us, uid, from, to }
    }

    #[test]
    fn the_sqlite_log_has_bt_cpps_tables_and_a_session_per_run() {
        use NodeStatus::*;
        let path = dir("db").join("tree.db3");
        let nodes = [(1, "Sequence::1".to_string()), (2, "Grasp".to_string())];
        {
            let mut log = SqliteLog::create(&path, "<root/>", &nodes, true).unwrap();
            // Two transitions in the same microsecond still get distinct, rising timestamps.
            log.write(&[t(100, 1, Idle, Running), t(100, 2, Idle, Running)]).unwrap();
            log.write(&[t(400, 2, Running, Success), t(400, 1, Running, Success), t(500, 2, Success, Idle)]).unwrap();
        }
        let second = SqliteLog::create(&path, "<root/>", &nodes, true).unwrap();
        assert_eq!(second.session(), 2, "a second run is a second session");
        drop(second);

        let db = Connection::open(&path).unwrap();
        let rows: Vec<(i64, i64, i64, i64, i64, String)> = db
            .prepare("SELECT timestamp, session_id, node_uid, duration, state, extra_data FROM Transitions ORDER BY timestamp")
            .unwrap()
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?, r.get(5)?)))
            .unwrap()
            .map(Result::unwrap)
            .collect();
        let row = |ts, uid, duration, state| (ts, 1, uid, duration, state, String::new());
        assert_eq!(
            rows,
            [row(100, 1, 0, 1), row(101, 2, 0, 1), row(400, 2, 299, 2), row(401, 1, 301, 2), row(500, 2, 0, 0)]
        );
        let paths: Vec<(i64, String, i64)> = db
            .prepare("SELECT session_id, fullpath, node_uid FROM Nodes WHERE session_id = 1")
            .unwrap()
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert_eq!(paths, [(1, "Sequence::1".into(), 1), (1, "Grasp".into(), 2)]);
        let xml: String =
            db.query_row("SELECT xml_tree FROM Definitions WHERE session_id = 2", [], |r| r.get(0)).unwrap();
        assert_eq!(xml, "<root/>");

        let err = SqliteLog::create(&path.with_extension("sqlite"), "<root/>", &nodes, true).err().unwrap();
        assert!(err.to_string().contains("a tree log is a `.db3` file"), "{err}");
        drop(db);
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }

    #[test]
    fn the_btlog_is_the_header_the_tree_the_start_and_nine_bytes_a_transition() {
        use NodeStatus::*;
        let path = dir("btlog").join("tree.btlog");
        let mut log = BtLog::create(&path, "<root/>", 1_000_000).unwrap();
        log.write(&[t(1_000_250, 3, Idle, Running), t(1_000_250 + (1 << 40), 70, Running, Failure)]).unwrap();
        drop(log);
        let bytes = std::fs::read(&path).unwrap();
        let mut want = BTLOG_MAGIC.to_vec();
        want.push(1);
        want.extend(7i32.to_le_bytes());
        want.extend(b"<root/>");
        want.extend(1_000_000i64.to_le_bytes());
        want.extend([250, 0, 0, 0, 0, 0, 3, 0, 1]);
        want.extend([250, 0, 0, 0, 0, 1, 70, 0, 3]);
        assert_eq!(bytes, want);
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }
}
