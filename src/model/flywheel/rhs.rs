//! The right-hand side: hub forces of the motor and the flywheel, magnetic-bearing and external
//! loads, the axial and radial catcher contacts, the bearings between the races, the outer races'
//! support (o-ring, squeeze film, housing), drag torque, friction, the power quadratures and the
//! thermal networks, assembled into the state derivative.

use super::friction::{solve_small, FRICTION_AXIAL};
use super::kinematics::RadialKinematics;
use super::{acc, amb_axis, ix, AxialState, CatcherState, FlywheelModel, Modes, RadialGeom, N, NQ, NT, TEMP};
use crate::model::contact::{hunt_crossley_force_n, Friction};
use crate::model::damper::FilmModel;
use crate::model::losses;
use crate::model::params::HubParams;
use crate::model::planar_norm;
use crate::model::thermal::HeatInputs;

impl FlywheelModel {
    fn hub(
        h: &HubParams,
        d: [f64; 2],
        dd: [f64; 2],
        rot: [f64; 2],
        drot: [f64; 2],
    ) -> ([f64; 2], [f64; 2], f64, f64) {
        // Force and moment on the body, the damping power, and the skew-stiffness power.
        let f = [
            -(h.kt_xx_n_per_m * d[0] + h.kt_xy_n_per_m * d[1]) - h.ct_x_n_s_per_m * dd[0],
            -(h.kt_yx_n_per_m * d[0] + h.kt_yy_n_per_m * d[1]) - h.ct_y_n_s_per_m * dd[1],
        ];
        let m = [
            -(h.kr_xx_n_m_per_rad * rot[0] + h.kr_xy_n_m_per_rad * rot[1]) - h.cr_x_n_m_s_per_rad * drot[0],
            -(h.kr_yx_n_m_per_rad * rot[0] + h.kr_yy_n_m_per_rad * rot[1]) - h.cr_y_n_m_s_per_rad * drot[1],
        ];
        let damping = h.ct_x_n_s_per_m * dd[0] * dd[0]
            + h.ct_y_n_s_per_m * dd[1] * dd[1]
            + h.cr_x_n_m_s_per_rad * drot[0] * drot[0]
            + h.cr_y_n_m_s_per_rad * drot[1] * drot[1];
        // The skew part of K, s = (K_xy − K_yx)/2, applies −[0 s; −s 0] d and does work.
        let st = 0.5 * (h.kt_xy_n_per_m - h.kt_yx_n_per_m);
        let sr = 0.5 * (h.kr_xy_n_m_per_rad - h.kr_yx_n_m_per_rad);
        let skew =
            (-st * d[1]) * dd[0] + (st * d[0]) * dd[1] + (-sr * rot[1]) * drot[0] + (sr * rot[0]) * drot[1];
        (f, m, damping, skew)
    }

    /// Evaluates the right-hand side; fills `self.diag`.
    pub fn eval(&mut self, t: f64, y: &[f64; N], modes: &Modes, dy: &mut [f64; N]) {
        let v = NQ;
        let rp = &self.p.rotor;
        let cb = &self.p.catcher;
        let ct = &self.p.contact;
        let g_acc = self.p.gravity_m_s2;
        let spin = y[v + ix::PHR];
        let (sin_phi, cos_phi) = crate::model::spin_sin_cos(y[ix::PHR]);

        // Forces and moments on the rotor, summed as we go.
        let mut fr = [0.0_f64; 3];
        let mut mr = [0.0_f64; 2];
        let mut structural = 0.0;
        let mut external = 0.0;
        let mut contact_damping = 0.0;

        dy[..NQ].copy_from_slice(&y[v..v + NQ]);
        for i in 0..NQ {
            dy[v + i] = 0.0;
        }

        // Hubs: motor and flywheel.
        for (bi, (base, body)) in
            [(ix::MOTOR, &self.p.motor), (ix::FLYWHEEL, &self.p.flywheel)].into_iter().enumerate()
        {
            let dz = body.axial_offset_m;
            let d = [y[base] - y[ix::XR] - dz * y[ix::TYR], y[base + 1] - y[ix::YR] + dz * y[ix::TXR]];
            let dd = [
                y[v + base] - y[v + ix::XR] - dz * y[v + ix::TYR],
                y[v + base + 1] - y[v + ix::YR] + dz * y[v + ix::TXR],
            ];
            let rot = [y[base + 3] - y[ix::TXR], y[base + 4] - y[ix::TYR]];
            let drot = [y[v + base + 3] - y[v + ix::TXR], y[v + base + 4] - y[v + ix::TYR]];
            let (f, m, damp, skew) = Self::hub(&body.hub, d, dd, rot, drot);
            let h = &body.hub;
            let dza = y[base + 2] - y[ix::ZR];
            let dzv = y[v + base + 2] - y[v + ix::ZR];
            let fz = -h.axial_stiffness_n_per_m * dza - h.axial_damping_n_s_per_m * dzv;
            structural += damp + h.axial_damping_n_s_per_m * dzv * dzv;
            external += skew;
            // Unbalance: the mass centre runs e ahead of the geometric centre at the spin angle
            // plus the body's phase.
            let [cp, sp] = self.unbalance_phase[bi];
            let fu = body.mass_kg * body.unbalance_eccentricity_m * spin * spin;
            let fux = fu * (cos_phi * cp - sin_phi * sp);
            let fuy = fu * (sin_phi * cp + cos_phi * sp);
            external += fux * y[v + base] + fuy * y[v + base + 1];

            let m_b = body.mass_kg;
            dy[v + base] = (f[0] + fux) / m_b;
            dy[v + base + 1] = (f[1] + fuy) / m_b;
            dy[v + base + 2] = fz / m_b + g_acc;
            let (it, ip) = (body.transverse_moi_kg_m2, body.polar_moi_kg_m2);
            dy[v + base + 3] = (m[0] - ip * spin * y[v + base + 4]) / it;
            dy[v + base + 4] = (m[1] + ip * spin * y[v + base + 3]) / it;

            // Reactions on the rotor, the translational one applied at axial offset dz.
            fr[0] -= f[0];
            fr[1] -= f[1];
            fr[2] -= fz;
            mr[0] += -dz * (-f[1]);
            mr[1] += dz * (-f[0]);
            mr[0] -= m[0];
            mr[1] -= m[1];
        }

        // Magnetic-bearing (external) loads at their planes.
        for j in 0..2 {
            let f = self.loads.mb_force_n[j];
            let z = self.z_mb[j];
            fr[0] += f[0];
            fr[1] += f[1];
            mr[0] += -z * f[1];
            mr[1] += z * f[0];
            let (_, pv) = Self::rotor_point(y, z);
            external += f[0] * pv[0] + f[1] * pv[1];
        }
        fr[2] += self.loads.axial_force_n;
        external += self.loads.axial_force_n * y[v + ix::ZR];
        if let Some(a) = &self.amb {
            for j in 0..2 {
                let z = self.z_mb[j];
                let (pp, pv) = Self::rotor_point(y, z);
                let mut f = [0.0; 2];
                for k in 0..2 {
                    let c = a.coil_current_a[2 * j + k];
                    f[k] = a.laws[0].force_n(c[0], c[1], pp[k]);
                }
                fr[0] += f[0];
                fr[1] += f[1];
                mr[0] += -z * f[1];
                mr[1] += z * f[0];
                external += f[0] * pv[0] + f[1] * pv[1];
            }
            let c = a.coil_current_a[amb_axis::AXIAL];
            let fz = a.laws[1].force_n(c[0], c[1], y[ix::ZR]);
            fr[2] += fz;
            external += fz * y[v + ix::ZR];
        }
        external += self.loads.spin_torque_n_m * spin;
        // Side load F_sl: on the rotor's x axis through its mass centre (Appendix A).
        let f_sl = self.p.side_load_n;
        fr[0] += f_sl;
        external += f_sl * y[v + ix::XR];

        // Axial contact at the bottom catcher bearing (rotor shoulder on the inner-race face).
        let s_a = self.axial_penetration_m(y);
        let sd_a = y[v + ix::ZR] - y[v + ix::ZI2];
        let (f_cz, f_cz_elastic) = if modes.axial_contact {
            hunt_crossley_force_n(
                ct.axial_stiffness_n_per_m_pow,
                ct.exponent,
                ct.hunt_crossley_alpha_s_per_m,
                s_a,
                sd_a,
            )
        } else {
            (0.0, 0.0)
        };
        contact_damping += (f_cz - f_cz_elastic) * sd_a;
        fr[2] -= f_cz;

        // Catcher bearings.
        let mut rub = [0.0_f64; 2];
        let mut drag = [0.0_f64; 2];
        let mut film_power = 0.0;
        // Bearing stiffness and its speed derivative per catcher, looked up once per evaluation.
        let mut k_race = [([0.0; 2], [0.0; 2]); 2];
        for j in 0..2 {
            let RadialKinematics { z, pr, pv, b, bv, dv, delta, n, t: tt, s, v_rel } =
                self.radial_kinematics(y, j);
            let ii = ix::INNER[j];
            let io = ix::OUTER[j];
            self.geom[j] = RadialGeom { z, n, t: tt, delta, dv };
            let sd = n[0] * dv[0] + n[1] * dv[1];
            let w_b = y[v + ix::SPIN[j]];
            let (f_n, f_n_elastic) = if modes.radial_contact[j] {
                hunt_crossley_force_n(
                    ct.radial_stiffness_n_per_m_pow,
                    ct.exponent,
                    ct.hunt_crossley_alpha_s_per_m,
                    s,
                    sd,
                )
            } else {
                (0.0, 0.0)
            };
            contact_damping += (f_n - f_n_elastic) * sd;
            // Normal force: −F_n n on the rotor at plane z, +F_n n on the inner race.
            let (fx, fy) = (-f_n * n[0], -f_n * n[1]);
            fr[0] += fx;
            fr[1] += fy;
            mr[0] += -z * fy;
            mr[1] += z * fx;

            // Bearing between the races.
            let (k, dk) = self.bearing.at_with_speed_derivative(w_b);
            k_race[j] = (k, dk);
            let k_r = k[0];
            let o = [y[io], y[io + 1]];
            let ov = [y[v + io], y[v + io + 1]];
            let dio = [b[0] - o[0], b[1] - o[1]];
            let dvio = [bv[0] - ov[0], bv[1] - ov[1]];
            let c_b = cb.bearing_damping_n_s_per_m;
            let fb = [k_r * dio[0] + c_b * dvio[0], k_r * dio[1] + c_b * dvio[1]];
            structural += c_b * (dvio[0] * dvio[0] + dvio[1] * dvio[1]);
            let bearing_load = k_r * planar_norm(dio[0], dio[1]);

            // Outer race support: o-ring, squeeze film, housing.
            let sf = &self.p.sfd;
            let e = Self::outer_race_eccentricity_m(y, j);
            let mut fs = [
                -sf.oring_stiffness_n_per_m * o[0] - sf.oring_damping_n_s_per_m * ov[0],
                -sf.oring_stiffness_n_per_m * o[1] - sf.oring_damping_n_s_per_m * ov[1],
            ];
            structural += sf.oring_damping_n_s_per_m * (ov[0] * ov[0] + ov[1] * ov[1]);
            let mut film = [0.0; 2];
            let mut fpow = 0.0;
            if modes.film_on[j] {
                let ff = match &self.film {
                    FilmModel::Short(d) => d.force(o[0], o[1], ov[0], ov[1], self.film_viscosity_pa_s(y, j)),
                    FilmModel::FiniteElement(f) => f.force(j, o, ov),
                };
                film = [ff.fx_n, ff.fy_n];
                fpow = ff.power_w;
            }
            fs[0] += film[0];
            fs[1] += film[1];
            if modes.housing_contact[j] && e > 0.0 {
                let pen = e - sf.clearance_m;
                let fh = sf.housing_contact_stiffness_n_per_m * pen.max(0.0);
                fs[0] -= fh * o[0] / e;
                fs[1] -= fh * o[1] / e;
            }
            film_power += fpow;

            // Drag torque: Palmgren's load and viscous terms summed over the pair's two rows.
            // Eq. 13's F_ex per row: the preload with that row's share of the external thrust
            // (the shoulder's F_cz at the bottom; the top pair carries none) and half the radial
            // contact force F_n; Eq. 22 adds the thermally induced load to each row.
            let thrust = if j == 1 { f_cz } else { 0.0 };
            let lp = &self.p.losses;
            let dm = self.p.bearing.geometry.pitch_diameter_m;
            let induced = self.induced_load_n(&Self::temperatures(y, j));
            let t_load = losses::duplex_load_drag_torque_n_m(
                lp,
                dm,
                self.cot_contact_angle,
                self.p.bearing.preload_n,
                thrust,
                f_n,
                induced,
            );
            let t_visc = 2.0 * losses::viscous_drag_torque_n_m(lp, dm, w_b);
            let t_d = (t_load + t_visc) * losses::smooth_sign(w_b, lp.regularisation_speed_rad_s);
            drag[j] = t_d * w_b;

            // Accelerations of the races (friction comes later as increments).
            let mi = cb.inner_race_mass_kg;
            let mo = cb.outer_race_mass_kg;
            dy[v + ii] = (f_n * n[0] - fb[0]) / mi;
            dy[v + ii + 1] = (f_n * n[1] - fb[1]) / mi;
            dy[v + io] = (fb[0] + fs[0]) / mo;
            dy[v + io + 1] = (fb[1] + fs[1]) / mo;
            dy[v + ix::SPIN[j]] = -t_d / self.race_moi_kg_m2;

            self.diag.catcher[j] = CatcherState {
                penetration_m: s,
                penetration_rate_m_s: sd,
                normal_force_n: f_n,
                friction_force_n: 0.0,
                normal: n,
                relative_velocity_m_s: v_rel,
                rub_power_w: 0.0,
                drag_torque_n_m: t_d,
                drag_power_w: drag[j],
                race_speed_rad_s: w_b,
                bearing_radial_load_n: bearing_load,
                induced_load_n: induced,
                support_force_n: fs,
                film_force_n: film,
                film_power_w: fpow,
                eccentricity_ratio: e / sf.clearance_m,
                rotor_position_m: pr,
                rotor_velocity_m_s: pv,
            };
        }

        // Axial bearing and support of the bottom catcher (the top one carries no thrust).
        let k_a = k_race[1].0[1];
        let dzio = y[ix::ZI2] - y[ix::ZO2];
        let dvzio = y[v + ix::ZI2] - y[v + ix::ZO2];
        let f_ba = k_a * dzio + cb.bearing_axial_damping_n_s_per_m * dvzio;
        let f_sa = -cb.axial_support_stiffness_n_per_m * y[ix::ZO2]
            - cb.axial_support_damping_n_s_per_m * y[v + ix::ZO2];
        structural += cb.bearing_axial_damping_n_s_per_m * dvzio * dvzio
            + cb.axial_support_damping_n_s_per_m * y[v + ix::ZO2] * y[v + ix::ZO2];
        dy[v + ix::ZI2] = (f_cz - f_ba) / cb.inner_race_mass_kg;
        dy[v + ix::ZO2] = (f_ba + f_sa) / cb.outer_race_mass_kg;

        // Rotor accelerations (without friction), with the rotor's own gyroscopic moments.
        dy[v + ix::XR] = fr[0] / rp.mass_kg;
        dy[v + ix::YR] = fr[1] / rp.mass_kg;
        dy[v + ix::ZR] = fr[2] / rp.mass_kg + g_acc;
        let (it, ip) = (rp.transverse_moi_kg_m2, rp.polar_moi_kg_m2);
        dy[v + ix::TXR] = (mr[0] - ip * spin * y[v + ix::TYR]) / it;
        dy[v + ix::TYR] = (mr[1] + ip * spin * y[v + ix::TXR]) / it;
        // The spin: the motor's torque here, the contacts' friction below as increments.
        dy[v + ix::PHR] = self.loads.spin_torque_n_m / rp.system_polar_moi_kg_m2;

        // Friction: slip forces first, then the rolling forces that keep the rolling contacts'
        // relative tangential accelerations at zero.
        let in_contact = [modes.radial_contact[0], modes.radial_contact[1], modes.axial_contact];
        let friction = [modes.radial_friction[0], modes.radial_friction[1], modes.axial_friction];
        let normal = [self.diag.catcher[0].normal_force_n, self.diag.catcher[1].normal_force_n, f_cz];
        let mut ft = [0.0_f64; 3];
        let mut stick = [false; 3];
        for k in 0..3 {
            if !in_contact[k] {
                continue;
            }
            match friction[k] {
                Friction::Slip(dir) => {
                    ft[k] = ct.mu_dynamic * normal[k] * dir as f64;
                    let acc = &mut dy[v..v + NQ];
                    self.add_friction(k, ft[k], acc);
                }
                Friction::Stick => stick[k] = true,
            }
        }
        let ns = stick.iter().filter(|s| **s).count();
        if ns > 0 {
            let mut idx = [0usize; 3];
            let mut m = 0;
            for k in 0..3 {
                if stick[k] {
                    idx[m] = k;
                    m += 1;
                }
            }
            let mut w = [[0.0_f64; 3]; 3];
            let mut rhs = [0.0_f64; 3];
            let mut unit = [0.0_f64; NQ];
            for (cj, &j) in idx[..ns].iter().enumerate() {
                unit.fill(0.0);
                self.add_friction(j, 1.0, &mut unit);
                for (ck, &k) in idx[..ns].iter().enumerate() {
                    w[ck][cj] = self.rel_accel_linear(k, &unit);
                }
            }
            for (ck, &k) in idx[..ns].iter().enumerate() {
                rhs[ck] = -(self.rel_accel_velocity_term(k) + self.rel_accel_linear(k, &dy[v..v + NQ]));
            }
            let sol = solve_small(&mut w, &mut rhs, ns);
            for (c, &k) in idx[..ns].iter().enumerate() {
                ft[k] = sol[c];
                let acc = &mut dy[v..v + NQ];
                self.add_friction(k, ft[k], acc);
            }
        }

        // Rub power F_t V_rel (Eq. 15) and bookkeeping.
        for j in 0..2 {
            self.diag.catcher[j].friction_force_n = ft[j];
            rub[j] = ft[j] * self.diag.catcher[j].relative_velocity_m_s;
        }
        let v_rel_a = self.axial_relative_velocity_m_s(y);
        let rub_a = ft[FRICTION_AXIAL] * v_rel_a;
        self.diag.catcher[0].rub_power_w = rub[0];
        self.diag.catcher[1].rub_power_w = rub[1];

        dy[acc::RUB[0]] = rub[0];
        dy[acc::RUB[1]] = rub[1];
        dy[acc::AXIAL_RUB] = rub_a;
        dy[acc::DRAG[0]] = drag[0];
        dy[acc::DRAG[1]] = drag[1];
        dy[acc::IMPULSE[0]] = self.diag.catcher[0].normal_force_n;
        dy[acc::IMPULSE[1]] = self.diag.catcher[1].normal_force_n;
        dy[acc::FILM] = film_power;
        dy[acc::CONTACT_DAMPING] = contact_damping;
        dy[acc::STRUCTURAL_DAMPING] = structural;
        // A speed-dependent bearing stiffness changes the elastic energy ½ k(ω_b) δ² at the rate
        // ½ (dk/dω) ω̇_b δ² with no force doing that work: book it as external work.
        if self.bearing_speed_dependent {
            for j in 0..2 {
                let (ii, io) = (ix::INNER[j], ix::OUTER[j]);
                let dk = k_race[j].1;
                let d2 = (y[ii] - y[io]).powi(2) + (y[ii + 1] - y[io + 1]).powi(2);
                let mut e = 0.5 * dk[0] * d2;
                if j == 1 {
                    e += 0.5 * dk[1] * (y[ix::ZI2] - y[ix::ZO2]).powi(2);
                }
                external += e * dy[v + ix::SPIN[j]];
            }
        }
        dy[acc::EXTERNAL_WORK] = external;
        dy[acc::AXIAL_IMPULSE] = f_cz;

        // Thermal networks: rub heat (radial, and the axial face at the bottom), drag and film
        // dissipation in; free convection out.
        let ambient = self.p.ambient_temperature_c;
        let mut convected = 0.0;
        for j in 0..2 {
            let temps = Self::temperatures(y, j);
            // The bottom race's face friction heats the same two nodes as its bore's rub.
            let face = if j == 1 { rub_a } else { 0.0 };
            let inputs = HeatInputs {
                rub_power_w: self.diag.catcher[j].rub_power_w + face,
                drag_power_w: drag[j],
                damper_power_w: self.diag.catcher[j].film_power_w,
            };
            let touching = modes.radial_contact[j] || (j == 1 && modes.axial_contact);
            let mut dt = [0.0; NT];
            convected += self.thermal.derivatives(&temps, ambient, &inputs, touching, &mut dt);
            dy[TEMP[j]..TEMP[j] + NT].copy_from_slice(&dt);
        }
        dy[acc::CONVECTED] = convected;

        // The catcher states were written in place; the rest of the by-products now.
        self.diag.time_s = t;
        self.diag.rotor_speed_rad_s = spin;
        self.diag.axial = AxialState {
            penetration_m: s_a,
            penetration_rate_m_s: sd_a,
            force_n: f_cz,
            friction_force_n: ft[FRICTION_AXIAL],
            relative_velocity_m_s: v_rel_a,
            rub_power_w: rub_a,
        };
    }
}
