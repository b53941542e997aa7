//! No code: the package holds the core crate's lane-width equivalence tests (tests/batch.rs),
//! compiled unoptimised (Cargo.toml says why). The pools they instantiate are the core crate's
//! generic code, so unoptimised they also show that the bytes do not depend on optimisation: the
//! scalar path and the dispatched pools they are compared with are the core crate's optimised ones.
