//! Cross-crate and cross-target consistency tests live in `tests/`.
