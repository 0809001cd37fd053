//! The documents: the README and docs/*.md run as written, their figures against results/, the layers of src/ and the metric registry they are generated from.
//!
//! One test binary per boundary, not one per file: each links the whole library, and 40 of
//! them made the first `cargo test --release` mostly linking (README, "Building"). The files
//! stay in tests/ and are modules here; `cargo test --release --test docs FILE::` runs one.

#[path = "../cluster_docs.rs"]
mod cluster_docs;
#[path = "../docs.rs"]
mod docs;
#[path = "../layers.rs"]
mod layers;
#[path = "../metric_registry.rs"]
mod metric_registry;
#[path = "../readme_figures.rs"]
mod readme_figures;
#[path = "../spec_refs.rs"]
mod spec_refs;
