//! Shared helpers of the workspace integration tests (the tests are in `tests/tests/`).
