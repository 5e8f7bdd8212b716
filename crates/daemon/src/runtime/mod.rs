//! The robot's control loop, shared by `bbr sim` and `bbr run`: the clock
//! abstraction and one tick of sensing, estimating, controlling and
//! allocating.

pub mod clock;
