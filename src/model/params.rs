//! Model parameters (docs/model.md §1): every key of the spec's `[model]` table, its default and unit,
//! and the validation rules.

use crate::error::{PrsmError, Result};
use serde::Serialize;

/// Most rollers one instance may have; the GPU kernel's private arrays are sized by it (the
/// WGSL `MAX_ROLLERS` is generated from this constant by src/gpu/shader.rs).
pub const MAX_ROLLERS: u32 = 16;
/// Most engaged threads per roller and interface (the WGSL `MAX_THREADS` is generated from it).
pub const MAX_THREADS: u32 = 64;

/// Relative tolerance of the geometric rule d_N = d_S + 2 d_R and of t being integral (docs/model.md §1).
const GEOMETRY_RTOL: f64 = 1e-9;

macro_rules! param_type {
    (F) => { f64 };
    (U) => { u32 };
    (O) => { Option<f64> };
}

macro_rules! params {
    ($( $(#[doc = $doc:literal])* $name:ident : $kind:ident = $default:expr, $unit:literal; )*) => {
        /// All parameters of one mechanism, SI units (the flank angle in degrees).
        /// `Option` fields are derived from the geometry when `None` (docs/model.md §1–§2).
        #[derive(Debug, Clone, PartialEq, Serialize)]
        pub struct Params {
            $( $(#[doc = $doc])* pub $name: param_type!($kind), )*
        }

        impl Default for Params {
            fn default() -> Self {
                Params { $( $name: $default, )* }
            }
        }

        /// Description of one `[model]` key, for docs and `prsm info`.
        #[derive(Debug, Clone, Copy)]
        pub struct ParamInfo {
            /// Key as written in the spec.
            pub key: &'static str,
            /// Unit, `-` for dimensionless.
            pub unit: &'static str,
            /// True for integer parameters.
            pub integer: bool,
            /// True when the default is derived from other parameters.
            pub derived_default: bool,
        }

        /// Every `[model]` key, in the order of docs/model.md §1.
        pub const PARAMS: &[ParamInfo] = &[
            $( ParamInfo {
                key: stringify!($name),
                unit: $unit,
                integer: params!(@is_int $kind),
                derived_default: params!(@is_opt $kind),
            }, )*
        ];

        impl Params {
            /// Sets a parameter by its spec key. Integers must be integral; the value is checked
            /// by [`Params::validate`], not here.
            pub fn set(&mut self, key: &str, value: f64) -> Result<()> {
                match key {
                    $( stringify!($name) => { params!(@set self.$name, $kind, key, value); Ok(()) } )*
                    _ => Err(unknown_key("model", key, PARAMS.iter().map(|p| p.key))),
                }
            }

            /// Reads a parameter by its spec key; `None` for a derived default left unset.
            pub fn get(&self, key: &str) -> Option<f64> {
                match key {
                    $( stringify!($name) => params!(@get self.$name, $kind), )*
                    _ => None,
                }
            }
        }
    };
    (@is_int U) => { true };
    (@is_int $k:ident) => { false };
    (@is_opt O) => { true };
    (@is_opt $k:ident) => { false };
    (@set $f:expr, F, $key:expr, $v:expr) => { $f = $v };
    (@set $f:expr, O, $key:expr, $v:expr) => { $f = Some($v) };
    (@set $f:expr, U, $key:expr, $v:expr) => {
        if !($v.is_finite() && $v.fract() == 0.0 && $v >= 0.0 && $v <= u32::MAX as f64) {
            return Err(PrsmError::invalid(format!("model.{}", $key), "must be a non-negative integer", $v));
        }
        $f = $v as u32
    };
    (@get $f:expr, F) => { Some($f) };
    (@get $f:expr, O) => { $f };
    (@get $f:expr, U) => { Some($f as f64) };
}

params! {
    /// Screw pitch diameter d_S, m. Default 19.5e-3.
    screw_diameter: F = 19.5e-3, "m";
    /// Roller pitch diameter d_R, m. Default 6.5e-3.
    roller_diameter: F = 6.5e-3, "m";
    /// Nut pitch diameter d_N, m; must equal d_S + 2 d_R. Default 32.5e-3.
    nut_diameter: F = 32.5e-3, "m";
    /// Thread pitch p, m. Default 2e-3.
    pitch: F = 2e-3, "m";
    /// Screw starts n_S. Default 5.
    screw_starts: U = 5, "-";
    /// Roller starts n_R. Default 1.
    roller_starts: U = 1, "-";
    /// Nut starts n_N. Default 5.
    nut_starts: U = 5, "-";
    /// Engaged threads per roller and interface, n. Default 20.
    threads: U = 20, "-";
    /// Number of rollers N. Default 5.
    rollers: U = 5, "-";
    /// Flank half-angle β, degrees (90° included angle). Default 45.
    flank_angle: F = 45.0, "deg";
    /// Effective screw length l (for K1, K2 and the screw mass), m. Default 0.2.
    screw_length: F = 0.2, "m";
    /// Roller length l_R, m. Default 0.045.
    roller_length: F = 0.045, "m";
    /// Nut outer diameter D_N, m. Default 0.048.
    nut_outer_diameter: F = 0.048, "m";
    /// Nut length l_N, m. Default 0.05.
    nut_length: F = 0.05, "m";
    /// Young's modulus E, Pa. Default 206e9.
    youngs_modulus: F = 206e9, "Pa";
    /// Poisson's ratio ν. Default 0.3.
    poisson_ratio: F = 0.3, "-";
    /// Density ρ, kg/m³. Default 7850.
    density: F = 7850.0, "kg/m^3";
    /// Payload carried by the nut, kg. Default 0.
    payload_mass: F = 0.0, "kg";
    /// Screw mass m_S, kg. Default ρ π d_S² l / 4.
    screw_mass: O = None, "kg";
    /// Screw polar inertia J_S, kg·m². Default m_S d_S² / 8.
    screw_inertia: O = None, "kg*m^2";
    /// Roller mass m_R, kg. Default ρ π d_R² l_R / 4.
    roller_mass: O = None, "kg";
    /// Roller polar inertia J_R, kg·m². Default m_R d_R² / 8.
    roller_inertia: O = None, "kg*m^2";
    /// Carrier (cage) inertia J_C about the screw axis, kg·m². Default 0.
    carrier_inertia: F = 0.0, "kg*m^2";
    /// Nut mass m_N without payload, kg. Default ρ π (D_N² − d_N²) l_N / 4.
    nut_mass: O = None, "kg";
    /// Axial Hertz stiffness of one screw–roller flank K_SR, N/m^1.5. Default from Hertz (docs/model.md §2).
    stiffness_sr: O = None, "N/m^1.5";
    /// Axial Hertz stiffness of one roller–nut flank K_RN, N/m^1.5. Default from Hertz (docs/model.md §2).
    stiffness_rn: O = None, "N/m^1.5";
    /// Damping of one screw–roller flank c_SR, N·s/m. Default 10.
    damping_sr: F = 10.0, "N*s/m";
    /// Damping of one roller–nut flank c_RN, N·s/m. Default 10.
    damping_rn: F = 10.0, "N*s/m";
    /// Torsional damping ratio ζ_1 of the screw shaft. Default 0.02.
    torsion_damping_ratio: F = 0.02, "-";
    /// Axial damping ratio ζ_2 of the screw shaft. Default 0.02.
    axial_damping_ratio: F = 0.02, "-";
    /// Unilateral thread clearance b, m. Default 0.02e-3.
    clearance: F = 0.02e-3, "m";
    /// Standard deviation of the machining error S_d, m. Default 0.
    error_sd: F = 0.0, "m";
    /// Coulomb (dynamic) friction coefficient μ_c. Default 0.3.
    friction_coulomb: F = 0.3, "-";
    /// Static friction coefficient μ_s. Default 0.5.
    friction_static: F = 0.5, "-";
    /// Stribeck velocity v_s, m/s. Default 1e-3.
    stribeck_velocity: F = 1e-3, "m/s";
    /// LuGre bristle stiffness k0, N/m. Default 1e5.
    bristle_stiffness: F = 1e5, "N/m";
    /// LuGre bristle damping k1, N·s/m. Default √1e5.
    bristle_damping: F = 316.227_766_016_837_94, "N*s/m";
    /// LuGre viscous coefficient k2, N·s/m. Default 0.4.
    viscous_friction: F = 0.4, "N*s/m";
    /// Rolling friction coefficient μ_r (an assumption: the seed gives none). Default 0.002.
    rolling_friction: F = 0.002, "-";
    /// Slide-roll ratio s. Default tan λ_S.
    slide_roll_ratio: O = None, "-";
    /// Normal-force floor F_n,min of the LuGre g function, N. Default 1.
    normal_force_floor: F = 1.0, "N";
    /// Rolling-sign regularisation ω_ε, rad/s. Default 1.
    rolling_sign_eps: F = 1.0, "rad/s";
}

/// Error for a key that is not in `valid`, suggesting the nearest valid key.
pub fn unknown_key<'a>(
    section: &str,
    key: &str,
    valid: impl Iterator<Item = &'a str>,
) -> PrsmError {
    let rule = format!("unknown key{}", crate::suggest::did_you_mean(key, valid));
    PrsmError::invalid(format!("{section}.{key}"), rule, "")
}

fn rule(key: &str, rule: &str, value: f64) -> PrsmError {
    PrsmError::invalid(format!("model.{key}"), rule, value)
}

impl Params {
    /// Checks every rule of docs/model.md §1; the first broken rule is returned, naming the parameter.
    pub fn validate(&self) -> Result<()> {
        for p in PARAMS {
            if let Some(v) = self.get(p.key) {
                if !v.is_finite() {
                    return Err(rule(p.key, "must be finite", v));
                }
            }
        }
        let positive = [
            ("screw_diameter", self.screw_diameter),
            ("roller_diameter", self.roller_diameter),
            ("nut_diameter", self.nut_diameter),
            ("pitch", self.pitch),
            ("screw_length", self.screw_length),
            ("roller_length", self.roller_length),
            ("nut_outer_diameter", self.nut_outer_diameter),
            ("nut_length", self.nut_length),
            ("youngs_modulus", self.youngs_modulus),
            ("density", self.density),
            ("bristle_stiffness", self.bristle_stiffness),
            ("stribeck_velocity", self.stribeck_velocity),
            ("normal_force_floor", self.normal_force_floor),
            ("rolling_sign_eps", self.rolling_sign_eps),
        ];
        for (k, v) in positive {
            if v <= 0.0 {
                return Err(rule(k, "must be > 0", v));
            }
        }
        let optional_positive = [
            ("screw_mass", self.screw_mass),
            ("screw_inertia", self.screw_inertia),
            ("roller_mass", self.roller_mass),
            ("roller_inertia", self.roller_inertia),
            ("nut_mass", self.nut_mass),
            ("stiffness_sr", self.stiffness_sr),
            ("stiffness_rn", self.stiffness_rn),
        ];
        for (k, v) in optional_positive {
            if let Some(v) = v {
                if v <= 0.0 {
                    return Err(rule(k, "must be > 0", v));
                }
            }
        }
        let non_negative = [
            ("payload_mass", self.payload_mass),
            ("carrier_inertia", self.carrier_inertia),
            ("damping_sr", self.damping_sr),
            ("damping_rn", self.damping_rn),
            ("torsion_damping_ratio", self.torsion_damping_ratio),
            ("axial_damping_ratio", self.axial_damping_ratio),
            ("clearance", self.clearance),
            ("error_sd", self.error_sd),
            ("bristle_damping", self.bristle_damping),
            ("viscous_friction", self.viscous_friction),
            ("rolling_friction", self.rolling_friction),
        ];
        for (k, v) in non_negative {
            if v < 0.0 {
                return Err(rule(k, "must be >= 0", v));
            }
        }
        if let Some(s) = self.slide_roll_ratio {
            if s < 0.0 {
                return Err(rule("slide_roll_ratio", "must be >= 0", s));
            }
        }
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(rule(
                "poisson_ratio",
                "must lie in (-1, 0.5)",
                self.poisson_ratio,
            ));
        }
        if !(self.flank_angle > 0.0 && self.flank_angle < 90.0) {
            return Err(rule(
                "flank_angle",
                "must lie in (0, 90) degrees",
                self.flank_angle,
            ));
        }
        if self.nut_outer_diameter <= self.nut_diameter {
            return Err(rule(
                "nut_outer_diameter",
                &format!("must exceed nut_diameter = {}", self.nut_diameter),
                self.nut_outer_diameter,
            ));
        }
        let d_n = self.screw_diameter + 2.0 * self.roller_diameter;
        if ((self.nut_diameter - d_n) / d_n).abs() > GEOMETRY_RTOL {
            return Err(rule(
                "nut_diameter",
                &format!(
                    "must equal screw_diameter + 2 roller_diameter = {d_n} (within 1e-9 relative)"
                ),
                self.nut_diameter,
            ));
        }
        if self.roller_starts == 1 {
            let t = self.screw_diameter / self.roller_diameter;
            if (t - t.round()).abs() > GEOMETRY_RTOL * t {
                return Err(rule(
                    "roller_diameter",
                    &format!("with roller_starts = 1, t = screw_diameter / roller_diameter = {t} must be an integer"),
                    self.roller_diameter,
                ));
            }
            let starts = t.round() + 2.0;
            if self.screw_starts as f64 != starts {
                return Err(rule(
                    "screw_starts",
                    &format!("with roller_starts = 1 must equal t + 2 = {starts}"),
                    self.screw_starts as f64,
                ));
            }
            if self.nut_starts as f64 != starts {
                return Err(rule(
                    "nut_starts",
                    &format!("with roller_starts = 1 must equal t + 2 = {starts}"),
                    self.nut_starts as f64,
                ));
            }
        }
        for (k, v) in [
            ("screw_starts", self.screw_starts),
            ("roller_starts", self.roller_starts),
            ("nut_starts", self.nut_starts),
        ] {
            if v < 1 {
                return Err(rule(k, "must be >= 1", v as f64));
            }
        }
        if !(1..=MAX_THREADS).contains(&self.threads) {
            return Err(rule(
                "threads",
                &format!("must lie in 1..={MAX_THREADS} (the engine's compiled maximum)"),
                self.threads as f64,
            ));
        }
        if !(1..=MAX_ROLLERS).contains(&self.rollers) {
            return Err(rule(
                "rollers",
                &format!("must lie in 1..={MAX_ROLLERS} (the engine's compiled maximum)"),
                self.rollers as f64,
            ));
        }
        if self.friction_coulomb <= 0.0 {
            return Err(rule(
                "friction_coulomb",
                "must be > 0",
                self.friction_coulomb,
            ));
        }
        if self.friction_static < self.friction_coulomb {
            return Err(rule(
                "friction_static",
                &format!("must be >= friction_coulomb = {}", self.friction_coulomb),
                self.friction_static,
            ));
        }
        Ok(())
    }
}
