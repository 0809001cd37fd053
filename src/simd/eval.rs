//! One right-hand side of the lane engines at given states, for the parity tests: what the
//! GPU's debug entry point (`GpuEngine::eval_rhs`) is for the kernel.

use super::engine::lane_rhs;
use super::isa::Isa;
use super::lanes::Lanes;
use super::pack::lanes_of;
use crate::batch::Precision;
use crate::error::Result;
use crate::model::{Aux, Drive, Real};
use crate::simulate::Instance;

/// dy and the auxiliary outputs of one evaluation, widened to f64.
#[derive(Debug, Clone)]
pub struct LaneRhs {
    /// dy in the instance's layout.
    pub dy: Vec<f64>,
    /// The auxiliary outputs.
    pub aux: Aux<f64>,
}

/// The lane engine's right-hand side (`precision`, instruction set `isa` where this CPU has
/// it) at state `y` under drive `d`, for each item. Each item fills every lane of one vector.
pub fn eval_rhs(
    precision: Precision,
    isa: Isa,
    items: &[(&Instance, Vec<f64>, Drive<f64>)],
) -> Result<Vec<LaneRhs>> {
    items
        .iter()
        .map(|(inst, y, d)| with_lanes!(precision, isa, V => one::<V>(inst, y, d)))
        .collect()
}

fn one<V: Lanes>(inst: &Instance, y: &[f64], d: &Drive<f64>) -> Result<LaneRhs> {
    assert!(
        V::supported(),
        "lane type built on a CPU without its instructions"
    );
    let plant = lanes_of::<V>(&inst.plant::<V::Scalar>()?);
    let yv: Vec<V> = y.iter().map(|&v| V::c(v)).collect();
    let dv = Drive {
        omega_in: V::c(d.omega_in),
        load: V::c(d.load),
        window: V::c(d.window),
    };
    let mut dy = vec![V::zero(); y.len()];
    let a = lane_rhs(inst.interferes(), &plant, &dv, &yv, &mut dy);
    let w = |v: V| v.lane(0).f64();
    Ok(LaneRhs {
        dy: dy.into_iter().map(w).collect(),
        aux: Aux {
            friction: w(a.friction),
            input_torque: w(a.input_torque),
            force_sr: w(a.force_sr),
            force_rn: w(a.force_rn),
            penetration_sr: w(a.penetration_sr),
            penetration_rn: w(a.penetration_rn),
            power_in: w(a.power_in),
        },
    })
}
