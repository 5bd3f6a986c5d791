//! The emitter: snapshots of generated source, hostile names, the C backend.

mod c_backend;
mod f32_pool;
mod hostile;
mod source;
