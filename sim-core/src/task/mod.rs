//! The imitation task: reference motions, observations, rewards, terminations, episodes and the
//! scenarios of the study, as environments with `reset` and `step` (one or a batch).

pub mod reference;
