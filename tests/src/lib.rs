//! Shared helpers of the end-to-end tests (reference data, tolerances).
