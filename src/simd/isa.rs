//! The instruction sets the lane engines' hot loop is built for, which this CPU has, and the
//! cap `PRSM_SIMD_ISA` puts on them. A lane computes the same bits on every one (tests/simd.rs),
//! so the choice changes only the speed.

use crate::error::{PrsmError, Result};

/// The instruction set the hot loop is built for, ordered narrowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// What every CPU of the target has (SSE2 on x86-64).
    Baseline,
    /// AVX2 with FMA (x86-64), detected at run time.
    Avx2,
    /// AVX-512F with AVX2 and FMA (x86-64), detected at run time.
    Avx512,
}

impl Isa {
    /// Every instruction set, narrowest first.
    pub const ALL: [Isa; 3] = [Isa::Baseline, Isa::Avx2, Isa::Avx512];

    /// The environment variable that caps the lane engines' instruction set
    /// ([`SimdEngine::new`](super::SimdEngine::new)): `baseline`, `avx2` or `avx512`
    /// ([`Isa::key`]). The outcomes are the same bits on every one, so it changes only the
    /// speed: a CPU on which the 512-bit registers run slower than the 256-bit ones (one that
    /// splits them in two, or lowers its clock for them) can be held to AVX2.
    pub const ENV: &'static str = "PRSM_SIMD_ISA";

    /// The name [`Isa::ENV`] takes.
    pub fn key(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// The instruction set keyed `s` (case-insensitive, surrounding blanks ignored).
    pub fn parse(s: &str) -> Option<Isa> {
        Isa::ALL
            .into_iter()
            .find(|i| i.key().eq_ignore_ascii_case(s.trim()))
    }

    /// The lane engines' instruction set: the widest this CPU has, capped by `env` (the value
    /// of [`Isa::ENV`]; unset or blank: no cap). `Err` names an `env` that keys none.
    pub fn configured(env: Option<&str>) -> Result<Isa> {
        let widest = Isa::detect();
        match env.filter(|v| !v.trim().is_empty()) {
            None => Ok(widest),
            Some(v) => Isa::parse(v).map(Isa::available).ok_or_else(|| {
                let keys: Vec<&str> = Isa::ALL.iter().map(|i| i.key()).collect();
                PrsmError::invalid(
                    Isa::ENV,
                    format!("must be {} (or unset)", keys.join(", ")),
                    v,
                )
            }),
        }
    }

    /// [`Isa::configured`] with this process's [`Isa::ENV`].
    pub fn from_env() -> Result<Isa> {
        Isa::configured(std::env::var(Isa::ENV).ok().as_deref())
    }

    /// The widest this CPU runs.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if super::avx512::avx512() {
                return Isa::Avx512;
            }
            if super::avx::avx2_fma() {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// `self` where this CPU has it, else the widest narrower one it has.
    pub fn available(self) -> Isa {
        self.min(Isa::detect())
    }

    /// Name in the engine's description.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "AVX2+FMA",
            Isa::Avx512 => "AVX-512",
        }
    }
}
