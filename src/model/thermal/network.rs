//! The network: its nodes, their heat capacities, the Table 1 resistances as conductances, the
//! heat inputs, the right-hand side `m c_p dT/dt = Q_in - Q_out` (Eq. 17) and the steady state.

use std::f64::consts::PI;

use super::params::{JournalLumping, RingLumping, ThermalError, ThermalParams};

/// Number of temperature states of one catcher-bearing network.
pub const NODES: usize = 9;
/// Rotor end / shaft under the bearing, `T_s`.
pub const SHAFT: usize = 0;
/// Inner race (its bore surface, where the rotor rubs), `T_i`.
pub const INNER_RACE: usize = 1;
/// Inner-race/ball lubricant film at the inner raceway `r_i`, `T_Li`.
pub const INNER_LUBRICANT: usize = 2;
/// Balls (pitch circle), `T_b`.
pub const BALL: usize = 3;
/// Outer-race/ball lubricant film at the outer raceway `r_e`, `T_Le`.
pub const OUTER_LUBRICANT: usize = 4;
/// Outer race (its outside surface `r_o`), `T_e`.
pub const OUTER_RACE: usize = 5;
/// Damper journal (its outside surface `r_j`), `T_j`.
pub const JOURNAL: usize = 6;
/// Squeeze film (mid-film), `T_sf`.
pub const FILM: usize = 7;
/// Housing (its bore `r_hi`), `T_h`.
pub const HOUSING: usize = 8;
/// Human-readable node names in state order (the paper's symbols).
pub const NODE_NAMES: [&str; NODES] = ["T_s", "T_i", "T_Li", "T_b", "T_Le", "T_e", "T_j", "T_sf", "T_h"];

/// Table 1 resistances (K/W) of one network; the convective ones are split into their
/// conduction part and the convecting area, since `h` depends on temperature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resistances {
    pub r_li_k_per_w: f64,
    pub r_le_k_per_w: f64,
    pub r_b_k_per_w: f64,
    pub r_i_k_per_w: f64,
    pub r_sr_k_per_w: f64,
    pub r_e_k_per_w: f64,
    pub r_j_k_per_w: f64,
    pub r_sf1_k_per_w: f64,
    pub r_sf2_k_per_w: f64,
    /// `L_s / (k_s pi r_s^2)`, the conduction part of `R_sa`.
    pub r_sa_conduction_k_per_w: f64,
    /// `pi r_s^2`, the rotor end face.
    pub rotor_end_area_m2: f64,
    /// `ln(r_h/r_hi) / (2 pi k_h L_h)`, the conduction part of `R_hr`.
    pub r_hr_conduction_k_per_w: f64,
    /// `2 pi r_h L_h`, the housing's outer cylinder.
    pub housing_radial_area_m2: f64,
    /// `L_h / (2 pi k_h (r_h^2 - r_hi^2))`, the conduction part of `R_ha`.
    pub r_ha_conduction_k_per_w: f64,
    /// `pi (r_h^2 - r_hi^2)`, one housing end face.
    pub housing_axial_area_m2: f64,
}

/// Heat sources of one call, all in W.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeatInputs {
    /// Rotor/inner-race rub power `H_r` (Eq. 15); zero while out of contact.
    pub rub_power_w: f64,
    /// Bearing drag-torque loss `H_ie` (Eqs. 13/14/22 times the race speed in rad/s).
    pub drag_power_w: f64,
    /// Squeeze-film viscous loss `H_sf` (Eq. 12).
    pub damper_power_w: f64,
}

/// A convective path: conduction `r_cond` in series with `1/(h area)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ConvectivePath {
    area_m2: f64,
    r_cond_k_per_w: f64,
}

/// The precomputed network of one catcher bearing.
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalNetwork {
    /// `g_link(k)` joins node k and k+1 (W/K); `g_link(0)` (shaft-race) only acts in contact.
    g_link: [f64; NODES - 1],
    inv_capacity: [f64; NODES],
    capacity: [f64; NODES],
    rotor_end: ConvectivePath,
    housing_radial: ConvectivePath,
    housing_axial: ConvectivePath,
    h_coefficient: f64,
    h_exponent: f64,
    rub_rotor_fraction: f64,
    drag_inner_fraction: f64,
    drag_ball_fraction: f64,
    resistances: Resistances,
}

/// Heat capacity of an annulus `a..b` of width `w` split onto its two faces by the linear shape
/// functions (row-sum lumping), so `C_a dT_a + C_b dT_b` is the stored heat of a linear profile.
fn ring_face_capacities(a: f64, b: f64, width: f64, rho_c: f64) -> (f64, f64) {
    let k = PI * width * rho_c * (b - a) / 3.0;
    (k * (2.0 * a + b), k * (a + 2.0 * b))
}

impl ThermalNetwork {
    /// Validates the parameters and precomputes conductances and heat capacities.
    pub fn new(params: &ThermalParams) -> Result<Self, ThermalError> {
        params.validate()?;
        let p = params;
        let g = p.geometry();
        let w = g.width_m;
        let n = g.balls;
        let rb = g.r_b_m;
        let ball_section_m2 = n * PI * rb * rb;

        // Table 1, with r_hi for the housing bore (`docs/thermal.md`).
        let r_li = rb / (p.lubricant_conductivity_w_per_m_k * (2.0 * PI * g.r_i_m * w - ball_section_m2));
        let r_le = rb / (p.lubricant_conductivity_w_per_m_k * (2.0 * PI * g.r_e_m * w - ball_section_m2));
        let r_b = 1.0 / (n * p.ball_conductivity_w_per_m_k * PI * rb);
        let r_i = (g.r_i_m / g.r_s_m).ln() / (2.0 * PI * p.race_conductivity_w_per_m_k * w);
        let r_sr = 1.0 / (PI * p.rotor_conductivity_w_per_m_k * w);
        let r_e = (g.r_o_m / g.r_e_m).ln() / (2.0 * PI * p.race_conductivity_w_per_m_k * w);
        let r_j = (g.r_j_m / g.r_o_m).ln() / (2.0 * PI * p.journal_conductivity_w_per_m_k * w);
        let r_mid = g.r_j_m + 0.5 * p.damper_clearance_m;
        let k_sf_2pi_l = 2.0 * PI * p.damper_oil_conductivity_w_per_m_k * p.journal_length_m;
        let r_sf1 = (r_mid / g.r_j_m).ln() / k_sf_2pi_l;
        let r_sf2 = (g.r_hi_m / r_mid).ln() / k_sf_2pi_l;
        let rotor_end_area = PI * g.r_s_m * g.r_s_m;
        let r_sa_cond = p.rotor_end_length_m / (p.rotor_conductivity_w_per_m_k * rotor_end_area);
        let r_hr_cond =
            (g.r_h_m / g.r_hi_m).ln() / (2.0 * PI * p.housing_conductivity_w_per_m_k * p.housing_length_m);
        let housing_radial_area = 2.0 * PI * g.r_h_m * p.housing_length_m;
        let housing_face = PI * (g.r_h_m * g.r_h_m - g.r_hi_m * g.r_hi_m);
        // Half the length conducts to each end face; only one face convects (Table 1).
        let r_ha_cond = 0.5 * p.housing_length_m / (p.housing_conductivity_w_per_m_k * housing_face);

        let resistances = Resistances {
            r_li_k_per_w: r_li,
            r_le_k_per_w: r_le,
            r_b_k_per_w: r_b,
            r_i_k_per_w: r_i,
            r_sr_k_per_w: r_sr,
            r_e_k_per_w: r_e,
            r_j_k_per_w: r_j,
            r_sf1_k_per_w: r_sf1,
            r_sf2_k_per_w: r_sf2,
            r_sa_conduction_k_per_w: r_sa_cond,
            rotor_end_area_m2: rotor_end_area,
            r_hr_conduction_k_per_w: r_hr_cond,
            housing_radial_area_m2: housing_radial_area,
            r_ha_conduction_k_per_w: r_ha_cond,
            housing_axial_area_m2: housing_face,
        };

        let g_link = [
            1.0 / r_sr,
            1.0 / r_i,
            1.0 / r_b + 1.0 / r_li,
            1.0 / r_b + 1.0 / r_le,
            1.0 / r_e,
            1.0 / r_j,
            1.0 / r_sf1,
            1.0 / r_sf2,
        ];

        // Heat capacities [J/K].
        let rc_race = p.race_density_kg_per_m3 * p.race_specific_heat_j_per_kg_k;
        let rc_journal = p.journal_density_kg_per_m3 * p.journal_specific_heat_j_per_kg_k;
        let rc_grease = p.lubricant_density_kg_per_m3 * p.lubricant_specific_heat_j_per_kg_k;
        let (c_inner_bore, c_inner_raceway) = ring_face_capacities(g.r_s_m, g.r_i_m, w, rc_race);
        let (c_outer_raceway, c_outer_od) = ring_face_capacities(g.r_e_m, g.r_o_m, w, rc_race);
        let (c_journal_in, c_journal_out) =
            ring_face_capacities(g.r_o_m, g.r_j_m, p.journal_length_m, rc_journal);
        let half_ball_volumes = n * (2.0 / 3.0) * PI * rb * rb * rb;
        let grease_inner_m3 = p.grease_fill_fraction
            * (PI * (g.r_pitch_m * g.r_pitch_m - g.r_i_m * g.r_i_m) * w - half_ball_volumes);
        let grease_outer_m3 = p.grease_fill_fraction
            * (PI * (g.r_e_m * g.r_e_m - g.r_pitch_m * g.r_pitch_m) * w - half_ball_volumes);
        // Rotor stub from the inboard face of the pair to the rotor end.
        let rotor_m3 = rotor_end_area * (p.rotor_end_length_m + 0.5 * w);
        let film_m3 = PI * (g.r_hi_m * g.r_hi_m - g.r_j_m * g.r_j_m) * p.journal_length_m;
        let housing_m3 = housing_face * p.housing_length_m;

        // (bore side, raceway side) of the inner ring etc., per the chosen lumpings.
        let (c_i, c_li, c_le, c_e_ring) = match p.ring_lumping {
            RingLumping::FaceShapeFunctions => (c_inner_bore, c_inner_raceway, c_outer_raceway, c_outer_od),
            RingLumping::WholeBody => {
                (c_inner_bore + c_inner_raceway, 0.0, 0.0, c_outer_raceway + c_outer_od)
            }
        };
        let (c_e, c_j) = match p.journal_lumping {
            JournalLumping::WholeBody => (c_e_ring, c_journal_in + c_journal_out),
            JournalLumping::FaceShapeFunctions => (c_e_ring + c_journal_in, c_journal_out),
        };
        let mut capacity = [0.0; NODES];
        capacity[SHAFT] = rotor_m3 * p.rotor_density_kg_per_m3 * p.rotor_specific_heat_j_per_kg_k;
        capacity[INNER_RACE] = c_i;
        capacity[INNER_LUBRICANT] = c_li + grease_inner_m3.max(0.0) * rc_grease;
        capacity[BALL] = 2.0 * half_ball_volumes * p.ball_density_kg_per_m3 * p.ball_specific_heat_j_per_kg_k;
        capacity[OUTER_LUBRICANT] = c_le + grease_outer_m3.max(0.0) * rc_grease;
        capacity[OUTER_RACE] = c_e;
        capacity[JOURNAL] = c_j;
        capacity[FILM] = film_m3 * p.damper_oil_density_kg_per_m3 * p.damper_oil_specific_heat_j_per_kg_k;
        capacity[HOUSING] = housing_m3 * p.housing_density_kg_per_m3 * p.housing_specific_heat_j_per_kg_k;
        // Only the film nodes can end up empty (whole-body lumping with no grease).
        for k in [INNER_LUBRICANT, OUTER_LUBRICANT] {
            if !(capacity[k].is_finite() && capacity[k] > 0.0) {
                return Err(ThermalError::InvalidParameter {
                    field: "grease_fill_fraction",
                    value: p.grease_fill_fraction,
                    reason: "film nodes need a heat mass: grease, or face_shape_functions lumping",
                });
            }
        }
        let mut inv_capacity = [0.0; NODES];
        for k in 0..NODES {
            inv_capacity[k] = 1.0 / capacity[k];
        }

        Ok(Self {
            g_link,
            inv_capacity,
            capacity,
            rotor_end: ConvectivePath { area_m2: rotor_end_area, r_cond_k_per_w: r_sa_cond },
            housing_radial: ConvectivePath { area_m2: housing_radial_area, r_cond_k_per_w: r_hr_cond },
            housing_axial: ConvectivePath { area_m2: housing_face, r_cond_k_per_w: r_ha_cond },
            h_coefficient: p.convection_coefficient_w_per_m2_k,
            h_exponent: p.convection_exponent,
            rub_rotor_fraction: p.rub_heat_rotor_fraction,
            drag_inner_fraction: p.drag_heat_inner_fraction,
            drag_ball_fraction: p.drag_heat_ball_fraction,
            resistances,
        })
    }

    /// Lumped `m c_p` of each node (J/K), in state order.
    pub fn heat_capacities_j_per_k(&self) -> [f64; NODES] {
        self.capacity
    }

    /// The Table 1 resistances as computed (for reports and checks).
    pub fn resistances(&self) -> Resistances {
        self.resistances
    }

    /// Free-convection coefficient (W/m^2 K) at a rise `dt_k` over ambient.
    #[inline]
    pub fn convection_h_w_per_m2_k(&self, dt_k: f64) -> f64 {
        let a = dt_k.abs();
        // sqrt(sqrt()) is exact for the paper's 0.25 and several times cheaper than powf.
        let f = if self.h_exponent == 0.25 {
            a.sqrt().sqrt()
        } else if self.h_exponent == 0.0 {
            1.0
        } else {
            a.powf(self.h_exponent)
        };
        self.h_coefficient * f
    }

    /// Conductance (W/K) of a conduction + convection path at a rise `dt_k`; written as
    /// `hA / (1 + hA R)` so that it stays finite (zero) when `h` vanishes at `dt = 0`.
    #[inline]
    fn path_conductance(&self, path: &ConvectivePath, h: f64) -> f64 {
        let ha = h * path.area_m2;
        ha / (1.0 + ha * path.r_cond_k_per_w)
    }

    /// Conductances to ambient of the shaft (`1/R_sa`) and of the housing (`1/R_h`) (W/K).
    #[inline]
    fn ambient_conductances(&self, dt_shaft_k: f64, dt_housing_k: f64) -> (f64, f64) {
        let h_s = self.convection_h_w_per_m2_k(dt_shaft_k);
        let h_h = self.convection_h_w_per_m2_k(dt_housing_k);
        let g_sa = self.path_conductance(&self.rotor_end, h_s);
        let g_h = self.path_conductance(&self.housing_radial, h_h)
            + self.path_conductance(&self.housing_axial, h_h);
        (g_sa, g_h)
    }

    /// Node heat sources (W) for the given inputs.
    #[inline]
    fn sources(&self, inputs: &HeatInputs) -> [f64; NODES] {
        let mut q = [0.0; NODES];
        q[SHAFT] = self.rub_rotor_fraction * inputs.rub_power_w;
        q[INNER_RACE] = (1.0 - self.rub_rotor_fraction) * inputs.rub_power_w;
        let film = (1.0 - self.drag_ball_fraction) * inputs.drag_power_w;
        q[INNER_LUBRICANT] = self.drag_inner_fraction * film;
        q[BALL] = self.drag_ball_fraction * inputs.drag_power_w;
        q[OUTER_LUBRICANT] = (1.0 - self.drag_inner_fraction) * film;
        q[FILM] = inputs.damper_power_w;
        q
    }

    /// `dT/dt` of every node (C/s) (Eq. 17); returns the heat convected to ambient (W), the same
    /// as [`Self::convected_power_w`], from the same two convection evaluations. No allocation.
    #[inline]
    pub fn derivatives(
        &self,
        temps_c: &[f64; NODES],
        ambient_c: f64,
        inputs: &HeatInputs,
        rotor_contact: bool,
        dtemps_c_per_s: &mut [f64; NODES],
    ) -> f64 {
        let mut net = self.sources(inputs);
        let dt_s = temps_c[SHAFT] - ambient_c;
        let dt_h = temps_c[HOUSING] - ambient_c;
        let (g_sa, g_h) = self.ambient_conductances(dt_s, dt_h);
        net[SHAFT] -= g_sa * dt_s;
        net[HOUSING] -= g_h * dt_h;
        // The link flows first, then each node's balance from its two links: the same operations
        // in the same order per node as flowing link by link, without the chain of dependent
        // additions through the nodes that made this a third of the call.
        let first = if rotor_contact { 0 } else { 1 };
        let mut q = [0.0; NODES - 1];
        for k in first..NODES - 1 {
            q[k] = self.g_link[k] * (temps_c[k] - temps_c[k + 1]);
        }
        for k in 0..NODES {
            let mut n = net[k];
            if k > first {
                n += q[k - 1];
            }
            if k >= first && k < NODES - 1 {
                n -= q[k];
            }
            dtemps_c_per_s[k] = n * self.inv_capacity[k];
        }
        g_sa * dt_s + g_h * dt_h
    }

    /// Heat leaving to ambient (W) by convection (rotor end face + housing).
    pub fn convected_power_w(&self, temps_c: &[f64; NODES], ambient_c: f64) -> f64 {
        let dt_s = temps_c[SHAFT] - ambient_c;
        let dt_h = temps_c[HOUSING] - ambient_c;
        let (g_sa, g_h) = self.ambient_conductances(dt_s, dt_h);
        g_sa * dt_s + g_h * dt_h
    }

    /// Steady temperatures (C) under constant inputs, with the non-linear convection.
    ///
    /// Fixed point on the two ambient conductances: with them frozen the network is linear and
    /// tridiagonal (a chain), solved exactly by the Thomas algorithm. The map's slope at the
    /// root lies in [-n, 0] (`h ~ dT^n`), so relaxing by `1/(1+n)` makes it contract by at
    /// most `n/(1+n)` per step. Out of contact the rotor is held only by its end face, so a rub
    /// input with `rotor_contact = false` gives a physically meaningless (very hot) rotor.
    pub fn steady_state(
        &self,
        ambient_c: f64,
        inputs: &HeatInputs,
        rotor_contact: bool,
    ) -> Result<[f64; NODES], ThermalError> {
        if !ambient_c.is_finite() {
            return Err(ThermalError::InvalidInput { what: "ambient_c", value: ambient_c });
        }
        for (what, v) in [
            ("rub_power_w", inputs.rub_power_w),
            ("drag_power_w", inputs.drag_power_w),
            ("damper_power_w", inputs.damper_power_w),
        ] {
            if !v.is_finite() {
                return Err(ThermalError::InvalidInput { what, value: v });
            }
        }
        let q = self.sources(inputs);
        let omega = 1.0 / (1.0 + self.h_exponent);
        // Start from a 10-K rise for h; the floor keeps an unheated isolated rotor from
        // making the system singular (its solution is then exactly ambient anyway).
        const DT_FLOOR_K: f64 = 1e-9;
        let mut rise = [10.0f64; NODES];
        let max_iter = 500;
        let mut change = f64::INFINITY;
        for _ in 0..max_iter {
            let (g_sa, g_h) = self
                .ambient_conductances(rise[SHAFT].abs().max(DT_FLOOR_K), rise[HOUSING].abs().max(DT_FLOOR_K));
            let new = self.solve_linear_rise(&q, g_sa, g_h, rotor_contact);
            change = 0.0;
            let mut scale = 1.0f64;
            for k in 0..NODES {
                let next = rise[k] + omega * (new[k] - rise[k]);
                change = change.max((next - rise[k]).abs());
                scale = scale.max(next.abs());
                rise[k] = next;
            }
            if !change.is_finite() {
                break;
            }
            if change <= 1e-12 * scale {
                let mut t = [0.0; NODES];
                for k in 0..NODES {
                    t[k] = ambient_c + rise[k];
                }
                return Ok(t);
            }
        }
        Err(ThermalError::NotConverged { iterations: max_iter, change_k: change })
    }

    /// Temperature rises of the linear network with frozen ambient conductances (Thomas).
    fn solve_linear_rise(&self, q: &[f64; NODES], g_sa: f64, g_h: f64, rotor_contact: bool) -> [f64; NODES] {
        let mut g = self.g_link;
        if !rotor_contact {
            g[0] = 0.0;
        }
        // Row k: -g[k-1] x[k-1] + (g[k-1] + g[k] + g_amb) x[k] - g[k] x[k+1] = q[k].
        let mut diag = [0.0; NODES];
        for k in 0..NODES {
            let left = if k > 0 { g[k - 1] } else { 0.0 };
            let right = if k < NODES - 1 { g[k] } else { 0.0 };
            diag[k] = left + right;
        }
        diag[SHAFT] += g_sa;
        diag[HOUSING] += g_h;
        let mut c_prime = [0.0; NODES];
        let mut d_prime = [0.0; NODES];
        c_prime[0] = -g[0] / diag[0];
        d_prime[0] = q[0] / diag[0];
        for k in 1..NODES {
            let sub = -g[k - 1];
            let denom = diag[k] - sub * c_prime[k - 1];
            c_prime[k] = if k < NODES - 1 { -g[k] / denom } else { 0.0 };
            d_prime[k] = (q[k] - sub * d_prime[k - 1]) / denom;
        }
        let mut x = [0.0; NODES];
        x[NODES - 1] = d_prime[NODES - 1];
        for k in (0..NODES - 1).rev() {
            x[k] = d_prime[k] - c_prime[k] * x[k + 1];
        }
        x
    }
}

// Thermal growth and induced load (Eqs. 18-21)
