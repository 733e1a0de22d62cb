//! The factor for the next eccentricity level, built ahead of need: the levels of |e|, the build
//! a few rows per call on the caller's thread or whole by a preparing worker that the caller runs
//! on a thread of its own, and the adoption of the prepared factor at the matrix update.

use super::mesh::MeshData;
use super::workspace::Workspace;
use super::{FeSfd, RefactorCriterion, MAX_FILM_ECCENTRICITY_RATIO};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// A factor for the next eccentricity level, built ahead of need a few rows per
/// [`FeSfd::prepare`] call.
pub(super) struct Prepared {
    pub(super) ws: Workspace,
    /// The level it is for; None: nothing under way.
    pub(super) level: Option<i64>,
    /// Next column to factorise (nf: the factor is complete).
    pub(super) next_col: usize,
    /// The factor's own responses done (three shapes).
    pub(super) shapes_done: usize,
}

/// Builds the factor for one level from scratch: the matrix at `eps`, the set in `ws.cav`, the
/// factor's three responses. The same operations as a prepared factor built a slice at a time
/// (`factor_columns` never splits a pair of columns), so either gives the same bits.
fn build_level(ws: &mut Workspace, md: &MeshData, eps: f64) -> bool {
    begin_level(ws, md, eps);
    if ws.factor_columns(md, 0, md.nf).is_none() {
        return false;
    }
    for shape in 0..3 {
        ws.base_response(md, shape);
    }
    ws.lr.base_resp_valid = true;
    true
}

/// The start of [`build_level`], which a prepared factor built a slice at a time shares: the
/// matrix at `eps`, the factor's set from `ws.cav`, the rows initialised.
fn begin_level(ws: &mut Workspace, md: &MeshData, eps: f64) {
    ws.assemble(md, eps);
    ws.pending_from = None;
    ws.fcav.copy_from_slice(&ws.cav);
    ws.lr.reset();
    ws.factor_begin(md, 0);
}

/// What the caller and the preparing thread share: the latest request and the thread's
/// workspace. Requests are numbered; the caller consumes one by taking its result, waiting while
/// the thread works on it, or building it itself if the thread has not started it.
pub(super) struct JobSlot {
    /// Number of the latest request (0: none yet) and whether it is still wanted.
    pub(super) req_gen: u64,
    pub(super) req_active: bool,
    pub(super) req_level: i64,
    pub(super) req_eps: f64,
    /// The cavitated set of the latest request.
    pub(super) req_cav: Vec<bool>,
    /// The request the thread is building (0: none) and the last one it finished.
    pub(super) running_gen: u64,
    pub(super) done_gen: u64,
    pub(super) done_ok: bool,
    /// The thread's workspace (None while it builds in it); after a finished request, its factor.
    pub(super) ws: Option<Box<Workspace>>,
    pub(super) shutdown: bool,
}

pub(super) struct Worker {
    pub(super) slot: Arc<(Mutex<JobSlot>, Condvar)>,
}

/// The work of a preparing thread, for whoever runs the damper to run on a thread of its own
/// ([`FeSfd::prepare_worker`]): it builds each requested factor until the damper is dropped or
/// [`PrepareStop::stop`] is called. The damper itself starts no thread.
pub struct PrepareWorker {
    pub(super) slot: Arc<(Mutex<JobSlot>, Condvar)>,
    pub(super) md: Arc<MeshData>,
}

impl PrepareWorker {
    /// Builds requested factors until stopped; returns then.
    pub fn run(self) {
        worker_loop(self.slot, self.md)
    }

    /// A handle that ends [`PrepareWorker::run`].
    pub fn stopper(&self) -> PrepareStop {
        PrepareStop(Arc::clone(&self.slot))
    }
}

/// Ends a [`PrepareWorker`]'s run (the damper's drop does too).
pub struct PrepareStop(pub(super) Arc<(Mutex<JobSlot>, Condvar)>);

impl PrepareStop {
    pub fn stop(&self) {
        lock(&self.0 .0).shutdown = true;
        self.0 .1.notify_all();
    }
}

pub(super) fn lock(m: &Mutex<JobSlot>) -> MutexGuard<'_, JobSlot> {
    // A panic on the other side leaves the slot consistent (every write is a plain store).
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn worker_loop(slot: Arc<(Mutex<JobSlot>, Condvar)>, md: Arc<MeshData>) {
    let (m, cv) = &*slot;
    let mut g = lock(m);
    loop {
        if g.shutdown {
            return;
        }
        let wanted = g.req_active && g.req_gen > g.done_gen && g.running_gen != g.req_gen && g.ws.is_some();
        if !wanted {
            g = cv.wait(g).unwrap_or_else(|e| e.into_inner());
            continue;
        }
        let gen = g.req_gen;
        let eps = g.req_eps;
        let Some(mut ws) = g.ws.take() else { continue };
        ws.cav.copy_from_slice(&g.req_cav);
        g.running_gen = gen;
        drop(g);
        // A panic here must not leave the caller waiting for this job: it finishes as failed
        // (the caller then factorises in the call), and the workspace is rebuilt whole next time.
        let ok = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| build_level(&mut ws, &md, eps)))
            .unwrap_or(false);
        g = lock(m);
        g.ws = Some(ws);
        g.running_gen = 0;
        g.done_gen = gen;
        g.done_ok = ok;
        cv.notify_all();
    }
}

impl FeSfd {
    /// The matrix is assembled at a level of |e|, a whole number of steps `fraction` of a level
    /// coordinate u(|e|) (the level nearest when an update falls due; the update still falls due
    /// when |e| has moved more than one step from the held level, so the matrix is never staler
    /// than under the plain rule). Under [`RefactorCriterion::EccentricityChange`] u = |e|/c, so
    /// the levels are `fraction · c` apart; under [`RefactorCriterion::MinFilmRelative`]
    /// u = −ln(1 − |e|/c), so that each step changes the minimum film c − |e| by the same
    /// fraction (≈ `fraction · h_min` apart, closer together where the stale matrix errs most).
    /// Levels are what lets [`FeSfd::prepare`] know the next matrix before it is needed. None
    /// under the paper's displacement rule.
    pub(super) fn level_of(&self, e_m: f64) -> Option<i64> {
        let f = self.opts.refactor_fraction;
        if f <= 0.0 {
            return None;
        }
        let eps = (e_m / self.geom.clearance_m).min(MAX_FILM_ECCENTRICITY_RATIO);
        match self.opts.refactor_criterion {
            RefactorCriterion::EccentricityChange => Some((eps / f).round() as i64),
            RefactorCriterion::MinFilmRelative => Some((-(1.0 - eps).ln() / f).round() as i64),
            RefactorCriterion::JournalDisplacement => None,
        }
    }

    pub(super) fn level_e_m(&self, level: i64) -> f64 {
        let (f, c) = (self.opts.refactor_fraction, self.geom.clearance_m);
        match self.opts.refactor_criterion {
            RefactorCriterion::MinFilmRelative => c * (1.0 - (-(level as f64) * f).exp()),
            _ => level as f64 * f * c,
        }
    }

    /// The next level in the direction of motion, requested (or started) if it is not yet, then
    /// `budget_rows` rows of its factor (0: only the request).
    pub(super) fn prepare_next(&mut self, budget_rows: usize) {
        if !self.cached.has_matrix {
            return;
        }
        let held = self.level;
        let target = if self.last_e_m >= self.level_e_m(held) { held + 1 } else { held - 1 };
        if target < 0 || self.level_e_m(target) / self.geom.clearance_m > MAX_FILM_ECCENTRICITY_RATIO {
            return;
        }
        let eps = (self.level_e_m(target) / self.geom.clearance_m).min(MAX_FILM_ECCENTRICITY_RATIO);
        if let Some(w) = &self.worker {
            let (m, cv) = &*w.slot;
            let mut g = lock(m);
            if !(g.req_active && g.req_level == target) {
                g.req_gen += 1;
                g.req_active = true;
                g.req_level = target;
                g.req_eps = eps;
                g.req_cav.copy_from_slice(&self.cached.cav);
                cv.notify_all();
            }
            return;
        }
        let (md, p) = (&self.md, &mut self.prepared);
        if p.level != Some(target) {
            // Start over for this level (a reversal drops the other's work).
            p.ws.cav.copy_from_slice(&self.cached.cav);
            begin_level(&mut p.ws, md, eps);
            p.level = Some(target);
            p.next_col = 0;
            p.shapes_done = 0;
        }
        let mut budget = budget_rows;
        if budget == 0 {
            return;
        }
        if p.next_col < md.nf {
            let stop = (p.next_col + budget).min(md.nf);
            let Some(j) = p.ws.factor_columns(md, p.next_col, stop) else {
                p.level = None;
                return;
            };
            self.counters.prepared_rows += (j - p.next_col) as u64;
            budget = budget.saturating_sub(j - p.next_col);
            p.next_col = j;
        }
        let solve_rows = md.solve_rows();
        while p.next_col >= md.nf && p.shapes_done < 3 && budget > 0 {
            p.ws.base_response(md, p.shapes_done);
            p.shapes_done += 1;
            budget = budget.saturating_sub(solve_rows);
        }
        if p.shapes_done == 3 {
            p.ws.lr.base_resp_valid = true;
        }
    }

    /// The level a prepared factor is (being) built for.
    pub(super) fn prepared_level(&self) -> Option<i64> {
        match &self.worker {
            Some(w) => {
                let g = lock(&w.slot.0);
                g.req_active.then_some(g.req_level)
            }
            None => self.prepared.level,
        }
    }

    /// Makes the prepared factor the cached one, finishing what `prepare` left; the current set
    /// carries over through the low-rank layer (or re-factorises from its first difference at
    /// the next solve). False if the factor failed (the caller assembles and factorises).
    pub(super) fn adopt_prepared(&mut self) -> bool {
        if self.worker.is_some() {
            return self.adopt_from_thread();
        }
        let (md, p) = (&self.md, &mut self.prepared);
        p.level = None;
        if p.next_col < md.nf {
            let Some(j) = p.ws.factor_columns(md, p.next_col, md.nf) else {
                return false;
            };
            self.counters.factorisations += 1;
            self.counters.factorised_rows += (j - p.next_col) as u64;
        }
        for shape in p.shapes_done..3 {
            p.ws.base_response(md, shape);
            self.counters.solves += 1;
        }
        p.ws.lr.base_resp_valid = true;
        std::mem::swap(&mut self.cached, &mut p.ws);
        Self::carry_set_over(md, &mut self.cached, &p.ws);
        self.counters.prepared_adoptions += 1;
        true
    }

    /// After a prepared factor became `cached`: the current set (in `old`, the workspace it
    /// replaced) carries over.
    fn carry_set_over(md: &MeshData, cached: &mut Workspace, old: &Workspace) {
        cached.cav.copy_from_slice(&old.cav);
        cached.resp_valid = false;
        cached.has_matrix = true;
        cached.pending_from = if cached.update_delta(md) { None } else { Some(md.nf) };
    }

    /// [`FeSfd::adopt_prepared`] with the thread: the latest request if it is for the level due
    /// (the caller knows it is), taken when finished, waited for while being built, or built here
    /// if the thread has not started it.
    fn adopt_from_thread(&mut self) -> bool {
        let Some(w) = &self.worker else { return false };
        let (m, cv) = &*w.slot;
        let mut g = lock(m);
        g.req_active = false;
        let gen = g.req_gen;
        let mut waited = false;
        loop {
            if g.done_gen == gen {
                let ok = g.done_ok;
                let Some(ws) = g.ws.as_mut() else { return false };
                if ok {
                    std::mem::swap(&mut self.cached, &mut **ws);
                    Self::carry_set_over(&self.md, &mut self.cached, ws);
                    self.counters.prepared_adoptions += 1;
                }
                return ok;
            }
            if g.running_gen == gen {
                if !waited {
                    waited = true;
                    self.counters.prepared_waits += 1;
                }
                g = cv.wait(g).unwrap_or_else(|e| e.into_inner());
                continue;
            }
            break;
        }
        self.counters.prepared_built_here += 1;
        // Not started: build it here, the same way, in the reference workspace.
        self.fresh.cav.copy_from_slice(&g.req_cav);
        let eps = g.req_eps;
        drop(g);
        if !build_level(&mut self.fresh, &self.md, eps) {
            return false;
        }
        self.counters.factorisations += 1;
        self.counters.factorised_rows += self.md.nf as u64;
        self.counters.solves += 3;
        std::mem::swap(&mut self.cached, &mut self.fresh);
        Self::carry_set_over(&self.md, &mut self.cached, &self.fresh);
        self.counters.prepared_adoptions += 1;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::super::{FeSfdOptions, SfdGeometry};
    use super::*;
    use std::f64::consts::PI;

    /// A journal path that crosses many levels of |e| both ways, with cavitation: the damper
    /// that prepares factors between calls takes most of its matrix updates from them, and gives
    /// the forces of the one that does not to round-off, the same bits on a second run.
    #[test]
    fn prepared_factors_are_adopted_and_change_only_round_off() {
        for (fraction, criterion) in
            [(0.01, RefactorCriterion::EccentricityChange), (0.02, RefactorCriterion::MinFilmRelative)]
        {
            prepared_factors_change_only_round_off(fraction, criterion);
        }
    }

    fn prepared_factors_change_only_round_off(refactor_fraction: f64, refactor_criterion: RefactorCriterion) {
        let geom = SfdGeometry::paper_table2();
        let c = geom.clearance_m;
        let opts = FeSfdOptions { refactor_fraction, refactor_criterion, ..FeSfdOptions::default() };
        let run = |budget: usize| {
            let mut fe = FeSfd::with_options(geom, opts).unwrap();
            let mut out = Vec::new();
            for n in 0..3000 {
                let t = n as f64 * 2e-5;
                // Whirl at 300 Hz with |e| swinging between 0.15 c and 0.75 c at 20 Hz.
                let (w, r) = (2.0 * PI * 300.0, c * (0.45 + 0.3 * (2.0 * PI * 20.0 * t).sin()));
                let rdot = c * 0.3 * 2.0 * PI * 20.0 * (2.0 * PI * 20.0 * t).cos();
                let (cs, sn) = ((w * t).cos(), (w * t).sin());
                let (x, y) = (r * cs, r * sn);
                let (vx, vy) = (rdot * cs - r * w * sn, rdot * sn + r * w * cs);
                let f = fe.force(x, y, vx, vy, 0.0305);
                out.push((f.fx_n, f.fy_n, f.power_loss_w));
                fe.prepare(budget);
            }
            (out, fe.counters())
        };
        let (plain, kp) = run(0);
        let (prep, kq) = run(96);
        assert_eq!(kp.prepared_adoptions, 0);
        assert_eq!(kq.matrix_updates, kp.matrix_updates, "the levels do not depend on preparing");
        assert!(kp.matrix_updates > 100, "{kp:?}");
        assert!(kq.prepared_adoptions * 10 > kq.matrix_updates * 8, "most updates prepared: {kq:?}");
        assert!(kq.factorised_rows * 3 < kp.factorised_rows, "{kq:?} against {kp:?}");
        let top = plain.iter().fold(0.0f64, |m, f| m.max(f.0.hypot(f.1)));
        for (n, (a, b)) in plain.iter().zip(&prep).enumerate() {
            assert!(
                (a.0 - b.0).abs() < 1e-8 * top && (a.1 - b.1).abs() < 1e-8 * top,
                "call {n}: {a:?} {b:?}"
            );
            assert!((a.2 - b.2).abs() < 1e-7 * a.2.abs().max(1.0), "call {n}: {a:?} {b:?}");
        }
        assert_eq!(run(96).0, prep, "preparing is deterministic");
    }
}
