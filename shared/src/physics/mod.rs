//! Layer 1, the physics: the 3-DoF quarter car with a seat, its integrators, the roads, and
//! everything measured on a response. Nothing here knows about configuration files, search or
//! processes; every quantity is SI unless a name says otherwise (`speed_kmh`).
//!
//! * [`model`]: parameters, the state-space matrices and the frequency response;
//! * [`modes`]: static deflections, natural frequencies and damped modes of a design;
//! * [`integrate`]: the exact discretisation, RK4 and the steady-state start;
//! * [`road`], [`iri`]: road inputs (bump, sine, ISO 8608, measured profile) and the IRI;
//! * [`wk`], [`metrics`], [`exposure`]: ISO 2631-1 weighting, comfort metrics, exposure limits;
//! * [`spectral`]: the frequency-domain evaluation on random roads;
//! * [`batch`], [`simd`]: the batched kernel (16 designs per pass) and its lane types;
//! * [`linalg`]: the small dense linear algebra the model needs.

pub mod batch;
pub mod exposure;
pub mod integrate;
pub mod iri;
pub mod linalg;
pub mod metrics;
pub mod model;
pub mod modes;
pub mod road;
pub mod simd;
pub mod spectral;
pub mod wk;
