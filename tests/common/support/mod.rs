//! Helpers shared by the examples and the GPU tests, one module a concern; everything is
//! re-exported here, so callers write `support::pump` whichever module it lives in.

#![allow(dead_code)]

mod app;
mod flags;
mod framing;
mod measure;
mod readback;
mod scene;

// Each example uses some of them.
#[allow(unused_imports)]
pub use app::*;
#[allow(unused_imports)]
pub use flags::*;
#[allow(unused_imports)]
pub use framing::*;
#[allow(unused_imports)]
pub use measure::*;
#[allow(unused_imports)]
pub use readback::*;
#[allow(unused_imports)]
pub use scene::*;
