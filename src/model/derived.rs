//! Derived quantities (docs/model.md §2): kinematic ratios, shaft stiffnesses, inertias and Hertz
//! contact stiffnesses, all in f64.

use super::params::Params;
use crate::error::Result;
use serde::Serialize;
use std::f64::consts::PI;

/// Every quantity the state equations use, computed once from validated [`Params`].
#[derive(Debug, Clone, Serialize)]
pub struct Derived {
    /// Rollers N.
    pub rollers: usize,
    /// Threads per roller and interface n.
    pub threads: usize,
    /// Diameter ratio t = d_S / d_R.
    pub t: f64,
    /// Lead L = n_S p, m.
    pub lead: f64,
    /// Axial travel per radian of screw a = L / (2π), m/rad.
    pub a: f64,
    /// Screw helix angle λ_S, rad.
    pub lambda_s: f64,
    /// Roller helix angle λ_R, rad.
    pub lambda_r: f64,
    /// Flank half-angle β, rad.
    pub beta: f64,
    /// Roller revolution ratio ω_e / ω_S.
    pub revolution_ratio: f64,
    /// Roller spin ratio ω_R / ω_S.
    pub spin_ratio: f64,
    /// Shear modulus G, Pa.
    pub shear_modulus: f64,
    /// Torsional stiffness of the screw K1, N·m/rad.
    pub k1: f64,
    /// Axial stiffness of the screw K2, N/m.
    pub k2: f64,
    /// Screw mass m_S, kg.
    pub m_s: f64,
    /// Screw inertia J_S, kg·m².
    pub j_s: f64,
    /// Roller mass m_R, kg.
    pub m_r: f64,
    /// Roller inertia J_R, kg·m².
    pub j_r: f64,
    /// Carrier inertia J_C, kg·m².
    pub j_c: f64,
    /// Nut mass including payload m_N, kg.
    pub m_n: f64,
    /// Roller-centre radius r_c = (d_S + d_R)/2, m.
    pub r_c: f64,
    /// Equivalent screw inertia with roller spin and revolution reflected J_eq, kg·m².
    pub j_eq: f64,
    /// Torsional damping c1, N·m·s/rad.
    pub c1: f64,
    /// Axial damping c2, N·s/m.
    pub c2: f64,
    /// Rolling lever ρ_roll, m.
    pub rho_roll: f64,
    /// Slide-roll ratio s in use.
    pub slide_roll_ratio: f64,
    /// Sliding lever s d_S / 2: sliding speed per rad/s of screw, m/rad.
    pub slide_lever: f64,
    /// Roller flank radius R_r, m.
    pub flank_radius: f64,
    /// Effective modulus E* = E / (2(1−ν²)), Pa.
    pub e_star: f64,
    /// Hertz normal stiffness of the screw–roller contact, N/m^1.5.
    pub kn_sr: f64,
    /// Hertz normal stiffness of the roller–nut contact, N/m^1.5.
    pub kn_rn: f64,
    /// Axial flank stiffness K_SR, N/m^1.5.
    pub k_sr: f64,
    /// Axial flank stiffness K_RN, N/m^1.5.
    pub k_rn: f64,
    /// Normal-force projection cos β cos λ_S of the screw–roller flank.
    pub cos_sr: f64,
    /// Normal-force projection cos β cos λ_R of the roller–nut flank.
    pub cos_rn: f64,
}

impl Derived {
    /// Validates `p` and computes every derived quantity.
    pub fn new(p: &Params) -> Result<Self> {
        p.validate()?;
        let t = p.screw_diameter / p.roller_diameter;
        let lead = p.screw_starts as f64 * p.pitch;
        let a = lead / (2.0 * PI);
        let lambda_s = (lead / (PI * p.screw_diameter)).atan();
        let lambda_r = (p.roller_starts as f64 * p.pitch / (PI * p.roller_diameter)).atan();
        let beta = p.flank_angle.to_radians();
        let revolution_ratio = t / (2.0 * (t + 1.0));
        let spin_ratio = t * (t + 2.0) / (2.0 * (t + 1.0));
        let shear_modulus = p.youngs_modulus / (2.0 * (1.0 + p.poisson_ratio));
        let d_s = p.screw_diameter;
        let k1 = PI * shear_modulus * d_s.powi(4) / (32.0 * p.screw_length);
        let k2 = PI * d_s * d_s * p.youngs_modulus / (4.0 * p.screw_length);
        let m_s = p
            .screw_mass
            .unwrap_or(p.density * PI * d_s * d_s * p.screw_length / 4.0);
        let j_s = p.screw_inertia.unwrap_or(m_s * d_s * d_s / 8.0);
        let d_r = p.roller_diameter;
        let m_r = p
            .roller_mass
            .unwrap_or(p.density * PI * d_r * d_r * p.roller_length / 4.0);
        let j_r = p.roller_inertia.unwrap_or(m_r * d_r * d_r / 8.0);
        let m_n = p.nut_mass.unwrap_or(
            p.density * PI * (p.nut_outer_diameter.powi(2) - p.nut_diameter.powi(2)) * p.nut_length
                / 4.0,
        ) + p.payload_mass;
        let n_r = p.rollers as f64;
        let r_c = (d_s + d_r) / 2.0;
        let j_eq = j_s
            + n_r * j_r * spin_ratio * spin_ratio
            + (n_r * m_r * r_c * r_c + p.carrier_inertia) * revolution_ratio * revolution_ratio;
        let c1 = 2.0 * p.torsion_damping_ratio * (k1 * j_eq).sqrt();
        let c2 = 2.0 * p.axial_damping_ratio * (k2 * m_s).sqrt();
        let rho_roll = (d_s / 2.0) * (t + 2.0) / (2.0 * (t + 1.0));
        let slide_roll_ratio = p.slide_roll_ratio.unwrap_or(lambda_s.tan());
        let slide_lever = slide_roll_ratio * d_s / 2.0;

        let flank_radius = (d_r / 2.0) / beta.sin();
        let sum_sr = 2.0 / flank_radius + beta.sin() / (d_s / 2.0);
        let sum_rn = 2.0 / flank_radius - beta.sin() / (p.nut_diameter / 2.0);
        let e_star = p.youngs_modulus / (2.0 * (1.0 - p.poisson_ratio * p.poisson_ratio));
        let kn = |sum: f64| (4.0 / 3.0) * e_star * (2.0 / sum).sqrt();
        let kn_sr = kn(sum_sr);
        let kn_rn = kn(sum_rn);
        let cos_sr = beta.cos() * lambda_s.cos();
        let cos_rn = beta.cos() * lambda_r.cos();
        let k_sr = p.stiffness_sr.unwrap_or(kn_sr * cos_sr.powf(2.5));
        let k_rn = p.stiffness_rn.unwrap_or(kn_rn * cos_rn.powf(2.5));

        Ok(Derived {
            rollers: p.rollers as usize,
            threads: p.threads as usize,
            t,
            lead,
            a,
            lambda_s,
            lambda_r,
            beta,
            revolution_ratio,
            spin_ratio,
            shear_modulus,
            k1,
            k2,
            m_s,
            j_s,
            m_r,
            j_r,
            j_c: p.carrier_inertia,
            m_n,
            r_c,
            j_eq,
            c1,
            c2,
            rho_roll,
            slide_roll_ratio,
            slide_lever,
            flank_radius,
            e_star,
            kn_sr,
            kn_rn,
            k_sr,
            k_rn,
            cos_sr,
            cos_rn,
        })
    }

    /// Kinematic nut velocity a ω_S for a screw speed `omega`, m/s.
    pub fn v_kin(&self, omega: f64) -> f64 {
        self.a * omega
    }

    /// Flank deflection δ at which one flank of stiffness `k` carries `force`, m.
    pub fn flank_deflection(k: f64, force: f64) -> f64 {
        (force / k).powf(2.0 / 3.0)
    }

    /// Every derived quantity as (name, value, unit), for `prsm info --model`.
    pub fn table(&self) -> Vec<(&'static str, f64, &'static str)> {
        vec![
            ("t = d_S/d_R", self.t, "-"),
            ("lead L", self.lead, "m"),
            ("a = L/(2 pi)", self.a, "m/rad"),
            ("helix angle lambda_S", self.lambda_s.to_degrees(), "deg"),
            ("helix angle lambda_R", self.lambda_r.to_degrees(), "deg"),
            ("revolution ratio w_e/w_S", self.revolution_ratio, "-"),
            ("spin ratio w_R/w_S", self.spin_ratio, "-"),
            ("shear modulus G", self.shear_modulus, "Pa"),
            ("torsional stiffness K1", self.k1, "N*m/rad"),
            ("axial stiffness K2", self.k2, "N/m"),
            ("screw mass m_S", self.m_s, "kg"),
            ("screw inertia J_S", self.j_s, "kg*m^2"),
            ("roller mass m_R", self.m_r, "kg"),
            ("roller inertia J_R", self.j_r, "kg*m^2"),
            ("carrier inertia J_C", self.j_c, "kg*m^2"),
            ("nut mass m_N (with payload)", self.m_n, "kg"),
            ("roller-centre radius r_c", self.r_c, "m"),
            ("equivalent inertia J_eq", self.j_eq, "kg*m^2"),
            ("torsional damping c1", self.c1, "N*m*s/rad"),
            ("axial damping c2", self.c2, "N*s/m"),
            ("rolling lever rho_roll", self.rho_roll, "m"),
            ("slide-roll ratio s", self.slide_roll_ratio, "-"),
            ("sliding lever s*d_S/2", self.slide_lever, "m/rad"),
            ("roller flank radius R_r", self.flank_radius, "m"),
            ("effective modulus E*", self.e_star, "Pa"),
            ("Hertz normal stiffness SR", self.kn_sr, "N/m^1.5"),
            ("Hertz normal stiffness RN", self.kn_rn, "N/m^1.5"),
            ("axial flank stiffness K_SR", self.k_sr, "N/m^1.5"),
            ("axial flank stiffness K_RN", self.k_rn, "N/m^1.5"),
            ("cos(beta) cos(lambda_S)", self.cos_sr, "-"),
            ("cos(beta) cos(lambda_R)", self.cos_rn, "-"),
        ]
    }
}
