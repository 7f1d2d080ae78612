//! MuJoCo simulation: FFI, model/data ownership, the Meta-World-style env.
