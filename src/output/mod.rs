//! Output files of a run directory: CSV tables and the manifest.

pub mod csv;
pub mod lock;
pub mod manifest;
pub mod tables;

pub use manifest::Manifest;
pub use tables::Tables;
