//! The debug entry point `eval_rhs`: one right-hand side per item on the GPU, for the parity
//! tests against the CPU's `rhs`. Its input and output order are the [`EvalInput`] and
//! [`EvalOutput`] tables, from which the WGSL constants are generated too.

use super::buffers::{BufferSet, BufferSizes, ReadSizes};
use super::context::{Entry, GpuError};
use super::engine::GpuEngine;
use super::layout::{EvalInput, EvalOutput, GpuDispatch, BIND_GROUP};
use super::pack::{features, place_state, prepare, Prepared};
use crate::error::Result;
use crate::model::{Aux, Drive, Layout};
use crate::simulate::Instance;

/// One debug evaluation of the right-hand side on the GPU (entry point `eval_rhs`).
#[derive(Debug, Clone, PartialEq)]
pub struct RhsEval {
    /// dy in the instance's layout (f32 widened).
    pub dy: Vec<f64>,
    /// The auxiliary outputs.
    pub aux: Aux<f64>,
    /// Stored energy E, J.
    pub energy: f64,
}

impl GpuEngine {
    /// Evaluates the right-hand side once per item on the GPU (debug entry point `eval_rhs`):
    /// state `y` (instance layout) under drive `d`. All items run padded to the largest shape.
    pub fn eval_rhs(&self, items: &[(&Instance, Vec<f64>, Drive<f64>)]) -> Result<Vec<RhsEval>> {
        let mut preps = Vec::with_capacity(items.len());
        for (inst, _, _) in items {
            preps.push(prepare(inst)?);
        }
        let r = preps.iter().map(|p| p.layout().rollers).max().unwrap_or(1);
        let t = preps.iter().map(|p| p.threads()).max().unwrap_or(1);
        let pipe = self
            .ctx
            .pipeline(Entry::Eval, self.shape(r, t, features(&preps))?)?;
        let kl = Layout::new(r);
        let ns = kl.len();
        let count = items.len();
        let mut input = vec![0f32; (ns + EvalInput::ALL.len()) * count];
        for (n, ((_, y, d), p)) in items.iter().zip(&preps).enumerate() {
            place_state(
                kl,
                p.layout(),
                y.iter().map(|&v| v as f32),
                count,
                n,
                &mut input,
            );
            for e in EvalInput::ALL {
                let v = match e {
                    EvalInput::OmegaIn => d.omega_in,
                    EvalInput::Load => d.load,
                    EvalInput::Window => d.window,
                };
                input[(ns + e.slot()) * count + n] = v as f32;
            }
        }
        let out_bytes = ((ns + EvalOutput::ALL.len()) * count * 4) as u64;
        let sizes = BufferSizes::new(count, r, t, input.len(), out_bytes);
        let mut pool = self
            .buffers
            .lock()
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let b = BufferSet::ensure(&self.ctx, &mut pool, sizes, self.max_binding());
        let refs: Vec<&Prepared> = preps.iter().collect();
        b.upload(&self.ctx, &refs, r, t, &input);
        b.write_dispatch(
            &self.ctx,
            &GpuDispatch {
                count: count as u32,
                chunk: 0,
                _pad0: 0,
                _pad1: 0,
            },
        );
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("eval"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("eval"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipe);
            pass.set_bind_group(BIND_GROUP, &b.bind, &[]);
            pass.dispatch_workgroups((count as u32).div_ceil(self.workgroup()), 1, 1);
        }
        self.ctx.queue.submit([enc.finish()]);
        let back = b.read_back(
            &self.ctx,
            ReadSizes {
                probes: out_bytes,
                ..ReadSizes::default()
            },
        )?;
        drop(pool);
        let out: &[f32] = bytemuck::cast_slice(&back.probes);
        let at = |k: usize, n: usize| out[k * count + n] as f64;
        let aux_at = |e: EvalOutput, n: usize| at(ns + e.slot(), n);
        Ok(preps
            .iter()
            .enumerate()
            .map(|(n, p)| {
                let l = p.layout();
                RhsEval {
                    dy: (0..l.len()).map(|k| at(kl.remap(l, k), n)).collect(),
                    aux: Aux {
                        friction: aux_at(EvalOutput::Friction, n),
                        input_torque: aux_at(EvalOutput::InputTorque, n),
                        force_sr: aux_at(EvalOutput::ForceSr, n),
                        force_rn: aux_at(EvalOutput::ForceRn, n),
                        penetration_sr: aux_at(EvalOutput::PenetrationSr, n),
                        penetration_rn: aux_at(EvalOutput::PenetrationRn, n),
                        power_in: aux_at(EvalOutput::PowerIn, n),
                    },
                    energy: aux_at(EvalOutput::Energy, n),
                }
            })
            .collect())
    }
}
