//! Built-in reference motions (being authored).
