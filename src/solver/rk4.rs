//! Classical fixed-step fourth-order Runge–Kutta. The caller maps each [`Stage`] to a time from
//! the integer step index (t = (k + c)·dt), so time never accumulates rounding error
//! (docs/model.md §11). `shaders/rk4.wgsl` follows the same stage order.

use crate::model::Value;

/// Where a stage is evaluated within the step [t_k, t_k + dt].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// t_k (stage 1).
    Start,
    /// t_k + dt/2 (stages 2 and 3).
    Mid,
    /// t_k + dt (stage 4).
    End,
}

impl Stage {
    /// Fraction c of the step at which the stage is evaluated.
    pub fn fraction(self) -> f64 {
        match self {
            Stage::Start => 0.0,
            Stage::Mid => 0.5,
            Stage::End => 1.0,
        }
    }
}

/// What an RK4 step evaluates: dy = f(y) at a stage. Every `FnMut(Stage, &[T], &mut [T])` is
/// one; a type of its own can mark its `eval` `#[inline(always)]`, which a closure cannot on
/// stable Rust (the SIMD engine needs it inlined into its instruction-set builds).
pub trait Derivative<T> {
    /// Writes the derivative at `y` into `dy`.
    fn eval(&mut self, stage: Stage, y: &[T], dy: &mut [T]);
}

impl<T, F: FnMut(Stage, &[T], &mut [T])> Derivative<T> for F {
    #[inline(always)]
    fn eval(&mut self, stage: Stage, y: &[T], dy: &mut [T]) {
        self(stage, y, dy)
    }
}

/// Work buffers of the RK4 step, allocated once per instance.
#[derive(Debug, Clone)]
pub struct Rk4<T> {
    k1: Vec<T>,
    k2: Vec<T>,
    k3: Vec<T>,
    k4: Vec<T>,
    tmp: Vec<T>,
}

impl<T: Value> Rk4<T> {
    /// Buffers for a state of length `dim`.
    pub fn new(dim: usize) -> Self {
        let z = vec![T::zero(); dim];
        Rk4 {
            k1: z.clone(),
            k2: z.clone(),
            k3: z.clone(),
            k4: z.clone(),
            tmp: z,
        }
    }

    /// Advances `y` by one step of `dt`: y += dt/6 (k1 + 2 k2 + 2 k3 + k4).
    /// `f(stage, y, dy)` evaluates the derivative; stage 1 is called first, at the current y.
    #[inline(always)]
    pub fn step(&mut self, dt: T, y: &mut [T], mut f: impl FnMut(Stage, &[T], &mut [T])) {
        self.step_with(dt, y, &mut f);
    }

    /// [`Rk4::step`] with any [`Derivative`].
    #[inline(always)]
    pub fn step_with(&mut self, dt: T, y: &mut [T], f: &mut impl Derivative<T>) {
        let half = T::c(0.5) * dt;
        f.eval(Stage::Start, y, &mut self.k1);
        for ((t, &yi), &k) in self.tmp.iter_mut().zip(y.iter()).zip(&self.k1) {
            *t = yi + half * k;
        }
        f.eval(Stage::Mid, &self.tmp, &mut self.k2);
        for ((t, &yi), &k) in self.tmp.iter_mut().zip(y.iter()).zip(&self.k2) {
            *t = yi + half * k;
        }
        f.eval(Stage::Mid, &self.tmp, &mut self.k3);
        for ((t, &yi), &k) in self.tmp.iter_mut().zip(y.iter()).zip(&self.k3) {
            *t = yi + dt * k;
        }
        f.eval(Stage::End, &self.tmp, &mut self.k4);
        let sixth = dt / T::c(6.0);
        let two = T::c(2.0);
        for (i, yi) in y.iter_mut().enumerate() {
            *yi += sixth * (self.k1[i] + two * (self.k2[i] + self.k3[i]) + self.k4[i]);
        }
    }
}
