//! The top-level error: an exit code and a one-paragraph message.
