//! myodyn-report
