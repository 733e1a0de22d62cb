//! The physics parameters: the plain data every physics model reads.
//!
//! One struct per physical part, SI units with the unit in every field name, and
//! [`ModelParams`], all that the assembled flywheel model reads. The values and their sources
//! live in `config/rig.toml` (paper table, handbook, or a stated assumption next to each value);
//! this module only defines the shape and the range checks. The file's root, its loading and the
//! `--set` overrides live in `crate::config`.

use serde::{Deserialize, Serialize};

/// A parameter value that is out of its physical range, named by its dotted config key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("config key `{key}` = {value} is out of range: {reason}")]
pub struct RangeError {
    pub key: String,
    pub value: f64,
    pub reason: &'static str,
}

/// Collects range checks with their dotted key names.
pub(crate) struct Check<'a> {
    prefix: &'a str,
}

impl<'a> Check<'a> {
    pub(crate) fn new(prefix: &'a str) -> Self {
        Self { prefix }
    }
    fn fail(&self, name: &str, value: f64, reason: &'static str) -> Result<(), RangeError> {
        Err(RangeError { key: format!("{}.{}", self.prefix, name), value, reason })
    }
    pub(crate) fn positive(&self, name: &str, value: f64) -> Result<(), RangeError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            self.fail(name, value, "must be finite and > 0")
        }
    }
    pub(crate) fn non_negative(&self, name: &str, value: f64) -> Result<(), RangeError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            self.fail(name, value, "must be finite and >= 0")
        }
    }
    pub(crate) fn finite(&self, name: &str, value: f64) -> Result<(), RangeError> {
        if value.is_finite() {
            Ok(())
        } else {
            self.fail(name, value, "must be finite")
        }
    }
    pub(crate) fn within(
        &self,
        name: &str,
        value: f64,
        lo: f64,
        hi: f64,
        reason: &'static str,
    ) -> Result<(), RangeError> {
        if value.is_finite() && value >= lo && value <= hi {
            Ok(())
        } else {
            self.fail(name, value, reason)
        }
    }
}

/// The central rotor (journal shaft): 6 dof (x, y, z, θx, θy, spin).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorParams {
    /// Rotor mass [kg] (Table 3).
    pub mass_kg: f64,
    /// Rotor transverse moment of inertia about its mass centre [kg m²] (Table 3).
    pub transverse_moi_kg_m2: f64,
    /// Rotor polar moment of inertia [kg m²] (Table 3); used in the rotor's gyroscopic term.
    pub polar_moi_kg_m2: f64,
    /// Polar moment of inertia of the whole spinning assembly [kg m²] (Table 3 "Total"): the
    /// inertia of the spin degree of freedom.
    pub system_polar_moi_kg_m2: f64,
    /// Radius of the rotor journal that touches the catcher-bearing bore [m].
    pub journal_radius_m: f64,
    /// Axial distance from the rotor mass centre up to the top catcher-bearing plane, l1 [m].
    pub top_catcher_offset_m: f64,
    /// Axial distance from the rotor mass centre down to the bottom catcher-bearing plane, l2 [m].
    pub bottom_catcher_offset_m: f64,
    /// Axial distance from the rotor mass centre up to the top radial magnetic-bearing plane [m].
    pub top_mb_offset_m: f64,
    /// Axial distance from the rotor mass centre down to the bottom radial magnetic-bearing plane [m].
    pub bottom_mb_offset_m: f64,
    /// Radial air gap of the magnetic bearings [m] (Table 3).
    pub mb_radial_gap_m: f64,
}

/// A hub: the flexible connection between the rotor and a body (motor or flywheel).
/// Translational and rotational 2×2 stiffness with cross-coupling (Appendix A), direct damping,
/// and axial stiffness and damping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HubParams {
    /// Direct translational stiffness in x [N/m].
    pub kt_xx_n_per_m: f64,
    /// Direct translational stiffness in y [N/m].
    pub kt_yy_n_per_m: f64,
    /// Cross-coupled translational stiffness, force in x per displacement in y [N/m].
    pub kt_xy_n_per_m: f64,
    /// Cross-coupled translational stiffness, force in y per displacement in x [N/m].
    pub kt_yx_n_per_m: f64,
    /// Translational damping in x [N s/m].
    pub ct_x_n_s_per_m: f64,
    /// Translational damping in y [N s/m].
    pub ct_y_n_s_per_m: f64,
    /// Direct rotational stiffness about x [N m/rad].
    pub kr_xx_n_m_per_rad: f64,
    /// Direct rotational stiffness about y [N m/rad].
    pub kr_yy_n_m_per_rad: f64,
    /// Cross-coupled rotational stiffness, moment about x per tilt about y [N m/rad].
    pub kr_xy_n_m_per_rad: f64,
    /// Cross-coupled rotational stiffness, moment about y per tilt about x [N m/rad].
    pub kr_yx_n_m_per_rad: f64,
    /// Rotational damping about x [N m s/rad].
    pub cr_x_n_m_s_per_rad: f64,
    /// Rotational damping about y [N m s/rad].
    pub cr_y_n_m_s_per_rad: f64,
    /// Axial stiffness [N/m].
    pub axial_stiffness_n_per_m: f64,
    /// Axial damping [N s/m].
    pub axial_damping_n_s_per_m: f64,
}

/// A rigid body carried on the rotor by a hub: the motor or the flywheel (5 dof each).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyParams {
    /// Mass [kg] (Table 3).
    pub mass_kg: f64,
    /// Transverse moment of inertia [kg m²] (Table 3).
    pub transverse_moi_kg_m2: f64,
    /// Polar moment of inertia [kg m²] (Table 3).
    pub polar_moi_kg_m2: f64,
    /// Mass-centre eccentricity (unbalance) [m] (Table 3).
    pub unbalance_eccentricity_m: f64,
    /// Phase of the unbalance relative to the rotor's spin angle [deg]. The motor is the 0°
    /// reference; Appendix A puts the flywheel 90° ahead.
    pub unbalance_phase_deg: f64,
    /// Signed axial position of the body's mass centre relative to the rotor's, +z downward
    /// (d1 for the motor, d2 for the flywheel) [m].
    pub axial_offset_m: f64,
    pub hub: HubParams,
}

/// The catcher bearings (both ends use the same duplex pair and cartridge).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatcherParams {
    /// Radial clearance between rotor journal and inner-race bore [m] (Table 3).
    pub radial_clearance_m: f64,
    /// Axial clearance between rotor shoulder and the bottom inner race [m] (Table 3).
    pub axial_clearance_m: f64,
    /// Inner-race bore radius R_b [m] (Table 2: bore 1.7 cm).
    pub bore_radius_m: f64,
    /// Translating mass of the inner races of the pair [kg].
    pub inner_race_mass_kg: f64,
    /// Translating mass of the outer races and the damper journal cartridge [kg].
    pub outer_race_mass_kg: f64,
    /// Which spin inertia I_b of the inner-race assembly the dynamics use (Appendix A,
    /// `I_b θ̈_b = F_t R_b − T_d`).
    pub race_spin_inertia: RaceSpinInertia,
    /// I_b of the inner-race assembly as identified from the paper's reference case [kg m²].
    pub assembly_polar_moi_kg_m2: f64,
    /// I_b of the two bare inner rings (plus the balls' share) [kg m²].
    pub bare_ring_polar_moi_kg_m2: f64,
    /// Radial damping of the bearing between the races, C_b [N s/m].
    pub bearing_damping_n_s_per_m: f64,
    /// Axial damping of the bearing between the races, C_ba [N s/m].
    pub bearing_axial_damping_n_s_per_m: f64,
    /// Axial stiffness of the outer-race support, K_sa [N/m].
    pub axial_support_stiffness_n_per_m: f64,
    /// Axial damping of the outer-race support, C_sa [N s/m].
    pub axial_support_damping_n_s_per_m: f64,
}

/// The two readings of the inner-race spin inertia I_b the paper leaves out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RaceSpinInertia {
    /// `assembly_polar_moi_kg_m2`: what the reference case's rub heat implies.
    Assembly,
    /// `bare_ring_polar_moi_kg_m2`: the rings of the bearing alone.
    BareRing,
}

impl CatcherParams {
    /// The spin inertia I_b the dynamics use [kg m²].
    pub fn race_polar_moi_kg_m2(&self) -> f64 {
        match self.race_spin_inertia {
            RaceSpinInertia::Assembly => self.assembly_polar_moi_kg_m2,
            RaceSpinInertia::BareRing => self.bare_ring_polar_moi_kg_m2,
        }
    }
}

/// Which bearing-stiffness model to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BearingModelKind {
    /// Fixed radial and axial stiffness from the config.
    Constant,
    /// Quasi-static Hertzian model of the preloaded DB pair (Section 2.2, Eqs. 4–6), tabulated
    /// against inner-race speed at start-up.
    QuasiStatic,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BearingParams {
    pub model: BearingModelKind,
    /// Axial preload of the duplex pair [N] (Table 2 / Table 4).
    pub preload_n: f64,
    /// Radial stiffness of the pair for the `constant` model [N/m].
    pub radial_stiffness_n_per_m: f64,
    /// Axial stiffness of the pair for the `constant` model [N/m].
    pub axial_stiffness_n_per_m: f64,
    /// Highest inner-race speed of the `quasi_static` table [rev/min]; lookups above it clamp.
    pub table_max_speed_rev_per_min: f64,
    /// Number of speeds in the `quasi_static` table (uniform from 0).
    pub table_points: u32,
    /// Internal geometry and materials of one bearing of the pair (Table 2 and the values the
    /// paper omits).
    pub geometry: crate::model::ball_bearing::BallBearingParams,
}

/// Rotor/catcher contact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParams {
    /// Radial Hertzian contact stiffness K_c of Eq. 2 [N/m^n].
    pub radial_stiffness_n_per_m_pow: f64,
    /// Axial (shoulder/inner-race face) contact stiffness [N/m^n].
    pub axial_stiffness_n_per_m_pow: f64,
    /// Load–deflection exponent n of Eq. 2 (10/9, line contact).
    pub exponent: f64,
    /// Hunt–Crossley damping factor α [s/m] of Eq. 2 (0.08–0.2 for steel, Section 2.1).
    pub hunt_crossley_alpha_s_per_m: f64,
    /// Static friction coefficient μs (Table 4).
    pub mu_static: f64,
    /// Dynamic friction coefficient μd (Table 4).
    pub mu_dynamic: f64,
    /// Effective friction radius of the axial shoulder contact [m].
    pub axial_friction_radius_m: f64,
    /// |relative velocity| below which a new contact starts in the rolling (stick) state [m/s].
    pub stick_band_m_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DamperModelKind {
    /// Closed-form short-bearing (Ocvirk) film with dynamic π-film cavitation.
    ShortBearing,
    /// Finite-element Reynolds film with cavitation (Section 2.2, Eqs. 7–12).
    FiniteElement,
    /// The same finite-element film tabulated at start-up over (ε, squeeze direction, squeeze
    /// over supply pressure) and interpolated ([`crate::model::sfd_table`]): a film update of
    /// fixed cost, for the real-time rig.
    FiniteElementTable,
}

/// Squeeze-film damper with the o-ring in parallel (Table 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SfdParams {
    pub model: DamperModelKind,
    /// Journal radius R_j [m] (Table 2).
    pub journal_radius_m: f64,
    /// Axial length of the journal L_j [m] (Table 2).
    pub length_m: f64,
    /// Radial clearance c_sf [m] (Table 2).
    pub clearance_m: f64,
    /// Oil supply pressure P_a [Pa] (Table 2).
    pub supply_pressure_pa: f64,
    /// Oil dynamic viscosity [Pa s] at the film temperature `viscosity_temperature_c` (Table 4
    /// gives cP, rated at 40 °C; 1 cP = 1e-3 Pa s). The film runs at
    /// μ exp(−β (T_film − viscosity_temperature_c)).
    pub viscosity_pa_s: f64,
    /// Film temperature at which the film has `viscosity_pa_s` [°C]. The bundled config takes the
    /// drop's start (the paper's μ_i, "updated according to the oil temperature increase").
    pub viscosity_temperature_c: f64,
    /// O-ring radial stiffness K_s [N/m] (Table 2).
    pub oring_stiffness_n_per_m: f64,
    /// O-ring radial damping [N s/m].
    pub oring_damping_n_s_per_m: f64,
    /// Eccentricity ratio above which the film force is switched off (Section 3: 0.9).
    pub cutoff_eccentricity: f64,
    /// Stiffness of the journal/housing hard contact beyond the clearance [N/m].
    pub housing_contact_stiffness_n_per_m: f64,
    /// `finite_element`: circumferential divisions of the film mesh (Section 3: 32).
    pub fe_mesh_circumferential: u32,
    /// `finite_element`: axial divisions of the half film (Section 3: 10).
    pub fe_mesh_axial: u32,
    /// `finite_element`: re-assemble and re-factorise the film matrix when the journal has moved
    /// this fraction of the clearance since the last update (Section 3: 0.05).
    pub fe_refactor_fraction: f64,
    /// `finite_element`: what "moved" means for `fe_refactor_fraction`: the journal centre's
    /// displacement (the paper's wording) or the change of |e| (what the matrix depends on,
    /// since the mesh follows the attitude).
    pub fe_refactor_criterion: crate::model::sfd_fe::RefactorCriterion,
    /// `finite_element`: how the cavitated region is found (Section 2.2's back-substitution).
    #[serde(default)]
    pub fe_cavitation_rule: crate::model::sfd_fe::CavitationRule,
    /// `finite_element`: the film force is re-solved at least this often [s]; in between it is
    /// its linearisation in the journal velocity, F₀ + B (v − v₀), taken at the last solve.
    pub fe_update_interval_s: f64,
    /// `finite_element`: … and whenever the journal has moved this fraction of the clearance
    /// since the last solve.
    pub fe_update_displacement_fraction: f64,
    /// `finite_element`: … and whenever the journal's velocity seen from its attitude has changed
    /// by this fraction of its speed at the last solve (0: not used).
    pub fe_update_velocity_fraction: f64,
    /// `finite_element`: a journal slower than this [m/s] at the last solve and now is at rest:
    /// the interval does not apply to it (its held film is exact until it moves).
    pub fe_rest_velocity_m_s: f64,
    /// `finite_element_table`: the table's resolution (defaults if absent).
    #[serde(default)]
    pub fe_table: crate::model::sfd_table::TableGrid,
}

/// Bearing power losses: Palmgren's drag torque (Eqs. 13–14).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossParams {
    /// Palmgren's lubricant factor f0 of Eq. 14 (1.5–5 for grease-packed bearings, Section 2.3).
    pub f0: f64,
    /// Kinematic viscosity ν0 of the lubricant's base oil at operating temperature [cSt].
    pub lubricant_viscosity_cst: f64,
    /// z in Palmgren's load factor f1 = z (P0/C0)^y (Eq. 13).
    pub f1_z: f64,
    /// y in Palmgren's load factor f1 = z (P0/C0)^y (Eq. 13).
    pub f1_y: f64,
    /// Basic static load rating C0 of one bearing [N].
    pub static_load_rating_n: f64,
    /// Axial factor Y0 of the static equivalent load P0 = max(X0 F_r + Y0 F_a, F_r) that sets
    /// Palmgren's f1 (ISO 76; X0 = 0.5 for single-row angular-contact ball bearings).
    pub static_axial_factor: f64,
    /// Speed below which the drag torque is faded smoothly to zero (regularised Coulomb) [rad/s].
    pub regularisation_speed_rad_s: f64,
}

impl HubParams {
    fn validate(&self, prefix: &str) -> Result<(), RangeError> {
        let c = Check::new(prefix);
        c.positive("kt_xx_n_per_m", self.kt_xx_n_per_m)?;
        c.positive("kt_yy_n_per_m", self.kt_yy_n_per_m)?;
        c.finite("kt_xy_n_per_m", self.kt_xy_n_per_m)?;
        c.finite("kt_yx_n_per_m", self.kt_yx_n_per_m)?;
        c.non_negative("ct_x_n_s_per_m", self.ct_x_n_s_per_m)?;
        c.non_negative("ct_y_n_s_per_m", self.ct_y_n_s_per_m)?;
        c.positive("kr_xx_n_m_per_rad", self.kr_xx_n_m_per_rad)?;
        c.positive("kr_yy_n_m_per_rad", self.kr_yy_n_m_per_rad)?;
        c.finite("kr_xy_n_m_per_rad", self.kr_xy_n_m_per_rad)?;
        c.finite("kr_yx_n_m_per_rad", self.kr_yx_n_m_per_rad)?;
        c.non_negative("cr_x_n_m_s_per_rad", self.cr_x_n_m_s_per_rad)?;
        c.non_negative("cr_y_n_m_s_per_rad", self.cr_y_n_m_s_per_rad)?;
        c.positive("axial_stiffness_n_per_m", self.axial_stiffness_n_per_m)?;
        c.non_negative("axial_damping_n_s_per_m", self.axial_damping_n_s_per_m)
    }
}

impl BodyParams {
    /// Range checks; the error names the dotted key under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), RangeError> {
        let c = Check::new(prefix);
        c.positive("mass_kg", self.mass_kg)?;
        c.positive("transverse_moi_kg_m2", self.transverse_moi_kg_m2)?;
        c.positive("polar_moi_kg_m2", self.polar_moi_kg_m2)?;
        c.within(
            "unbalance_eccentricity_m",
            self.unbalance_eccentricity_m,
            0.0,
            1e-3,
            "must be in [0, 1 mm]",
        )?;
        c.finite("unbalance_phase_deg", self.unbalance_phase_deg)?;
        c.within("axial_offset_m", self.axial_offset_m, -2.0, 2.0, "must be in [-2, 2] m")?;
        self.hub.validate(&format!("{prefix}.hub"))
    }
}

impl RotorParams {
    /// The catcher bearings' planes (top, bottom) along Z from the rotor's mass centre, +Z down [m].
    pub fn catcher_planes_m(&self) -> [f64; 2] {
        [-self.top_catcher_offset_m, self.bottom_catcher_offset_m]
    }

    /// The magnetic bearings' (and their probes') planes (top, bottom), +Z down [m].
    pub fn mb_planes_m(&self) -> [f64; 2] {
        [-self.top_mb_offset_m, self.bottom_mb_offset_m]
    }

    /// Range checks; the error names the dotted `rotor.` key.
    pub fn validate(&self) -> Result<(), RangeError> {
        let r = self;
        let c = Check::new("rotor");
        c.positive("mass_kg", r.mass_kg)?;
        c.positive("transverse_moi_kg_m2", r.transverse_moi_kg_m2)?;
        c.positive("polar_moi_kg_m2", r.polar_moi_kg_m2)?;
        c.positive("system_polar_moi_kg_m2", r.system_polar_moi_kg_m2)?;
        c.positive("journal_radius_m", r.journal_radius_m)?;
        c.positive("top_catcher_offset_m", r.top_catcher_offset_m)?;
        c.positive("bottom_catcher_offset_m", r.bottom_catcher_offset_m)?;
        c.positive("top_mb_offset_m", r.top_mb_offset_m)?;
        c.positive("bottom_mb_offset_m", r.bottom_mb_offset_m)?;
        c.positive("mb_radial_gap_m", r.mb_radial_gap_m)?;
        Ok(())
    }
}

impl CatcherParams {
    /// Range checks, and the bore against the rotor journal; the error names the dotted key.
    pub fn validate(&self, rotor: &RotorParams) -> Result<(), RangeError> {
        let (cb, r) = (self, rotor);
        let c = Check::new("catcher");
        c.positive("radial_clearance_m", cb.radial_clearance_m)?;
        c.positive("axial_clearance_m", cb.axial_clearance_m)?;
        c.positive("bore_radius_m", cb.bore_radius_m)?;
        if (cb.bore_radius_m - cb.radial_clearance_m - r.journal_radius_m).abs() > 1e-6 {
            return Err(RangeError {
                key: "rotor.journal_radius_m".into(),
                value: r.journal_radius_m,
                reason: "must equal catcher.bore_radius_m - catcher.radial_clearance_m (to 1 µm)",
            });
        }
        c.positive("inner_race_mass_kg", cb.inner_race_mass_kg)?;
        c.positive("outer_race_mass_kg", cb.outer_race_mass_kg)?;
        c.positive("assembly_polar_moi_kg_m2", cb.assembly_polar_moi_kg_m2)?;
        c.positive("bare_ring_polar_moi_kg_m2", cb.bare_ring_polar_moi_kg_m2)?;
        c.non_negative("bearing_damping_n_s_per_m", cb.bearing_damping_n_s_per_m)?;
        c.non_negative("bearing_axial_damping_n_s_per_m", cb.bearing_axial_damping_n_s_per_m)?;
        c.positive("axial_support_stiffness_n_per_m", cb.axial_support_stiffness_n_per_m)?;
        c.non_negative("axial_support_damping_n_s_per_m", cb.axial_support_damping_n_s_per_m)?;
        Ok(())
    }
}

impl BearingParams {
    /// Range checks; the error names the dotted `bearing.` key.
    pub fn validate(&self) -> Result<(), RangeError> {
        let b = self;
        let c = Check::new("bearing");
        c.non_negative("preload_n", b.preload_n)?;
        c.positive("radial_stiffness_n_per_m", b.radial_stiffness_n_per_m)?;
        c.positive("axial_stiffness_n_per_m", b.axial_stiffness_n_per_m)?;
        c.within(
            "table_max_speed_rev_per_min",
            b.table_max_speed_rev_per_min,
            1000.0,
            200_000.0,
            "must be in [1000, 200000] rev/min",
        )?;
        c.within("table_points", b.table_points as f64, 4.0, 2000.0, "must be in 4..=2000")?;
        b.geometry.validate().map_err(|e| match e {
            crate::model::ball_bearing::BearingError::InvalidParameter { field, value, reason } => {
                RangeError { key: format!("bearing.geometry.{field}"), value, reason }
            }
            _ => RangeError { key: "bearing.geometry".into(), value: f64::NAN, reason: "invalid geometry" },
        })?;
        Ok(())
    }
}

impl ContactParams {
    /// Range checks; the error names the dotted `contact.` key.
    pub fn validate(&self) -> Result<(), RangeError> {
        let k = self;
        let c = Check::new("contact");
        c.positive("radial_stiffness_n_per_m_pow", k.radial_stiffness_n_per_m_pow)?;
        c.positive("axial_stiffness_n_per_m_pow", k.axial_stiffness_n_per_m_pow)?;
        c.within("exponent", k.exponent, 1.0, 2.0, "must be in [1, 2]")?;
        c.within(
            "hunt_crossley_alpha_s_per_m",
            k.hunt_crossley_alpha_s_per_m,
            0.0,
            2.0,
            "must be in [0, 2] s/m",
        )?;
        c.within("mu_static", k.mu_static, 0.0, 2.0, "must be in [0, 2]")?;
        c.within("mu_dynamic", k.mu_dynamic, 0.0, 2.0, "must be in [0, 2]")?;
        if k.mu_dynamic > k.mu_static {
            return Err(RangeError {
                key: "contact.mu_dynamic".into(),
                value: k.mu_dynamic,
                reason: "must not exceed contact.mu_static",
            });
        }
        c.positive("axial_friction_radius_m", k.axial_friction_radius_m)?;
        c.positive("stick_band_m_s", k.stick_band_m_s)?;
        Ok(())
    }
}

impl SfdParams {
    /// Range checks; the error names the dotted `sfd.` key.
    pub fn validate(&self) -> Result<(), RangeError> {
        let s = self;
        let c = Check::new("sfd");
        c.positive("journal_radius_m", s.journal_radius_m)?;
        c.positive("length_m", s.length_m)?;
        c.within("clearance_m", s.clearance_m, 1e-6, 5e-3, "must be in [1 µm, 5 mm]")?;
        c.non_negative("supply_pressure_pa", s.supply_pressure_pa)?;
        c.within("viscosity_pa_s", s.viscosity_pa_s, 0.0, 10.0, "must be in [0, 10] Pa s")?;
        c.within(
            "viscosity_temperature_c",
            s.viscosity_temperature_c,
            -50.0,
            300.0,
            "must be in [-50, 300] °C",
        )?;
        c.positive("oring_stiffness_n_per_m", s.oring_stiffness_n_per_m)?;
        c.non_negative("oring_damping_n_s_per_m", s.oring_damping_n_s_per_m)?;
        c.within("cutoff_eccentricity", s.cutoff_eccentricity, 0.1, 0.99, "must be in [0.1, 0.99]")?;
        c.positive("housing_contact_stiffness_n_per_m", s.housing_contact_stiffness_n_per_m)?;
        c.within(
            "fe_mesh_circumferential",
            s.fe_mesh_circumferential as f64,
            4.0,
            1024.0,
            "must be in 4..=1024",
        )?;
        if s.fe_mesh_circumferential % 2 != 0 {
            return Err(RangeError {
                key: "sfd.fe_mesh_circumferential".into(),
                value: s.fe_mesh_circumferential as f64,
                reason: "must be even (the mesh is mirrored about the max-film line)",
            });
        }
        c.within("fe_mesh_axial", s.fe_mesh_axial as f64, 1.0, 256.0, "must be in 1..=256")?;
        c.within("fe_refactor_fraction", s.fe_refactor_fraction, 0.0, 0.5, "must be in [0, 0.5]")?;
        c.within("fe_update_interval_s", s.fe_update_interval_s, 0.0, 0.01, "must be in [0, 0.01] s")?;
        c.within(
            "fe_update_displacement_fraction",
            s.fe_update_displacement_fraction,
            0.0,
            0.5,
            "must be in [0, 0.5]",
        )?;
        c.within(
            "fe_update_velocity_fraction",
            s.fe_update_velocity_fraction,
            0.0,
            10.0,
            "must be in [0, 10]",
        )?;
        c.within("fe_rest_velocity_m_s", s.fe_rest_velocity_m_s, 0.0, 1e-3, "must be in [0, 1e-3] m/s")?;
        c.within(
            "fe_table.eccentricity_points",
            s.fe_table.eccentricity_points as f64,
            4.0,
            400.0,
            "must be in 4..=400",
        )?;
        c.within(
            "fe_table.direction_points",
            s.fe_table.direction_points as f64,
            8.0,
            720.0,
            "must be in 8..=720",
        )?;
        if s.fe_table.direction_points % 2 != 0 {
            return Err(RangeError {
                key: "sfd.fe_table.direction_points".into(),
                value: s.fe_table.direction_points as f64,
                reason: "must be even (the table is built over half a turn and mirrored)",
            });
        }
        c.within(
            "fe_table.ratio_points_per_decade",
            s.fe_table.ratio_points_per_decade as f64,
            1.0,
            20.0,
            "must be in 1..=20",
        )?;
        Ok(())
    }

    /// The damper's film geometry for the finite-element model.
    pub fn geometry(&self) -> crate::model::sfd_fe::SfdGeometry {
        crate::model::sfd_fe::SfdGeometry {
            radius_m: self.journal_radius_m,
            length_m: self.length_m,
            clearance_m: self.clearance_m,
            supply_pressure_pa: self.supply_pressure_pa,
        }
    }
}

impl LossParams {
    /// Range checks; the error names the dotted `losses.` key.
    pub fn validate(&self) -> Result<(), RangeError> {
        let l = self;
        let c = Check::new("losses");
        c.non_negative("f0", l.f0)?;
        c.positive("lubricant_viscosity_cst", l.lubricant_viscosity_cst)?;
        c.non_negative("f1_z", l.f1_z)?;
        c.non_negative("f1_y", l.f1_y)?;
        c.positive("static_load_rating_n", l.static_load_rating_n)?;
        c.positive("static_axial_factor", l.static_axial_factor)?;
        c.positive("regularisation_speed_rad_s", l.regularisation_speed_rad_s)?;
        Ok(())
    }
}

/// The thermal network's parameters: `thermal` (the `[thermal]` table) plus the geometry it
/// shares with the bearing and the damper.
pub fn thermal_params(
    thermal: &crate::model::thermal::ThermalParams,
    bearing: &BearingParams,
    sfd: &SfdParams,
) -> crate::model::thermal::ThermalParams {
    let g = &bearing.geometry;
    crate::model::thermal::ThermalParams {
        bore_diameter_m: g.bore_diameter_m,
        outside_diameter_m: g.outside_diameter_m,
        width_per_row_m: g.width_m,
        rows: 2,
        balls_per_row: g.balls_per_row as u32,
        ball_diameter_m: g.ball_diameter_m,
        pitch_diameter_m: g.pitch_diameter_m,
        journal_radius_m: sfd.journal_radius_m,
        journal_length_m: sfd.length_m,
        damper_clearance_m: sfd.clearance_m,
        ball_density_kg_per_m3: g.ball_density_kg_per_m3,
        race_poisson_ratio: g.race_poisson_ratio,
        ..thermal.clone()
    }
}

/// Range checks of the thermal network's parameters; the error names the dotted `thermal.` key.
pub fn validate_thermal(thermal: &crate::model::thermal::ThermalParams) -> Result<(), RangeError> {
    thermal.validate().map_err(|e| match e {
        crate::model::thermal::ThermalError::InvalidParameter { field, value, reason } => {
            RangeError { key: format!("thermal.{field}"), value, reason }
        }
        _ => RangeError { key: "thermal".into(), value: f64::NAN, reason: "invalid thermal parameters" },
    })
}

/// Everything the flywheel model reads: its parts, and the surroundings of the drop that the
/// scenario sets.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelParams {
    pub rotor: RotorParams,
    pub motor: BodyParams,
    pub flywheel: BodyParams,
    pub catcher: CatcherParams,
    pub bearing: BearingParams,
    pub contact: ContactParams,
    pub sfd: SfdParams,
    pub losses: LossParams,
    /// The thermal network of each catcher bearing, with the geometry it shares filled in from
    /// `bearing.geometry` and `sfd` ([`thermal_params`]).
    pub thermal: crate::model::thermal::ThermalParams,
    /// Gravitational acceleration [m/s²] (`scenario.gravity_m_s2`).
    pub gravity_m_s2: f64,
    /// X-axis side load from the magnetic bearings on the rotor, F_sl [N] (`scenario.side_load_n`).
    pub side_load_n: f64,
    /// Temperature of every catcher-bearing part at release [°C]: the thermally induced load
    /// grows with the rise above it (`scenario.initial_temperature_c`).
    pub initial_temperature_c: f64,
    /// Ambient temperature [°C] (`scenario.ambient_temperature_c`).
    pub ambient_temperature_c: f64,
}
