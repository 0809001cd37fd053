//! The lane runner: each worker thread keeps one lane vector of instances in flight and refills
//! a lane from the batch's queue ([`super::queue`]: follow-ups, then the longest instance) as
//! soon as its instance ends, so a short instance never waits for a long one. Each lane has its
//! own step, step count, drive and observer; the lanes share only the arithmetic of the
//! right-hand side and the RK4 step.
//!
//! The right-hand side has the GPU kernel's structure: the flank sums of `contact::Every`
//! (every thread, no branch; in f32 the series of a fully engaged interface in its place,
//! `series::Engaged`), specialised per vector to the interference its lanes need, and the
//! drive's sines, the Stribeck exp and the rolling tanh of all lanes at once.

use super::drive::LaneDrive;
use super::isa::Isa;
use super::lanes::Lanes;
use super::pack::{lanes_of, set_lane};
use super::queue::{lock, shape, Collect, Queue, Run, Shape};
use crate::batch::{failure, BatchRun, FollowUps, Followed, Progress};
use crate::error::Result;
use crate::model::{
    energy, nut_displacement, rhs_with, Aux, Drive, Engaged, Every, Plant, Real, Value,
};
use crate::observe::{LoadPhase, Observer, Sample, Status};
use crate::scenario::DriveParts;
use crate::simulate::{finish_rk4, running_residual, Instance, Outcome, PointObserver, Rk4End};
use crate::solver::rk4::Derivative;
use crate::solver::{Rk4, Stage};
use rayon::prelude::*;
use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// Outcomes of a worker went to the sink; `None` once the cancel flag was seen.
type Worked = Option<()>;

/// Runs `batch` on lane vectors `V` across the rayon threads, each outcome to `sink` as its run
/// ends and the follow-ups `sink` names in the same batch. Instances of different shapes
/// (rollers, threads) never share a vector: each shape runs as its own queue.
pub(crate) fn run_lanes<V: Lanes>(
    batch: &[Instance],
    isa: Isa,
    sink: &dyn FollowUps,
    progress: Progress<'_>,
    cancel: &AtomicBool,
) -> Result<Followed> {
    assert!(
        V::supported(),
        "lane type built on a CPU without its instructions"
    );
    // One queue per shape. Interference is a vector's, not the queue's: a vector evaluates the
    // far flanks only while one of its lanes holds an instance with a negative clearance (the
    // GPU's KernelFeatures::interference, chosen per instance there), so that a few
    // interfering instances neither double the flank work of the rest nor run as a small
    // queue of their own after it, bound by its longest instance on one thread.
    let mut shapes: Vec<Shape> = batch.iter().map(shape).collect();
    shapes.sort_unstable();
    shapes.dedup();
    let other = Mutex::new(Vec::new());
    let mut queues: Vec<Queue<'_>> = shapes
        .into_iter()
        .map(|s| Queue::new(s, batch, sink, &other))
        .collect();
    while !queues.is_empty() {
        for q in &queues {
            let workers = rayon::current_num_threads()
                .min(q.len().max(q.waiting()).div_ceil(V::LANES))
                .max(1);
            let done: Vec<Worked> = (0..workers)
                .into_par_iter()
                .map(|_| worker::<V>(q, isa, progress, cancel))
                .collect::<Result<_>>()?;
            if done.iter().any(Option::is_none) {
                return Ok(Followed::Interrupted);
            }
        }
        // Follow-ups of a shape whose queue had ended: queues of their own.
        let mut later = std::mem::take(&mut *lock(&other));
        later.sort_by_key(|(_, i)| shape(i));
        queues = later
            .chunk_by(|a, b| shape(&a.1) == shape(&b.1))
            .map(|runs| Queue::of_follow_ups(runs.to_vec(), sink, &other))
            .collect();
    }
    Ok(Followed::Complete)
}

/// [`run_lanes`] without follow-ups: outcome `i` belongs to `batch[i]`.
pub(crate) fn run_batch<V: Lanes>(
    batch: &[Instance],
    isa: Isa,
    progress: Progress<'_>,
    cancel: &AtomicBool,
) -> Result<BatchRun> {
    let sink = Collect(Mutex::new(vec![None; batch.len()]));
    if run_lanes::<V>(batch, isa, &sink, progress, cancel)? == Followed::Interrupted {
        return Ok(BatchRun::Interrupted);
    }
    let outs = sink.0.into_inner().unwrap_or_else(|e| e.into_inner());
    Ok(outs
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .map_or(BatchRun::Interrupted, BatchRun::Complete))
}

fn worker<V: Lanes>(
    q: &Queue<'_>,
    isa: Isa,
    progress: Progress<'_>,
    cancel: &AtomicBool,
) -> Result<Worked> {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if super::avx512::avx512() => {
            // SAFETY: the CPU has AVX-512F, AVX2 and FMA, checked just above.
            unsafe { work_avx512::<V>(q, progress, cancel) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 | Isa::Avx512 if super::avx::avx2_fma() => {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            unsafe { work_avx2::<V>(q, progress, cancel) }
        }
        _ => work::<V>(q, progress, cancel),
    }
}

/// [`work`] built for AVX2 with FMA: the lane loops of the inlined right-hand side become
/// 256-bit instructions and `mul_add` one instruction. Same operations, so the same bits as
/// the baseline build (whose `mul_add` is the correctly rounded library call).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn work_avx2<V: Lanes>(
    q: &Queue<'_>,
    progress: Progress<'_>,
    cancel: &AtomicBool,
) -> Result<Worked> {
    work::<V>(q, progress, cancel)
}

/// [`work`] built for AVX-512F, for the 512-bit lane types of [`super::avx512`] (whose
/// operations need the target feature in the function they are inlined into).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn work_avx512<V: Lanes>(
    q: &Queue<'_>,
    progress: Progress<'_>,
    cancel: &AtomicBool,
) -> Result<Worked> {
    work::<V>(q, progress, cancel)
}

/// The instance in one lane.
struct Active<'a, S> {
    /// The run's tag in its batch.
    tag: usize,
    inst: Cow<'a, Instance>,
    /// A spare run's flag: once set, the lane drops the run without an outcome.
    dropped: Option<Arc<AtomicBool>>,
    plant: Plant<S>,
    points: PointObserver,
    obs: Observer,
    /// The load's phase at the step points (harmonic runs).
    phase: Option<LoadPhase>,
    /// Steps taken.
    k: u64,
}

/// The lane vector of one worker and its instances.
struct Vector<'a, V: Lanes> {
    active: Vec<Option<Active<'a, V::Scalar>>>,
    plant: Plant<V>,
    y: Vec<V>,
    dt: V,
    rk: Rk4<V>,
    drive: LaneDrive<V>,
    /// Bit l set while lane l holds an instance with a negative clearance.
    interfering: u64,
}

/// What `prepare` gives: an instance ready for a lane, with its initial state.
struct Ready<'a, S> {
    lane: Active<'a, S>,
    y0: Vec<S>,
}

/// The start of [`crate::simulate::run_rk4`] for `inst`: ready for a lane, or the outcome of
/// an instance that fails before its first step (an error of the engine is the batch's).
fn prepare<'a, S: Real>(run: Run<'a>) -> Result<Prepared<'a, S>> {
    let Run { tag, inst, dropped } = run;
    let parts = (|| {
        let grid = inst.grid()?;
        let plant = inst.plant::<S>()?;
        let y0: Vec<S> = inst.initial_state()?.into_iter().map(S::c).collect();
        let e0 = energy(&plant, &y0).f64();
        let points = PointObserver::new(&inst, grid, e0)?;
        Ok((grid, plant, y0, points))
    })();
    let (grid, plant, y0, points) = match parts {
        Ok(p) => p,
        Err(e) => return Ok(Prepared::Failed(Box::new(failure(&inst, e)?))),
    };
    Ok(Prepared::Ready(Ready {
        lane: Active {
            tag,
            dropped,
            points,
            obs: Observer::new(&inst.scenario, &inst.probes),
            phase: LoadPhase::of(&inst.scenario, &grid),
            plant,
            k: 0,
            inst,
        },
        y0,
    }))
}

/// What [`prepare`] gives.
#[allow(clippy::large_enum_variant)] // one per instance started, never stored
enum Prepared<'a, S> {
    Ready(Ready<'a, S>),
    /// The instance failed before its first step, with this outcome.
    Failed(Box<Outcome>),
}

/// Lane `l` of `y` as one instance's state.
#[inline(always)]
fn extract<V: Lanes>(y: &[V], l: usize, out: &mut [V::Scalar]) {
    for (o, v) in out.iter_mut().zip(y) {
        *o = v.lane(l);
    }
}

/// The end of [`crate::simulate::run_rk4`] for the instance of lane state `y` (scalar).
fn finish<S: Real>(mut a: Active<'_, S>, y: &[S], dy: &mut [S], status: Status) -> Outcome {
    // A harmonic run whose window closed before the end of its grid has no final point.
    let final_point = status == Status::Ok && !a.obs.done();
    if final_point {
        a.points.observe_end(&a.inst, &a.plant, y, dy, &mut a.obs);
    }
    let grid = a.points.grid;
    finish_rk4(
        &a.inst,
        &grid,
        &a.plant,
        a.obs,
        Rk4End {
            y,
            e0: a.points.e0,
            status,
            steps: a.k,
            final_point,
        },
    )
}

/// The right-hand side of every lane at one stage, and the step point's observation of each
/// active lane at the first stage.
struct Stages<'s, 'a, V: Lanes> {
    active: &'s mut [Option<Active<'a, V::Scalar>>],
    plant: &'s Plant<V>,
    drives: &'s mut [DriveParts<V::Scalar>],
    /// The vectors' drive, taken where it holds every lane.
    lane_drive: &'s LaneDrive<V>,
    ys: &'s mut [V::Scalar],
    /// Scratch for the step point's observables, [`OBSERVABLES`] × LANES.
    observables: &'s mut [V::Scalar],
    /// The drive of the step's first Mid stage, which the second one reuses.
    mid: Option<Drive<V>>,
    /// Whether some lane holds an instance with a negative clearance: the far flanks then.
    interference: bool,
}

impl<V: Lanes> Stages<'_, '_, V> {
    /// Every lane's drive at `stage` of its current step.
    #[inline(always)]
    fn drive(&mut self, stage: Stage) -> Drive<V> {
        if let (Stage::Mid, Some(d)) = (stage, self.mid) {
            return d;
        }
        let c = stage.fraction();
        let drive = if self.lane_drive.on_vectors() {
            self.lane_drive.at(c)
        } else {
            self.scalar_drive(c)
        };
        if stage == Stage::Mid {
            self.mid = Some(drive);
        }
        drive
    }

    /// [`Self::drive`] through each lane's scalar `drive_parts_at` (speed runs).
    #[inline(always)]
    fn scalar_drive(&mut self, c: f64) -> Drive<V> {
        for (d, a) in self.drives.iter_mut().zip(self.active.iter()) {
            if let Some(a) = a {
                *d = a.inst.scenario.drive_parts_at(&a.points.grid, a.k, c);
            }
        }
        let drives = &*self.drives;
        let lanes = |f: fn(&DriveParts<V::Scalar>) -> V::Scalar| V::from_fn(|l| f(&drives[l]));
        let phase = lanes(|d| d.phase);
        Drive {
            omega_in: lanes(|d| d.omega_in),
            load: lanes(|d| d.load_amplitude).mul_add(phase.sin(), lanes(|d| d.load_mean)),
            window: lanes(|d| d.window),
        }
    }
}

impl<V: Lanes> Derivative<V> for Stages<'_, '_, V> {
    // Inlined into `work`, so that the right-hand side is built for `work_avx2`'s instruction
    // set too.
    #[inline(always)]
    fn eval(&mut self, stage: Stage, y: &[V], dy: &mut [V]) {
        let drive = self.drive(stage);
        let aux = lane_rhs(self.interference, self.plant, &drive, y, dy);
        if stage == Stage::Start {
            // θ_in is 0 in a harmonic run: lanes of it only where some lane is not one.
            let theta = if self.lane_drive.on_vectors() {
                V::zero()
            } else {
                let active = &*self.active;
                V::from_fn(|i| match &active[i] {
                    Some(a) => a.inst.scenario.theta_at(&a.points.grid, a.k),
                    None => V::Scalar::zero(),
                })
            };
            observe_lanes(
                self.active,
                self.plant,
                y,
                theta,
                &aux,
                self.ys,
                self.observables,
            );
        }
    }
}

/// The lane engines' right-hand side: in f32 with the series of every fully engaged interface
/// ([`Engaged`]), in f64 with the thread loop ([`Every`]); the far flanks only for a vector
/// with interference (`true`), whose other lanes they leave as they are.
#[inline(always)]
pub(super) fn lane_rhs<V: Lanes>(
    interference: bool,
    plant: &Plant<V>,
    drive: &Drive<V>,
    y: &[V],
    dy: &mut [V],
) -> Aux<V> {
    match (V::Scalar::ENGAGED_SERIES, interference) {
        (true, true) => rhs_with::<V, Engaged<true>>(plant, drive, y, dy),
        (true, false) => rhs_with::<V, Engaged<false>>(plant, drive, y, dy),
        (false, true) => rhs_with::<V, Every<true>>(plant, drive, y, dy),
        (false, false) => rhs_with::<V, Every<false>>(plant, drive, y, dy),
    }
}

/// The observables of a step point ([`crate::observe::Sample`]) in the order
/// [`observe_lanes`] writes them, lane-major per observable.
const OBSERVABLES: usize = 9;

/// The step point of every active lane at θ_in `theta`, through the scalar observer of its instance. The
/// observables are formed on the vectors, with the scalar `sample`'s operations, and moved out
/// lane by lane; a lane's whole state is moved out only where its observer needs the energy.
/// Inlined into `work`, so that the lane moves are built for its instruction set.
#[inline(always)]
fn observe_lanes<V: Lanes>(
    active: &mut [Option<Active<'_, V::Scalar>>],
    plant: &Plant<V>,
    y: &[V],
    theta: V,
    aux: &Aux<V>,
    ys: &mut [V::Scalar],
    observables: &mut [V::Scalar],
) {
    let l = plant.layout;
    let values = [
        nut_displacement(plant, y, theta),
        y[l.v_n()],
        aux.friction,
        y[1],
        aux.input_torque,
        aux.force_sr,
        aux.force_rn,
        aux.penetration_sr,
        aux.penetration_rn,
    ];
    let n = V::LANES;
    let lanes = &mut observables[..OBSERVABLES * n];
    for (o, v) in lanes.chunks_exact_mut(n).zip(values) {
        v.write_lanes(o);
    }
    for (i, a) in active.iter_mut().enumerate() {
        if let Some(a) = a {
            let v = |j: usize| lanes[j * n + i].f64();
            let s = Sample {
                x_n: v(0),
                v_n: v(1),
                friction: v(2),
                omega_s: v(3),
                torque: v(4),
                force_sr: v(5),
                force_rn: v(6),
                pen_sr: v(7),
                pen_rn: v(8),
                energy_residual: f64::NAN,
                load_phase: a.phase.as_mut().map(|p| p.at(a.k)),
            };
            let (plant, e0) = (&a.plant, a.points.e0);
            a.points.observe_sample(a.k, s, &mut a.obs, || {
                extract(y, i, ys);
                running_residual(plant, ys, e0)
            });
        }
    }
}

/// One worker's loop: fill free lanes, step every lane once, retire the lanes that ended.
#[inline(always)]
fn work<V: Lanes>(q: &Queue<'_>, progress: Progress<'_>, cancel: &AtomicBool) -> Result<Worked> {
    let n = V::LANES;
    let mut vec: Option<Vector<'_, V>> = None;
    let mut ys: Vec<V::Scalar> = Vec::new();
    let mut dys: Vec<V::Scalar> = Vec::new();
    let mut observables = vec![V::Scalar::zero(); OBSERVABLES * n];
    // Idle lanes keep the last drive they had: any finite one serves.
    let z = V::Scalar::zero();
    let mut drives = vec![
        DriveParts {
            omega_in: z,
            load_mean: z,
            load_amplitude: z,
            phase: z,
            window: z,
        };
        n
    ];
    loop {
        if cancel.load(Ordering::Relaxed) {
            return Ok(None);
        }
        // Refill: an instance that ends before its first step (0 steps) leaves at once.
        for l in 0..n {
            while vec.as_ref().is_none_or(|v| v.active[l].is_none()) {
                let interfering = vec.as_ref().is_some_and(|v| v.interfering != 0);
                // A vector that holds nothing may take an interfering spare run.
                let idle = || {
                    vec.as_ref()
                        .is_none_or(|v| v.active.iter().all(Option::is_none))
                };
                let Some(run) = q
                    .pop(interfering)
                    .or_else(|| q.spare(interfering || idle()))
                else {
                    break;
                };
                let tag = run.tag;
                let ready = match prepare::<V::Scalar>(run)? {
                    Prepared::Ready(r) => r,
                    Prepared::Failed(outcome) => {
                        q.ended(tag, *outcome)?;
                        progress(1);
                        continue;
                    }
                };
                let v = vec.get_or_insert_with(|| {
                    let len = ready.y0.len();
                    ys = vec![V::Scalar::zero(); len];
                    dys = ys.clone();
                    Vector {
                        active: (0..n).map(|_| None).collect(),
                        plant: lanes_of(&ready.lane.plant),
                        y: vec![V::zero(); len],
                        dt: V::zero(),
                        rk: Rk4::new(len),
                        drive: LaneDrive::new(),
                        interfering: 0,
                    }
                });
                set_lane(&mut v.plant, l, &ready.lane.plant);
                for (y, &y0) in v.y.iter_mut().zip(&ready.y0) {
                    y.set_lane(l, y0);
                }
                v.dt.set_lane(l, V::Scalar::c(ready.lane.points.grid.dt));
                if ready.lane.points.grid.steps == 0 {
                    q.ended(tag, finish(ready.lane, &ready.y0, &mut dys, Status::Ok))?;
                    progress(1);
                } else {
                    v.drive
                        .start(l, &ready.lane.inst.scenario, &ready.lane.points.grid);
                    v.interfering &= !(1 << l);
                    v.interfering |= u64::from(ready.lane.inst.interferes()) << l;
                    v.active[l] = Some(ready.lane);
                }
            }
        }
        let Some(v) = vec.as_mut() else {
            break;
        };
        if v.active.iter().all(Option::is_none) {
            break;
        }
        let Vector {
            active,
            plant,
            y,
            dt,
            rk,
            drive,
            interfering,
        } = v;
        let mut f = Stages::<V> {
            active,
            plant,
            drives: &mut drives,
            lane_drive: drive,
            ys: &mut ys,
            observables: &mut observables,
            mid: None,
            interference: *interfering != 0,
        };
        rk.step_with(*dt, y, &mut f);
        drive.advance();
        let bad = V::nonfinite_lanes(y);
        for (l, slot) in active.iter_mut().enumerate() {
            let Some(a) = slot else { continue };
            a.k += 1;
            // `None`: a spare run no longer wanted, which ends without an outcome.
            let status = if a
                .dropped
                .as_ref()
                .is_some_and(|d| d.load(Ordering::Relaxed))
            {
                None
            } else if bad & (1 << l) != 0 {
                Some(Status::Nonfinite)
            } else if a.k == a.points.grid.steps || a.obs.done() {
                Some(Status::Ok)
            } else {
                continue;
            };
            let a = slot.take().expect("an active lane");
            drive.retire(l);
            *interfering &= !(1 << l);
            let Some(status) = status else { continue };
            extract(y, l, &mut ys);
            q.ended(a.tag, finish(a, &ys, &mut dys, status))?;
            progress(1);
        }
    }
    Ok(Some(()))
}
