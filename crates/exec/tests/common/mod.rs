//! Helpers shared by the integration tests: the float64 reference renderer, volume loading,
//! in-memory stores and image comparison.

#![allow(dead_code)]

pub mod cases;
pub mod channels;
pub mod reference;
pub mod shapes;
