//! Cycle-shape comparison of joint-angle curves (being written).
