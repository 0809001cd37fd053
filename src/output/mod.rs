//! Output files of a run directory: CSV tables and the manifest.

pub mod atomic;
pub mod csv;
pub mod guard;
pub mod lease;
pub mod lock;
pub mod manifest;
pub mod record;
pub mod seal;
pub mod tables;

pub use manifest::Manifest;
pub use tables::Tables;
