//! The assembled flywheel system as the integrator sees it: [`HybridSystem`] for
//! [`FlywheelModel`] (its right-hand side, event functions and event handling, stiff and linear
//! blocks, tolerances). The physics is in [`crate::model::flywheel`]; this is its face to the
//! integrator, so that the model does not depend on the integrator.

use crate::model::contact::Friction;
use crate::model::damper::FilmModel;
use crate::model::flywheel::*;
use crate::sim::ode::{HybridSystem, LinearBlock, StiffCoordinate, Tolerances, MAX_LINEAR_BLOCKS};

/// The integrator of the assembled system.
pub type SystemIntegrator = crate::sim::ode::Integrator<N, NE, Modes, NB>;

impl HybridSystem<N, NE> for FlywheelModel {
    type Modes = Modes;

    fn event_changes_stiffness(&self, which: usize) -> bool {
        // A change of friction regime leaves every spring and damper of the block as it was.
        !(ev::RADIAL_FRICTION.contains(&which) || which == ev::AXIAL_FRICTION)
    }

    fn stiff_block(&self, block: &mut [StiffCoordinate]) -> bool {
        let (i, o) = (ix::INNER, ix::OUTER);
        let coords: [usize; NB] = [
            ix::XR,
            ix::YR,
            ix::ZR,
            ix::TXR,
            ix::TYR,
            i[0],
            i[0] + 1,
            o[0],
            o[0] + 1,
            i[1],
            i[1] + 1,
            o[1],
            o[1] + 1,
            ix::ZI2,
            ix::ZO2,
        ];
        if block.len() != NB {
            return false;
        }
        for (b, &q) in block.iter_mut().zip(&coords) {
            *b = StiffCoordinate { position: q, rate: NQ + q };
        }
        true
    }

    fn rhs(&mut self, t: f64, y: &[f64; N], modes: &Modes, dy: &mut [f64; N]) {
        self.eval(t, y, modes, dy);
    }

    fn event_values(&self, m: &Modes, g: &mut [f64; NE]) {
        let d = &self.diag;
        let mu_s = self.p.contact.mu_static;
        for j in 0..2 {
            let c = &d.catcher[j];
            g[ev::RADIAL_CONTACT[j]] = if m.radial_contact[j] { c.penetration_m } else { -c.penetration_m };
            g[ev::RADIAL_FRICTION[j]] = if !m.radial_contact[j] {
                1.0
            } else {
                match m.radial_friction[j] {
                    Friction::Slip(dir) => dir as f64 * c.relative_velocity_m_s,
                    Friction::Stick => mu_s * c.normal_force_n - c.friction_force_n.abs(),
                }
            };
            let cut = self.p.sfd.cutoff_eccentricity;
            g[ev::FILM_CUTOFF[j]] =
                if m.film_on[j] { cut - c.eccentricity_ratio } else { c.eccentricity_ratio - cut };
            g[ev::HOUSING[j]] =
                if m.housing_contact[j] { c.eccentricity_ratio - 1.0 } else { 1.0 - c.eccentricity_ratio };
        }
        let a = &d.axial;
        g[ev::AXIAL_CONTACT] = if m.axial_contact { a.penetration_m } else { -a.penetration_m };
        g[ev::AXIAL_FRICTION] = if !m.axial_contact {
            1.0
        } else {
            match m.axial_friction {
                Friction::Slip(dir) => dir as f64 * a.relative_velocity_m_s,
                Friction::Stick => mu_s * a.force_n - a.friction_force_n.abs(),
            }
        };
    }

    fn state_event_value(&self, _t: f64, y: &[f64; N], m: &Modes, which: usize) -> Option<f64> {
        // Each value as `event_values` forms it; a stuck contact's margin needs the forces.
        let slip = |in_contact: bool, f: Friction, v_rel: &dyn Fn() -> f64| match (in_contact, f) {
            (false, _) => Some(1.0),
            (true, Friction::Slip(dir)) => Some(dir as f64 * v_rel()),
            (true, Friction::Stick) => None,
        };
        for j in 0..2 {
            if which == ev::RADIAL_CONTACT[j] {
                let s = self.radial_kinematics(y, j).s;
                return Some(if m.radial_contact[j] { s } else { -s });
            }
            if which == ev::RADIAL_FRICTION[j] {
                return slip(m.radial_contact[j], m.radial_friction[j], &|| {
                    self.radial_kinematics(y, j).v_rel
                });
            }
            let eps = || Self::outer_race_eccentricity_m(y, j) / self.p.sfd.clearance_m;
            if which == ev::FILM_CUTOFF[j] {
                let cut = self.p.sfd.cutoff_eccentricity;
                return Some(if m.film_on[j] { cut - eps() } else { eps() - cut });
            }
            if which == ev::HOUSING[j] {
                return Some(if m.housing_contact[j] { eps() - 1.0 } else { 1.0 - eps() });
            }
        }
        match which {
            ev::AXIAL_CONTACT => {
                let s = self.axial_penetration_m(y);
                Some(if m.axial_contact { s } else { -s })
            }
            ev::AXIAL_FRICTION => {
                slip(m.axial_contact, m.axial_friction, &|| self.axial_relative_velocity_m_s(y))
            }
            _ => None,
        }
    }

    fn handle_event(&mut self, t: f64, y: &[f64; N], m: &mut Modes, which: usize) {
        let band = self.p.contact.stick_band_m_s;
        match which {
            w if w == ev::RADIAL_CONTACT[0] || w == ev::RADIAL_CONTACT[1] => {
                let j = if w == ev::RADIAL_CONTACT[0] { 0 } else { 1 };
                m.radial_contact[j] = !m.radial_contact[j];
                if m.radial_contact[j] {
                    let small = self.diag.catcher[j].relative_velocity_m_s.abs() < band;
                    self.settle_friction(t, y, m, j, small);
                }
            }
            ev::AXIAL_CONTACT => {
                m.axial_contact = !m.axial_contact;
                if m.axial_contact {
                    let small = self.diag.axial.relative_velocity_m_s.abs() < band;
                    self.settle_friction(t, y, m, FRICTION_AXIAL, small);
                }
            }
            w if w == ev::RADIAL_FRICTION[0] || w == ev::RADIAL_FRICTION[1] || w == ev::AXIAL_FRICTION => {
                let k = if w == ev::RADIAL_FRICTION[0] {
                    FRICTION_TOP
                } else if w == ev::RADIAL_FRICTION[1] {
                    FRICTION_BOTTOM
                } else {
                    FRICTION_AXIAL
                };
                let current = match k {
                    FRICTION_AXIAL => m.axial_friction,
                    _ => m.radial_friction[k],
                };
                match current {
                    // Relative velocity reached zero: roll if the rolling force fits.
                    Friction::Slip(_) => self.settle_friction(t, y, m, k, true),
                    // The rolling force outgrew μs F_n: slip the way it was pushing.
                    Friction::Stick => {
                        let f = match k {
                            FRICTION_AXIAL => self.diag.axial.friction_force_n,
                            _ => self.diag.catcher[k].friction_force_n,
                        };
                        let fr = Friction::slip_for(f);
                        match k {
                            FRICTION_AXIAL => m.axial_friction = fr,
                            _ => m.radial_friction[k] = fr,
                        }
                    }
                }
            }
            w if w == ev::FILM_CUTOFF[0] || w == ev::FILM_CUTOFF[1] => {
                let j = if w == ev::FILM_CUTOFF[0] { 0 } else { 1 };
                m.film_on[j] = !m.film_on[j];
            }
            w if w == ev::HOUSING[0] || w == ev::HOUSING[1] => {
                let j = if w == ev::HOUSING[0] { 0 } else { 1 };
                m.housing_contact[j] = !m.housing_contact[j];
            }
            _ => {}
        }
    }

    fn after_step(&mut self, t: f64, y: &[f64; N], modes: &Modes) -> bool {
        let mut changed = false;
        for j in 0..2 {
            let FilmModel::FiniteElement(f) = &self.film else {
                return false;
            };
            let io = ix::OUTER[j];
            let o = [y[io], y[io + 1]];
            let v = [y[NQ + io], y[NQ + io + 1]];
            if !(modes.film_on[j] && f.due(j, t, o, v)) {
                continue;
            }
            // The viscosity (an exponential of the oil's rise) only when a solve is due: most
            // steps need none.
            let mu = self.film_viscosity_pa_s(y, j);
            if let FilmModel::FiniteElement(f) = &mut self.film {
                f.refresh(j, t, o, v, mu);
                changed = true;
            }
        }
        changed
    }

    /// The held FE film's damping on each outer race, ∂v̇/∂v = B/m_o: at high eccentricity its
    /// real eigenvalue reaches −1e6 1/s (docs/integrator.md §1.3), the stiffest mode of a drop.
    fn linear_blocks(&self, modes: &Modes, blocks: &mut [LinearBlock; MAX_LINEAR_BLOCKS]) -> usize {
        let FilmModel::FiniteElement(f) = &self.film else {
            return 0;
        };
        let mut n = 0;
        for j in 0..2 {
            if let (true, Some(b)) = (modes.film_on[j], f.held_velocity_jacobian(j)) {
                let io = ix::OUTER[j];
                let inv_m = 1.0 / self.p.catcher.outer_race_mass_kg;
                blocks[n] = LinearBlock {
                    idx: [NQ + io, NQ + io + 1],
                    m: [[b[0][0] * inv_m, b[0][1] * inv_m], [b[1][0] * inv_m, b[1][1] * inv_m]],
                };
                n += 1;
            }
        }
        n
    }

    fn absolute_tolerance(&self, t: &Tolerances, a: &mut [f64; N]) {
        for (i, v) in a.iter_mut().enumerate() {
            *v = if i < NQ {
                let angle = matches!(i, ix::TXR | ix::TYR | ix::PHR | 9 | 10 | 14 | 15 | 20 | 25);
                if angle {
                    t.atol_angle_rad
                } else {
                    t.atol_position_m
                }
            } else if i < 2 * NQ {
                let q = i - NQ;
                let rate = matches!(q, ix::TXR | ix::TYR | ix::PHR | 9 | 10 | 14 | 15 | 20 | 25);
                if rate {
                    t.atol_rate_rad_s
                } else {
                    t.atol_velocity_m_s
                }
            } else if i < TEMP[0] {
                // Quadratures: energies [J] and impulses [N s] share one tolerance.
                t.atol_energy_j
            } else {
                t.atol_temperature_c
            };
        }
    }
}
