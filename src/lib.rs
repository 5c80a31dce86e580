//! Cross-crate integration tests of rlvo live in `tests/`; this library is empty.
