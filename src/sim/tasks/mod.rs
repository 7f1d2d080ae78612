//! The shipped tasks, one module each: its name, scene file, spec and the
//! scripted expert's route. The registry that lists them is
//! `shipped_tasks!` in `sim/task.rs`.

pub mod button_press;
pub mod drawer_close;
pub mod window_close;
