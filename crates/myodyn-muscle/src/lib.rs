//! myodyn-muscle
