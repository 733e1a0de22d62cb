//! What the rig runs and keeps beside its physics for the finite-element film: the threads that
//! build the dampers' next factors ahead of need, and the film tables. The dampers only hand out
//! the work ([`FeSfd::prepare_worker`]); the rig starts a thread for each, and stops and joins
//! them when it is dropped. The tables are the rig's for the process: rigs built one after
//! another (a soak campaign's episodes, a reset) build one table.

use std::thread::JoinHandle;

use crate::model::sfd_fe::{FeSfd, PrepareStop};
use crate::model::sfd_table::FilmTables;

/// The film tables of every rig in this process.
pub static TABLES: FilmTables = FilmTables::new();

/// The film-preparing threads of one rig.
#[derive(Default)]
pub struct FilmThreads {
    running: Vec<(PrepareStop, JoinHandle<()>)>,
}

impl FilmThreads {
    /// Starts a preparing thread for `fe` (nothing if its refactoring criterion has no levels).
    pub fn start(&mut self, fe: &mut FeSfd) -> std::io::Result<()> {
        let Some(job) = fe.prepare_worker() else { return Ok(()) };
        let stop = job.stopper();
        let handle = std::thread::Builder::new().name("fe-film-prepare".into()).spawn(move || job.run())?;
        self.running.push((stop, handle));
        Ok(())
    }

    /// How many threads are running.
    pub fn len(&self) -> usize {
        self.running.len()
    }

    pub fn is_empty(&self) -> bool {
        self.running.is_empty()
    }
}

impl Drop for FilmThreads {
    fn drop(&mut self) {
        for (stop, _) in &self.running {
            stop.stop();
        }
        for (_, handle) in self.running.drain(..) {
            let _ = handle.join();
        }
    }
}
