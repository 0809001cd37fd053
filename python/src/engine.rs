//! The engines of a Python process, opened once per (backend, adapter) and kept: the second
//! call of `prsm.run` or `prsm.evaluate` finds the GPU adapter open and its pipelines compiled,
//! which is what keeps an optimiser's per-generation call cheap.

use crate::errors::IntoPy;
use prsm::backend::{open, BackendKind};
use prsm::batch::Engine;
use pyo3::prelude::*;
use std::sync::{Arc, Mutex};

/// An open engine and what `auto` said when it fell back to the CPU.
#[derive(Clone)]
pub struct Opened {
    pub engine: Arc<dyn Engine>,
    pub notice: Option<String>,
}

type Key = (BackendKind, Option<String>);

static OPEN: Mutex<Vec<(Key, Opened)>> = Mutex::new(Vec::new());

/// The engine of `backend` on `adapter`, opened on first use.
pub fn get(backend: &str, adapter: Option<&str>) -> PyResult<Opened> {
    let kind: BackendKind = backend.parse().py_err()?;
    let key = (kind, adapter.map(str::to_string));
    let mut open_now = OPEN.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((_, o)) = open_now.iter().find(|(k, _)| *k == key) {
        return Ok(o.clone());
    }
    let s = open(kind, adapter).py_err()?;
    let o = Opened {
        engine: Arc::from(s.engine),
        notice: s.fallback.map(|f| f.to_string()),
    };
    open_now.push((key, o.clone()));
    Ok(o)
}
