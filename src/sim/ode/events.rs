//! Event location: the earliest crossing of an event function within an accepted step, by
//! Illinois regula falsi on the step's dense output.

use super::{BlockDim, HybridSystem, Integrator};

impl<const N: usize, const E: usize, M: Copy + PartialEq + std::fmt::Debug, const B: usize>
    Integrator<N, E, M, B>
where
    nalgebra::Const<B>: BlockDim<B>,
{
    /// θ just past the crossing of event `i` within the last step (Illinois regula falsi on the
    /// dense output; returns the bracket end where the value is already negative).
    pub(super) fn locate<S: HybridSystem<N, E, Modes = M>>(&mut self, sys: &mut S, h: f64, i: usize) -> f64 {
        let (mut a, mut b) = (0.0_f64, 1.0_f64);
        let (mut ga, mut gb) = (self.g0[i], self.g1[i]);
        let mut side = 0i32;
        let mut yq = [0.0; N];
        let mut dq = [0.0; N];
        let tol = (1e-13 / h.max(1e-300)).max(1e-12);
        for _ in 0..80 {
            if b - a <= tol {
                break;
            }
            let mut c = (a * gb - b * ga) / (gb - ga);
            if !(c > a && c < b) {
                c = 0.5 * (a + b);
            }
            self.interpolate(c, &mut yq);
            let tc = self.t + c * h;
            let gc = match sys.state_event_value(tc, &yq, &self.modes, i) {
                Some(g) => g,
                None => {
                    sys.rhs(tc, &yq, &self.modes, &mut dq);
                    self.stats.rhs_evaluations += 1;
                    self.stats.location_evaluations += 1;
                    sys.event_values(&self.modes, &mut self.gtmp);
                    self.gtmp[i]
                }
            };
            if gc < 0.0 {
                b = c;
                gb = gc;
                if side == -1 {
                    ga *= 0.5;
                }
                side = -1;
            } else {
                a = c;
                ga = gc;
                if side == 1 {
                    gb *= 0.5;
                }
                side = 1;
            }
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_systems::{tol, Falling};
    use super::super::{Integrator, Method, Tolerances};

    /// Both explicit methods: Dormand–Prince on its 4th-order dense output, Kutta–Merson on its
    /// cubic Hermite one.
    #[test]
    fn event_is_located_at_the_analytic_crossing() {
        for method in [Method::DormandPrince5, Method::KuttaMerson4] {
            let mut s = Falling { last: [0.0; 2], state_only: false };
            let tol = Tolerances { rtol: 1e-8, max_step_s: 0.5, method, ..tol() };
            let mut it: Integrator<2, 1, bool> = Integrator::new(&mut s, 0.0, [2.0, 0.0], false, tol, 0.1);
            let mut event_t = None;
            it.advance_to(&mut s, 5.0, |v, sys: &mut Falling| {
                if event_t.is_none() && sys.last[0] <= 0.0 {
                    event_t = Some(v.t_end);
                }
            })
            .unwrap();
            assert!(it.modes);
            assert_eq!(it.stats.events, 1);
            // y = 2 − t²/2 = 0 at t = 2.
            let te = event_t.unwrap();
            assert!((te - 2.0).abs() < 1e-9, "{method:?}: event at {te}");
        }
    }

    /// An event value offered from the state is located at the same instant, bit for bit, as the
    /// one read after a right-hand-side evaluation, and its location evaluates nothing.
    #[test]
    fn state_event_values_locate_without_evaluations() {
        for method in [Method::DormandPrince5, Method::KuttaMerson4] {
            let run = |state_only: bool| {
                let mut s = Falling { last: [0.0; 2], state_only };
                let tol = Tolerances { rtol: 1e-8, max_step_s: 0.5, method, ..tol() };
                let mut it: Integrator<2, 1, bool> =
                    Integrator::new(&mut s, 0.0, [2.0, 0.0], false, tol, 0.1);
                let mut ends = Vec::new();
                it.advance_to(&mut s, 5.0, |v, _: &mut Falling| ends.push(v.t_end)).unwrap();
                assert_eq!(it.stats.events, 1);
                (ends, it.y, it.stats)
            };
            let (t_rhs, y_rhs, st_rhs) = run(false);
            let (t_state, y_state, st_state) = run(true);
            // Every step end, the event's among them, and the final state.
            assert_eq!(t_rhs, t_state, "{method:?}");
            assert_eq!(y_rhs, y_state, "{method:?}");
            assert!(st_rhs.location_evaluations > 3, "{method:?}: {st_rhs:?}");
            assert_eq!(st_state.location_evaluations, 0, "{method:?}");
            assert_eq!(st_rhs.rhs_evaluations - st_state.rhs_evaluations, st_rhs.location_evaluations);
        }
    }
}
